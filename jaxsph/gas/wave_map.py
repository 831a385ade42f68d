"""Which viscosity loud sound needs: α*, β* of the steepening sine across acoustic Mach number
and particles per wavelength (``jaxsph map steepening``, docs/steepening.md).

Every point runs the same distance, ``periods`` wavelengths (so the same number of steps at a
particle count), which is ``σ = β k u0 t = 2π β (u0/c0) periods`` shock-formation times: at Mach
1e-4 a wave that is still linear (σ ~ 1e-3), at Mach 0.1 one long past its shock.  Each point is
one :func:`~jaxsph.gas.wave_calibrate.calibrate_wave` of (α_Π, β_Π) against the exact solution
(J = L1(u)/u0), and its identifiability: the change of J, relative, when α_Π moves by 0.1 and
when β_Π moves by 1 from the optimum (two more runs).  A point whose run goes bad is a row with
its status and its reason.
"""
from __future__ import annotations

import math

from ..solver.types import SimulationError
from .steepening import simulate_wave, steepening, wave_errors
from .wave_calibrate import calibrate_wave

__all__ = ["WAVE_MAP_COLUMNS", "wave_map", "sigma_for"]

WAVE_MAP_COLUMNS = ("amplitude", "mach", "particles", "sigma", "status", "problem", "alpha", "beta", "l1_u_start",
                    "l1_u", "rms_u", "peak", "peak_exact", "dj_alpha", "dj_beta", "converged", "iterations")

#: the steps of the identifiability probe: α_Π by 0.1, β_Π by 1
PROBE = (0.1, 1.0)


def sigma_for(scene, periods: float) -> float:
    """σ after ``periods`` wavelengths of travel: ``2π β (u0/c0) periods``."""
    return 2.0 * math.pi * scene.beta_nl * scene.amplitude / scene.c0 * periods


def wave_map(amplitudes, particles, *, periods: float = 3.0, iterations: int = 12, start=(0.1, 0.5),
             progress=None, **scene_changes) -> list[dict]:
    """One row per (amplitude u0 in m/s, particles a wavelength): WAVE_MAP_COLUMNS.  Every
    point's scene is checked before the first runs (``ValueError``)."""
    if not (isinstance(periods, (int, float)) and 0 < periods <= 100):
        raise ValueError(f"periods: got {periods!r}; expected a number in (0, 100]")
    if not (isinstance(iterations, int) and iterations >= 1):
        raise ValueError(f"iterations: got {iterations!r}; expected an integer >= 1")
    points = []
    for a in amplitudes:
        for n in particles:
            sc = steepening(amplitude=float(a), particles=int(n), alpha=float(start[0]), beta=float(start[1]),
                            **scene_changes)
            points.append(sc.replace(sigma_end=sigma_for(sc, periods)))
    rows = []
    for k, sc in enumerate(points):
        if progress is not None:
            progress(k, len(points), f"u0 {sc.amplitude:g} m/s, {sc.particles} particles")
        row = dict(amplitude=sc.amplitude, mach=sc.amplitude / sc.c0, particles=sc.particles, sigma=sc.sigma_end,
                   status="ok", problem="")
        try:
            cal = calibrate_wave(sc, iterations=iterations)
            j = cal.l1_u
            a_, b_ = cal.values["alpha"], cal.values["beta"]
            dj = []
            for ch in (dict(alpha=a_ + PROBE[0], beta=b_), dict(alpha=a_, beta=b_ + PROBE[1])):
                s2 = cal.scene.replace(**ch)
                dj.append((wave_errors(s2, simulate_wave(s2))["l1_u"] - j) / j)
        except SimulationError as e:
            rows.append({**{c: None for c in WAVE_MAP_COLUMNS}, **row, "status": "bad", "problem": str(e)})
            continue
        row.update(alpha=a_, beta=b_, l1_u_start=cal.l1_u_start, l1_u=j, rms_u=cal.errors["rms_u"],
                   peak=cal.errors["peak"], peak_exact=cal.errors["peak_exact"], dj_alpha=dj[0], dj_beta=dj[1],
                   converged=cal.converged, iterations=len(cal.history))
        rows.append(row)
    if progress is not None:
        progress(len(points), len(points), "done")
    return rows
