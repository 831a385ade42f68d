"""Pairs that follow the particles (docs/physics.md §12): fixed shapes under
``jit``, recomputed from the positions at every evaluation.

In 1D the particles keep their order, so each particle's neighbours lie
within ``K`` particles either side of it in index (the *window*, sized from
the scene's largest compression).  Most particles need far fewer: away from a
density jump a support holds 2-3 particles a side, and only particles beside a
jump (a sparse particle whose large h reaches into dense gas, and the dense
particles it reaches) need offsets past a few.  So the pairs come in rows of
``M = 2 · near`` slots:

- one *near* row per particle: offsets ``±1 .. ±near`` (static indices);
- *far* rows for at most ``capacity`` particles, selected per evaluation:
  the particles with a pair at an offset past ``near`` inside
  ``reach · max(h_i, h_j)`` (``reach`` = the kernel's support times a skin,
  so that an h that changes within the evaluation stays covered); each holds
  offsets ``±(near + 1) .. ±K`` cut into rows of M slots.

:func:`neighbours` gives the rows as a :class:`Neighbours` (``(R, M)``
neighbour indices, their mask, each row's particle); the rates only gather
(:meth:`Neighbours.own`, :meth:`Neighbours.of`) and sum
(:meth:`Neighbours.sum`), so nothing downstream knows the neighbours are
index offsets: this is the one function a 2D/3D cell list would replace
(rows of a cell list's fixed capacity, the same three methods).  With
``near >= K`` there are no far rows: every particle holds the whole window.

The pairs' honesty, pair by pair so that a run can name the particles:
:func:`window_check` reports particles that crossed (order lost) or a
neighbour inside a support just past the window; :attr:`Neighbours.n_far`
against the capacity reports a far list too small; :func:`skin_exceeded`
reports an h that grew past the selection's skin within an evaluation (where
a far pair inside a support could have been left out).
"""
from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

__all__ = ["Neighbours", "neighbours", "far_need", "skin_exceeded", "window_check", "SKIN", "pairs_inside", "n_slots"]

#: the far selection's margin on the support: an h may grow this much within one evaluation
#: (the summation density's Newton steps; Sod changes h by under 1% a step) and its pairs stay listed
SKIN = 1.25


class Neighbours(NamedTuple):
    """Rows of neighbour slots.  owner: ``(R,)`` int32, the particle of each
    row (rows ``0 .. N−1`` are the near rows of particles ``0 .. N−1``; the
    rest are far rows, ``R − N`` of them); j: ``(R, M)`` int32 neighbour
    indices (clipped into range where invalid); valid: ``(R, M)`` bool;
    n_far: the number of particles that needed far rows (int32 scalar; at
    most the capacity when the rows hold every pair); far_rows: ``R − N``
    (static)."""

    owner: jax.Array
    j: jax.Array
    valid: jax.Array
    n_far: jax.Array
    far_rows: int = 0

    def own(self, a):
        """Row particle's values of a per-particle ``(N,)`` array: ``(R, 1)``."""
        if self.far_rows == 0:
            return a[:, None]
        return a[self.owner][:, None]

    def of(self, a):
        """Neighbours' values of a per-particle ``(N,)`` array: ``(R, M)``."""
        return a[self.j]

    def sum(self, pair):
        """``Σ_j`` of a pair array ``(R, M)``, per particle: ``(N,)``."""
        s = jnp.sum(pair, axis=1)
        if self.far_rows == 0:
            return s
        n = self.n_particles
        return s[:n] + jnp.zeros_like(s[:n]).at[self.owner[n:]].add(s[n:])

    @property
    def n_particles(self) -> int:
        return int(self.owner.shape[0]) - self.n_far_rows

    @property
    def n_far_rows(self) -> int:
        return int(self.far_rows)


def _offsets(near: int):
    return np.concatenate([np.arange(-near, 0), np.arange(1, near + 1)])


def far_need(x, h, near: int, window: int, reach: float):
    """Particles with a pair at an offset ``near < |k| <= window`` inside
    ``reach · max(h_i, h_j)``: ``(N,)`` bool.  x, h: (N,) (m)."""
    n = x.shape[0]
    k = np.arange(near + 1, window + 1)
    if k.size == 0 or n <= near + 1:
        return jnp.zeros((n,), bool)
    i = np.arange(n)[:, None]
    need = jnp.zeros((n,), bool)
    for j, ok in ((i + k[None, :], i + k[None, :] < n), (i - k[None, :], i - k[None, :] >= 0)):
        j = np.clip(j, 0, n - 1)                    # pairs (i, i + k), then (i − k, i)
        hit = jnp.asarray(ok) & (jnp.abs(x[j] - x[:, None]) < reach * jnp.maximum(h[:, None], h[j]))
        need = need | jnp.any(hit, axis=1)
    return need


