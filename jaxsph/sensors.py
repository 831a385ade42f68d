"""Pressure sensors, an effect — and the worked example of adding one.

A sensor records the acoustic pressure at the particle site nearest to its
position (along axis 0), at the whole steps ``n = 0, stride, 2 stride, ...``.
The records come back stacked, shape (n_records, n_sensors): memory grows with
sensors x recorded steps, never with particles x steps.
"""
from __future__ import annotations

import numpy as np

from .effects import Effect, Recorder, register

__all__ = ["Sensors", "sensor_sites"]


def sensor_sites(scene, x0) -> np.ndarray:
    """Index of the particle nearest to each sensor position, shape (S,)."""
    x = np.asarray(x0)[:, 0]
    return np.array([int(np.argmin(np.abs(x - s))) for s in scene.sensors], dtype=np.int32)


class Sensors(Effect):
    name = "sensors"

    def enabled(self, scene):
        return bool(scene.sensors)

    def recorder(self, scene, model):
        idx = sensor_sites(scene, model.lattice.x0)

        def record(p, drho, x):
            return p[idx]

        return Recorder(scene.sensor_stride, record, {"index": idx, "x": model.lattice.x0[idx, 0]})


register(Sensors())
