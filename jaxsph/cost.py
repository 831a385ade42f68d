"""What accuracy costs in time: ε_pre / RMS error against run time.

``measure(preset, quick)`` times variants of a preset one factor at a time
(spacing at fixed h/dx and at fixed h, h/dx, integrator and Courant number up
to its limit, kernel, particle motion, precision, viscosity), each the median
of ``repeats`` runs with compile time apart; ``pareto(rows)`` marks the
settings no other setting beats in both time and error; ``headline(rows)``
finds the least time that reaches the accuracy of the study's settings
(cubic, dx = 0.04, h = 0.13, C = 0.04, liu).  Resolutions are compared by
the RMS error (ε_pre carries 1/sqrt(n), docs/physics.md §6).
"""
from __future__ import annotations

import statistics
import time
from types import MappingProxyType

import jax
import numpy as np

from . import scene as S
from .analysis import amplification, stability_limit
from .metrics import evaluate
from .solver import compiled, default_params, make_model
from .solver.tuning import jit as _jit

__all__ = ["time_compiled", "time_run", "variants", "measure", "check_preset", "COST_PRESETS", "pareto", "headline", "scaling", "liu_courant_limit",
           "accuracy_cost", "calibrated_alpha", "fdtd_front"]


def time_compiled(fn, args, repeats: int = 3):
    """Compile the jitted ``fn`` for ``args`` and run it ``repeats`` times:
    ``(compile s, median run s, executable, last output)``."""
    t0 = time.perf_counter()
    exe = fn.lower(*args).compile()
    c = time.perf_counter() - t0
    ts, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = jax.block_until_ready(exe(*args))
        ts.append(time.perf_counter() - t0)
    return c, statistics.median(ts), exe, out


def time_run(scene, repeats: int = 3):
    """(compile s, median run s, metrics dict, result) of one scene."""
    c, t, _, res = time_compiled(compiled(scene).fn, (default_params(scene),), repeats)
    return c, t, evaluate(scene, res), res


def liu_courant_limit(scene, growth: float = 0.1) -> float:
    """Largest C at which the liu scheme's fastest mode grows by at most
    ``growth`` over the scene's run (it is weakly unstable at every C)."""
    eta = scene.h / scene.dx
    kmax = stability_limit(scene.kernel, eta, "liu", dim=scene.dim)["k_eff_max"]
    lo, hi = 1e-3, 2.0
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        n = scene.replace(courant=mid).n_steps
        _, g = amplification("liu", kmax * mid * (eta if scene.dt_scale == "h" else 1.0))
        lo, hi = (lo, mid) if n * np.log(float(g[0])) > np.log1p(growth) else (mid, hi)
    return lo


def variants(base, quick: bool = False, alpha_cal: float = 0.04, alpha_label: str = ""):
    """(factor, label, scene) of each variant, one factor at a time from
    ``base``: spacings 2, 1.5, 1.25, 1 and 0.75 times the base's (at an
    integer h/dx and at the base's h), h/dx from 2 to 4 in 1D (1.5 to 3 in 2D
    and 3D, where the offsets grow as (h/dx)^d), Courant numbers up to each
    integrator's limit, the other kernels, fixed particles, float32 and the
    viscosity at ``alpha_cal``."""
    dx0, h0 = base.dx, base.h
    ratio = int(round(h0 / dx0))
    out = [("study settings", f"{base.kernel} dx={dx0:g} h={h0:g} C={base.courant:g} {base.integrator}", base)]
    facs = [2.0, 1.5, 1.0] if quick else [2.0, 1.5, 1.25, 1.0, 0.75]
    for f in facs:
        dx = round(f * dx0, 9)
        out.append((f"dx at h/dx={ratio}", f"dx={dx:g} h={ratio * dx:.3g}", base.replace(dx=dx, h=round(ratio * dx, 9))))
        out.append((f"dx at h={h0:g}", f"dx={dx:g} h={h0:g}", base.replace(dx=dx)))
    if base.dim == 1:
        ratios = [2.0, 3.0, 4.0] if quick else [2.0 + 0.25 * k for k in range(9)]
    else:
        ratios = [1.5, 2.0, 3.0] if quick else [1.5, 2.0, 2.5, 3.0]
    for r in ratios:
        out.append((f"h/dx at dx={dx0:g}", f"h/dx={r:g}", base.replace(h=round(r * dx0, 9))))
    lim_s = 0.9 * stability_limit(base.kernel, base.h / base.dx, "symplectic", dim=base.dim)["courant"]
    lim_l = liu_courant_limit(base)
    for integ, lim in (("liu", lim_l), ("symplectic", lim_s)):
        cs = np.geomspace(0.02, lim, 3 if quick else 6)
        for c in cs:
            out.append((f"courant, {integ}", f"{integ} C={c:.3g}", base.replace(integrator=integ, courant=float(c))))
    for k in ("gaussian", "quintic"):
        out.append(("kernel", k, base.replace(kernel=k)))
    out.append(("particles", "fixed" if base.moving else "moving", base.replace(moving=not base.moving)))
    out.append(("precision", "float32", base.replace(dtype="float32")))
    out.append(("viscosity", f"alpha={alpha_cal:.4g}{alpha_label} beta=0.5",
                base.replace(viscosity="monaghan", alpha=alpha_cal, beta=0.5)))
    return out


