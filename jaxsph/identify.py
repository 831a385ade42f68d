"""What a scene can tell about each viscosity parameter.

**Sensitivity.**  S_θ = (max - min of ε_pre over θ ∈ {lo, θ0, hi}) / ε_pre(θ0),
the other parameter held at its start θ0: how much ε_pre can change across
the parameter's range :data:`RANGES` (α_Π 0-0.5, β_Π 0-10), relative to
ε_pre.  Two runs per parameter (fewer where the start is a range end), as
lanes of one compiled loss.  A run at a range end that goes unstable makes
the parameter sensitive (S = inf): it matters.

**Identifiable** when S_θ >= :data:`THRESHOLD` (1e-3).  Below it the whole
range moves ε_pre by less than 0.1%: the minimum along θ is then shallower
than the differences between runs that only round-off, the spacing's
error or a 1% change of the Courant number make, so a calibrated value would
say nothing about the scene.  Such a parameter is held at its start.

**Step weight.**  Adam's normalised step moves every parameter by about the
learning rate per iteration, whatever its gradient; each free parameter's
update is multiplied by w_θ = min(1, S_θ / :data:`FULL_STEP`), so only a
parameter that moves ε_pre by at least 1% over its range takes full steps
and a flat one cannot drift.

**Uncertainty** at the optimum θ*: the distance δ over which ε_pre rises by
a fraction :data:`TOLERANCE` of ε*, from the exact gradient g and the
curvature c (a central difference of the exact gradient, one-sided at the
bound θ = 0): ``c δ²/2 + |g| δ = TOLERANCE ε*``, i.e. ``sqrt(2 TOLERANCE ε*/c)``
at an interior minimum and ``TOLERANCE ε*/|g|`` on the bound where c ≈ 0.
Diagonal only (each parameter with the other at θ*).
"""
from __future__ import annotations

import math
from types import MappingProxyType
from typing import NamedTuple

import numpy as np

from .gradients import PARAMS, Target, courant_lanes, loss_lanes, value_and_grad_lanes
from .scene import Scene
from .solver import SimulationError

__all__ = ["RANGES", "THRESHOLD", "FULL_STEP", "TOLERANCE", "Identifiability", "sensitivities", "step_weights",
           "uncertainties", "report"]

RANGES = MappingProxyType({"alpha": (0.0, 0.5), "beta": (0.0, 10.0)})
THRESHOLD = 1e-3
FULL_STEP = 1e-2
TOLERANCE = 1e-3


class Identifiability(NamedTuple):
    """One parameter's account: its sensitivity S (relative change of ε_pre
    over its range), whether that reaches :data:`THRESHOLD`, whether the
    calibration held it at its start, and at the optimum the curvature
    d²ε/dθ² and the uncertainty δ (None where not computed: held parameters)."""

    name: str
    sensitivity: float
    identifiable: bool
    held: bool
    uncertainty: float | None = None
    curvature: float | None = None

    def as_dict(self) -> dict:
        s = self.sensitivity
        return dict(sensitivity=s if math.isfinite(s) else None, identifiable=self.identifiable, held=self.held,
                    uncertainty=self.uncertainty, curvature=self.curvature)


def _points(start, free):
    """The points the sensitivities need: the start, then each free parameter at its range ends."""
    pts = [tuple(float(v) for v in start)]
    where = {}
    for f in free:
        k = PARAMS.index(f)
        for end in RANGES[f]:
            if end == pts[0][k]:
                continue
            p = list(pts[0])
            p[k] = end
            where.setdefault(f, []).append(len(pts))
            pts.append(tuple(p))
    return pts, where


def sensitivities(scene: Scene, starts, free=PARAMS, target: Target | None = None, strategy: str = "auto") -> list:
    """Per start of ``starts`` (``(alpha, beta)`` pairs), ``{name: S}`` for each
    free parameter (module docstring); all runs are lanes of one program."""
    return measure(scene, starts, free, target, strategy)[0]


