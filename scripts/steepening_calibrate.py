"""α_Π, β_Π of the steepening sine calibrated by gradient against the weak-shock solution
(docs/steepening.md, "After the shock").

    python scripts/steepening_calibrate.py [--sigma 3] [--particles 400] [--amplitude 10]
        [--iterations 20] [--start 0.2,0] [--out steepening_calibrate] [--quiet]

J = L1(u)/u0 at sigma (jaxsph.gas.wave_calibrate), from the start, Adam on the scaled
coordinates; then the calibrated coefficients held out at 2x the particles and at a later
sigma (1.5x), each beside the start's.  Writes OUT/steepening_calibrate.md and .json
(atomically).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

from jaxsph.gas.steepening import simulate_wave, steepening, wave_errors  # noqa: E402
from jaxsph.gas.wave_calibrate import calibrate_wave  # noqa: E402
from jaxsph.io import atomic_write_text  # noqa: E402


def _row(name, e):
    rel = np.array(e["harmonics"][:3]) / np.array(e["harmonics_exact"][:3]) - 1
    return (f"| {name} | {e['l1_u']:.3e} | {e['peak']:.3f} / {e['peak_exact']:.3f} | "
            + " | ".join(f"{r:+.1%}" for r in rel) + " |")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sigma", type=float, default=3.0)
    ap.add_argument("--particles", type=int, default=400)
    ap.add_argument("--amplitude", type=float, default=10.0)
    ap.add_argument("--iterations", type=int, default=20)
    ap.add_argument("--start", default="0.2,0")
    ap.add_argument("--out", default="steepening_calibrate")
    ap.add_argument("--quiet", action="store_true")
    a = ap.parse_args(argv)
    start = [float(v) for v in a.start.split(",")]
    sc = steepening(sigma_end=a.sigma, particles=a.particles, amplitude=a.amplitude, alpha=start[0], beta=start[1])

    def progress(rec):
        if not a.quiet:
            print(f"  iteration {rec['iteration']}: alpha {rec['alpha']:.4f} beta {rec['beta']:.4f} "
                  f"L1(u)/u0 {rec['l1_u']:.4e}", file=sys.stderr, flush=True)

    cal = calibrate_wave(sc, iterations=a.iterations, callback=progress)
    md = [f"steepening, u0 {a.amplitude} m/s, {a.particles} particles a wavelength, sigma {a.sigma}: "
          f"calibrated alpha {cal.values['alpha']:.4f}, beta {cal.values['beta']:.4f} "
          f"({cal.stop}); sensitivity at the start (scale x dJ/dtheta / J): "
          + ", ".join(f"{k} {v:+.3g}" for k, v in cal.sensitivity.items()), "",
          "| run | L1(u)/u0 | peak / exact | B1 | B2 | B3 |", "|---|---|---|---|---|---|",
          _row(f"start (alpha {start[0]}, beta {start[1]})", cal.errors_start), _row("calibrated", cal.errors)]
    held = {}
    for name, ch in ((f"{2 * a.particles} particles", dict(particles=2 * a.particles)),
                     (f"sigma {1.5 * a.sigma:g}", dict(sigma_end=1.5 * a.sigma))):
        for which, sc_ in (("start", sc), ("calibrated", cal.scene)):
            s2 = sc_.replace(**ch)
            held[f"{name}, {which}"] = wave_errors(s2, simulate_wave(s2))
            md.append(_row(f"{name}, {which}", held[f"{name}, {which}"]))
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    data = dict(values=cal.values, l1_u=cal.l1_u, l1_u_start=cal.l1_u_start, sensitivity=cal.sensitivity,
                converged=cal.converged, stop=cal.stop, errors=cal.errors, errors_start=cal.errors_start,
                held_out=held, history=[{k: v for k, v in r.items() if k != "opt_state"} for r in cal.history])
    atomic_write_text(out / "steepening_calibrate.json", json.dumps(data, indent=1, default=float))
    atomic_write_text(out / "steepening_calibrate.md", "\n".join(md) + "\n")
    print("\n".join(md))


if __name__ == "__main__":
    main()
