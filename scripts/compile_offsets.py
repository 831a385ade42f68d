"""Compile time and run time against the number of lattice offsets in the
kernel's support: the offsets as a loop in the program (``Tuning(unrolled_offsets=False)``)
against the offsets unrolled in Python (``unrolled_offsets=True``).

    python scripts/compile_offsets.py [--quick] [--small] [--repeats 3] [--out compile_offsets]

Each row is one scene (float64, viscous, fixed or moving particles), the two
forms compiled and run in this process, interleaved: compile is lowering plus
XLA's compile (``Timing.compile_s``), run the median of ``--repeats`` calls of
the compiled program per step.  Unrolled forms whose offsets exceed
``--max-unrolled`` are not compiled (minutes each); ``--small`` runs the 2D
and 3D cases at twice the spacing (the same offsets, a quarter and an eighth
of the particles: what the tests run).  Writes
OUT/compile_offsets.md and .json; exits 1 if a loop's compile exceeds 10 s or
its numbers differ from the unrolled form's by more than 1e-12 of the amplitude.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import warnings

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)
import numpy as np  # noqa: E402

import jaxsph as js  # noqa: E402
from jaxsph.solver.tuning import default_tuning  # noqa: E402

COMPILE_GOAL_S = 10.0


def cases(quick: bool, small: bool = False):
    """(label, preset, overrides): 1D, 2D, 3D at growing h/dx (``small``: 2D
    and 3D at twice the spacing)."""
    grow = 2.0 if small else 1.0
    ratios = {1: (1.5, 3.25, 8.0) if quick else (1.5, 3.25, 8.0, 20.0),
              2: (1.5, 3.25) if quick else (1.5, 2.5, 3.25, 6.0),
              3: (1.5, 2.5) if quick else (1.5, 2.0, 2.5, 3.25)}
    for moving in (False, True):
        for q in ratios[1]:
            dx = 0.02
            yield "1D propagation", "propagation", dict(dx=dx, h=q * dx, end_time=0.002, moving=moving,
                                                        alpha=0.1, beta=0.5)
        for q in ratios[2]:
            dx = 0.05 * grow
            yield "2D pulse2d", "pulse2d", dict(dx=dx, h=q * dx, end_time=0.0002, moving=moving, alpha=0.1, beta=0.5)
        for q in ratios[3]:
            dx = 0.1 * grow
            yield "3D pulse3d", "pulse3d", dict(dx=dx, h=q * dx, end_time=0.0001, moving=moving, alpha=0.1, beta=0.5)


def measure(sc, tuning, repeats):
    res, t = js.simulate_timed(sc, tuning=tuning, repeats=repeats, check=False)
    steps = sc.n_steps
    return np.asarray(res.final.p), t.compile_s, t.run_s / steps


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--small", action="store_true", help="2D/3D at twice the spacing (the tests' size)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--max-unrolled", type=int, default=260, help="largest offset count compiled unrolled")
    ap.add_argument("--out", default="compile_offsets")
    ap.add_argument("--quiet", action="store_true")
    a = ap.parse_args(argv)
    os.makedirs(a.out, exist_ok=True)
    warnings.simplefilter("ignore")
    rows, bad = [], []
    for label, name, kw in cases(a.quick, a.small):
        sc = js.PRESETS[name](**kw)
        model = js.make_model(sc)
        n_off = len(model.pairs.offsets)
        base = default_tuning(sc)
        p_loop, c_loop, r_loop = measure(sc, base.replace(unrolled_offsets=False), a.repeats)
        row = dict(case=label, moving=sc.moving, h_dx=round(sc.h / sc.dx, 3), particles=model.lattice.n,
                   offsets=n_off, loop_compile_s=c_loop, loop_step_s=r_loop)
        if n_off <= a.max_unrolled:
            p_unr, c_unr, r_unr = measure(sc, base.replace(unrolled_offsets=True), a.repeats)
            diff = float(np.abs(p_loop - p_unr).max() / max(np.abs(p_unr).max(), 1e-300))
            row.update(unrolled_compile_s=c_unr, unrolled_step_s=r_unr, diff=diff)
            if diff > 1e-12:
                bad.append(f"{label} h/dx={row['h_dx']}: loop and unrolled differ by {diff:.2e}")
        if c_loop > COMPILE_GOAL_S:
            bad.append(f"{label} h/dx={row['h_dx']}: the loop compiles in {c_loop:.1f} s > {COMPILE_GOAL_S:g} s")
        rows.append(row)
        if not a.quiet:
            print(row, flush=True)

    def f(v, fmt):
        return "not compiled" if v is None else format(v, fmt)

    md = ["| case | particles | moving | h/dx | offsets | compile, loop (s) | compile, unrolled (s) | "
          "step, loop (ms) | step, unrolled (ms) | loop / unrolled step |",
          "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        u = r.get("unrolled_step_s")
        md.append(f"| {r['case']} | {r['particles']} | {'yes' if r['moving'] else 'no'} | {r['h_dx']:g} | {r['offsets']} | "
                  f"{r['loop_compile_s']:.2f} | {f(r.get('unrolled_compile_s'), '.2f')} | "
                  f"{1e3 * r['loop_step_s']:.3f} | {f(None if u is None else 1e3 * u, '.3f')} | "
                  f"{f(None if u is None else r['loop_step_s'] / u, '.2f')} |")
    from jaxsph.io import atomic_write_text

    atomic_write_text(os.path.join(a.out, "compile_offsets.md"), "\n".join(md) + "\n")
    atomic_write_text(os.path.join(a.out, "compile_offsets.json"), json.dumps(rows, indent=1))
    print("\n".join(md))
    if bad:
        print("\n".join(bad), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
