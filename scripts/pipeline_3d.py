"""The 2D and 3D presets' run programs under both XLA:CPU pipelines, in one
process: compiled once each (``jax.jit(..., compiler_options=...)`` with
``jaxsph.solver.tuning.PIPELINES``), then timed in turn, interleaved,
medians of ``--repeats`` rounds of 20 steps; the per-round ratio loop/default.

    python scripts/pipeline_3d.py [--repeats 3] [--quick] [--out pipeline_3d] [--quiet]

Rows: pulse3d (91,125 particles, 61 offsets: the offsets a loop), room3d
(64,821, h = 2 dx: 128), pulse2d and mode2d.  ``--quick``: pulse3d at dx
0.2 and mode2d.  Writes OUT/pipeline_3d.md and .json.
"""
from __future__ import annotations

import statistics
import sys
import time

import jax

jax.config.update("jax_enable_x64", True)

import jaxsph as js  # noqa: E402
from jaxsph import solver  # noqa: E402
from jaxsph.solver import tuning  # noqa: E402
from timing import machine, report_args, write_report  # noqa: E402


def main(argv=None) -> int:
    a, show = report_args(__doc__, "pipeline_3d", argv, repeats=3)
    cases = ({"pulse3d, dx 0.2": js.pulse3d(dx=0.2, h=0.3), "mode2d": js.mode2d()} if a.quick else
             {"pulse3d": js.pulse3d(), "room3d": js.room3d(), "pulse2d": js.pulse2d(), "mode2d": js.mode2d()})
    rows = []
    for name, sc in cases.items():
        sc = sc.replace(end_time=sc.dt * 20, snapshots=())
        key = solver.static_key(sc)
        p = js.default_params(sc)
        run = solver.make_run(key, solver.default_effects(key), solver.default_tuning(key).replace(pipeline=None))
        exes, comp = {}, {}
        for pl in ("default", "loop"):
            t0 = time.perf_counter()
            exes[pl] = jax.jit(run, compiler_options=dict(tuning.PIPELINES["cpu"][pl]) or None).lower(p).compile()
            comp[pl] = time.perf_counter() - t0
            jax.block_until_ready(exes[pl](p))
        ts = {pl: [] for pl in exes}
        for _ in range(a.repeats):
            for pl, exe in exes.items():
                t = time.perf_counter()
                jax.block_until_ready(exe(p))
                ts[pl].append(time.perf_counter() - t)
        rows.append(dict(scene=name, dim=sc.dim, particles=js.make_model(sc).lattice.n,
                         offsets=len(js.make_model(sc).pairs.offsets), steps=sc.n_steps,
                         compile_default=comp["default"], compile_loop=comp["loop"],
                         step_default=statistics.median(ts["default"]) / sc.n_steps,
                         step_loop=statistics.median(ts["loop"]) / sc.n_steps,
                         ratio=statistics.median(b / a_ for a_, b in zip(ts["default"], ts["loop"]))))
        show(f"{name} done")
    lines = [f"# Run programs under both XLA:CPU pipelines, in one process ({machine()}; medians of {a.repeats} "
             "interleaved rounds)", "",
             "| scene | d | particles | offsets | compile s (default / loop) | ms a step (default / loop) | "
             "loop/default |", "|---|---|---|---|---|---|---|"]
    lines += [f"| {r['scene']} | {r['dim']} | {r['particles']} | {r['offsets']} | {r['compile_default']:.2f} / "
              f"{r['compile_loop']:.2f} | {1e3 * r['step_default']:.2f} / {1e3 * r['step_loop']:.2f} | "
              f"{r['ratio']:.2f} |" for r in rows]
    lines += ["", f"`python scripts/pipeline_3d.py{' --quick' if a.quick else ''} --repeats {a.repeats}`"]
    path = write_report(a.out, "pipeline_3d", lines, dict(rows=rows))
    if not a.quiet:
        print("\n".join(lines))
        print(f"written {path}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
