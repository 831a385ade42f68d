"""Pair backends: how the pair sums of the rates reach the particles.

Both backends present one interface to :mod:`jaxsph.solver.rates`, which is
written once: per particle fields come in and go out with the solver's shapes
(scalars (n,), vectors (n, d)); inside, a backend holds its pair arrays in the
layout it computes fastest and says how a pair's value goes to its first
particle ``i`` and to its second ``j``.

- :class:`Stencil`, the 1D lattice fast path: the pairs of lattice offset
  ``k`` are ``(i, i + k)``, so every pair array of every offset is a shifted
  slice of a padded field (no gather, no scatter).
- :class:`Grid`, the lattice fast path in 2D and 3D: the same construction
  over the flattened padded box, each lattice offset one flat shift, its
  pairs two contiguous slices of the padded field.
- :class:`PairList`, the general path, any particle set: one flat list of
  pairs, gathers and scatter-adds.

Interface (``g`` a pair group: a lattice offset for the stencil, the one
list for the pair list):
  ``n``: stored entries per field (the N particles, then spares that stay 0);
  ``frame``: the length of every pair array of a group;
  ``groups``: the group ids; ``r0[g]``: initial separations ``x_i - x_j`` (m);
  ``valid[g]``: 1/0 per pair (pairs past a free end), or None;
  ``components(v)``: a vector field (n, d) in the backend's pair layout;
  ``vector(a)``: back to (n, d);  ``pad(f, vector)``: a field ready for :meth:`pick`
  (``vector``: the velocity or displacement, whose wall images flip their normal);
  ``comp(a, c)``: component c of a vector in the pair layout;
  ``pick(g, fpad) -> (f_i, f_j)`` per pair;  ``to_first / to_second(g, q)``:
  per-pair values summed onto particles i / j;  ``dot``, ``r2``, ``times``:
  vector algebra in the pair layout;  ``mask_out(f)``: a particle sum back to
  the stored layout (the spare entries zeroed; the grid's axes flattened).
"""
from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from ..pairs import Pairs
from ..scene import Scene

__all__ = ["Stencil", "Grid", "SlabGrid", "PairList", "uses_stencil", "make_backend"]


