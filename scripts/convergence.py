"""Convergence of the pulse scene: RMS error against dx at fixed h/dx (fitted
order), the phase-speed error of each kernel, and the self-convergence order
in time of each integrator.

    python scripts/convergence.py [--out convergence] [--quiet]

Writes OUT/convergence.md and OUT/convergence.json (atomically).
"""
from __future__ import annotations

import argparse
import sys

import jax

jax.config.update("jax_enable_x64", True)
import numpy as np  # noqa: E402

import jaxsph as js  # noqa: E402
from timing import write_report  # noqa: E402
from jaxsph.metrics import evaluate, fitted_order, phase_speed_error  # noqa: E402
from jaxsph.scene import convergence_pulse as pulse  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="convergence")
    ap.add_argument("--quiet", action="store_true")
    a = ap.parse_args(argv)
    dxs = [0.04, 0.02, 0.01]
    cases = [("quintic", 3.25), ("cubic", 3.0), ("cubic", 3.25), ("gaussian", 3.0)]
    rows = []
    for kern, ratio in cases:
        rms, cerr = [], []
        for dx in dxs:
            sc = pulse(kernel=kern, dx=dx, h=ratio * dx)
            r = js.simulate(sc)
            rms.append(evaluate(sc, r)["rms"])
            cerr.append(phase_speed_error(sc, r))
        order = fitted_order(dxs, rms)
        rows.append(dict(kernel=kern, h_over_dx=ratio, dx=dxs, rms=rms, phase_speed_error=cerr, order=order))
        if not a.quiet:
            print(f"{kern} h/dx={ratio}: order {order:.2f}", file=sys.stderr, flush=True)
    time_rows = []
    for integ in ("liu", "symplectic"):
        ps = [np.asarray(js.simulate(pulse(pulse=js.Pulse(10.0, 3.0, 50.0, 1), integrator=integ, courant=c)).final.p)
              for c in (0.4, 0.2, 0.1)]
        e1, e2 = (np.sqrt(np.mean((ps[i] - ps[i + 1]) ** 2)) for i in (0, 1))
        time_rows.append(dict(integrator=integ, order=float(np.log2(e1 / e2))))
    lines = ["Right-going 0.5 Pa pulse (half-width 3 m) on a periodic 20 m domain, 0.02 s, fixed particles, C = 0.1.", "",
             "| kernel | h/dx | RMS (Pa) at dx = " + ", ".join(f"{d:g}" for d in dxs) +
             " m | fitted order | phase-speed error (c-c0)/c0 at dx = " + ", ".join(f"{d:g}" for d in dxs) + " |",
             "|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['kernel']} | {r['h_over_dx']} | " + ", ".join(f"{v:.3g}" for v in r["rms"]) +
                     f" | {r['order']:.2f} | " + ", ".join(f"{v:.2e}" for v in r["phase_speed_error"]) + " |")
    lines += ["", "| integrator | self-convergence order in time (C = 0.4, 0.2, 0.1) |", "|---|---|"]
    lines += [f"| {r['integrator']} | {r['order']:.2f} |" for r in time_rows]
    print(write_report(a.out, "convergence", lines, dict(space=rows, time=time_rows)))


if __name__ == "__main__":
    main()
