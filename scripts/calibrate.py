"""Calibrate α_Π (β_Π fixed at 0.5) and both (α_Π, β_Π) on both presets against
brute-force scans, from several starting points, and cross-check each preset's
α_Π on the other.

    python scripts/calibrate.py [--fixed] [--iterations 30] [--alpha-step 0.0025] [--n-betas 9] [--quick]
                                [--out calibration] [--quiet]

Writes OUT/calibration.md, OUT/calibration.json and OUT/<preset>.png (atomically).
"""
from __future__ import annotations

import argparse
import sys
import time

import jax

jax.config.update("jax_enable_x64", True)
import numpy as np  # noqa: E402

import jaxsph as js  # noqa: E402
from timing import write_report  # noqa: E402
from jaxsph.calibration import calibrate, calibrate_starts, landscape  # noqa: E402
from jaxsph.plotting import plot_calibration  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--fixed", action="store_true", help="fixed particles (the presets are moving)")
    ap.add_argument("--iterations", type=int, default=30)
    ap.add_argument("--quick", action="store_true", help="end time / 5")
    ap.add_argument("--out", default="calibration")
    ap.add_argument("--alpha-step", type=float, default=0.0025, help="brute-force scan step in alpha over [0, 0.1]")
    ap.add_argument("--n-betas", type=int, default=9, help="brute-force scan points in beta over [0, 2]")
    ap.add_argument("--quiet", action="store_true")
    a = ap.parse_args(argv)
    t0 = time.perf_counter()

    def say(msg):
        if not a.quiet:
            print(f"[{time.perf_counter() - t0:6.0f} s] {msg}", file=sys.stderr, flush=True)

    scenes = {}
    for name in ("propagation", "interference"):
        sc = js.PRESETS[name](alpha=0.0, beta=0.5, moving=not a.fixed, snapshots=())
        if a.quick:
            sc = sc.replace(end_time=sc.end_time / 5)
        scenes[name] = sc
    alphas = np.round(np.arange(0.0, 0.1 + 1e-9, a.alpha_step), 6)
    betas = np.linspace(0.0, 2.0, a.n_betas)
    if not np.any(betas == 0.5):
        raise SystemExit(f"--n-betas: got {a.n_betas}; the scan over [0, 2] must contain beta = 0.5 (use 5, 9, 17, ...)")
    out = {}
    for name, sc in scenes.items():
        say(f"{name}: 2D brute-force scan, {len(alphas)} x {len(betas)} runs")
        E = landscape(sc, alphas, betas)
        ib = int(np.where(betas == 0.5)[0][0])
        a_brute = float(alphas[int(np.argmin(E[:, ib]))])
        i2, j2 = np.unravel_index(np.argmin(E), E.shape)
        e_off = float(js.metrics.evaluate(sc.replace(viscosity="off"), js.simulate(sc.replace(viscosity="off")))["eps_pre"])
        say(f"{name}: calibrating alpha (beta = 0.5) from 0")
        c1 = calibrate(sc, free=("alpha",), start=(0.0, 0.5), iterations=a.iterations)
        starts = [(0.0, 0.5), (0.1, 0.0), (0.05, 2.0)]
        say(f"{name}: calibrating alpha and beta from {starts}, the starts as lanes of one program")
        c2s = calibrate_starts(sc, starts, iterations=a.iterations)
        best2 = min(c2s, key=lambda c: c.eps_pre)
        flat = float(np.max((E.max(axis=1) - E.min(axis=1)) / E.min(axis=1)))
        out[name] = dict(
            eps_off=e_off, eps_alpha0_beta05=float(E[0, ib]), alpha_brute=a_brute, eps_brute_1d=float(E[:, ib].min()),
            alpha_cal=c1.alpha, eps_cal=c1.eps_pre, brute_2d=dict(alpha=float(alphas[i2]), beta=float(betas[j2]),
                                                                  eps=float(E.min())),
            cal_2d=[dict(start=s, alpha=c.alpha, beta=c.beta, eps=c.eps_pre) for s, c in zip(starts, c2s)],
            beta_flatness=flat, alpha_spread_2d=float(np.ptp([c.alpha for c in c2s])),
            beta_sensitivity=[next(i.sensitivity for i in c.identifiability if i.name == "beta") for c in c2s],
            beta_held=all(next(i.held for i in c.identifiability if i.name == "beta") for c in c2s),
        )
        plot_calibration(best2.history, f"{a.out}/{name}.png", (alphas, betas, E), title=f"{name}: both free",
                         identifiability=best2.identifiability)
    # cross-check: each preset's calibrated alpha on the other
    for name, other in (("propagation", "interference"), ("interference", "propagation")):
        sc = scenes[other].replace(viscosity="monaghan", alpha=out[name]["alpha_cal"], beta=0.5)
        out[name]["on_other"] = dict(scene=other, eps=float(js.metrics.evaluate(sc, js.simulate(sc))["eps_pre"]),
                                     eps_own_best=out[other]["eps_cal"])
    lines = [f"{'Fixed' if a.fixed else 'Moving'} particles{', end time / 5' if a.quick else ''}; "
             f"{a.iterations} Adam iterations, forward-mode gradients.", "",
             f"| preset | ε_pre viscosity off | brute-force α_Π (β_Π = 0.5, step {a.alpha_step:g}) | calibrated α_Π | ε_pre at it | "
             "2D brute-force min (α_Π, β_Π, ε_pre) | both free, 3 starts (α_Π, β_Π, ε_pre) | β_Π sensitivity, held | "
             "ε_pre spread along β_Π ∈ [0, 2] |",
             "|---|---|---|---|---|---|---|---|---|"]
    for name, r in out.items():
        b = r["brute_2d"]
        cs = "; ".join(f"({c['alpha']:.4f}, {c['beta']:.2f}, {c['eps']:.6e})" for c in r["cal_2d"])
        lines.append(f"| {name} | {r['eps_off']:.6e} | {r['alpha_brute']:.4f} | {r['alpha_cal']:.4f} | {r['eps_cal']:.6e} | "
                     f"({b['alpha']:.4f}, {b['beta']:.2f}, {b['eps']:.6e}) | {cs} | "
                     f"{'-'.join(f'{100 * v:.3g}' for v in (min(r['beta_sensitivity']), max(r['beta_sensitivity'])))}%, "
                     f"{'held' if r['beta_held'] else 'free'} | {100 * r['beta_flatness']:.4f}% |")
    lines += ["", "Each preset's calibrated α_Π (β_Π = 0.5) on the other preset:", ""]
    for name, r in out.items():
        o = r["on_other"]
        lines.append(f"- {name}'s α_Π = {r['alpha_cal']:.4f} on {o['scene']}: ε_pre {o['eps']:.6e} "
                     f"(its own calibrated: {o['eps_own_best']:.6e}, {100 * (o['eps'] / o['eps_own_best'] - 1):.2f}% higher)")
    print(write_report(a.out, "calibration", lines, out))


if __name__ == "__main__":
    main()
