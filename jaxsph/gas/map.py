"""α*, β* of a shock tube across particle counts and h/Δx (``jaxsph map sod``).

Each point of the grid is one :func:`~jaxsph.gas.calibrate.calibrate_gas`
of (α_Π, β_Π) from α 1, β 2 against the exact solution, with the same
objective J; a row keeps the calibrated values, J at the start and at the
end, L1(ρ) and the excess total variation of u there, each parameter's
sensitivity at the start and whether the stopping rule was met.  A point
whose run goes bad is a row with its status and its reason.
"""
from __future__ import annotations

from ..solver.types import SimulationError
from .calibrate import TV_WEIGHT, calibrate_gas
from .scene import GAS_PRESETS

__all__ = ["MAP_COLUMNS", "gas_map"]

MAP_COLUMNS = ("n_left", "n_right", "eta", "status", "problem", "alpha", "beta", "objective_start", "objective",
               "l1_rho", "tv_excess_u", "l1_rho_start", "tv_excess_u_start", "sensitivity_alpha",
               "sensitivity_beta", "converged", "iterations")


def gas_map(name: str, particles, etas, *, iterations: int = 25, weight: float = TV_WEIGHT, progress=None,
            **scene_changes) -> list[dict]:
    """One row per (particles left, η): the calibrated α*, β* (MAP_COLUMNS).
    Every point's scene is checked before the first runs (``ValueError``)."""
    if name not in GAS_PRESETS:
        raise ValueError(f"scene: got {name!r}; the gas scenes are {sorted(GAS_PRESETS)}")
    if iterations < 1:
        raise ValueError(f"iterations: got {iterations}; expected an integer >= 1")
    base = GAS_PRESETS[name](**scene_changes)
    ratio = base.n_right / base.n_left
    points = [base.replace(n_left=int(n), n_right=max(1, round(int(n) * ratio)), eta=float(e))
              for n in particles for e in etas]
    rows = []
    for k, sc in enumerate(points):
        if progress is not None:
            progress(k, len(points), f"{sc.n} particles, h/dx {sc.eta:g}")
        row = dict(n_left=sc.n_left, n_right=sc.n_right, eta=sc.eta, status="ok", problem="")
        try:
            cal = calibrate_gas(sc, ("alpha", "beta"), weight=weight, iterations=iterations, mode="reverse")
        except SimulationError as e:
            rows.append({**{c: None for c in MAP_COLUMNS}, **row, "status": "bad", "problem": str(e)})
            continue
        row.update(alpha=cal.values["alpha"], beta=cal.values["beta"], objective_start=cal.objective_start,
                   objective=cal.objective, l1_rho=cal.errors["l1_rho"], tv_excess_u=cal.errors["tv_excess_u"],
                   l1_rho_start=cal.errors_start["l1_rho"], tv_excess_u_start=cal.errors_start["tv_excess_u"],
                   sensitivity_alpha=cal.sensitivity["alpha"], sensitivity_beta=cal.sensitivity["beta"],
                   converged=cal.converged, iterations=len(cal.history))
        rows.append(row)
    if progress is not None:
        progress(len(points), len(points), "done")
    return rows
