"""What each effect costs: the propagation scene with one effect switched on at
a time, against the same scene with all optional effects off (fixed
particles, no viscosity, sensors or snapshots), interleaved in one process.

    python scripts/effect_cost.py [--repeats 5] [--quick] [--out effects] [--quiet]

Writes OUT/effect_cost.md and OUT/effect_cost.json (atomically).
"""
from __future__ import annotations

import argparse

import jax

jax.config.update("jax_enable_x64", True)

import jaxsph as js  # noqa: E402
from jaxsph.solver import compiled  # noqa: E402
from timing import compile_fn, machine, medians, progress_printer, time_interleaved, write_report  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--quick", action="store_true", help="end time / 10")
    ap.add_argument("--out", default="effects")
    ap.add_argument("--quiet", action="store_true")
    a = ap.parse_args(argv)
    show = progress_printer(a.quiet)
    base = js.propagation(moving=False)
    T = base.end_time / (10 if a.quick else 1)
    base = base.replace(end_time=T)
    variants = {
        "none (fixed, viscosity off)": base,
        "viscosity: Monaghan": base.replace(viscosity="monaghan", alpha=0.05, beta=0.5),
        "motion: moving particles": base.replace(moving=True),
        "sensors: 10 sensors every step": base.replace(sensors=tuple(range(5, 90, 9)), sensor_stride=1),
        "sensors: 10 sensors every 20 steps": base.replace(sensors=tuple(range(5, 90, 9)), sensor_stride=20),
        "snapshots: 6 times": base.replace(snapshots=tuple(T * k / 5 for k in range(6))),
    }
    progs, comp = {}, {}
    for label, sc in variants.items():
        p = js.default_params(sc)
        exe, comp[label] = compile_fn(compiled(sc).fn, (p,))
        progs[label] = (exe, (p,))
        show(f"compiled {label}")
    med = medians(time_interleaved(progs, a.repeats, lambda k, n: show(f"round {k}/{n}"))[0])
    t0 = med["none (fixed, viscosity off)"]
    rows = [dict(effect=k, compile_s=comp[k], run_s=med[k], ratio=med[k] / t0) for k in variants]
    lines = [f"Machine: {machine()}; propagation scene to {T:g} s, float64; medians of {a.repeats} interleaved "
             "rounds; one effect on at a time.", "",
             "| effect on | compile s | run s | × the run with none |", "|---|---|---|---|"]
    lines += [f"| {r['effect']} | {r['compile_s']:.2f} | {r['run_s']:.3f} | {r['ratio']:.2f} |" for r in rows]
    print(write_report(a.out, "effect_cost", lines, rows))


if __name__ == "__main__":
    main()
