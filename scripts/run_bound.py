"""How fast the viscous forward run could be at most, whatever the Monaghan term's arithmetic.

    python scripts/run_bound.py [--repeats 5] [--out run_bound] [--quiet]

Times, interleaved in one process (propagation, 2501 particles, 16346 steps,
fixed particles, float32 and float64): the viscous run as ``jaxsph run``
compiles it; the same program with the Monaghan pair term replaced by one
multiply (``alpha * u_ij . r_ij``, the same data flow, stored the same way:
its pressure is wrong on purpose); and the inviscid run.  The middle row is a
floor for the viscous run's time in this program structure: no cheaper way of
evaluating Monaghan's term can beat one multiply.  Writes OUT/run_bound.md and
.json (atomically).
"""
from __future__ import annotations

import argparse
import statistics
import sys

import jax

jax.config.update("jax_enable_x64", True)

import jaxsph as js  # noqa: E402
from jaxsph.cost import time_interleaved  # noqa: E402
from jaxsph.effects import register, registered  # noqa: E402
from jaxsph.io import write_report  # noqa: E402
from jaxsph.solver import default_params, make_run  # noqa: E402
from jaxsph.viscosity import MonaghanViscosity  # noqa: E402


class OneMultiply(MonaghanViscosity):
    """A viscous pair term of one multiply (cost floor only, wrong physics)."""

    def pair_momentum(self, scene, dtype):
        return lambda vr, r2, d_i, d_j, params: params.alpha * vr


def _progress(done, total):
    print(f"  round {done}/{total}", file=sys.stderr, flush=True)


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--out", default="run_bound")
    ap.add_argument("--quiet", action="store_true")
    a = ap.parse_args(argv)
    real = registered()["viscosity"]
    exes = {}
    try:
        for dtype in ("float32", "float64"):
            for label, effect, viscous in (("Monaghan", real, True), ("one multiply", OneMultiply(), True),
                                           ("viscosity off", real, False)):
                register(effect)
                kw = dict(alpha=0.03, beta=0.5) if viscous else {}
                sc = js.propagation(moving=False, snapshots=(), dtype=dtype, **kw)
                p = default_params(sc)
                exes[(dtype, label)] = (jax.jit(make_run(sc)).lower(p).compile(), (p,))
    finally:
        register(real)
    times, outs = time_interleaved(exes, a.repeats, None if a.quiet else _progress)
    p_end = {k: float(abs(r.final.p).max()) for k, r in outs.items()}
    rows = []
    lines = ["| dtype | viscous pair term | run s (median) | × Monaghan | max abs(p) at the end (Pa) |", "|---|---|---|---|---|"]
    for (dtype, label), ts in times.items():
        t, base = statistics.median(ts), statistics.median(times[(dtype, "Monaghan")])
        rows.append(dict(dtype=dtype, term=label, run_s=t, ratio=t / base, runs=ts, max_abs_p=p_end[(dtype, label)]))
        lines.append(f"| {dtype} | {label} | {t:.3f} | {t / base:.2f} | {p_end[(dtype, label)]:.4g} |")
    print(write_report(a.out, "run_bound", lines, rows))


if __name__ == "__main__":
    main()
