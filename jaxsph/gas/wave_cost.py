"""What accuracy costs for loud sound: the steepening sine's error against run time over
particles a wavelength, forms, kernels and smoothing, before and after its shock, with each
variant's convergence order (``jaxsph cost steepening``, docs/steepening.md).

Two regimes: *before the shock* (σ 0.5, no viscosity; the error is RMS(u − u_exact)/u0
against Fubini's solution) and *after it* (σ 3, α_Π 0.276 calibrated at 400 particles a
wavelength, β_Π 0; L1(u)/u0 against the weak-shock solution).  Each variant changes one thing
from the base (the consistent form, the cubic kernel, h = Δx) at every particle count; a run
is compiled apart and timed as the median of ``repeats`` calls of the compiled program.  A run
that goes bad is a row with its status and its reason, never a number.
"""
from __future__ import annotations

from ..solver.types import SimulationError
from .cost import order_of, timed_calls
from .steepening import _wave_program, raise_if_bad_wave, steepening, wave_errors, wave_params

__all__ = ["WAVE_VARIANTS", "REGIMES", "wave_cost", "wave_orders"]

#: a variant: its label and what it changes from the base
WAVE_VARIANTS = (("base: consistent, cubic, h = dx", {}),
                 ("h = 1.3 dx", {"eta": 1.3}),
                 ("quintic kernel", {"kernel": "quintic"}),
                 ("symmetric form", {"form": "symmetric"}))
#: a regime: its label, the scene's changes and the error it is measured by
REGIMES = (("before the shock (sigma 0.5)", {"sigma_end": 0.5}, "rms_u"),
           ("after the shock (sigma 3, alpha 0.276)", {"sigma_end": 3.0, "alpha": 0.276}, "l1_u"))


def wave_cost(quick: bool = False, repeats: int = 3, progress=None, counts=None, **scene_changes) -> list[dict]:
    """One row per regime, variant and particle count (``counts``; default 100-800 particles a
    wavelength, 25 and 50 with ``quick``): ``regime``, ``variant``, ``particles``, ``n_steps``,
    ``status``, ``problem``, ``metric`` (its name), ``error``, ``run_s``, ``compile_s``.  Every
    point's scene is checked before the first runs."""
    if counts is None:
        counts = (25, 50) if quick else (100, 200, 400, 800)
    todo = [(reg, rch, metric, label, ch, steepening(particles=n, **scene_changes, **rch, **ch))
            for reg, rch, metric in REGIMES for label, ch in WAVE_VARIANTS for n in counts]
    rows = []
    for k, (reg, _, metric, label, _, sc) in enumerate(todo):
        if progress is not None:
            progress(k, len(todo), f"{reg}, {label}, {sc.particles} particles")
        row = dict(regime=reg, variant=label, particles=sc.particles, n_steps=sc.n_steps, status="ok", problem="",
                   metric=metric, error=None, run_s=None, compile_s=None)
        res, row["compile_s"], row["run_s"] = timed_calls(_wave_program(sc), wave_params(sc), repeats)
        try:
            row["error"] = float(wave_errors(sc, raise_if_bad_wave(sc, res))[metric])
        except SimulationError as err:
            row.update(status="bad", problem=str(err))
        rows.append(row)
    if progress is not None:
        progress(len(todo), len(todo), "done")
    return rows


def wave_orders(rows) -> dict:
    """Per (regime, variant): the slope of log error against log particles over its good rows
    (None with fewer than two), keyed ``"regime: variant"``."""
    out = {}
    for reg, _, _ in REGIMES:
        for label, _ in WAVE_VARIANTS:
            good = [r for r in rows if r["regime"] == reg and r["variant"] == label and r["status"] == "ok"]
            out[f"{reg}: {label}"] = order_of([r["particles"] for r in good], [r["error"] for r in good])
    return out
