"""Lanes: many runs of one compiled program that differ only in traced inputs
(α_Π, β_Π, the Courant number through Δt and the step count, a calibration
start), and the three ways to run them.

- ``"sequential"``: one lane after the other through the one-lane program.
- ``"parallel"``: the same one-lane program on a pool of host threads, one
  per core, longest lane first (greedy list scheduling); JAX releases the
  GIL while a program runs, so the lanes use every core.  No masked steps.
- ``"vmap"``: lanes batched into one program (``jax.vmap``, the lane axis
  leading), sharded over the devices where there are several.  Lanes of
  different lengths are grouped so that the steps a batch runs past its
  shorter lanes' ends (masked) stay within :data:`MASKED_WASTE` of its
  useful steps.
- ``"auto"``: whichever :func:`estimate` predicts fastest, from the lanes'
  step counts, the cores and devices, and the per-lane costs measured on
  this project's CPU (:data:`LANE_COST`, ``scripts/sweep_bench.py``).

The functions here never look inside a lane: ``single(lane) -> out`` and
``batched(stacked_lanes, n_steps) -> stacked_out`` are what the caller
compiled (a run, or a value and gradient).
"""
from __future__ import annotations

import os
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from typing import Callable, NamedTuple, Sequence

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec
from .tuning import jit as _jit

__all__ = ["STRATEGIES", "MASKED_WASTE", "LANE_COST", "LaneCost", "host_cores", "batches", "makespan", "estimate",
           "choose", "map_lanes", "Program", "Lanes"]

STRATEGIES = ("auto", "sequential", "parallel", "vmap")

#: a vmapped batch's masked steps stay at most this fraction of its useful steps
MASKED_WASTE = 0.25


class LaneCost(NamedTuple):
    """Wall time of one lane-step by each strategy, as a multiple of the same
    step of a lane run alone (measured, ``python scripts/sweep_bench.py``)."""

    vmap_one_core: float  # inside a vmapped batch, the process on one core
    vmap_cores: float  # the same, XLA free to split the batch's loops over the cores
    vmap_sharded: float  # inside a batch sharded over devices, per device (each on its own core)
    parallel: float  # a lane on a pool thread while the other threads run theirs


#: measured on this project's 2-core CPU (docs/performance.md, "Lanes"): medians over the
#: benchmark's cases (fixed and moving, float64 and float32, 1D and 2D, alpha and Courant lanes)
LANE_COST = LaneCost(vmap_one_core=0.98, vmap_cores=1.05, vmap_sharded=1.18, parallel=1.04)


def host_cores() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def batches(counts: Sequence[int], waste: float = MASKED_WASTE) -> list[list[int]]:
    """Lane indices grouped into batches, longest first, each batch growing
    while its masked steps ``Σ (n_max - n_i)`` stay within ``waste`` of its
    useful steps ``Σ n_i``."""
    order = sorted(range(len(counts)), key=lambda i: -counts[i])
    out: list[list[int]] = []
    for i in order:
        if out:
            b = out[-1]
            top = counts[b[0]]
            useful = sum(counts[j] for j in b) + counts[i]
            if top * (len(b) + 1) - useful <= waste * useful:
                b.append(i)
                continue
        out.append([i])
    return out


def makespan(counts: Sequence[int], workers: int) -> int:
    """Steps of the busiest of ``workers`` threads taking lanes longest first."""
    load = [0] * max(1, workers)
    for n in sorted(counts, reverse=True):
        load[load.index(min(load))] += n
    return max(load)


def _platform() -> str:
    return jax.devices()[0].platform


def estimate(counts: Sequence[int], *, workers: int | None = None, devices: int | None = None,
             platform: str | None = None, cost: LaneCost = LANE_COST) -> dict:
    """Predicted wall time of each strategy, in lane-steps of a lone lane on one core.

    sequential: ``Σ n_i``.  parallel (CPU, two or more cores):
    ``makespan(n, cores) · cost.parallel``.  vmap: ``Σ_batches B · n_max · c``,
    with ``c`` the measured per-lane-step cost of a batch: on one core, on
    several (one device), or sharded, shared by ``min(devices, cores)``
    devices.  Off the CPU nothing was measured: vmap is taken as
    free per lane (one step of the batch costs one lone step)."""
    workers = host_cores() if workers is None else workers
    devices = len(jax.devices()) if devices is None else devices
    platform = _platform() if platform is None else platform
    out = {"sequential": float(sum(counts))}
    groups = batches(counts)
    if platform == "cpu":
        if workers >= 2 and len(counts) > 1:
            out["parallel"] = makespan(counts, workers) * cost.parallel
        if devices > 1:  # each device's shard of a batch on its own core
            per = cost.vmap_sharded / min(devices, max(1, workers))
        else:
            per = cost.vmap_one_core if workers < 2 else cost.vmap_cores
        out["vmap"] = sum(len(b) * counts[b[0]] for b in groups) * per
    else:
        out["vmap"] = float(sum(counts[b[0]] for b in groups))
    return out


def choose(counts: Sequence[int], **kw) -> str:
    """The strategy :func:`estimate` predicts fastest (sequential for one lane)."""
    if len(counts) < 2:
        return "sequential"
    est = estimate(counts, **kw)
    return min(est, key=est.get)


def _signature(args):
    """What a compiled program is specialised on: the inputs' tree, shapes, dtypes, weak types, shardings."""
    leaves, tree = jax.tree.flatten(args)
    return tree, tuple((np.shape(x), x.dtype if hasattr(x, "dtype") else np.result_type(x),
                        getattr(x, "weak_type", False), getattr(x, "sharding", None)) for x in leaves)


