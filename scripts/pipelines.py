"""Which XLA:CPU pipeline jaxsph's programs should compile with: XLA's
default (fusion emitters) or its loop emitters (``xla_cpu_use_fusion_emitters
= false``), measured on the benchmark rows.  Each setting runs in its own
fresh process (the option is given the way the library gives it,
``JAXSPH_XLA_PIPELINE``, read by ``jaxsph.solver.tuning.compiler_options``), the two interleaved round by
round with the order swapped each round; medians of ``--repeats`` rounds.

    python scripts/pipelines.py [--repeats 3] [--quick] [--out pipelines] [--quiet]

Rows: scripts/bench.py's (the propagation and interference presets, fixed
and moving, float64 and float32, viscous), scripts/bench_nd.py's smallest 2D
and 3D modes (1e4 particles), a sweep's lane program (interference, two
Courant lanes) and a map point (propagation, dx 0.16 m, whole: its
programs' compiles and runs).  Per row: compile seconds, run seconds (median
of 3 calls of the compiled program), the compiled program's temporary memory,
and the child process's peak RSS.  ``--quick``: the 1D fixed rows only, at a
tenth of their end time.  Writes OUT/pipelines.md and .json.
"""
from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys

from timing import machine, report_args, write_report

SETTINGS = ("default", "loop")

CHILD = r'''
import json, resource, statistics, sys, time
import jax
jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp
import jaxsph as js
from jaxsph import solver, sweeps, viscosity_map as vm
from jaxsph.solver import tuning

setting, quick = sys.argv[1], sys.argv[2] == "1"
assert tuning.compiler_options() == tuning.PIPELINES["cpu"][setting]  # JAXSPH_XLA_PIPELINE, set by the parent

def timed(exe, args, n=3):
    ts = []
    for _ in range(n):
        t = time.perf_counter()
        jax.block_until_ready(exe(*args))
        ts.append(time.perf_counter() - t)
    return statistics.median(ts)

def program(fn, args):
    t0 = time.perf_counter()
    exe = (fn if hasattr(fn, "lower") else tuning.jit(fn)).lower(*args).compile()
    c = time.perf_counter() - t0
    mem = exe.memory_analysis()
    return dict(compile_s=c, run_s=timed(exe, args), temp_mib=(mem.temp_size_in_bytes / 2**20) if mem else None)

def mode(dim, n_side, steps):
    dx, h = 0.1, (0.2 if dim == 2 else 0.15)
    sc = js.Scene(name=f"mode{dim}d", domain=((0.0, n_side * dx),) * dim, periodic=True, dx=dx, h=h,
                  mode=js.StandingMode((1, 1) if dim == 2 else (1, 1, 0), 1.0), courant=0.04, end_time=1.0,
                  error_P=1.0, viscosity="monaghan", alpha=0.1, beta=0.5)
    return sc.replace(end_time=steps * sc.courant * h / sc.c0)

vis = dict(viscosity="monaghan", alpha=0.05, beta=0.5)
rows = {"propagation, fixed": js.propagation(moving=False, **vis),
        "propagation, fixed, float32": js.propagation(moving=False, dtype="float32", **vis),
        "interference, fixed": js.interference(moving=False, snapshots=(), **vis)}
if not quick:
    rows.update({"propagation, moving": js.propagation(**vis),
                 "interference, moving": js.interference(snapshots=(), **vis),
                 "mode2d 100x100, fixed": mode(2, 100, 400), "mode3d 22^3, fixed": mode(3, 22, 100)})
else:
    rows = {k: v.replace(end_time=v.end_time / 10) for k, v in rows.items()}
out = {}
for name, sc in rows.items():
    key = solver.static_key(sc)
    run = solver.make_run(key, solver.default_effects(key), solver.default_tuning(key))
    r = program(run, (js.default_params(sc),))
    r["pairs_s"] = None
    out[name] = r
if not quick:
    sc = js.interference(end_time=0.015, moving=True, snapshots=())
    key = solver.static_key(sc)
    params, counts = sweeps.lane_params(sc, [(0.04, 0.0, 0.5), (0.02, 0.0, 0.5)], jnp.float64)
    single, _ = sweeps.lane_programs(key)
    r = program(single._fn, (params[1],))
    out["sweep lane (interference, C 0.02)"] = r
    t0 = time.perf_counter()
    row = vm.map_point("propagation", dict(dx=0.16, h_ratio=3.25), beta=0.5)
    out["map point (propagation, dx 0.16)"] = dict(compile_s=None, run_s=time.perf_counter() - t0, temp_mib=None,
                                                   alpha_star=row["alpha_star"])
print(json.dumps(dict(rows=out, peak_rss_mib=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)))
'''


