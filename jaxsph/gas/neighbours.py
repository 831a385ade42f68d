"""Pairs that follow the particles (docs/physics.md §9): fixed shapes under
``jit``, recomputed from the positions at every evaluation.

In 1D the particles keep their order, so each particle's neighbours are the
``K`` particles either side of it in index: :func:`neighbours` gives, for the
current positions, a ``(N, 2K)`` array of neighbour indices and its validity
mask; the rates sum over that axis.  This is the one function a 2D/3D cell
list would replace (the same ``(N, M)`` indices and mask, M the cell list's
fixed capacity); nothing downstream of it knows the neighbours are offsets.

:func:`window_check` is the window's honesty: it reports a run whose
particles crossed (order lost) or whose window missed a neighbour inside a
support (the particle just outside the window is within ``R max(h_i, h_j)``),
pair by pair, so that the run can name the particles.
"""
from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

__all__ = ["Neighbours", "neighbours", "window_check"]


class Neighbours(NamedTuple):
    """j: ``(N, M)`` int32 neighbour indices (clipped into range where invalid);
    valid: ``(N, M)`` bool, False for entries past the ends."""

    j: jnp.ndarray
    valid: jnp.ndarray


def neighbours(x, window: int) -> Neighbours:
    """The window of index offsets ``±1 .. ±window`` of each of the ``N``
    particles at positions ``x`` ((N,), m; ordered).  Static shapes: the
    window is fixed for the run, the positions are traced (they are not read:
    in 1D the order is the neighbourhood, which :func:`window_check` verifies)."""
    n = x.shape[0]
    k = np.concatenate([np.arange(-window, 0), np.arange(1, window + 1)])
    j = np.arange(n)[:, None] + k[None, :]
    valid = (j >= 0) & (j < n)
    return Neighbours(jnp.asarray(np.clip(j, 0, n - 1), jnp.int32), jnp.asarray(valid))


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
