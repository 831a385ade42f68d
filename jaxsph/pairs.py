"""Particle lattices and fixed-support pair arrays (built once, outside jit).

Particles sit at the lattice sites ``x = i * dx`` (per axis, anchored at 0)
inside the scene's domain.  Pairs are the lattice offsets ``o`` (a half space of
them: each unordered pair once, which the solver uses for the pair symmetry)
whose initial distance ``|o| dx`` lies within the kernel support.  Because the
particles start on a lattice, every pair with the same offset has the same
initial separation vector ``r0 = x_i - x_j = -o * dx``.

For moving particles the pairs stay valid as long as no pair that is *not*
listed comes within the support: with ``skin`` the gap between the support
radius and the shortest unlisted initial distance, that holds while
``2 * max|displacement| < skin``.  The solver tracks the largest displacement
and reports it.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from .scene import Scene

__all__ = ["Lattice", "Pairs", "make_lattice", "make_pairs", "jitter_displacement"]


@dataclass(frozen=True, eq=False)
class Lattice:
    """Particle sites.

    Attributes:
      x0: initial positions, shape (N, d) (m).
      shape: number of sites per axis (the sites form a full box).
      index: integer site index per axis, shape (N, d).
    """

    x0: np.ndarray
    shape: tuple
    index: np.ndarray

    @property
    def n(self) -> int:
        return self.x0.shape[0]


def _axis_sites(lo: float, hi: float, dx: float, periodic: bool) -> np.ndarray:
    eps = 1e-9 * max(1.0, abs(lo), abs(hi)) / dx
    i0 = int(np.ceil(lo / dx - eps))
    if periodic:
        n = int(round((hi - lo) / dx))
        return np.arange(i0, i0 + n)
    i1 = int(np.floor(hi / dx + eps))
    return np.arange(i0, i1 + 1)


def make_lattice(scene: Scene) -> Lattice:
    """The particle sites of ``scene`` (row-major over axes)."""
    axes = [_axis_sites(lo, hi, scene.dx, per) for (lo, hi), per in zip(scene.domain, scene.periodic_axes)]
    grids = np.meshgrid(*axes, indexing="ij")
    idx = np.stack([g.ravel() for g in grids], axis=-1)
    return Lattice(x0=idx.astype(np.float64) * scene.dx, shape=tuple(len(a) for a in axes), index=idx)


def jitter_displacement(scene: Scene, lattice: Lattice | None = None) -> np.ndarray:
    """(N, d) the particles' initial displacement from their sites (m):
    uniform in ``[-jitter dx, jitter dx]`` per axis from ``jitter_seed``, 0 in
    the normal direction on a wall (rigid, soft, absorbing) face; zeros
    without jitter."""
    lat = make_lattice(scene) if lattice is None else lattice
    if not scene.jitter:
        return np.zeros_like(lat.x0)
    rng = np.random.default_rng(scene.jitter_seed)
    xi = rng.uniform(-1.0, 1.0, lat.x0.shape) * scene.jitter * scene.dx
    for a, (pair, (lo, hi)) in enumerate(zip(scene.faces, scene.domain)):
        for kind, x in zip(pair, (lo, hi)):
            if kind != "open" and not scene.periodic_axes[a]:
                xi[np.abs(lat.x0[:, a] - x) < 1e-6 * scene.dx, a] = 0.0
    return xi


def _half_offsets(kmax: int, dim: int):
    """Integer offsets with each unordered pair once: lexicographically positive."""
    rng = range(-kmax, kmax + 1)
    for o in itertools.product(rng, repeat=dim):
        if any(o) and next(c for c in o if c != 0) > 0:
            yield o


@dataclass(frozen=True, eq=False)
class Pairs:
    """Fixed-support pair arrays for a lattice, grouped by lattice offset.

    Attributes:
      n: number of particles N.
      offsets: (K, d) integer lattice offsets; each pair (i, j) has
        ``site_j = site_i + offset`` (wrapped on periodic domains).
      i, j: per offset, int arrays of the pair's particle indices.
      r0: (K, d) initial separation ``x_i - x_j = -offset * dx`` (m).
      radius: kernel support radius (m).
      skin: shortest unlisted initial distance minus the radius (m).
      periodic: per axis, whether it wraps;  shape: sites per axis.
    """

    n: int
    offsets: np.ndarray
    i: tuple
    j: tuple
    r0: np.ndarray
    radius: float
    skin: float
    periodic: tuple
    shape: tuple

    @property
    def n_pairs(self) -> int:
        return int(sum(len(a) for a in self.i))

    def flat(self):
        """All pairs in one list: ``(i, j, r0)`` with shapes (P,), (P,), (P, d)."""
        i = np.concatenate(self.i)
        j = np.concatenate(self.j)
        r0 = np.concatenate([np.broadcast_to(r, (len(a), r.shape[0])) for r, a in zip(self.r0, self.i)])
        return i, j, r0


def make_pairs(scene: Scene, lattice: Lattice | None = None) -> Pairs:
    """Pairs of ``scene``'s lattice within the kernel support ``support * h``."""
    lat = make_lattice(scene) if lattice is None else lattice
    dx, dim = scene.dx, scene.dim
    radius = scene.kernel_obj.radius(scene.h)
    kmax = int(np.floor(radius / dx * (1 + 1e-12))) + 1
    listed, unlisted = [], []
    for o in _half_offsets(kmax, dim):
        dist = dx * float(np.sqrt(np.dot(o, o)))
        (listed if dist <= radius * (1 + 1e-12) else unlisted).append((o, dist))
    skin = min(d for _, d in unlisted) - radius
    if scene.jitter and not 2 * np.sqrt(dim) * scene.jitter * dx < skin:
        raise ValueError(f"jitter: got {scene.jitter!r}; with h/dx = {scene.h / dx:.4g} the {scene.kernel} kernel's "
                         f"fixed support leaves a skin of {skin / dx:.3g} dx, so the jitter must be below "
                         f"{skin / (2 * np.sqrt(dim) * dx):.3g} (a fraction of dx)")
    shape = np.array(lat.shape)
    flat_index = np.arange(lat.n).reshape(lat.shape)
    site = lat.index - lat.index.min(axis=0)  # 0-based per axis
    I, J, R0, O = [], [], [], []
    per = np.array(scene.periodic_axes)
    for o, _ in listed:
        tgt = site + np.array(o)
        tgt = np.where(per, np.mod(tgt, shape), tgt)
        ok = np.all(per | ((tgt >= 0) & (tgt < shape)), axis=1)
        i = np.nonzero(ok)[0]
        j = flat_index[tuple(tgt[ok].T)]
        if len(i) == 0:
            continue
        I.append(i.astype(np.int32))
        J.append(np.asarray(j, np.int32))
        R0.append(-np.array(o, np.float64) * dx)
        O.append(o)
    for a, (n, p) in enumerate(zip(lat.shape, scene.periodic_axes)):
        if p and n <= 2 * kmax:
            raise ValueError(
                f"domain[{a}]: a periodic lattice of {n} sites along this axis is too small for a kernel reaching "
                f"{kmax} sites: a pair would be counted twice; make it longer than {2 * kmax * dx:g} m"
            )
    return Pairs(
        n=lat.n,
        offsets=np.array(O, np.int64).reshape(-1, dim),
        i=tuple(I),
        j=tuple(J),
        r0=np.array(R0).reshape(-1, dim),
        radius=radius,
        skin=skin,
        periodic=scene.periodic_axes,
        shape=lat.shape,
    )