class Program:
    """A jitted function compiled ahead of its first call (``lower().compile()``),
    once per input signature, so that the time of a call is its run's and the
    compilation is measured apart (:meth:`compile` returns its seconds; 0 when
    that signature was compiled before).  Calls run the stored executable."""

    def __init__(self, fn: Callable):
        self._fn = fn if hasattr(fn, "lower") else _jit(fn)
        self._exe: dict = {}
        self._lock = threading.Lock()

    def compile(self, *args) -> float:
        key = _signature(args)
        with self._lock:
            if key in self._exe:
                return 0.0
            t0 = time.perf_counter()
            self._exe[key] = self._fn.lower(*args).compile()
            return time.perf_counter() - t0

    def __call__(self, *args):
        exe = self._exe.get(_signature(args))
        if exe is None:
            self.compile(*args)
            exe = self._exe[_signature(args)]
        return exe(*args)


class Lanes(NamedTuple):
    """What :func:`map_lanes` returns: the outputs (host numpy pytrees, in the
    lanes' order), the strategy used, each lane's run seconds (the compiled
    call's; a batch's shared by its lanes) and the seconds spent compiling
    (the programs given as :class:`Program`, before any lane is timed)."""

    out: list
    strategy: str
    run_s: list
    compile_s: float


def _stack(lanes):
    return jax.tree.map(lambda *a: jnp.stack(a), *lanes)


def _shard(stacked, n: int):
    """Pad the lane axis to a multiple of the device count (repeating the last
    lane) and shard it over the devices; on one device as given."""
    devs = jax.devices()
    if len(devs) < 2:
        return stacked
    pad = (-n) % len(devs)
    if pad:
        stacked = jax.tree.map(lambda x: jnp.concatenate([x, jnp.repeat(x[-1:], pad, axis=0)]), stacked)
    sh = NamedSharding(Mesh(np.array(devs), ("lanes",)), PartitionSpec("lanes"))
    return jax.tree.map(lambda x: jax.device_put(x, sh), stacked)


def map_lanes(single: Callable, batched: Callable | None, lanes: Sequence, counts: Sequence[int], *,
              strategy: str = "auto", workers: int | None = None,
              progress: Callable[[int, int], None] | None = None) -> tuple[list, str, list]:
    """``[single(lane) for lane in lanes]`` by ``strategy``; returns :class:`Lanes`:
    the outputs (host numpy pytrees, in the lanes' order), the strategy used,
    each lane's seconds (its own run, on its thread; a batch's time shared by
    its lanes) and the compile seconds.  A program given as :class:`Program` is
    compiled before its first lane is timed, so a lane's seconds are its run's
    alone; another callable's first call includes whatever it compiles.

    ``batched(stacked, n_steps)``: the lanes' program vmapped (lane axis 0),
    ``n_steps`` the batch's longest count (int32); None: no vmap.
    ``counts``: each lane's step count (what the schedule and the masked
    waste are reckoned in).  ``progress(done, total)`` after each lane or batch.
    """
    if strategy not in STRATEGIES:
        raise ValueError(f"strategy: got {strategy!r}; valid strategies are {', '.join(map(repr, STRATEGIES))}")
    if len(lanes) != len(counts):
        raise ValueError(f"counts: {len(counts)} step counts for {len(lanes)} lanes")
    workers = host_cores() if workers is None else workers
    if strategy == "auto":
        strategy = choose(counts, workers=workers)
        if strategy == "vmap" and batched is None:
            strategy = "parallel" if workers >= 2 and len(lanes) > 1 else "sequential"
    if strategy == "vmap" and batched is None:
        raise ValueError("strategy: 'vmap' needs a batched program; this caller has none")
    total, done = len(lanes), 0
    out: list = [None] * total
    secs: list = [0.0] * total
    compile_s = 0.0

    def host(f, *args):
        t0 = time.perf_counter()
        y = jax.tree.map(np.asarray, jax.block_until_ready(f(*args)))
        return y, time.perf_counter() - t0

    if strategy != "vmap" and isinstance(single, Program):
        for lane in lanes:  # one signature for lanes of one group; compiled once, before any lane runs
            compile_s += single.compile(lane)
    if strategy == "sequential" or (strategy == "parallel" and (workers < 2 or total < 2)):
        for i, lane in enumerate(lanes):
            out[i], secs[i] = host(single, lane)
            done += 1
            if progress:
                progress(done, total)
        return Lanes(out, strategy, secs, compile_s)
    if strategy == "parallel":
        order = sorted(range(total), key=lambda i: -counts[i])
        with ThreadPoolExecutor(max_workers=min(workers, total)) as pool:
            futs = {pool.submit(host, single, lanes[i]): i for i in order}
            for f in futs:  # collected in submission order; each finishes on its thread
                out[futs[f]], secs[futs[f]] = f.result()
                done += 1
                if progress:
                    progress(done, total)
        return Lanes(out, "parallel", secs, compile_s)
    for b in batches(counts):
        stacked = _shard(_stack([lanes[i] for i in b]), len(b))
        n_b = jnp.asarray(counts[b[0]], jnp.int32)
        if isinstance(batched, Program):
            compile_s += batched.compile(stacked, n_b)
        res, t = host(batched, stacked, n_b)
        for q, i in enumerate(b):
            out[i] = jax.tree.map(lambda a: a[q], res)
            secs[i] = t / len(b)
        done += len(b)
        if progress:
            progress(done, total)
    return Lanes(out, "vmap", secs, compile_s)