def calibrated_alpha(scene, iterations: int = 30, repeats: int = 3) -> dict:
    """α_Π calibrated by gradient on ``scene`` (β_Π = 0.5, from α_Π = 0, forward
    mode) and what it costs: the whole calibration's wall time (compiles
    included) and one value + gradient's median run time."""
    from .calibration import calibrate, value_and_grad

    sc = scene.replace(viscosity="monaghan", alpha=0.0, beta=0.5)
    t0 = time.perf_counter()
    cal = calibrate(sc, free=("alpha",), start=(0.0, 0.5), iterations=iterations)
    whole = time.perf_counter() - t0
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(value_and_grad(sc, cal.alpha, 0.5, free=("alpha",)))
        ts.append(time.perf_counter() - t0)
    return dict(alpha=cal.alpha, eps_pre=cal.eps_pre, iterations=iterations, calibration_s=whole,
                gradient_s=statistics.median(ts))


#: the presets whose every variant (:func:`variants`) is a valid scene: "full" at the preset's end
#: time and with ``quick``, "quick" with ``quick`` only (the full end time's wave reaches the box's
#: edge); tests/test_cli_contract.py checks this table against :func:`check_preset` on every preset
COST_PRESETS = MappingProxyType({"propagation": "full", "interference": "full", "rigid_end": "full",
                                 "soft_end": "full", "pulse2d": "quick", "pulses2d": "quick"})


def check_preset(preset: str, quick: bool = False) -> None:
    """``ValueError`` naming the first variant of ``preset`` that is not a valid
    scene (a spacing whose lattice misses a wall, a box the longer run's wave
    leaves, ...), before anything is compiled; None when all are."""
    if preset not in S.PRESETS:
        raise ValueError(f"preset: got {preset!r}; valid presets are {', '.join(S.PRESETS)}")
    base = S.PRESETS[preset](snapshots=())
    label = None
    try:
        if quick:
            base = base.replace(end_time=base.end_time / 10)
        for _factor, label, sc in variants(base, quick, 0.04):
            make_model(sc)
    except ValueError as e:
        ok = ", ".join(p for p, m in COST_PRESETS.items() if m == "full" or quick)
        which = f"its variant {label!r} is" if label else "one of its variants is"
        raise ValueError(f"cost {preset}{' --quick' if quick else ''}: {which} not a valid scene ({e}); cost runs on "
                         f"{ok}" + ("" if quick else " (and with --quick on " + ", ".join(COST_PRESETS) + ")")) from None


def measure(preset: str, quick: bool = False, repeats: int = 3, alpha_cal: float | None = None, progress=None):
    """Rows (dict) for every variant of ``preset``: error and time.  The
    viscosity point's α_Π is ``alpha_cal`` or, by default, calibrated by
    gradient on the preset (:func:`calibrated_alpha`; its costs are in that
    row's ``calibration_s`` and ``gradient_s``)."""
    base = S.PRESETS[preset](snapshots=())
    if quick:
        base = base.replace(end_time=base.end_time / 10)
    cal = None
    if alpha_cal is None:
        cal = calibrated_alpha(base, iterations=6 if quick else 30, repeats=repeats)
        alpha_cal = cal["alpha"]
    vs = variants(base, quick, alpha_cal, " (calibrated)" if cal else "")
    rows = []
    for k, (factor, label, sc) in enumerate(vs):
        c, t, e, res = time_run(sc, repeats)
        ok = int(res.first_bad_step) == np.iinfo(np.int32).max
        rows.append(dict(preset=preset, factor=factor, label=label, kernel=sc.kernel, dx=sc.dx, h=sc.h,
                         integrator=sc.integrator, courant=sc.courant, moving=sc.moving, dtype=sc.dtype,
                         viscosity=sc.viscosity, alpha=sc.alpha, n_particles=make_model(sc).lattice.n,
                         n_steps=sc.n_steps, compile_s=c, run_s=t, stable=ok, **e,
                         calibration_s=cal["calibration_s"] if cal and factor == "viscosity" else None,
                         gradient_s=cal["gradient_s"] if cal and factor == "viscosity" else None))
        if progress:
            progress(k + 1, len(vs), label)
    return rows