def uses_stencil(scene: Scene) -> bool:
    """Whether the lattice fast path (:class:`Stencil` in 1D, :class:`Grid` in
    2D and 3D) runs this scene: ``pair_path`` "auto" or "lattice"."""
    return scene.pair_path in ("auto", "lattice")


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

    def __init__(self, pairs: Pairs, pad_multiple: int = 1, mirrors=((0, 0),)):
        self.ks = [int(o[0]) for o in pairs.offsets]
        self.K = max(self.ks)
        self.n_real = N = pairs.n
        self.n = -(-N // pad_multiple) * pad_multiple
        self.L = self.frame = self.n + self.K
        self.periodic = pairs.periodic[0]
        self.mirrors = tuple(mirrors[0])
        a = np.arange(self.L)[None, :] - self.K
        k = np.array(self.ks)[:, None]
        lo_ok = (a >= 0) | bool(self.mirrors[0])  # a wall's images complete the support
        hi_ok = (a + k < N) | bool(self.mirrors[1])
        self.valid = None if self.periodic or all(self.mirrors) else list((lo_ok & hi_ok).astype(np.float64))
        # periodic or a wall at the far end: frames past the last particle read
        # images or spare entries; their sums land on the spares only, which this mask keeps at 0
        spill = self.periodic or bool(self.mirrors[1])
        self._out_mask = (np.arange(self.n) < N).astype(np.float64) if spill and self.n > N else None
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
    def comp(a, c):
        """Component ``c`` of a vector in the pair layout (1D: the value)."""
        return a

    @staticmethod
    def times(coef, g):
        return coef * g

    def grad(self, kernel, r, h, dim):
        """∇_i W_ij = dW/dr(|r|) sign(r) in 1D (no division)."""
        return kernel.dWdr(jnp.abs(r), h, 1) * jnp.sign(r)

    @staticmethod
    def masked(g, valid, dtype):
        return g if valid is None else g * valid

    def pad(self, f, vector=False):
        """``f`` (n,) padded to (n + 2K,): wrapped, zeros past an open end, or
        the mirror images past a wall (:func:`_images`; ``vector``: ``f`` is
        the normal velocity or displacement, whose images flip sign)."""
        K, N = self.K, self.n_real
        if self.periodic:
            return jnp.concatenate([f[N - K : N], f[:N], f[:K], f[N:]])
        if not any(self.mirrors):
            return jnp.pad(f, (K, K))
        s_lo, s_hi = (-m if vector else m for m in self.mirrors)
        with jax.named_scope("walls"):
            lo = _images(f[1 : K + 1], s_lo, 0) if s_lo else jnp.zeros(K, f.dtype)
            hi = _images(f[N - 1 - K : N - 1], s_hi, 0) if s_hi else jnp.zeros(K, f.dtype)
            return jnp.concatenate([lo, f[:N], hi, f[N:]])

    def pick(self, g, fpad):
        return fpad[: self.L], _slice(fpad, _shift(self.ks, g), self.L)

    def to_first(self, g, q):
        return q[self.K : self.K + self.n]

    def to_second(self, g, q):
        return _slice(q, self.K - _shift(self.ks, g), self.n)

    def sum_zeros(self, vector, dtype):
        """Zeros of a particle sum's shape before :meth:`mask_out`: (n,)."""
        return jnp.zeros((self.n,), dtype)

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
        self.frame = len(i)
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
    def comp(a, c):
        return a[..., c]

    @staticmethod
    def times(coef, g):
        return coef[:, None] * g

    def grad(self, kernel, r, h, dim):
        """∇_i W_ij = F(|r|) r_ij."""
        return kernel.F(jnp.sqrt(jnp.sum(r * r, axis=-1, keepdims=True)), h, dim) * r

    @staticmethod
    def weight(valid, dtype):
        return None

    @staticmethod
    def pad(f, vector=False):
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


class Grid:
    """The lattice fast path in d = 2, 3 dimensions, on flattened fields.

    The lattice box ``(n_0, .., n_{d-1})`` is padded once per rate
    evaluation along every axis (zeros on a free axis, wrapped values on a
    periodic one): by ``K_a = max |o_a|`` sites on both sides of axis
    ``a >= 1`` and by ``K_0 + 2`` along axis 0, so that the flattened padded
    box (row-major, strides ``S``) holds every neighbour of every particle.
    A lattice offset ``o`` is then one flat shift ``k = o · S > 0`` (offsets
    are taken lexicographically positive), and its pairs are two shifted
    slices of the flat padded field, ``f~[p]`` and ``f~[p + k]`` for
    ``p = 0 .. L - 1`` (as in :class:`Stencil`: no gather, no scatter, every
    pair array contiguous).  A pair's term goes to its first particle from
    ``p`` and to its second from ``p - k``; the sums are kept over the flat
    range ``[f, f + n_0 S_0)`` that holds every particle (``f``: the
    flat index of the first one) and the particles are picked out of it
    once per sum (:meth:`mask_out`).  A pair with a padding site across a
    free face does not exist: its scalar terms are multiplied by the weight
    ``ind~[p] ind~[p + k]``, ``ind`` the padded indicator of the particles.
    Past a wall the padding holds the particles' mirror images instead
    (:func:`_images`), which are pairs like any other."""

    def __init__(self, pairs: Pairs, mirrors=None, block_sites: int | None = None):
        self.shape = shape = tuple(int(n) for n in pairs.shape)
        self.d = d = len(shape)
        self.n = self.n_real = pairs.n
        offs = np.asarray(pairs.offsets, np.int64)
        self.periodic = tuple(pairs.periodic)
        self.mirrors = tuple(tuple(m) for m in mirrors) if mirrors is not None else ((0, 0),) * d
        K = [int(np.abs(offs[:, a]).max()) for a in range(d)]
        self.K = K
        self.w = [K[0] + 2] + K[1:]  # pad widths per axis
        self.Q = [n + 2 * w for n, w in zip(shape, self.w)]  # padded box
        self.S = [int(np.prod(self.Q[a + 1:])) for a in range(d)]  # row-major strides
        self.ks = [int(np.dot(o, self.S)) for o in offs]
        self.Ltot = int(np.prod(self.Q))
        self.L = self.frame = self.Ltot - max(self.ks)  # frame length
        self.first = int(np.dot(self.w, self.S))  # flat index of the first particle
        self.span = shape[0] * self.S[0]  # the sums' range: rows of the padded box holding the particles
        assert min(self.ks) > 0 and self.first >= max(self.ks) and self.first + self.span <= self.L
        self.groups = tuple(range(len(self.ks)))
        self.r0 = [np.asarray(r, np.float64).reshape(d, 1) for r in pairs.r0]
        self.blocks = None
        if block_sites is not None:
            self._cut(block_sites)
        if all(p or all(m) for p, m in zip(self.periodic, self.mirrors)):
            self.valid = None
            self._ind = None
        else:
            self._ind = True  # 1 at particles and their images: :meth:`_ind_of`
            self.valid = list(self.groups)  # per offset: built from the indicator in the traced program

    def _cut(self, block_sites: int):
        """The sums in blocks of the flat range that holds the particles
        (issue 40; docs/performance.md): ``block_sites`` consecutive padded
        sites each (the whole range where it is shorter), every *ordered*
        offset of a block before the next.  Each pair is then computed once
        for each of its particles (the offset ``-o`` gives the second
        particle's term: ``r0 -> -r0``, ``g -> -g``), so a block's sums read
        its fields and their halo, which stay in cache, and are written once,
        never added back at a shift: ``to_second`` is nothing.  The frame is
        one block, a pair group ``(b, g)``: block ``b``, ordered offset ``g``;
        the padded fields gain zeros at their end up to the last block's
        halo (:meth:`pad`)."""
        self.frame = min(int(block_sites), self.span)
        self.blocks = -(-self.span // self.frame)
        self.extra = self.blocks * self.frame - self.span
        self.ks = self.ks + [-k for k in self.ks]
        self.r0 = self.r0 + [-r for r in self.r0]
        self.groups = tuple(range(len(self.ks)))

    def _over_blocks(self, per_block):
        """``per_block(b)`` for every block ``b`` (one scan: the program's size
        does not depend on their count) and each array it returns, (..., frame),
        laid end to end over the sums' range, (..., span)."""
        _, out = lax.scan(lambda _, b: (None, per_block(b)), None, jnp.arange(self.blocks))

        def joined(o):
            o = jnp.moveaxis(o, 0, -2)
            return o.reshape(o.shape[:-2] + (self.blocks * self.frame,))[..., : self.span]

        return jax.tree.map(joined, out)

    def fold(self, body, init):
        """``body((b, g), acc)`` over every ordered offset ``g`` of each block
        ``b`` (a loop over blocks, in it a loop over offsets: the program's
        size depends on neither count), the blocks' sums laid end to end over
        the sums' range (``init``'s array leaves: zeros of one block's sums;
        its Python numbers stay as they are)."""
        G = len(self.groups)
        arrays = [isinstance(z, jax.Array) for z in jax.tree.leaves(init)]

        def per_block(b):
            acc = lax.fori_loop(0, G, lambda g, acc: body((b, g), acc), init)
            return [a for a, keep in zip(jax.tree.leaves(acc), arrays) if keep]

        summed = iter(self._over_blocks(per_block))
        return jax.tree.map(lambda z: next(summed) if isinstance(z, jax.Array) else z, init)

    def fold_rows(self, row, table):
        """``Σ_g row((b, g)) table[g]`` over every ordered offset ``g`` of each
        block ``b``: a block's ``row`` values (one per site, (frame,)) of all
        ``G`` offsets stored as the rows of a (G, frame) array, which stays in
        cache, and contracted with ``table`` (G, d) in one matrix product;
        the blocks' (d, frame) sums laid end to end, (d, span)."""
        G = len(self.groups)

        def per_block(b):
            def put(g, C):
                return lax.dynamic_update_slice_in_dim(C, row((b, g))[None].astype(C.dtype), g, 0)

            C = lax.fori_loop(0, G, put, jnp.zeros((G, self.frame), table.dtype))
            return jnp.einsum("gl,gc->cl", C, table)

        return self._over_blocks(per_block)

    @staticmethod
    def group_of(grp):
        """The offset of a pair group: the group itself, or a slab's ``(b, g)``'s ``g``."""
        return grp[1] if isinstance(grp, tuple) else grp

    def pad_np(self, f, vector=False, uniform=False):
        """The padded, flattened field of ``f`` (shape ``(..., n_0, .., n_{d-1})``;
        ``vector``: the leading axis holds the d components) (numpy or jnp);
        ``uniform``: ``f`` is the same on every device (a neighbour's planes
        are its own: :class:`SlabGrid` sends nothing)."""
        lead = f.ndim - self.d
        for a in range(self.d):
            lo, hi = self._sides(f, a, lead, vector, uniform)
            f = (jnp if isinstance(f, jax.Array) else np).concatenate([lo, f, hi], axis=lead + a)
        return f.reshape(f.shape[:lead] + (self.Ltot,))

    def _sides(self, f, a, lead, vector, uniform=False):
        """The padding below and above axis ``a`` of ``f`` (``w_a`` sites each):
        wrapped values on a periodic axis, zeros past a free face, the
        particles' mirror images (then zeros) past a wall."""
        xp = jnp if isinstance(f, jax.Array) else np
        w, ax = self.w[a], lead + a
        n = f.shape[ax]
        if self.periodic[a]:  # w <= n: the pairs need n > 2 K_a sites on a periodic axis
            return _take(f, ax, n - w, n), _take(f, ax, 0, w)
        K = self.K[a]
        sides = []
        for m, (lo, hi) in zip(self.mirrors[a], ((1, K + 1), (n - 1 - K, n - 1))):
            zeros = xp.zeros(f.shape[:ax] + (w,) + f.shape[ax + 1:], f.dtype)
            if not m:
                sides.append(zeros)
                continue
            sign = m
            if vector:  # the normal component's images flip sign against the scalar's
                sign = np.full((self.d,) + (1,) * self.d, float(m))
                sign[a] = -m
            img = _images(_take(f, ax, lo, hi), sign, ax)
            sides.append(img if w == K else xp.concatenate(
                [_take(zeros, ax, 0, w - K), img] if not sides else [img, _take(zeros, ax, 0, w - K)], axis=ax))
        return sides[0], sides[1]

    def components(self, v):
        """(n, d) -> (d, n)."""
        return v.T

    @staticmethod
    def vector(a):
        """(d, n) -> (n, d)."""
        return a.T

    @staticmethod
    def dot(a, b):
        out = a[0] * b[0]
        for c in range(1, len(a)):
            out = out + a[c] * b[c]
        return out

    @classmethod
    def r2(cls, r):
        return cls.dot(r, r)

    @staticmethod
    def comp(a, c):
        return a[c]

    @staticmethod
    def times(coef, g):
        return coef[None] * g

    def grad(self, kernel, r, h, dim):
        """∇_i W_ij = F(|r|) r_ij (r: (d, ...))."""
        return kernel.F(jnp.sqrt(self.r2(r)), h, dim)[None] * r

    def weight(self, valid, dtype):
        """Per pair of the frame, 1 for a pair and 0 across a free face (None:
        every entry is a pair), from the padded indicator of the particles;
        it multiplies the pair's scalar terms, never a stored gradient."""
        if valid is None:
            return None
        ind_i, ind_j = self.pick(valid, self._ind_of(dtype))
        return ind_i * ind_j

    def _ind_of(self, dtype):
        """The padded indicator, built in the traced program from a field of
        ones (as a folded constant, 10 MB at 1e6 particles in 3D)."""
        return jnp.abs(self.pad(lax.broadcast(jnp.asarray(1.0, dtype), (self.n,)), uniform=True))

    def pad(self, f, vector=False, uniform=False):
        """A field (n,) or (d, n) (``vector``) padded and flattened: (Ltot,) or
        (d, Ltot); ``uniform`` as :meth:`pad_np`."""
        if any(any(m) for m in self.mirrors):
            with jax.named_scope("walls"):
                out = self.pad_np(f.reshape(f.shape[:-1] + self.shape), vector, uniform)
        else:
            out = self.pad_np(f.reshape(f.shape[:-1] + self.shape), vector, uniform)
        if self.blocks is not None and self.extra:  # the last block's reach past the box
            out = jnp.concatenate([out, jnp.zeros(out.shape[:-1] + (self.extra,), out.dtype)], axis=-1)
        return out

    def pick(self, g, fpad):
        if self.blocks is not None:  # g = (slab, ordered offset)
            b, k = g
            start = self.first + b * self.frame
            return (lax.dynamic_slice_in_dim(fpad, start, self.frame, axis=fpad.ndim - 1),
                    lax.dynamic_slice_in_dim(fpad, start + _shift(self.ks, k), self.frame, axis=fpad.ndim - 1))
        return fpad[..., : self.L], _slice(fpad, _shift(self.ks, g), self.L)

    def to_first(self, g, q):
        if self.blocks is not None:
            return q
        return q[..., self.first : self.first + self.span]

    def to_second(self, g, q):
        if self.blocks is not None:  # the offset -o brings the second particle's term
            return 0.0
        return _slice(q, self.first - _shift(self.ks, g), self.span)

    def sum_zeros(self, vector, dtype):
        """Zeros of a particle sum's shape before :meth:`mask_out`: (span,) or
        (d, span); in slabs, of one slab's sums."""
        size = self.span if self.blocks is None else self.frame
        return jnp.zeros(((self.d,) if vector else ()) + (size,), dtype)

    def mask_out(self, f, dtype):
        """A sum over the flat range back to the particles, (..., n)."""
        lead = f.shape[:-1]
        box = f.reshape(lead + (self.shape[0],) + tuple(self.Q[1:]))
        idx = (Ellipsis, slice(None)) + tuple(slice(0, n) for n in self.shape[1:])
        return box[idx].reshape(lead + (self.n,))


def check_slabs(n0: int, devices: int | None, name: str = "devices") -> None:
    """``ValueError`` unless ``devices`` (None: one) share the lattice's ``n0``
    sites along axis 0 in equal slabs, naming counts that would."""
    if devices is None or n0 % devices == 0:
        return
    ok = [k for k in range(2, min(n0, 64) + 1) if n0 % k == 0][:6]
    raise ValueError(f"{name}: got {devices}; the lattice's axis 0 has {n0} sites, which {devices} devices cannot "
                     f"share in equal slabs (counts that would: {', '.join(map(str, ok)) or 'none'}; or a domain "
                     f"whose axis 0 holds a multiple of {devices} sites)")


class SlabGrid(Grid):
    """:class:`Grid` on one device's slab of the lattice's axis 0, inside
    ``shard_map`` over a mesh axis ``"slab"`` of ``slabs`` devices (axis 0's
    ``n_0`` sites in equal slabs of ``n_0 / slabs``, the particles stored axis
    0 slowest).  The padding of axis 0 comes from the neighbouring slabs:
    each device sends its last ``K_0`` planes up and its first ``K_0`` down
    (``lax.ppermute``, one ring each way), the farthest 2 of the ``K_0 + 2``
    padding planes zeros (no pair reaches them); the first and last slabs
    pad their outer side as :class:`Grid` does (zeros, wall images; a
    periodic axis 0 is the ring itself).  Every other axis, the frame, the
    pair sums and their reading back are :class:`Grid`'s on the slab, so
    each device holds its slab's fields and ``K_0`` planes of halo each side,
    never the whole box.  The indicator of the particles (open faces) is the
    same on every slab: it is padded from the slab's own planes, unsent."""

    def __init__(self, pairs: Pairs, slabs: int, mirrors=None, block_sites: int | None = None):
        shape = tuple(int(n) for n in pairs.shape)
        check_slabs(shape[0], slabs, "slabs")
        self.slabs = slabs
        super().__init__(dataclasses.replace(pairs, shape=(shape[0] // slabs, *shape[1:]), n=pairs.n // slabs), mirrors,
                         block_sites)
        if self.shape[0] < self.K[0] + 1:
            raise ValueError(f"slabs: {slabs} slabs of {self.shape[0]} planes each; the kernel reaches "
                             f"{self.K[0]} planes along axis 0, so a slab needs at least {self.K[0] + 1}")

    def _sides(self, f, a, lead, vector, uniform=False):
        if a > 0:
            return super()._sides(f, a, lead, vector)
        ax, K, w, N = lead, self.K[0], self.w[0], self.slabs
        n = f.shape[ax]
        up = [(i, (i + 1) % N) for i in range(N)]
        down = [(i, (i - 1) % N) for i in range(N)]
        below, above = _take(f, ax, n - K, n), _take(f, ax, 0, K)
        if not uniform:  # the indicator of the particles is the same on every slab: nothing to send
            below = lax.ppermute(below, "slab", up)  # the previous slab's last K planes
            above = lax.ppermute(above, "slab", down)  # the next slab's first K planes
        gap = jnp.zeros(f.shape[:ax] + (w - K,) + f.shape[ax + 1:], f.dtype)
        lo, hi = jnp.concatenate([gap, below], axis=ax), jnp.concatenate([above, gap], axis=ax)
        if self.periodic[0]:
            return lo, hi
        edge_lo, edge_hi = super()._sides(f, 0, lead, vector)  # the box's own faces, for the end slabs
        i = lax.axis_index("slab")
        return jnp.where(i == 0, edge_lo, lo), jnp.where(i == N - 1, edge_hi, hi)


def _shift(ks, g):
    """The flat shift of group ``g``: a Python int where ``g`` is one (the
    offsets unrolled), else read from the table in the program (a loop)."""
    if isinstance(g, (int, np.integer)):
        return ks[g]
    return jnp.asarray(np.asarray(ks, np.int32))[g]


def _slice(f, start, size):
    """``f[..., start : start + size]``, ``start`` static or traced."""
    if isinstance(start, (int, np.integer)):
        return f[..., start : start + size]
    return lax.dynamic_slice_in_dim(f, start, size, axis=f.ndim - 1)


def _images(f, sign, axis):
    """The mirror images of the sites ``f`` next to a wall through the end
    particle (docs/physics.md §9): the same sites in reverse order along
    ``axis``, times the parity ``sign`` (+1 for δρ at a rigid wall, -1 at a
    soft one; the normal velocity the opposite)."""
    xp = jnp if isinstance(f, jax.Array) else np
    return xp.flip(f, axis=axis) * sign


def _take(f, axis, lo, hi):
    """``f[..., lo:hi, ...]`` along ``axis``."""
    idx = [slice(None)] * f.ndim
    idx[axis] = slice(lo, hi)
    return f[tuple(idx)]


def make_backend(scene: Scene, pairs: Pairs, pad_multiple: int = 1, slabs: int | None = None,
                 block_sites: int | None = None):
    """The backend that runs ``scene``: :class:`Stencil` (1D) or :class:`Grid`
    (2D, 3D) on the lattice path, :class:`PairList` on the general one;
    ``slabs``: one device's slab of the 2D/3D lattice (:class:`SlabGrid`);
    ``block_sites``: a 2D/3D lattice's sums in slabs of at most this many
    padded sites (:meth:`Grid._cut`; None: over the whole lattice)."""
    if slabs is not None:
        return SlabGrid(pairs, slabs, scene.mirrors, block_sites)
    if uses_stencil(scene):
        return (Stencil(pairs, pad_multiple, scene.mirrors) if scene.dim == 1
                else Grid(pairs, scene.mirrors, block_sites))
    return PairList(pairs)
