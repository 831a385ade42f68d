"""The loud-sound scenes' largest stable Courant number, by bisection (docs/stability.md).

    python scripts/steepening_stability.py [--quick] [--out steepening_stability] [--quiet]

The steepening sine as docs/steepening.md uses it (air, 10 m/s, 400 particles a wavelength, the
consistent form, the cubic at h = Δx), ``Δt = C h/(c0 + 2 u0)``: at σ 0.5 without viscosity (its
error RMS(u − u_exact)/u0), at σ 3 and σ 10 with α_Π 0.276 (L1(u)/u0); and the driven scene at
500 Pa and 5 kPa (Δx 0.04 m, the error half a wavelength behind the front, where the strip's edge
would ring).  A run is stable when it ends without a SimulationError and its error is within 1.5x
of the run at C = 0.05 (a run that survives but is wrong is not stable).  Bisection on C in [0.05,
2] to 0.01; then the first of C = 0.5, 0.75, 1, 1.5, 2 at which the run goes bad (a SimulationError:
which step, what).  --quick: σ 0.5 at 100 particles, to 0.1.  Writes OUT/steepening_stability.md
and .json (atomically).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

from jaxsph import SimulationError  # noqa: E402
from jaxsph.gas.driven import driven, driven_errors, simulate_driven  # noqa: E402
from jaxsph.gas.steepening import simulate_wave, steepening, wave_errors  # noqa: E402
from jaxsph.io import atomic_write_text  # noqa: E402

#: (label, scene, metric): the steepening sine's and the driven scene's cases
CASES = (("steepening, sigma 0.5, alpha 0", steepening(sigma_end=0.5), "rms_u"),
         ("steepening, sigma 3, alpha 0.276", steepening(sigma_end=3.0, alpha=0.276), "l1_u"),
         ("steepening, sigma 10, alpha 0.276", steepening(sigma_end=10.0, alpha=0.276), "l1_u"),
         ("driven, 500 Pa", driven(amplitude=500.0), "rms_u_behind"),
         ("driven, 5 kPa", driven(), "rms_u_behind"))
BLOW_UP = (0.5, 0.75, 1.0, 1.5, 2.0)


def _err(scene, metric):
    try:
        if scene.name == "driven":
            return driven_errors(scene, simulate_driven(scene))[metric], ""
        return wave_errors(scene, simulate_wave(scene))[metric], ""
    except SimulationError as e:
        return None, str(e).split(": ", 1)[1]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="steepening_stability")
    ap.add_argument("--quiet", action="store_true")
    ap.add_argument("--quick", action="store_true")
    a = ap.parse_args(argv)
    tol = 0.1 if a.quick else 0.01
    rows = []
    cases = ((CASES[0][0] + ", 100 particles", CASES[0][1].replace(particles=100), CASES[0][2]),) if a.quick else CASES
    for label, sc, metric in cases:
        ref, _ = _err(sc.replace(courant=0.05), metric)
        lo, hi = 0.05, 2.0
        e_hi, why_hi = _err(sc.replace(courant=hi), metric)
        good = e_hi is not None and e_hi <= 1.5 * ref
        if good:
            lo = hi
        while hi - lo > tol and not good:
            mid = round(0.5 * (lo + hi), 4)
            e, w = _err(sc.replace(courant=mid), metric)
            if e is not None and e <= 1.5 * ref:
                lo = mid
            else:
                hi, why_hi = mid, (w or f"survives, {metric} {e:.3e}")
        bad_at, bad_why = None, ""
        for c in BLOW_UP if not a.quick else BLOW_UP[-1:]:
            e, w = _err(sc.replace(courant=c), metric)
            if e is None:
                bad_at, bad_why = c, w
                break
        rows.append(dict(case=label, metric=metric, error_c005=ref, c_max=lo, above=why_hi, bad_at=bad_at,
                         bad_why=bad_why))
        if not a.quiet:
            print(f"{label}: C_max {lo:g} ({why_hi}); goes bad at {bad_at} ({bad_why})", file=sys.stderr, flush=True)
    md = ["| case | error at C 0.05 | largest stable C | just above it | first C of 0.5, 0.75, 1, 1.5, 2 that goes bad |",
          "|---|---|---|---|---|"]
    md += [f"| {r['case']} | {r['metric']} {r['error_c005']:.3e} | {r['c_max']:g} | {r['above']} | "
           + (f"{r['bad_at']:g}: {r['bad_why']}" if r["bad_at"] else "none (survives to 2)") + " |" for r in rows]
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "steepening_stability.json", json.dumps(rows, indent=1))
    atomic_write_text(out / "steepening_stability.md", "\n".join(md) + "\n")
    print("\n".join(md))


if __name__ == "__main__":
    main()
