"""Pressure sensors, an effect.

A sensor records the acoustic pressure at the particle site nearest to its
position (a number along axis 0 in 1D, a point in 2D and 3D), at the whole steps ``n = 0, stride, 2 stride, ...``
(``scene.sensors``, ``scene.sensor_stride``).  The records come back stacked,
shape (n_records, n_sensors): memory grows with sensors x recorded steps,
never with particles x steps.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .effects import Effect, Recorder

__all__ = ["Sensors", "sensor_sites"]


def sensor_sites(scene, x0) -> np.ndarray:
    """Index of the particle nearest to each sensor position, shape (S,)."""
    x = np.asarray(x0)
    pts = [np.atleast_1d(np.asarray(s, float)) for s in scene.sensors]
    return np.array([int(np.argmin(np.sum((x - pt) ** 2, axis=1))) for pt in pts], dtype=np.int32)


@dataclass(frozen=True)
class Sensors(Effect):
    name = "sensors"

    def recorder(self, scene, lattice):
        idx = sensor_sites(scene, lattice.x0)

        def record(p, drho, x):
            return p[idx]

        x = lattice.x0[idx, 0] if scene.dim == 1 else lattice.x0[idx]
        return Recorder(scene.sensor_stride, record, {"index": idx, "x": x})
