"""What it costs to build a program, this tree against an earlier commit, in
one process: the seconds of tracing (Python to jaxpr), lowering and XLA's
compile of the forward run and of the forward-mode value + gradient that
``calibrate`` runs, each pair interleaved (a fresh ``jax.jit`` every round,
medians of ``--repeats`` rounds), and the numbers of both compared.

    python scripts/trace_ab.py --commit 398969a [--repeats 3] [--quick] [--out trace_ab] [--quiet]

Cases: propagation fixed and moving, interference fixed, pulse2d fixed (end
times / 10: a program's size does not depend on its steps), free α_Π and
(α_Π, β_Π).  ``--quick``: propagation fixed only.  The earlier package is
imported as ``jaxsph_old`` (``ab_commit.load_old``).  Writes
OUT/trace_ab.md and .json.
"""
from __future__ import annotations

import argparse
import importlib
import statistics
import sys
import tempfile
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import jaxsph as new  # noqa: E402
from ab_commit import load_old  # noqa: E402
from timing import machine, progress_printer, write_report  # noqa: E402


def build(fn, args):
    """``(trace s, lower s, compile s, output)`` of a fresh jitted ``fn``."""
    t0 = time.perf_counter()
    tr = fn.trace(*args)
    t1 = time.perf_counter()
    lo = tr.lower()
    t2 = time.perf_counter()
    exe = lo.compile()
    t3 = time.perf_counter()
    return t1 - t0, t2 - t1, t3 - t2, jax.block_until_ready(exe(*args))


def programs(mod, sc, what):
    """A fresh jitted program of ``mod`` (this tree or the old one) and its arguments."""
    sol = importlib.import_module(mod.__name__ + ".solver")
    if what == "run":
        p = mod.default_params(sc)
        key = sol.static_key(sc)
        return jax.jit(sol.make_run(key, sol.default_effects(key), sol.default_tuning(key))), (p,)
    free = what
    grads = importlib.import_module(mod.__name__ + ".gradients")
    th = jnp.asarray([0.03, 0.5])
    return grads._vg.__wrapped__(sol.static_key(sc), free, "forward", None, None, True), (th[: len(free)], th)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--commit", default="398969a")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="propagation, fixed particles, only")
    ap.add_argument("--out", default="trace_ab")
    ap.add_argument("--quiet", action="store_true")
    a = ap.parse_args(argv)
    if a.repeats < 1:
        ap.error(f"--repeats: got {a.repeats}; expected an integer >= 1")
    show = progress_printer(a.quiet)
    tmp = tempfile.TemporaryDirectory()
    old = load_old(a.commit, Path(tmp.name))
    cases = [("propagation", False)] if a.quick else [("propagation", False), ("propagation", True),
                                                      ("interference", False), ("pulse2d", False)]
    rows = []
    for preset, moving in cases:
        for what in ("run", ("alpha",), ("alpha", "beta")):
            t = {k: [] for k in ("before", "now")}
            outs = {}
            for _ in range(a.repeats):
                for k, mod in (("before", old), ("now", new)):
                    sc = mod.PRESETS[preset](moving=moving, alpha=0.03, beta=0.5)
                    sc = sc.replace(end_time=sc.end_time / 10, snapshots=())
                    fn, args = programs(mod, sc, what)
                    *secs, outs[k] = build(fn, args)
                    t[k].append(secs)
            med = {k: [statistics.median(s[i] for s in v) for i in range(3)] for k, v in t.items()}
            if what == "run":
                b, n = (np.asarray(outs[k].final.p, np.float64) for k in ("before", "now"))
            else:
                b, n = (np.concatenate([np.ravel(outs[k][0]), np.ravel(outs[k][1])]) for k in ("before", "now"))
            rel = float(np.max(np.abs(n - b)) / np.max(np.abs(b)))
            label = "forward run" if what == "run" else f"value + grad, forward, {' and '.join(what)}"
            case = f"{preset} {'moving' if moving else 'fixed'}"
            rows.append(dict(case=case, what=label, before=med["before"], now=med["now"], max_rel_diff=rel))
            show(f"{case} {label}: trace {med['before'][0]:.2f} -> {med['now'][0]:.2f} s, "
                 f"compile {med['before'][2]:.2f} -> {med['now'][2]:.2f} s, numbers differ by {rel:.1e}")
    lines = [f"Machine: {machine()}; this tree against commit {a.commit}, interleaved in one process, a fresh jit "
             f"every round, medians of {a.repeats} rounds.", "",
             "| case | program | trace s, before | trace s, now | lower + compile s, before | lower + compile s, now "
             "| build, now / before | max relative difference |", "|---|---|---|---|---|---|---|---|"]
    lines += [f"| {r['case']} | {r['what']} | {r['before'][0]:.2f} | {r['now'][0]:.2f} | "
              f"{r['before'][1] + r['before'][2]:.2f} | {r['now'][1] + r['now'][2]:.2f} | "
              f"{sum(r['now']) / sum(r['before']):.2f} | {r['max_rel_diff']:.1e} |" for r in rows]
    print(write_report(a.out, "trace_ab", lines, dict(commit=a.commit, rows=rows)))
    tmp.cleanup()
    return 0


if __name__ == "__main__":
    sys.exit(main())
