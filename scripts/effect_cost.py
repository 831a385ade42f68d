"""What each effect costs: run time of the propagation scene with one effect
switched on at a time against the same scene with all optional effects off
(fixed particles, no viscosity, no sensors, no snapshots), in one process.

    python scripts/effect_cost.py [--repeats 3] [--out effects] [--quiet]

Writes OUT/effect_cost.md and OUT/effect_cost.json (atomically).
"""
from __future__ import annotations

import argparse
import sys

import jax

jax.config.update("jax_enable_x64", True)

import jaxsph as js  # noqa: E402
from jaxsph.io import write_report  # noqa: E402

sys.path.insert(0, __file__.rsplit("/", 1)[0])
from bench import time_scene  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", default="effects")
    ap.add_argument("--quiet", action="store_true")
    a = ap.parse_args(argv)
    base = js.propagation(moving=False)
    variants = [
        ("none (fixed, viscosity off)", base),
        ("viscosity: Monaghan", base.replace(viscosity="monaghan", alpha=0.05, beta=0.5)),
        ("viscosity: Monaghan at alpha = beta = 0", base.replace(viscosity="monaghan")),
        ("motion: moving particles", base.replace(moving=True)),
        ("sensors: 10 sensors every step", base.replace(sensors=tuple(range(5, 90, 9)), sensor_stride=1)),
        ("sensors: 10 sensors every 20 steps", base.replace(sensors=tuple(range(5, 90, 9)), sensor_stride=20)),
        ("snapshots: 6 times", base.replace(snapshots=(0.0, 0.05, 0.1, 0.15, 0.2, 0.25))),
    ]
    rows = []
    for k, (label, sc) in enumerate(variants):
        r = time_scene(sc, a.repeats)
        r["effect"] = label
        rows.append(r)
        if not a.quiet:
            print(f"[{k + 1}/{len(variants)}] {label}: {r['run_s']:.3f} s", file=sys.stderr, flush=True)
    t0 = rows[0]["run_s"]
    lines = ["Propagation scene, float64, median of %d runs; one effect on at a time." % a.repeats, "",
             "| effect on | compile s | run s | × the run with none |", "|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['effect']} | {r['compile_s']:.2f} | {r['run_s']:.3f} | {r['run_s'] / t0:.2f} |")
    print(write_report(a.out, "effect_cost", lines, rows))


if __name__ == "__main__":
    main()
