"""The initial particles of a gas tube (docs/physics.md §12): two lattices of
equal spacing either side of the diaphragm, each continued past its end by
reservoir particles.  numpy, static."""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .scene import GasScene, lattice

__all__ = ["Particles", "particles"]


class Particles(NamedTuple):
    """The initial particles, ordered by position, reservoirs included: (N,) numpy.

    x (m), u (m/s), rho (kg/m³), p (Pa), m (kg/m²), h (m, the initial
    ``η m/ρ``), live (1 in the tube, 0 in the reservoirs), inside (bool, the
    tube's particles: the error norms' particles)."""

    x: np.ndarray
    u: np.ndarray
    rho: np.ndarray
    p: np.ndarray
    m: np.ndarray
    h: np.ndarray
    live: np.ndarray
    inside: np.ndarray


def particles(scene: GasScene) -> Particles:
    """Lattices of ``n_left`` and ``n_right`` particles at cell centres, each
    side continued past its end by ``n_buffer`` reservoir particles."""
    dl, dr = scene.spacings
    b = scene.n_buffer
    x, left = lattice(scene)
    st = np.where(left[:, None], np.asarray(scene.left, float)[None, :], np.asarray(scene.right, float)[None, :])
    m = st[:, 0] * np.where(left, dl, dr)
    inside = np.zeros(x.size, bool)
    inside[b:x.size - b] = True
    return Particles(x, st[:, 1].copy(), st[:, 0].copy(), st[:, 2].copy(), m, scene.eta * m / st[:, 0],
                     inside.astype(float), inside)