def accuracy_cost(preset: str, quick: bool = False, repeats: int = 3, progress=None) -> list[dict]:
    """The rows of :func:`measure` for ``preset``, marked by :func:`pareto`
    (what ``jaxsph cost`` tabulates and plots)."""
    return pareto(measure(preset, quick=quick, repeats=repeats, progress=progress))


def fdtd_front(preset: str, quick: bool = False, repeats: int = 3, progress=None) -> list[dict]:
    """The grid baseline's error against run time on ``preset`` (fixed-grid
    FDTD, :mod:`jaxsph.fdtd`): orders 2 and 4 at 0.9 of their Courant limit,
    spacings from 8 to 0.5 times the study's 0.04 m (fewer with ``quick``),
    each the median of ``repeats`` runs with compile time apart."""
    from .fdtd import fdtd_run, fdtd_stability_limit
    from .metrics import errors, scene_error_mask

    base = S.PRESETS[preset](snapshots=(), moving=False)
    if quick:
        base = base.replace(end_time=base.end_time / 10)
    dxs = [0.32, 0.16, 0.08] if quick else [0.32, 0.16, 0.08, 0.04, 0.02]
    rows, cases = [], [(q, dx) for q in (2, 4) for dx in dxs]
    for k, (q, dx) in enumerate(cases):
        sc = base.replace(dx=dx, h=max(base.h, 1.3 * dx))  # h only sizes the domain checks; FDTD has no kernel
        C = 0.9 * fdtd_stability_limit(q)
        fn = _jit(lambda sc=sc, q=q, C=C: fdtd_run(sc, q, C).p)
        c, t, _, p = time_compiled(fn, (), repeats)
        x = make_model(sc).lattice.x0
        e = {key: float(v) for key, v in errors(sc, p, x, sc.end_time, scene_error_mask(sc)).items()}
        rows.append(dict(preset=preset, method="fdtd", factor=f"FDTD order {q}", label=f"FDTD{q} dx={dx:g}", order=q,
                         dx=dx, courant=C, n_particles=len(x), n_steps=int(np.ceil(sc.end_time * sc.c0 / (C * dx) - 1e-9)),
                         compile_s=c, run_s=t, stable=bool(np.isfinite(np.asarray(p)).all()), **e))
        if progress:
            progress(k + 1, len(cases), rows[-1]["label"])
    return rows


def pareto(rows, key: str = "rms"):
    """Mark ``pareto=True`` on rows that no other row beats in both run time and ``key``."""
    for r in rows:
        r["pareto"] = r["stable"] and not any(
            o is not r and o["stable"] and o["run_s"] <= r["run_s"] and o[key] <= r[key]
            and (o["run_s"] < r["run_s"] or o[key] < r[key]) for o in rows)
    return rows


def headline(rows):
    """The study-settings row, and the fastest stable row whose RMS error is no
    worse than it (with its settings)."""
    ref = next(r for r in rows if r["factor"] == "study settings")
    ok = [r for r in rows if r["stable"] and r["rms"] <= ref["rms"] * (1 + 1e-9)]
    best = min(ok, key=lambda r: r["run_s"])
    return ref, best


def halving_cost(rows, key: str = "rms"):
    """From the Pareto front: the time factor that buys half the error (log-log slope)."""
    front = sorted((r for r in rows if r.get("pareto")), key=lambda r: r["run_s"])
    if len(front) < 3:  # two points make a slope of whatever two settings happen to lie there
        return None
    t = np.log([r["run_s"] for r in front])
    e = np.log([r[key] for r in front])
    slope = np.polyfit(e, t, 1)[0]  # d log t / d log e
    return float(2.0 ** (-slope))


def scaling(sizes=(1_000, 10_000, 100_000, 1_000_000), steps: int = 200, repeats: int = 3, progress=None):
    """Run time per step and compiled memory against particle count (pulse
    scene on a longer periodic domain at dx = 0.04, fixed particles, float64)."""
    out = []
    for n in sizes:
        L = n * 0.04
        sc = S.pulse(domain=(0.0, L), pulse=S.Pulse(L / 2, 2.0, 50.0, 0), moving=False,
                     end_time=steps * 0.04 * 0.13 / 340)
        _, t, exe, _ = time_compiled(compiled(sc).fn, (default_params(sc),), repeats)
        m = exe.memory_analysis()
        out.append(dict(n_particles=make_model(sc).lattice.n, n_steps=sc.n_steps, s_per_step=t / sc.n_steps,
                        memory_bytes=m.temp_size_in_bytes + m.output_size_in_bytes + m.argument_size_in_bytes))
        if progress:
            progress(len(out), len(sizes), f"N={n}")
    return out


