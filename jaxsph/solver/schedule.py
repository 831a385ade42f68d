"""The run schedule: a plain plan of step ranges, then one scan executor.

A run is split at the snapshot steps into *segments*.  Inside a segment the
steps are scanned in *stretches*: a stretch is ``blocks`` blocks of
``length`` steps from step ``start``; a block that records first keeps the
recorders' values of its starting state, and with progress a check follows
every ``report`` blocks (the stepper's ``report`` decides whether to call the
host).  The plan is made in Python from static integers; :func:`execute` turns each stretch into nested ``lax.scan`` whose
only outputs are what the recorders keep (never particles x steps).
"""
from __future__ import annotations

from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
from jax import lax

__all__ = ["Stretch", "Plan", "make_plan", "Stepper", "execute", "execute_count"]


class Stretch(NamedTuple):
    start: int  # first step
    blocks: int  # number of blocks
    length: int  # steps per block
    record: bool  # each block first records its starting state
    report: int  # progress check after every `report` blocks (0: none)


class Plan(NamedTuple):
    """segments: per segment between snapshots, its stretches; snapshots: the
    snapshot steps (a segment ends at each); n_steps; stride: the record
    stride or None; record_last: the final state is a record step too."""

    segments: tuple
    snapshots: tuple
    n_steps: int
    stride: int | None
    record_last: bool


def _segment(a: int, b: int, stride: int | None, chunk: int | None) -> tuple:
    """Stretches covering steps a .. b-1."""
    out = []
    if stride is None:
        if chunk is None:
            return (Stretch(a, 1, b - a, False, 0),) if b > a else ()
        q, r = divmod(b - a, chunk)
        if q:
            out.append(Stretch(a, q, chunk, False, 1))
        if r:
            out.append(Stretch(a + q * chunk, 1, r, False, 1))
        return tuple(out)
    first = min(-(-a // stride) * stride, b)  # first record step >= a
    if first > a:
        out.append(Stretch(a, 1, first - a, False, 0))
    if first < b:
        q, r = divmod(b - first, stride)
        rep = 0 if chunk is None else max(1, chunk // stride)
        if q:
            out.append(Stretch(first, q, stride, True, rep))
        if r:
            out.append(Stretch(first + q * stride, 1, r, True, 1 if rep else 0))
    return tuple(out)


def make_plan(n_steps: int, snapshot_steps, stride: int | None, chunk: int | None) -> Plan:
    """The plan of a run of ``n_steps`` with snapshots at ``snapshot_steps``,
    records every ``stride`` steps and a progress check every ~``chunk`` steps."""
    snaps = tuple(min(max(s, 0), n_steps) for s in snapshot_steps)
    bounds = (0,) + snaps + (n_steps,)
    segs = tuple(_segment(a, b, stride, chunk) for a, b in zip(bounds[:-1], bounds[1:]))
    return Plan(segs, snaps, n_steps, stride, stride is not None and n_steps % stride == 0)


class Stepper(NamedTuple):
    """What the executor needs: step(state, n) -> state (n traced);
    record(state) -> pytree or None; report(done, state) -> state, or None;
    unroll: steps per loop iteration; remat_block: checkpointed blocks of
    this many steps (reverse mode), or None."""

    step: Callable
    record: Callable | None
    report: Callable | None
    unroll: int
    remat_block: int | None


def _steps(st: Stepper, state, start, length: int):
    """``length`` steps from ``start`` (static int or traced)."""
    if length <= 0:
        return state

    def body(c, n):
        return st.step(c, n), None

    def flat(c, s0, m):
        c, _ = lax.scan(body, c, s0 + jnp.arange(m, dtype=jnp.int32), unroll=st.unroll)
        return c

    if st.remat_block is None or length <= st.remat_block:
        return flat(state, start, length)
    q, r = divmod(length, st.remat_block)
    blk = jax.checkpoint(lambda c, k: (flat(c, start + k * st.remat_block, st.remat_block), None))
    state, _ = lax.scan(blk, state, jnp.arange(q, dtype=jnp.int32))
    return flat(state, start + q * st.remat_block, r) if r else state


def execute(st: Stepper, state, s: Stretch):
    """Run one stretch; returns the state and its records (stacked over blocks) or None."""
    if s.blocks == 1 and not s.record and not s.report:
        return _steps(st, state, s.start, s.length), None

    def block(c, k):
        y = st.record(c) if s.record else None
        return _steps(st, c, s.start + k * s.length, s.length), y

    ub = st.unroll if s.length < st.unroll else 1  # blocks shorter than the unroll unroll here
    if not s.report:
        return lax.scan(block, state, jnp.arange(s.blocks, dtype=jnp.int32), unroll=ub)
    m = s.report
    groups, rest = divmod(s.blocks, m)
    ys = []
    if groups:
        def group(c, g):
            c, y = lax.scan(block, c, g * m + jnp.arange(m, dtype=jnp.int32), unroll=ub)
            return st.report(s.start + (g + 1) * m * s.length, c), y

        state, y = lax.scan(group, state, jnp.arange(groups, dtype=jnp.int32))
        ys.append(None if y is None else jax.tree.map(lambda a: a.reshape((groups * m,) + a.shape[2:]), y))
    if rest:
        state, y = lax.scan(block, state, groups * m + jnp.arange(rest, dtype=jnp.int32), unroll=ub)
        state = st.report(s.start + s.blocks * s.length, state)
        ys.append(y)
    if not s.record:
        return state, None
    return state, jax.tree.map(lambda *a: jnp.concatenate(a), *ys)


def execute_count(st: Stepper, state, count):
    """``count`` steps (traced int32) from step 0: a loop of ``st.unroll``
    steps per iteration while whole iterations fit, then each remaining step
    under a conditional.  The loop's counter is never batched (under ``vmap``
    ``count`` is the lanes' largest), so the conditionals inside a step stay
    conditionals.  Nothing is recorded."""
    u = st.unroll

    def body(c):
        n, s = c
        for k in range(u):
            s = st.step(s, n + k)
        return n + u, s

    n, state = lax.while_loop(lambda c: c[0] + u <= count, body, (jnp.zeros((), jnp.int32), state))
    for k in range(u - 1):
        state = lax.cond(n + k < count, lambda s, m=n + k: st.step(s, m), lambda s: s, state)
    return state