def neighbours(x, h, window: int, near: int | None = None, capacity: int = 0, reach: float = 2.0) -> Neighbours:
    """The rows of the ``N`` particles at positions ``x`` ((N,), m; ordered)
    with smoothing lengths ``h`` ((N,), m; used only to select far rows).

    window: offsets a particle may need (K).  near: offsets every particle
    holds (None or ``>= window``: all of them, no far rows).  capacity: far
    particles the rows hold.  reach: the selection's support in units of
    ``max(h_i, h_j)`` (the kernel's support times :data:`SKIN`)."""
    n = x.shape[0]
    if near is None or near >= window:
        k = _offsets(window)
        j = np.arange(n)[:, None] + k[None, :]
        valid = (j >= 0) & (j < n)
        return Neighbours(jnp.arange(n, dtype=jnp.int32), jnp.asarray(np.clip(j, 0, n - 1), jnp.int32),
                          jnp.asarray(valid), jnp.asarray(0, jnp.int32))
    m = 2 * near
    k = _offsets(near)
    j = np.arange(n)[:, None] + k[None, :]
    valid = (j >= 0) & (j < n)
    need = far_need(x, h, near, window, reach)
    n_far = jnp.sum(need, dtype=jnp.int32)
    sel = jnp.nonzero(need, size=capacity, fill_value=0)[0].astype(jnp.int32)
    used = jnp.arange(capacity) < n_far
    kf = np.concatenate([np.arange(-window, -near), np.arange(near + 1, window + 1)])
    per = -(-kf.size // m)                                      # far rows per far particle
    kf_pad = np.concatenate([kf, np.zeros(per * m - kf.size, int)])
    real = np.arange(per * m) < kf.size
    jf = sel[:, None] + jnp.asarray(kf_pad)[None, :]            # (capacity, per·M)
    vf = (jf >= 0) & (jf < n) & jnp.asarray(real)[None, :] & used[:, None]
    owner = jnp.concatenate([jnp.arange(n, dtype=jnp.int32), jnp.repeat(sel, per)])
    jall = jnp.concatenate([jnp.asarray(np.clip(j, 0, n - 1), jnp.int32), jnp.clip(jf, 0, n - 1).reshape(-1, m)])
    vall = jnp.concatenate([jnp.asarray(valid), vf.reshape(-1, m)])
    return Neighbours(owner, jall, vall, n_far, capacity * per)


def skin_exceeded(h_start, h, nb: Neighbours):
    """Particles whose h grew past the selection's skin within the evaluation,
    ``h_i > SKIN · h_start_i``: ``(N,)`` bool (all False without far rows).
    Where none did, ``R max(h_i, h_j) <= R · SKIN · max(h_start)`` for every
    pair, so the far rows, selected with that reach, hold every far pair
    inside a support at the final h."""
    if nb.n_far_rows == 0:
        return jnp.zeros(h.shape, bool)
    return h > SKIN * h_start


def window_check(x, h, window: int, support: float):
    """The window's two checks at one evaluation, per pair, as bool masks:
    ``crossed`` ((N−1,): particles i, i+1 not in increasing order) and
    ``overflow`` ((N−window−1,): particle ``i + window + 1`` lies inside
    ``support · max(h_i, h_j)`` of particle i, a neighbour the window does not
    hold; empty where the window spans every particle).  x, h: (N,) (m)."""
    crossed = x[1:] <= x[:-1]
    k = window + 1
    if x.shape[0] <= k:
        return crossed, jnp.zeros((0,), bool)
    return crossed, (x[k:] - x[:-k]) < support * jnp.maximum(h[k:], h[:-k])


def pairs_inside(x, h, support: float) -> int:
    """The unique pairs with ``|x_i − x_j| < support · max(h_i, h_j)`` of
    ordered positions x ((N,), m) and smoothing lengths h: what the pair sums
    need (numpy; the count a pair rate is quoted in)."""
    x, h = np.asarray(x, np.float64), np.asarray(h, np.float64)
    total, reach = 0, support * h.max()
    for k in range(1, x.size):
        d = x[k:] - x[:-k]
        if d.min() >= reach:          # ordered: every further offset is outside too
            break
        total += int(np.sum(d < support * np.maximum(h[k:], h[:-k])))
    return total


def n_slots(n: int, window: int, near: int, capacity: int) -> int:
    """Pair slots an evaluation computes: ``N · 2 near`` near slots and each
    far particle's ``2 (window − near)`` offsets in rows of ``2 near``."""
    if near >= window:
        return n * 2 * window
    per = -(-2 * (window - near) // (2 * near))
    return (n + capacity * per) * 2 * near