def child(setting: str, quick: bool) -> dict:
    env = dict(os.environ, JAXSPH_XLA_PIPELINE=setting)
    env["XLA_FLAGS"] = env.get("XLA_FLAGS", "").replace("--xla_cpu_use_fusion_emitters=false", "").strip()
    r = subprocess.run([sys.executable, "-c", CHILD, setting, "1" if quick else "0"], capture_output=True, text=True,
                       timeout=3600, env=env)
    if r.returncode != 0:
        raise RuntimeError(f"{setting}: {r.stderr[-3000:]}")
    return json.loads(r.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    a, _show = report_args(__doc__, "pipelines", argv, repeats=3)
    got = {s: [] for s in SETTINGS}
    for k in range(a.repeats):
        for s in (SETTINGS if k % 2 == 0 else SETTINGS[::-1]):
            got[s].append(child(s, a.quick))
            if not a.quiet:
                print(f"  round {k + 1}/{a.repeats}: {s} done", file=sys.stderr, flush=True)
    names = list(got["default"][0]["rows"])

    def med(s, name, key):
        vals = [r["rows"][name][key] for r in got[s] if r["rows"][name][key] is not None]
        return statistics.median(vals) if vals else None

    def ratio(name, key):
        # per round: loop over default in the same round, then the median
        rs = [b["rows"][name][key] / a_["rows"][name][key] for a_, b in zip(got["default"], got["loop"])
              if a_["rows"][name][key]]
        return statistics.median(rs) if rs else None

    table = []
    for n in names:
        table.append(dict(row=n, **{f"{s}_{k}": med(s, n, k) for s in SETTINGS for k in ("compile_s", "run_s", "temp_mib")},
                          compile_ratio=ratio(n, "compile_s"), run_ratio=ratio(n, "run_s")))
    rss = {s: statistics.median(r["peak_rss_mib"] for r in got[s]) for s in SETTINGS}

    def f(v, fmt):
        return "" if v is None else format(v, fmt)

    lines = [f"# XLA:CPU pipelines: defaults against loop emitters ({machine()}; medians of {a.repeats} rounds, "
             "fresh processes, interleaved)", "",
             "| row | compile s (default / loop) | loop/default | run s (default / loop) | loop/default | "
             "temp MiB (default / loop) |", "|---|---|---|---|---|---|"]
    for t in table:
        lines.append(f"| {t['row']} | {f(t['default_compile_s'], '.2f')} / {f(t['loop_compile_s'], '.2f')} | "
                     f"{f(t['compile_ratio'], '.2f')} | {f(t['default_run_s'], '.3f')} / {f(t['loop_run_s'], '.3f')} | "
                     f"{f(t['run_ratio'], '.2f')} | {f(t['default_temp_mib'], '.1f')} / {f(t['loop_temp_mib'], '.1f')} |")
    lines += ["", f"Peak RSS of a child process: default {rss['default']:.0f} MiB, loop {rss['loop']:.0f} MiB.",
              f"`python scripts/pipelines.py{' --quick' if a.quick else ''} --repeats {a.repeats}`"]
    path = write_report(a.out, "pipelines", lines, dict(table=table, rss=rss, raw=got))
    if not a.quiet:
        print("\n".join(lines))
        print(f"written {path}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
