"""What a band of source frequencies costs as the lanes of one program
(the frequency traced, ``Params.omega_scale``) against each frequency as its
own program (the sources' factors tabulated at build time).

    python scripts/band_cost.py [--repeats 5] [--out band_cost] [--quick] [--quiet]   # --quick: propagation, end time / 10

Per scene: the value and gradient (forward mode, α_Π) of one lane of each
program, interleaved, and the compile time of a band of three frequencies:
three programs against one.  Writes OUT/band_cost.md and .json.
"""
from __future__ import annotations

import dataclasses
import sys

import jax

jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import jaxsph as js  # noqa: E402
from jaxsph.gradients import _vg  # noqa: E402
from jaxsph.solver import make_model, static_key  # noqa: E402
from timing import compile_fn, machine, medians, paired_ratio, report_args, time_interleaved, write_report  # noqa: E402

#: the band's frequency factors on the preset's source frequency
FACTORS = (0.8, 1.0, 1.2)


def main(argv=None):
    a, show = report_args(__doc__, "band_cost", argv, repeats=5)
    rows = []
    cases = [("propagation", False)] if a.quick else [(p, m) for p in ("propagation", "interference")
                                                      for m in (False, True)]
    for preset, moving in cases:
        sc = js.PRESETS[preset](alpha=0.03, beta=0.5, moving=moving, snapshots=())
        if a.quick:
            sc = sc.replace(end_time=sc.end_time / 10)
        th = jnp.asarray([0.03, 0.5])
        one = _vg.__wrapped__(static_key(sc), ("alpha",), "forward", None, None)
        single, c_single = compile_fn(one, (th[:1], th))
        lane, c_lane = compile_fn(one, (th[:1], th, jnp.asarray(1.0)))
        times, outs = time_interleaved({"single": (single, (th[:1], th)),
                                        "lane": (lane, (th[:1], th, jnp.asarray(1.0)))}, a.repeats)
        med = medians(times)
        same = abs(float(outs["lane"][0]) / float(outs["single"][0]) - 1)
        # a band of three: each frequency its own program, or one program for all
        own = []
        for f in FACTORS:
            scf = sc.replace(sources=tuple(dataclasses.replace(s, omega=f * s.omega) for s in sc.sources))
            own.append(compile_fn(_vg.__wrapped__(static_key(scf), ("alpha",), "forward", None, None),
                                  (th[:1], th))[1])
        row = dict(scene=preset, moving=moving, particles=len(make_model(sc).lattice.x0),
                   n_steps=sc.n_steps, single_s=med["single"], lane_s=med["lane"],
                   ratio=paired_ratio(times, "lane", "single"), lane_vs_single=same,
                   compile_single_s=c_single, compile_lane_s=c_lane, compile_three_programs_s=float(np.sum(own)))
        rows.append(row)
        show(f"{preset} {'moving' if moving else 'fixed'}: lane {row['lane_s']:.3f} s, single {row['single_s']:.3f} s "
             f"({row['ratio']:.2f}x); compile 3 programs {row['compile_three_programs_s']:.1f} s, one band "
             f"{c_lane:.1f} s")
    lines = [f"Machine: {machine()}; float64; value and gradient in forward mode (α_Π); the two programs "
             f"interleaved, medians of {a.repeats} rounds; × is the median of the rounds' ratios.", "",
             "| scene | particles | steps | single frequency s | band lane s | × | compile: 3 programs s | "
             "compile: one band s |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['scene']} | {'moving' if r['moving'] else 'fixed'} {r['particles']} | {r['n_steps']} | "
                     f"{r['single_s']:.3f} | {r['lane_s']:.3f} | {r['ratio']:.2f} | "
                     f"{r['compile_three_programs_s']:.2f} | {r['compile_lane_s']:.2f} |")
    print(write_report(a.out, "band_cost", lines, rows))
    if max(r["lane_vs_single"] for r in rows) > 1e-10:
        print("band_cost: a lane at factor 1 differs from the single-frequency run", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
