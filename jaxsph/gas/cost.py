"""What accuracy costs on a shock tube: L1(ρ) against run time over particle
counts, smoothing-length treatment, density, kernels and integrators, and
each variant's convergence order (``jaxsph cost sod``).

Each variant changes one thing from the base (adaptive h, summation density,
the cubic kernel, kdk), at every particle count; a run is compiled apart and
its time is the median of ``repeats`` calls of the compiled program.  A run
that goes bad is a row with its status and its reason, never a number.  The
order is the least-squares slope of log L1(ρ) against log n over a variant's
good rows (first order is what a shock allows: the shock and the contact are
a few h wide, and h ∝ 1/n).
"""
from __future__ import annotations

import statistics
import time
from types import MappingProxyType

import jax
import numpy as np

from ..solver.types import SimulationError
from .metrics import errors
from .scene import GAS_PRESETS
from .solver import _program, default_params, raise_if_bad

__all__ = ["VARIANTS", "shock_cost", "orders", "timed_calls", "order_of"]

#: a variant: its label and what it changes from the base
VARIANTS = (("base: adaptive h, summation, cubic, kdk", {}),
            ("continuity density", {"density": "continuity"}),
            ("fixed h", {"h": "fixed"}),
            ("quintic kernel (eta 1.0)", {"kernel": "quintic", "eta": 1.0}),
            ("liu integrator", {"integrator": "liu"}))
BASE = MappingProxyType({"h": "adaptive", "density": "summation", "kernel": "cubic", "integrator": "kdk"})


def timed_calls(program, params, repeats: int):
    """Compile ``program`` (a jitted function) for ``params`` apart, then call it ``repeats``
    times (at least once): ``(the last result, compile_s, the median call's s)``."""
    t0 = time.perf_counter()
    exe = program.lower(params).compile()
    compile_s = time.perf_counter() - t0
    times = []
    for _ in range(max(1, repeats)):
        t0 = time.perf_counter()
        res = jax.block_until_ready(exe(params))
        times.append(time.perf_counter() - t0)
    return res, compile_s, statistics.median(times)


def order_of(n, err) -> float | None:
    """The convergence order: minus the least-squares slope of log err against log n (None with
    fewer than two points)."""
    if len(n) < 2:
        return None
    return float(-np.polyfit(np.log(n), np.log(err), 1)[0])


def shock_cost(name: str, quick: bool = False, repeats: int = 3, progress=None) -> list[dict]:
    """One row per variant and particle count: ``variant``, ``n``, ``n_left``,
    ``status`` (ok or bad), ``problem``, ``l1_rho``, ``mean_rho``,
    ``tv_excess_u``, ``run_s``, ``compile_s``, ``n_steps``."""
    if name not in GAS_PRESETS:
        raise ValueError(f"scene: got {name!r}; the gas scenes are {sorted(GAS_PRESETS)}")
    base = GAS_PRESETS[name](**BASE)
    counts = (40, 80, 160) if quick else (80, 160, 320, 640)
    scale = base.n_right / base.n_left
    todo = [(label, ch, n) for label, ch in VARIANTS for n in counts]
    rows = []
    for k, (label, ch, n) in enumerate(todo):
        sc = base.replace(n_left=n, n_right=max(1, round(n * scale)), **ch)
        if progress is not None:
            progress(k, len(todo), f"{label}, {sc.n} particles")
        row = dict(variant=label, n=sc.n, n_left=sc.n_left, n_steps=sc.n_steps, status="ok", problem="",
                   l1_rho=None, mean_rho=None, tv_excess_u=None, run_s=None, compile_s=None)
        res, row["compile_s"], row["run_s"] = timed_calls(_program(sc), default_params(sc), repeats)
        try:
            raise_if_bad(sc, res)
            e = errors(sc, res)
            row.update(l1_rho=float(e["l1_rho"]), mean_rho=float(e["mean_rho"]), tv_excess_u=float(e["tv_excess_u"]))
        except SimulationError as err:
            row.update(status="bad", problem=str(err))
        rows.append(row)
    if progress is not None:
        progress(len(todo), len(todo), "done")
    return rows


def orders(rows) -> dict:
    """Per variant: the slope of log L1(ρ) against log n over its good rows (None with fewer than two)."""
    out = {}
    for label, _ in VARIANTS:
        good = [r for r in rows if r["variant"] == label and r["status"] == "ok"]
        out[label] = order_of([r["n"] for r in good], [r["l1_rho"] for r in good])
    return out
