"""The study of docs/physics.md §7, rerun: ``run_study(out_dir)``.

Writes into ``out_dir`` (atomically): ``table2.csv``/``table2.md`` (ε_pre and
RMS for both scenes, α_Π 0..0.08 by 0.01 at β_Π = 0.5, and α_Π = β_Π = 0),
the figures (PNG) and ``report.md``, written from the measurements.
``quick=True`` shortens the runs (end time / 10), coarsens the α and β grids (5 and 3
values, not 9 and 9) and calibrates in 6 iterations, not 30.
"""
from __future__ import annotations

import csv
import io
import json
import os
import time

import numpy as np

from . import scene as S
from .calibration import calibrate
from .io import atomic_savefig, atomic_write_text
from .metrics import evaluate
from .solver import simulate
from .sweeps import sweep

__all__ = ["run_study"]


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def run_study(out_dir, quick: bool = False, progress=None) -> dict:
    """Rerun the study; ``progress(message)`` is called at each stage. Returns the numbers."""
    t0 = time.perf_counter()
    out_dir = str(out_dir)
    os.makedirs(out_dir, exist_ok=True)
    say = (lambda m: progress(f"[{time.perf_counter() - t0:5.0f} s] {m}")) if progress else (lambda m: None)
    shrink = 10.0 if quick else 1.0
    alphas = [0.0, 0.02, 0.04, 0.06, 0.08] if quick else [round(0.01 * k, 2) for k in range(9)]
    betas = [0.0, 1.0, 2.0] if quick else [0.25 * k for k in range(9)]
    res: dict = {"quick": quick}

    def preset(name, **kw):
        sc = S.PRESETS[name](**kw)
        if quick:
            snaps = tuple(t / shrink for t in sc.snapshots)
            sc = sc.replace(end_time=sc.end_time / shrink, snapshots=snaps)
        return sc

    # ---- table 2
    rows = []
    for name in ("propagation", "interference"):
        say(f"table 2: {name}")
        base = preset(name, snapshots=())
        sw = sweep(base, alpha=alphas, beta=[0.5])
        off = evaluate(base, simulate(base))
        zero = base.replace(viscosity="monaghan", alpha=0.0, beta=0.0)
        z = evaluate(zero, simulate(zero))
        rows.append(dict(scene=name, alpha=0.0, beta=0.0, viscosity="off", eps_pre=off["eps_pre"], rms=off["rms"]))
        rows.append(dict(scene=name, alpha=0.0, beta=0.0, viscosity="monaghan", eps_pre=z["eps_pre"], rms=z["rms"]))
        rows += [dict(scene=name, alpha=r["alpha"], beta=0.5, viscosity="monaghan", eps_pre=r["eps_pre"], rms=r["rms"])
                 for r in sw]
        best = min(sw, key=lambda r: r["eps_pre"])
        res[name] = dict(eps_off=off["eps_pre"], eps_zero=z["eps_pre"], best_alpha=best["alpha"],
                         best_eps=best["eps_pre"])
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=["scene", "viscosity", "alpha", "beta", "eps_pre", "rms"])
    w.writeheader()
    w.writerows(rows)
    atomic_write_text(os.path.join(out_dir, "table2.csv"), buf.getvalue())
    md = ["| scene | viscosity | α_Π | β_Π | ε_pre | RMS (Pa) |", "|---|---|---|---|---|---|"]
    md += [f"| {r['scene']} | {r['viscosity']} | {r['alpha']:.2f} | {r['beta']:.2f} | {r['eps_pre']:.6e} | "
           f"{r['rms']:.5g} |" for r in rows]
    atomic_write_text(os.path.join(out_dir, "table2.md"), "\n".join(md) + "\n")

    # ---- calibrated alpha beside the brute-force one
    for name in ("propagation", "interference"):
        say(f"calibrating alpha on {name}")
        base = preset(name, snapshots=(), alpha=0.0, beta=0.5)
        cal = calibrate(base, free=("alpha",), iterations=6 if quick else 30)
        res[name]["calibrated_alpha"] = cal.alpha
        res[name]["calibrated_eps"] = cal.eps_pre

    plt = _plt()
    from .analytic import theory_at

    # ---- field figures
    say("figures: fields")
    prop = preset("propagation")
    a_best = res["propagation"]["best_alpha"]
    r_off = simulate(prop)
    r_vis = simulate(prop.replace(viscosity="monaghan", alpha=a_best, beta=0.5))
    fig, ax = plt.subplots(1, 3, figsize=(15, 4))
    xs = np.linspace(prop.domain[0][0], prop.domain[0][1], 5000)
    th = theory_at(prop, xs, float(r_off.t))
    wins = [None, (26 / shrink, 38 / shrink), (48 / shrink, 58 / shrink)]  # the first peak and a valley
    for k, win in enumerate(wins):
        sel = slice(None) if win is None else (xs >= win[0]) & (xs <= win[1])
        ax[k].plot(xs[sel], th[sel], "k-", lw=1.2, label="theory")
        for r, lab, mk in ((r_off, "standard SPH", "o"), (r_vis, f"α_Π = {a_best:g}, β_Π = 0.5", "x")):
            x, p = np.asarray(r.final.x[:, 0]), np.asarray(r.final.p)
            m = slice(None, None, 20) if win is None else (x >= win[0]) & (x <= win[1])
            ax[k].plot(x[m], p[m], mk, ms=3, mfc="none", label=lab)
        if win:
            ax[k].set_xlim(*win)
        ax[k].set_xlabel("x (m)")
        ax[k].set_ylabel("p (Pa)")
        ax[k].grid(alpha=0.3)
    ax[0].set_title(f"propagation at t = {float(r_off.t):.3g} s")
    ax[0].legend(fontsize=7)
    fig.tight_layout()
    atomic_savefig(fig, os.path.join(out_dir, "fig_propagation.png"), dpi=110)
    plt.close(fig)

    inter = preset("interference")
    ri = simulate(inter)
    ts = np.asarray(ri.snapshot_times)
    fig, axs = plt.subplots(len(ts), 1, figsize=(8, 1.6 * len(ts)), sharex=True)
    xs = np.linspace(inter.domain[0][0], inter.domain[0][1], 5000)
    for k, t in enumerate(ts):
        axs[k].plot(xs, theory_at(inter, xs, float(t)), "k-", lw=1)
        x, p = np.asarray(ri.snapshots.x[k][:, 0]), np.asarray(ri.snapshots.p[k])
        axs[k].plot(x[::20], p[::20], "o", ms=2, mfc="none", color="C3")
        axs[k].set_ylabel(f"t={t:.3g}s")
        axs[k].grid(alpha=0.3)
    axs[-1].set_xlabel("x (m)")
    axs[0].set_title("interference snapshots: theory (line), SPH (every 20th particle)")
    fig.tight_layout()
    atomic_savefig(fig, os.path.join(out_dir, "fig_interference_snapshots.png"), dpi=100)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(8, 3.5))
    ax.plot(xs, theory_at(inter, xs, float(ri.t)), "k-", lw=1.2, label="theory")
    ax.plot(np.asarray(ri.final.x[::20, 0]), np.asarray(ri.final.p[::20]), "o", ms=3, mfc="none", label="SPH")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("p (Pa)")
    ax.set_title(f"interference at t = {float(ri.t):.3g} s")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    atomic_savefig(fig, os.path.join(out_dir, "fig_interference.png"), dpi=110)
    plt.close(fig)

    # ---- one factor at a time on interference
    base = preset("interference", snapshots=())
    factors = {"kernel": ("kernel", ["gaussian", "cubic", "quintic"]), "dx": ("dx", [0.04, 0.06, 0.08]),
               "courant": ("courant", [0.02, 0.04, 0.06, 0.08])}
    res["factors"] = {}
    for fname, (field, values) in factors.items():
        say(f"one factor at a time: {fname}")
        curves = {}
        for v in values:
            sc = base.replace(**{field: v})
            ra = sweep(sc, alpha=alphas, beta=[0.5])
            rb = sweep(sc, alpha=[0.0], beta=betas)
            curves[str(v)] = dict(alpha=[r["alpha"] for r in ra], eps_alpha=[r["eps_pre"] for r in ra],
                                  rms_alpha=[r["rms"] for r in ra], beta=[r["beta"] for r in rb],
                                  eps_beta=[r["eps_pre"] for r in rb], rms_beta=[r["rms"] for r in rb])
        res["factors"][fname] = curves
        fig, ax = plt.subplots(1, 2, figsize=(11, 3.8))
        for v, c in curves.items():
            ax[0].plot(c["alpha"], c["eps_alpha"], "o-", ms=3, label=f"{fname} = {v}")
            ax[1].plot(c["beta"], c["eps_beta"], "o-", ms=3, label=f"{fname} = {v}")
        ax[0].set_xlabel("α_Π (β_Π = 0.5)")
        ax[1].set_xlabel("β_Π (α_Π = 0)")
        for a_ in ax:
            a_.set_ylabel("ε_pre")
            a_.grid(alpha=0.3)
            a_.legend(fontsize=7)
        ax[0].set_title(f"interference: ε_pre against α_Π, by {fname}")
        ax[1].set_title(f"against β_Π, by {fname}")
        fig.tight_layout()
        atomic_savefig(fig, os.path.join(out_dir, f"fig_eps_{fname}.png"), dpi=110)
        plt.close(fig)

    # ---- report
    say("report")
    atomic_write_text(os.path.join(out_dir, "report.md"), _report(res, alphas, betas))
    atomic_write_text(os.path.join(out_dir, "study.json"), json.dumps(res, indent=1))
    return res


