"""Pair backends: how the pair sums of the rates reach the particles.

Both backends present one interface to :mod:`jaxsph.solver.rates`, which is
written once: per particle fields come in and go out with the solver's shapes
(scalars (n,), vectors (n, d)); inside, a backend holds its pair arrays in the
layout it computes fastest and says how a pair's value goes to its first
particle ``i`` and to its second ``j``.

- :class:`Stencil`, the 1D lattice fast path: the pairs of lattice offset
  ``k`` are ``(i, i + k)``, so every pair array of every offset is a shifted
  slice of a padded field (no gather, no scatter).
- :class:`PairList`, the general path, any dimension: one flat list of pairs,
  gathers and scatter-adds.

Interface (``g`` a pair group: a lattice offset for the stencil, the one
list for the pair list):
  ``n``: stored entries per field (the N particles, then spares that stay 0);
  ``groups``: the group ids; ``r0[g]``: initial separations ``x_i - x_j`` (m);
  ``valid[g]``: 1/0 per pair (pairs past a free end), or None;
  ``components(v)``: a vector field (n, d) in the backend's pair layout;
  ``vector(a)``: back to (n, d);  ``pad(f)``: a field ready for :meth:`pick`;
  ``pick(g, fpad) -> (f_i, f_j)`` per pair;  ``to_first / to_second(g, q)``:
  per-pair values summed onto particles i / j;  ``dot``, ``r2``, ``times``:
  vector algebra in the pair layout;  ``mask_out(f)``: zero the spare entries.
"""
from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from ..pairs import Pairs
from ..scene import Scene

__all__ = ["Stencil", "PairList", "uses_stencil", "make_backend"]


def uses_stencil(scene: Scene) -> bool:
    """Whether the 1D lattice fast path runs this scene."""
    return scene.pair_path == "lattice" or (scene.pair_path == "auto" and scene.dim == 1)


class Stencil:
    """1D lattice fast path.  Each field is padded once by K sites (zeros, or
    wrapped on a periodic lattice); on the frame ``a = 0 .. L - 1``,
    ``L = n + K``, the pair ``(a - K, a - K + k)`` reads ``f~[a]`` and
    ``f~[a + k]``: pair arrays are shifted slices of shape (L,).  A pair's
    term goes to its first particle from frame ``a = i + K`` and to its second
    from ``a = i + K - k``.  Pairs that do not exist (past a free end) have
    their kernel gradient masked to 0.  Fields have ``n`` >= N entries
    (``pad_multiple``, :mod:`jaxsph.solver.tuning`); the spares have no pairs
    and stay 0."""

    def __init__(self, pairs: Pairs, pad_multiple: int = 1):
        self.ks = [int(o[0]) for o in pairs.offsets]
        self.K = max(self.ks)
        self.n_real = N = pairs.n
        self.n = -(-N // pad_multiple) * pad_multiple
        self.L = self.n + self.K
        self.periodic = pairs.periodic
        a = np.arange(self.L)[None, :] - self.K
        k = np.array(self.ks)[:, None]
        self.valid = None if self.periodic else list(((a >= 0) & (a + k < N)).astype(np.float64))
        # periodic: frames past the last particle read spare entries; their sums
        # land on the spare entries only, which this mask keeps at 0
        self._out_mask = (np.arange(self.n) < N).astype(np.float64) if self.periodic and self.n > N else None
        self.r0 = [np.asarray(r[:1], np.float64) for r in pairs.r0]  # per offset: -k dx, shape (1,)
        self.groups = tuple(range(len(self.ks)))

    # layout: 1D, so a vector is its one component
    @staticmethod
    def components(v):
        return v[:, 0]

    @staticmethod
    def vector(a):
        return a[:, None]

    @staticmethod
    def dot(a, b):
        return a * b

    @staticmethod
    def r2(r):
        return r * r

    @staticmethod
    def times(coef, g):
        return coef * g

    def grad(self, kernel, r, h, dim):
        """∇_i W_ij = dW/dr(|r|) sign(r) in 1D (no division)."""
        return kernel.dWdr(jnp.abs(r), h, 1) * jnp.sign(r)

    def pad(self, f):
        K, N = self.K, self.n_real
        if self.periodic:
            return jnp.concatenate([f[N - K : N], f[:N], f[:K], f[N:]])
        return jnp.pad(f, (K, K))

    def pick(self, g, fpad):
        k = self.ks[g]
        return fpad[: self.L], fpad[k : k + self.L]

    def to_first(self, g, q):
        return q[self.K : self.K + self.n]

    def to_second(self, g, q):
        k = self.ks[g]
        return q[self.K - k : self.K - k + self.n]

    def mask_out(self, f, dtype):
        return f if self._out_mask is None else f * jnp.asarray(self._out_mask, dtype)


class PairList:
    """General pair path: one flat list of pairs (P,), gathers and
    scatter-adds, vectors (P, d).  Works in any dimension."""

    def __init__(self, pairs: Pairs):
        i, j, r0 = pairs.flat()
        self.i, self.j = jnp.asarray(i), jnp.asarray(j)
        self.r0 = [r0]
        self.valid = None
        self.n = self.n_real = pairs.n
        self.groups = (0,)

    @staticmethod
    def components(v):
        return v

    @staticmethod
    def vector(a):
        return a

    @staticmethod
    def dot(a, b):
        return jnp.sum(a * b, axis=-1)

    @staticmethod
    def r2(r):
        return jnp.sum(r * r, axis=-1)

    @staticmethod
    def times(coef, g):
        return coef[:, None] * g

    def grad(self, kernel, r, h, dim):
        """∇_i W_ij = F(|r|) r_ij."""
        return kernel.F(jnp.sqrt(jnp.sum(r * r, axis=-1, keepdims=True)), h, dim) * r

    @staticmethod
    def pad(f):
        return f

    def pick(self, g, f):
        return f[self.i], f[self.j]

    def to_first(self, g, q):
        return jnp.zeros((self.n,) + q.shape[1:], q.dtype).at[self.i].add(q)

    def to_second(self, g, q):
        return jnp.zeros((self.n,) + q.shape[1:], q.dtype).at[self.j].add(q)

    @staticmethod
    def mask_out(f, dtype):
        return f


def make_backend(scene: Scene, pairs: Pairs, pad_multiple: int = 1):
    """The backend that runs ``scene``: :class:`Stencil` or :class:`PairList`."""
    if uses_stencil(scene):
        if scene.dim != 1:
            raise ValueError(f"pair_path: got 'lattice' for a {scene.dim}D scene; the lattice fast path is 1D only, "
                             "use 'general'")
        return Stencil(pairs, pad_multiple)
    return PairList(pairs)
