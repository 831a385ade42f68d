"""What XLA:CPU's loop emitters (``--xla_cpu_use_fusion_emitters=false``, the
test suite's setting: tests/conftest.py) do to a program's compile and run
time, against XLA's defaults: each setting in its own fresh process, the two
interleaved round by round, medians of ``--repeats`` rounds.

    python scripts/suite_flags.py [--repeats 3] [--quick] [--out suite_flags] [--quiet]

Programs: the forward run and the forward-mode value + gradient in alpha of
propagation (fixed and moving, 0.02 s) and pulse2d (a tenth of its end time);
``--quick``: fixed propagation only.  The numbers of both settings are
compared too.  Writes OUT/suite_flags.md and .json.
"""
from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys

from timing import machine, report_args, write_report

FLAG = "--xla_cpu_use_fusion_emitters=false"

CHILD = r'''
import json, statistics, sys, time
import jax
jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp
import jaxsph as js
from jaxsph import gradients, solver

def build(fn, args):
    lo = fn.trace(*args).lower()
    t0 = time.perf_counter()
    exe = lo.compile()
    c = time.perf_counter() - t0
    out = jax.block_until_ready(exe(*args))
    ts = []
    for _ in range(3):
        t = time.perf_counter()
        jax.block_until_ready(exe(*args))
        ts.append(time.perf_counter() - t)
    return c, statistics.median(ts), out

cases = {"propagation, fixed": js.propagation(end_time=0.02, moving=False),
         "propagation, moving": js.propagation(end_time=0.02, moving=True),
         "pulse2d": js.pulse2d(end_time=js.pulse2d().end_time / 10)}
res = {}
for name in json.loads(sys.argv[1]):
    sc = cases[name]
    key = solver.static_key(sc)
    run = jax.jit(solver.make_run(key, solver.default_effects(key), solver.default_tuning(key)))
    c, r, out = build(run, (js.default_params(sc),))
    th = jnp.asarray([0.03, 0.5])
    vg = gradients._vg.__wrapped__(key, ("alpha",), "forward", None, None, True)
    c2, r2, vout = build(vg, (th[:1], th))
    v, g = vout[0], vout[1]
    res[name] = dict(run_compile=c, run=r, vg_compile=c2, vg=r2, p_sum=float(jnp.sum(out.final.p)),
                     value=float(v), grad=float(jnp.ravel(g)[0]))
print(json.dumps(res))
'''


def child(names, loop_emitters: bool) -> dict:
    flags = os.environ.get("XLA_FLAGS", "").replace(FLAG, "").strip()
    env = dict(os.environ, XLA_FLAGS=(flags + " " + FLAG).strip() if loop_emitters else flags)
    out = subprocess.run([sys.executable, "-c", CHILD, json.dumps(names)], capture_output=True, text=True, env=env)
    if out.returncode != 0:
        raise SystemExit(out.stderr[-3000:])
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None):
    a, show = report_args(__doc__, "suite_flags", argv, repeats=3)
    names = ["propagation, fixed"] if a.quick else ["propagation, fixed", "propagation, moving", "pulse2d"]
    rounds = {False: [], True: []}
    for k in range(a.repeats):
        for loop in (False, True):
            rounds[loop].append(child(names, loop))
            show(f"round {k + 1}/{a.repeats}, {'loop emitters' if loop else 'defaults'}")

    def med(loop, name, what):
        return statistics.median(r[name][what] for r in rounds[loop])

    worst = max(abs(r1[n][q] - r0[n][q]) / max(abs(r0[n][q]), 1e-300)
                for r0, r1 in zip(rounds[False], rounds[True]) for n in names for q in ("p_sum", "value", "grad"))
    lines = [f"Machine: {machine()}; float64; each setting in a fresh process, interleaved, medians of "
             f"{a.repeats} rounds; largest relative difference of the two settings' numbers: {worst:.1e}.", "",
             "| program | compile, default (s) | compile, loop emitters (s) | run, default (s) | run, loop emitters (s) |",
             "|---|---|---|---|---|"]
    data = []
    for n in names:
        for what, label in (("run", "run"), ("vg", "forward-mode value + gradient in alpha")):
            row = dict(program=n, what=label, **{f"{k}_{'loop' if loop else 'default'}": med(loop, n, w)
                                                 for loop in (False, True)
                                                 for k, w in (("compile", f"{what}_compile"), ("run", what))})
            data.append(row)
            lines.append(f"| {n}: {label} | {row['compile_default']:.2f} | {row['compile_loop']:.2f} | "
                         f"{row['run_default']:.3f} | {row['run_loop']:.3f} |")
    md = write_report(a.out, "suite_flags", lines, dict(rows=data, largest_difference=worst))
    if not a.quiet:
        print(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
