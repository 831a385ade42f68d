"""vmap sweep against the same runs one after the other, in one process.

    python scripts/sweep_bench.py [--repeats 3] [--quick] [--out sweep_bench] [--quiet]

Cases: 4 Courant numbers (0.02..0.08: lanes of different length, masked) and
4 alpha values (lanes of equal length), on the propagation scene with fixed
particles.  Each strategy is run once to compile, then timed (median).
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time

import jax

jax.config.update("jax_enable_x64", True)
import jaxsph as js  # noqa: E402
from timing import write_report  # noqa: E402
from jaxsph.sweeps import sweep  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", default="sweep_bench")
    ap.add_argument("--quiet", action="store_true")
    a = ap.parse_args(argv)
    sc = js.propagation(moving=False, end_time=0.05 if a.quick else 0.25)
    cases = [("courant 0.02, 0.04, 0.06, 0.08", dict(courant=[0.02, 0.04, 0.06, 0.08])),
             ("alpha 0.02, 0.04, 0.06, 0.08 (beta 0.5)", dict(alpha=[0.02, 0.04, 0.06, 0.08], beta=[0.5]))]
    rows = []
    for label, kw in cases:
        t = {}
        for strat in ("vmap", "sequential"):
            sweep(sc, strategy=strat, **kw)  # compile
            ts = []
            for _ in range(a.repeats):
                t0 = time.perf_counter()
                sweep(sc, strategy=strat, **kw)
                ts.append(time.perf_counter() - t0)
            t[strat] = statistics.median(ts)
            if not a.quiet:
                print(f"{label}: {strat} {t[strat]:.2f} s", file=sys.stderr, flush=True)
        rows.append(dict(case=label, vmap_s=t["vmap"], sequential_s=t["sequential"], ratio=t["vmap"] / t["sequential"]))
    lines = [f"Propagation, fixed particles, float64, end time {sc.end_time} s; median of {a.repeats}.", "",
             "| sweep | vmap s | sequential s | vmap / sequential |", "|---|---|---|---|"]
    lines += [f"| {r['case']} | {r['vmap_s']:.2f} | {r['sequential_s']:.2f} | {r['ratio']:.2f} |" for r in rows]
    print(write_report(a.out, "sweep_bench", lines, rows))


if __name__ == "__main__":
    main()
