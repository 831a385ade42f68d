"""Write (or check) the reference numbers every redesign must keep: eps_pre,
the RMS error and a field checksum of each preset in each variant, and the
forward- and reverse-mode gradients of eps_pre, to 1e-10 relative.

    python scripts/reference_numbers.py --write tests/data/reference_short.json
    python scripts/reference_numbers.py --check tests/data/reference_short.json
    python scripts/reference_numbers.py --full --check tests/data/reference_full.json

The default scenes are the presets at a tenth of their end time (the
default test suite checks them: tests/test_reference.py); ``--full`` runs the
presets as users run them (a slow test).
"""
from __future__ import annotations

import argparse
import json
import sys

import jax

jax.config.update("jax_enable_x64", True)
import numpy as np  # noqa: E402

import jaxsph as js  # noqa: E402


def _value_and_grad():
    f = getattr(js, "value_and_grad", None)
    if f is None or not callable(f):  # before the redesign it lived in the calibrate module
        from jaxsph.calibration import value_and_grad as f
    return f


def cases(full: bool):
    """(name, scene) for every variant whose numbers are kept."""
    out = []
    for preset in ("propagation", "interference", "pulse"):
        base = js.PRESETS[preset]()
        if not full:
            base = base.replace(end_time=base.end_time / 10,
                                snapshots=tuple(t / 10 for t in base.snapshots))
        for moving in (False, True):
            for vis in ("off", "monaghan"):
                for integ in ("liu", "symplectic"):
                    sc = base.replace(moving=moving, integrator=integ, viscosity=vis,
                                      alpha=0.02 if vis == "monaghan" else 0.0,
                                      beta=0.5 if vis == "monaghan" else 0.0)
                    out.append((f"{preset}/{'moving' if moving else 'fixed'}/{vis}/{integ}", sc))
        if not full:
            out.append((f"{preset}/fixed/monaghan/liu/float32",
                        base.replace(moving=False, viscosity="monaghan", alpha=0.02, beta=0.5, dtype="float32")))
            out.append((f"{preset}/moving/monaghan/liu/general",
                        base.replace(viscosity="monaghan", alpha=0.02, beta=0.5, pair_path="general")))
    return out


def gradient_cases(full: bool):
    base = js.propagation()
    if not full:
        base = base.replace(end_time=0.025)
    modes = ("forward",) if full else ("forward", "reverse")
    return [(f"propagation/{'moving' if mv else 'fixed'}/{mode}", base.replace(moving=mv), mode)
            for mv in (False, True) for mode in modes]


def measure(full: bool, progress=None) -> dict:
    vg = _value_and_grad()
    out = {}
    for name, sc in cases(full):
        r = js.simulate(sc, check=False)
        e = js.metrics.evaluate(sc, r)
        p = np.asarray(r.final.p, np.float64)
        out[name] = dict(eps_pre=float(e["eps_pre"]), rms=float(e["rms"]),
                         p_sum_sq=float(np.sum(p * p)), p_sum=float(np.sum(p * np.arange(len(p)))))
        if r.snapshots is not None:
            out[name]["snap_sum_sq"] = float(np.sum(np.asarray(r.snapshots.p, np.float64) ** 2))
        if progress:
            progress(name)
    for name, sc, mode in gradient_cases(full):
        v, g = vg(sc, 0.02, 0.5, mode=mode)
        out["grad:" + name] = dict(eps_pre=float(v), d_alpha=float(g[0]), d_beta=float(g[1]))
        if progress:
            progress("grad:" + name)
    return out


def compare(now: dict, ref: dict, rtol: float = 1e-10) -> list[str]:
    """The entries that differ by more than ``rtol`` relative (float32 cases by
    more than 1e-5: their last digits depend on XLA's operation order)."""
    bad = []
    for name, vals in ref.items():
        if name not in now:
            bad.append(f"{name}: missing")
            continue
        tol = 1e-5 if "float32" in name else rtol
        for k, v in vals.items():
            w = now[name][k]
            if not abs(w - v) <= tol * max(abs(v), 1e-300):
                bad.append(f"{name}.{k}: {w!r} against {v!r} (relative {abs(w - v) / max(abs(v), 1e-300):.2e})")
    return bad


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--full", action="store_true", help="the presets at their full end time")
    g = ap.add_mutually_exclusive_group(required=True)
    g.add_argument("--write", metavar="FILE.json")
    g.add_argument("--check", metavar="FILE.json")
    ap.add_argument("--quiet", action="store_true")
    a = ap.parse_args(argv)
    prog = None if a.quiet else (lambda n: print("  " + n, file=sys.stderr, flush=True))
    now = measure(a.full, prog)
    if a.write:
        with open(a.write, "w") as f:
            json.dump(now, f, indent=1, sort_keys=True)
        print(f"{len(now)} entries written to {a.write}")
        return 0
    with open(a.check) as f:
        ref = json.load(f)
    bad = compare(now, ref)
    print(f"{len(ref) - len(bad)} of {len(ref)} entries equal to 1e-10 relative" + ("" if not bad else ":"))
    for b in bad:
        print("  " + b)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
