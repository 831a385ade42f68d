"""This working tree's solver against an earlier commit's, in one process:
the benchmark cases' run times and the forward-mode gradient costs, each
pair interleaved (medians of ``--repeats`` rounds), and their numbers
(final pressure, ε_pre and gradients) compared to 1e-10 relative.

    python scripts/ab_commit.py --commit bed3897 [--repeats 5] [--quick] [--out ab_commit] [--quiet]

``--quick``: end times / 10 and the propagation preset only (what the tests run).

The earlier package is extracted with ``git archive`` into a temporary
folder and imported as ``jaxsph_old`` (its imports are relative).  Old
commits expose ``solver._compiled`` and ``calibrate._vg``; this tree
``solver.compiled`` and ``gradients._vg``.  Writes OUT/ab_commit.md and .json.
"""
from __future__ import annotations

import argparse
import importlib
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import jaxsph as new  # noqa: E402
from jaxsph.gradients import _vg as new_vg  # noqa: E402
from timing import compile_fn, machine, medians, paired_ratio, progress_printer, time_interleaved, write_report  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


def load_old(commit: str, where: Path):
    tar = where / "old.tar"
    with open(tar, "wb") as f:
        subprocess.run(["git", "-C", str(ROOT), "archive", commit, "jaxsph"], stdout=f, check=True)
    with tarfile.open(tar) as t:
        t.extractall(where, filter="data")
    (where / "jaxsph").rename(where / "jaxsph_old")
    sys.path.insert(0, str(where))
    return importlib.import_module("jaxsph_old")


def old_programs(old):
    """The old commit's compiled run and gradient program: the solver package of
    the redesign (29b8f39 and later) or the one module before it (bed3897)."""
    sol = importlib.import_module("jaxsph_old.solver")
    if hasattr(sol, "compiled"):
        try:  # the gradient programs moved from calibration to gradients
            vg = importlib.import_module("jaxsph_old.gradients")._vg.__wrapped__
        except (ImportError, AttributeError):
            vg = importlib.import_module("jaxsph_old.calibration")._vg.__wrapped__
        return (lambda sc: sol.compiled(sc).fn), (lambda *a: vg(*a, False)), sol.static_key
    cal = importlib.import_module("jaxsph_old.calibrate")
    return (lambda sc: sol._compiled(sol.static_key(sc), False)), cal._vg.__wrapped__, sol.static_key


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--commit", default="bed3897")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--quick", action="store_true", help="end times / 10, the propagation preset only")
    ap.add_argument("--out", default="ab_commit")
    ap.add_argument("--quiet", action="store_true")
    a = ap.parse_args(argv)
    show = progress_printer(a.quiet)
    tmp = tempfile.TemporaryDirectory()
    old = load_old(a.commit, Path(tmp.name))
    old_run, old_vg, old_key = old_programs(old)
    rows = []

    def scene(mod, preset, **kw):
        sc = mod.PRESETS[preset](**kw)
        return sc.replace(end_time=sc.end_time / 10, snapshots=()) if a.quick else sc

    presets = ("propagation",) if a.quick else ("propagation", "interference")
    cases = [(p, mv, vis, dt) for p in presets for mv in (False, True)
             for vis in (False, True) for dt in ("float64", "float32")]
    for preset, mv, vis, dtype in cases:
        kw = dict(moving=mv, dtype=dtype, **(dict(alpha=0.05, beta=0.5) if vis else {}))
        sn, so = scene(new, preset, **kw), scene(old, preset, **kw)
        pn, po = new.default_params(sn), old.default_params(so)
        progs = {"before": (compile_fn(old_run(so), (po,))[0], (po,)),
                 "now": (compile_fn(new.solver.compiled(sn).fn, (pn,))[0], (pn,))}
        times, outs = time_interleaved(progs, a.repeats)
        med = medians(times)
        pb, pa = np.asarray(outs["before"].final.p, np.float64), np.asarray(outs["now"].final.p, np.float64)
        rel = float(np.max(np.abs(pa - pb)) / np.max(np.abs(pb)))
        label = f"{preset} {'moving' if mv else 'fixed'} {'viscous' if vis else 'inviscid'} {dtype}"
        rows.append(dict(case=label, what="run", before_s=med["before"], now_s=med["now"],
                         ratio=paired_ratio(times, "now", "before"), max_rel_diff=rel))
        show(f"{label}: {med['before']:.3f} -> {med['now']:.3f} s, p differs by {rel:.1e}")
    for preset in presets:
        for mv in (False, True):
            sn, so = scene(new, preset, alpha=0.03, beta=0.5, moving=mv), scene(old, preset, alpha=0.03, beta=0.5,
                                                                                 moving=mv)
            for free in (("alpha",), ("alpha", "beta")):
                th = jnp.asarray([0.03, 0.5])
                args = (th[: len(free)], th)
                fo = old_vg(old_key(so), free, "forward", None, None)
                fn = new_vg.__wrapped__(new.solver.static_key(sn), free, "forward", None, None, False)  # the same work
                progs = {"before": (compile_fn(fo, args)[0], args), "now": (compile_fn(fn, args)[0], args)}
                times, outs = time_interleaved(progs, a.repeats)
                med = medians(times)
                gb, ga = np.asarray(outs["before"][1]), np.asarray(outs["now"][1])
                rel = float(np.max(np.abs(ga - gb) / np.abs(gb)))
                label = f"{preset} {'moving' if mv else 'fixed'}"
                what = f"value + grad, forward, {' and '.join(free)} (unmonitored: the same work)"
                rows.append(dict(case=label, what=what, before_s=med["before"], now_s=med["now"],
                                 ratio=paired_ratio(times, "now", "before"), max_rel_diff=rel))
                show(f"{label} {what}: {med['before']:.3f} -> {med['now']:.3f} s, gradient differs by {rel:.1e}")
    lines = [f"Machine: {machine()}; this tree against commit {a.commit}, interleaved in one process, medians of "
             f"{a.repeats} rounds{' (end times / 10, propagation only)' if a.quick else ''}; the ratio is the median of the rounds' ratios.", "",
             "| case | what | before s | now s | now / before | max relative difference |", "|---|---|---|---|---|---|"]
    lines += [f"| {r['case']} | {r['what']} | {r['before_s']:.3f} | {r['now_s']:.3f} | {r['ratio']:.2f} | "
              f"{r['max_rel_diff']:.1e} |" for r in rows]
    print(write_report(a.out, "ab_commit", lines, dict(commit=a.commit, rows=rows)))
    tmp.cleanup()


if __name__ == "__main__":
    main()
