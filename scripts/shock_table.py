"""Sod at PySPH's example settings: jaxsph's standard and calibrated viscosity beside PySPH's schemes.

    python scripts/shock_table.py [--quick] [--iterations N] [--out shock_table] [--quiet]

The settings: x in [-0.5, 0.5], 640 equal-mass particles left of 0 and 80 right, gamma 1.4,
t = 0.15.  Rows: PySPH 1.0b2's four schemes (quoted: measured by the issue's author on this
machine, not rerun here: PySPH is not installed), jaxsph's alpha 1, beta 2 in the forms it offers,
then (alpha, beta) calibrated against the exact solution (summation density, adaptive h, h/dx 1.0
and 1.2; the objective L1(rho) + w TV_excess(u), w = jaxsph.gas.calibrate.TV_WEIGHT) and the same
coefficients where they were not fitted: 2x and 4x the particles, and t = 0.2.  --quick calibrates
at 160 | 20 particles (the held-out rows then at 320 | 40 and 640 | 80).
Writes OUT/shock_table.md, .csv and .json (atomically); progress on stderr unless --quiet.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

from jaxsph import gas  # noqa: E402
from jaxsph.gas.calibrate import TV_WEIGHT, calibrate_gas, scene_errors  # noqa: E402
from jaxsph.io import atomic_write_csv, atomic_write_text  # noqa: E402

PYSPH = [("PySPH mpm (grad-h, switch)", 2.63e-3), ("PySPH adke (its default)", 3.71e-3), ("PySPH gsph", 4.71e-3),
         ("PySPH crk", 7.86e-3)]
COLUMNS = ("row", "n_left", "n_right", "t_end", "density", "eta", "alpha", "beta", "l1_rho", "mean_rho", "l1_u", "l1_p",
           "tv_excess_u", "command")


def _row(name, sc, command, errors=None):
    e = scene_errors(sc) if errors is None else errors
    return dict(row=name, n_left=sc.n_left, n_right=sc.n_right, t_end=sc.t_end, density=sc.density, eta=sc.eta,
                alpha=sc.alpha, beta=sc.beta, l1_rho=e["l1_rho"], mean_rho=e["mean_rho"], l1_u=e["l1_u"],
                l1_p=e["l1_p"], tv_excess_u=e["tv_excess_u"], command=command)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="shock_table")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--iterations", type=int, default=25)
    ap.add_argument("--quiet", action="store_true")
    a = ap.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()

    def say(msg):
        if not a.quiet:
            print(f"[{time.perf_counter() - t0:6.0f} s] {msg}", file=sys.stderr, flush=True)

    nl = 160 if a.quick else 640
    base = gas.sod(n_left=nl, n_right=nl // 8, t_end=0.15)
    cmd = f"jaxsph run sod --particles {nl} --t-end 0.15"
    rows = [dict(row=name, l1_rho=v, command="quoted from issue 38 (PySPH 1.0b2, 640 | 80, t 0.15)")
            for name, v in PYSPH]
    forms = [("alpha 1, beta 2: continuity, eta 1.2 (the reading)", dict(), ""),
             ("alpha 1, beta 2: summation, eta 1.2", dict(density="summation"), " --density summation"),
             ("alpha 1, beta 2: summation, eta 1.0", dict(density="summation", eta=1.0),
              " --density summation --eta 1.0"),
             ("switch (0.1, 1, 0.1), beta 2: summation, eta 1.0", dict(density="summation", eta=1.0,
                                                                      switch=gas.Switch()),
              " --density summation --eta 1.0 --switch")]
    for name, ch, flags in forms:
        say(name)
        rows.append(_row("jaxsph " + name, base.replace(**ch), cmd + flags))
    for eta in (1.0, 1.2):
        sc = base.replace(density="summation", eta=eta)
        flags = f" --density summation --eta {eta:g}"
        say(f"calibrating (alpha, beta) at eta {eta:g}, {sc.n} particles")
        cal = calibrate_gas(sc, ("alpha", "beta"), iterations=a.iterations, mode="forward",
                            callback=lambda r: say(f"  iteration {r['iteration']}: alpha {r['alpha']:.4f}, "
                                                   f"beta {r['beta']:.4f}, J {r['objective']:.5e}"))
        al, be = cal.values["alpha"], cal.values["beta"]
        ccmd = (f"jaxsph calibrate sod --particles {nl} --t-end 0.15{flags} --free alpha,beta "
                f"--iterations {a.iterations}")
        rows.append(dict(_row(f"jaxsph calibrated (alpha, beta), eta {eta:g}", cal.scene, ccmd, cal.errors),
                         sensitivity_alpha=cal.sensitivity["alpha"], sensitivity_beta=cal.sensitivity["beta"],
                         converged=cal.converged, stop=cal.stop))
        for k, t in ((2, 0.15), (4, 0.15), (1, 0.2)):
            for name, (aa, bb) in (("calibrated", (al, be)), ("alpha 1, beta 2", (1.0, 2.0))):
                held = sc.replace(n_left=nl * k, n_right=nl * k // 8, t_end=t, alpha=aa, beta=bb)
                say(f"  held out: {name} at {held.n} particles, t {t:g}")
                rows.append(_row(f"  {name} (eta {eta:g}) at {held.n_left}/{held.n_right}, t {t:g}", held,
                                 f"jaxsph run sod --particles {held.n_left} --t-end {t:g}{flags} "
                                 f"--alpha {aa:.4g} --beta {bb:.4g}"))
    atomic_write_csv(out / "shock_table.csv", rows, COLUMNS)
    atomic_write_text(out / "shock_table.json", json.dumps(dict(weight=TV_WEIGHT, rows=rows), indent=1))
    md = ["| run | particles | t | α_Π | β_Π | ∫\\|ρ−ρ_exact\\|dx | mean \\|ρ−ρ_exact\\| | TV excess of u |",
          "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if "n_left" not in r:
            md.append(f"| {r['row']} | 640 \\| 80 | 0.15 | | | {r['l1_rho']:.2e} | | |")
            continue
        md.append(f"| {r['row']} | {r['n_left']} \\| {r['n_right']} | {r['t_end']:g} | {r['alpha']:.3g} | "
                  f"{r['beta']:.3g} | {r['l1_rho']:.3e} | {r['mean_rho']:.3e} | {r['tv_excess_u']:.4f} |")
    atomic_write_text(out / "shock_table.md", "\n".join(md) + "\n")
    print("\n".join(md))
    for r in rows:
        if "sensitivity_beta" in r:
            print(f"{r['row']}: sensitivity alpha {r['sensitivity_alpha']:+.4f}, beta {r['sensitivity_beta']:+.4f}; "
                  f"{r['stop']}")


if __name__ == "__main__":
    main()