def energy_growth(scene) -> float:
    """Relative growth of the acoustic energy of a pulse scene over its run
    (inf if the run went unstable)."""
    import jax.numpy as jnp

    from .analytic import initial_fields
    from .metrics import acoustic_energy
    from .pairs import make_lattice
    from .solver import simulate

    res = simulate(scene, check=False)
    if int(res.first_bad_step) != np.iinfo(np.int32).max:
        return float("inf")
    x0 = make_lattice(scene).x0
    p0, u0 = initial_fields(scene, jnp.asarray(x0))
    e0 = float(acoustic_energy(p0, u0, scene))
    e1 = float(acoustic_energy(res.final.p, res.final.u, scene))
    return e1 / e0 - 1 if np.isfinite(e1) else float("inf")


def measured_stability_limit(kernel: str, integrator: str, viscous: bool, run_length: float = 2.5,
                             tolerance: float = 0.01, lo: float = 0.01, hi: float = 4.0, iterations: int = 8,
                             scene: S.Scene | None = None):
    """Largest Courant number at which the pulse scene's acoustic energy grows by
    at most ``tolerance`` over ``run_length`` s (ten times the propagation
    scene), by bisection on [lo, hi].  Fixed particles; viscosity α_Π = 0.04,
    β_Π = 0.5 when ``viscous``.  ``scene``: another scene to bisect on (its
    kernel, integrator and run length are replaced), e.g. a 2D standing mode."""
    import warnings

    kw = dict(kernel=kernel, integrator=integrator, end_time=run_length, moving=False)
    if viscous:
        kw.update(viscosity="monaghan", alpha=0.04, beta=0.5) if scene is not None else kw.update(alpha=0.04, beta=0.5)

    def ok(c):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            sc = S.pulse(courant=float(c), **kw) if scene is None else scene.replace(courant=float(c), **kw)
            return energy_growth(sc) <= tolerance

    if not ok(lo):
        return lo
    if ok(hi):
        return hi
    for _ in range(iterations):
        mid = float(np.sqrt(lo * hi))  # bisect in log C
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return lo


def stability_table(run_length: float = 2.5, progress=None):
    """Measured limit beside the analysed one, per kernel, integrator, viscosity."""
    from .analysis import liu_practical_limit

    rows = []
    cases = [(k, i, v) for k in ("cubic", "quintic", "gaussian") for i in ("symplectic", "liu") for v in (False, True)]
    for n, (k, i, v) in enumerate(cases):
        eta = 0.13 / 0.04
        an = stability_limit(k, eta, i)
        if i == "liu":
            analysed = liu_practical_limit(k, eta, lambda c: int(round(run_length / (c * 0.13 / 340))))
        else:
            analysed = an["courant"]
        rows.append(dict(kernel=k, integrator=i, viscosity="monaghan" if v else "off",
                         analysed=analysed, weakly_unstable=an["weakly_unstable"],
                         measured=measured_stability_limit(k, i, v, run_length)))
        if progress:
            progress(n + 1, len(cases), f"stability {k} {i} {'viscous' if v else 'inviscid'}")
    return rows


def plot_dispersion(path, courant: float = 0.04):
    """Phase-speed error against k dx (semi-discrete and each integrator at ``courant``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .analysis import dispersion
    from .io import atomic_savefig

    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    for k, ls in (("cubic", "-"), ("quintic", "--"), ("gaussian", ":")):
        for eta, col in ((3.0, "C0"), (3.25, "C1")):
            d = dispersion(k, eta, "liu", courant)
            ax[0].plot(d["k_dx"], d["phase_error_semi"], ls, color=col, label=f"{k}, h/dx={eta:g}")
    for integ, col in (("liu", "C2"), ("symplectic", "C3")):
        for c in (0.04, 0.5, 1.5):
            d = dispersion("cubic", 3.25, integ, c)
            ax[1].plot(d["k_dx"], d["phase_error"], color=col, alpha=0.4 + 0.4 * (c / 1.5), label=f"{integ} C={c:g}")
    ax[0].set_title("semi-discrete phase-speed error k_e/k - 1")
    ax[1].set_title("fully discrete, cubic h/dx=3.25")
    for a in ax:
        a.set_xlabel("k dx")
        a.set_ylabel("(c - c0)/c0")
        a.set_ylim(-1.05, 0.3)
        a.grid(alpha=0.3)
        a.legend(fontsize=7)
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=110)
    plt.close(fig)