def measure(scene: Scene, starts, free=PARAMS, target: Target | None = None, strategy: str = "auto",
            courants=None, omegas=None):
    """:func:`sensitivities` and, from the same runs, ε_pre at each start:
    ``(rows, eps_at_starts)``.  ``courants``: one Courant number per start
    (the scene at each), all runs lanes of one program
    (:func:`jaxsph.gradients.courant_lanes`); ``omegas``: instead, one factor
    on the sources' frequencies per start (the lanes of a band,
    :func:`jaxsph.gradients.loss_lanes`)."""
    if courants is not None and omegas is not None:
        raise ValueError("measure: lanes over Courant numbers or over frequencies, not both")
    plans = [_points(s, free) for s in starts]
    pts = [p for ps, _ in plans for p in ps]
    try:
        if courants is None:
            ws = None if omegas is None else [w for w, (ps, _) in zip(omegas, plans) for _ in ps]
            vals = loss_lanes(scene, pts, target, strategy=strategy, omegas=ws)
        else:
            cs = [c for c, (ps, _) in zip(courants, plans) for _ in ps]
            vals = courant_lanes(scene, [(c, a, b) for c, (a, b) in zip(cs, pts)], strategy=strategy)
    except SimulationError:
        vals = [float("nan")] * len(pts)
    out, eps, k0 = [], [], 0
    for ps, where in plans:
        v = vals[k0: k0 + len(ps)]
        e0 = float(v[0])
        row = {}
        for f in free:
            vs = [e0] + [v[i] for i in where.get(f, [])]
            if not all(np.isfinite(vs)):
                row[f] = float("inf")  # a range end the run cannot take: the parameter matters
            else:
                row[f] = (max(vs) - min(vs)) / e0 if e0 > 0 else float("inf")
        out.append(row)
        eps.append(e0)
        k0 += len(ps)
    return out, eps


def step_weights(sens: dict, free) -> np.ndarray:
    """w_θ = min(1, S_θ / FULL_STEP) per free parameter, in ``free``'s order."""
    return np.array([min(1.0, sens[f] / FULL_STEP) if math.isfinite(sens[f]) else 1.0 for f in free])


def uncertainties(scene: Scene, theta, eps: float, free, scale, *, mode: str = "forward",
                  target: Target | None = None, strategy: str = "auto") -> dict:
    """``{name: (uncertainty, curvature)}`` at ``theta`` (ε_pre ``eps``) for each
    of ``free``; finite-difference steps of 1% of each parameter's scale."""
    theta = np.asarray(theta, np.float64)
    pts, spec = [], {}
    for f in free:
        k = PARAMS.index(f)
        h = 0.01 * scale[f]
        lo = theta[k] - h if theta[k] - h >= 0 else theta[k]
        hi = lo + (2 * h if lo < theta[k] else h)
        for v in (lo, hi):
            p = theta.copy()
            p[k] = v
            pts.append(tuple(p))
        spec[f] = (len(pts) - 2, hi - lo)
    free = tuple(f for f in PARAMS if f in free)
    vgs, _ = value_and_grad_lanes(scene, pts, free=free, mode=mode, target=target, strategy=strategy)
    out = {}
    for f, (i, width) in spec.items():
        j = free.index(f)
        g_lo, g_hi = float(np.asarray(vgs[i][1])[j]), float(np.asarray(vgs[i + 1][1])[j])
        c = (g_hi - g_lo) / width
        g = 0.5 * (g_lo + g_hi)
        rise = TOLERANCE * eps
        if c > 0:
            d = (-abs(g) + math.sqrt(g * g + 2 * c * rise)) / c
        else:
            d = rise / abs(g) if g != 0 else float("inf")
        out[f] = (float(d) if math.isfinite(d) else None, float(c))
    return out


def report(free, sens: dict, held, unc: dict | None = None) -> tuple:
    """The :class:`Identifiability` of each of ``free``."""
    unc = unc or {}
    return tuple(Identifiability(f, float(sens[f]), bool(sens[f] >= THRESHOLD), f in held,
                                 *(unc[f] if f in unc else (None, None))) for f in free)