def _report(res, alphas, betas) -> str:
    L = ["# The study, rerun" + (" (quick: end times / 10, 5 alphas and 3 betas, 6 calibration iterations)" if res["quick"] else ""), ""]
    L.append("## Which α_Π minimises each scene (β_Π = 0.5)")
    for name in ("propagation", "interference"):
        r = res[name]
        gain = 100 * (1 - r["best_eps"] / r["eps_off"])
        L.append(f"- {name}: α_Π = {r['best_alpha']:.2f} on the grid {alphas[0]:g}..{alphas[-1]:g} gives ε_pre "
                 f"{r['best_eps']:.5e}, {gain:.2f}% below standard SPH ({r['eps_off']:.5e}); gradient calibration "
                 f"finds α_Π = {r['calibrated_alpha']:.4f} (ε_pre {r['calibrated_eps']:.5e}).")
        L.append(f"  α_Π = β_Π = 0 with Monaghan on gives {r['eps_zero']:.6e}, standard SPH {r['eps_off']:.6e}: "
                 f"{'the same' if abs(r['eps_zero'] - r['eps_off']) <= 1e-12 * r['eps_off'] else 'DIFFERENT'}.")
    L.append("")
    L.append("## One factor at a time (interference)")
    for fname, curves in res["factors"].items():
        best_v, best = min(((v, min(c["rms_alpha"])) for v, c in curves.items()), key=lambda t: t[1])
        L.append(f"- {fname}: least RMS error {best:.4g} Pa at {fname} = {best_v} (over α_Π at β_Π = 0.5). By value:")
        for v, c in curves.items():
            k = int(np.argmin(c["eps_alpha"]))
            L.append(f"  - {fname} = {v}: best α_Π {c['alpha'][k]:.2f}, ε_pre {c['eps_alpha'][k]:.5e}, RMS "
                     f"{c['rms_alpha'][k]:.4g} Pa")
    L.append("")
    L.append("## Does β_Π matter?")
    spreads = []
    for fname, curves in res["factors"].items():
        for v, c in curves.items():
            e = np.array(c["eps_beta"])
            spreads.append((fname, v, (e.max() - e.min()) / e.min()))
    worst = max(spreads, key=lambda t: t[2])
    L.append(f"- Across β_Π = {betas[0]:g}..{betas[-1]:g} at α_Π = 0, ε_pre changes by at most "
             f"{100 * worst[2]:.4f}% (at {worst[0]} = {worst[1]}): β_Π barely matters in these linear scenes, "
             "because μ_ij² is second order in the tiny velocity differences.")
    L.append("")
    L.append("ε_pre carries a 1/√n: across Δx compare the RMS error (docs/physics.md §6).")
    return "\n".join(L) + "\n"
