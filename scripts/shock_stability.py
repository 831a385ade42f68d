"""The largest stable Courant number of each shock scene and integrator, by bisection.

    python scripts/shock_stability.py [--quick] [--out shock_stability] [--quiet]

Each scene as its preset declares it (α_Π 1, β_Π 2; Noh and the strong tube also with the
switch), Δt = C h_min / v_max with v_max the largest sound speed plus the largest velocity
difference of the exact solution (docs/physics.md §9).  A run is stable when it ends without a
SimulationError (crossing, window, non-finite, negative density or energy) and its L1(ρ) is
within 1.5x of the run at C = 0.1 (a run that survives but is wrong is not stable).  Bisection on
C in [0.1, 2] to 0.01 (--quick: Sod's reading only, kdk, 80 | 10 particles, to 0.1).  Writes OUT/shock_stability.md and .json (atomically).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

from jaxsph import SimulationError, gas  # noqa: E402
from jaxsph.gas.calibrate import scene_errors  # noqa: E402
from jaxsph.io import atomic_write_text  # noqa: E402

CASES = [("sod", dict()), ("sod", dict(density="summation")), ("noh", dict()), ("noh", dict(switch=gas.Switch())),
         ("strong_tube", dict()), ("strong_tube", dict(switch=gas.Switch()))]


def _ok(scene, ref):
    try:
        e = scene_errors(scene)
    except SimulationError as err:
        return False, str(err).split(": ", 1)[1]
    return e["l1_rho"] <= 1.5 * ref, f"L1(rho) {e['l1_rho']:.3e}"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="shock_stability")
    ap.add_argument("--quiet", action="store_true")
    ap.add_argument("--quick", action="store_true")
    a = ap.parse_args(argv)
    rows = []
    tol = 0.1 if a.quick else 0.01
    for name, ch in (CASES[:1] if a.quick else CASES):
        for integ in (("kdk",) if a.quick else ("kdk", "liu")):
            sc = gas.GAS_PRESETS[name](integrator=integ, **ch)
            if a.quick:
                sc = sc.replace(n_left=80, n_right=10)
            ref = scene_errors(sc.replace(courant=0.1))["l1_rho"]
            lo, hi, why = 0.1, 2.0, ""
            good, why_hi = _ok(sc.replace(courant=hi), ref)
            if good:
                lo = hi
            while hi - lo > tol and not good:
                mid = round(0.5 * (lo + hi), 4)
                ok, w = _ok(sc.replace(courant=mid), ref)
                if ok:
                    lo = mid
                else:
                    hi, why = mid, w
            desc = ", ".join(f"{k} {v if not isinstance(v, gas.Switch) else 'on'}" for k, v in ch.items()) or "preset"
            row = dict(scene=name, setting=desc, integrator=integ, c_max=lo, fails_at=hi if lo < 2.0 else None,
                       failure=why, l1_rho_c01=ref)
            rows.append(row)
            if not a.quiet:
                print(row, file=sys.stderr, flush=True)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "shock_stability.json", json.dumps(rows, indent=1))
    md = ["| scene | setting | integrator | largest stable C | what fails above it |", "|---|---|---|---|---|"]
    for r in rows:
        md.append(f"| {r['scene']} | {r['setting']} | {r['integrator']} | {r['c_max']:.2f} | "
                  f"{r['failure'] or '(stable to C = 2)'} |")
    atomic_write_text(out / "shock_stability.md", "\n".join(md) + "\n")
    print("\n".join(md))


if __name__ == "__main__":
    main()
