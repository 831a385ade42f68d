"""Cost of ε_pre's value and gradient against the forward run, side by side,
and the peak (temporary) memory of each, on the full presets.

    python scripts/gradient_cost.py [--repeats 3] [--out gradient_cost] [--quick] [--quiet]   # --quick: propagation, end time / 10

Rows: forward run + ε_pre; value and gradient in forward mode (1 and 2
parameters, with the run's monitors as calibrate uses them, and without);
reverse mode with jax.checkpoint over blocks of sqrt(n_steps) steps.  Each
scene's programs run interleaved.  Writes OUT/gradient_cost.md and .json.
"""
from __future__ import annotations

import argparse
import sys

import jax

jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import jaxsph as js  # noqa: E402
from jaxsph.gradients import _vg, make_loss  # noqa: E402
from jaxsph.solver import default_tuning, static_key  # noqa: E402
from timing import compile_fn, machine, medians, paired_ratio, time_interleaved, write_report  # noqa: E402


def _compile(fn, args):
    exe, c = compile_fn(jax.jit(fn), args)
    mem = exe.memory_analysis()
    return exe, c, mem.temp_size_in_bytes + mem.output_size_in_bytes


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", default="gradient_cost")
    ap.add_argument("--quick", action="store_true", help="end time / 10, the propagation preset only")
    ap.add_argument("--quiet", action="store_true")
    a = ap.parse_args(argv)
    rows = []
    for preset in ("propagation",) if a.quick else ("propagation", "interference"):
        for moving in (False, True):
            sc = js.PRESETS[preset](alpha=0.03, beta=0.5, moving=moving, snapshots=())
            if a.quick:
                sc = sc.replace(end_time=sc.end_time / 10)
            key = static_key(sc)
            th = jnp.asarray([0.03, 0.5])
            loss = make_loss(key, tuning=default_tuning(key))  # the forward run as it runs undifferentiated
            cases = [("forward run + eps_pre", lambda t: loss(t[0], t[1]), (th,))]
            f1 = _vg.__wrapped__(key, ("alpha",), "forward", None, None)
            f2 = _vg.__wrapped__(key, ("alpha", "beta"), "forward", None, None)
            f2u = _vg.__wrapped__(key, ("alpha", "beta"), "forward", None, None, False)
            blk = max(1, int(np.sqrt(sc.n_steps)))
            fr = _vg.__wrapped__(key, ("alpha", "beta"), "reverse", None, blk)
            cases += [("value + grad, forward mode, alpha", f1, (th[:1], th)),
                      ("value + grad, forward mode, alpha and beta", f2, (th, th)),
                      ("value + grad, forward mode, alpha and beta, unmonitored", f2u, (th, th)),
                      (f"value + grad, reverse mode, checkpoint every {blk} steps", fr, (th, th))]
            progs, info = {}, {}
            for label, fn, args in cases:
                exe, c, m = _compile(fn, args)
                progs[label], info[label] = (exe, args), (c, m)
            times, outs = time_interleaved(progs, a.repeats)
            med = medians(times)
            first = cases[0][0]
            for label, _, _ in cases:
                out, (c, m) = outs[label], info[label]
                ratio = paired_ratio(times, label, first)
                row = dict(scene=preset, moving=moving, case=label, compile_s=c, run_s=med[label], ratio=ratio,
                           peak_bytes=m, value=float(np.ravel(out[0] if isinstance(out, tuple) else out)[0]))
                if isinstance(out, tuple):
                    row["grad"] = [float(v) for v in np.ravel(out[1])]
                rows.append(row)
                if not a.quiet:
                    print(f"{preset} {'moving' if moving else 'fixed'} {label}: {med[label]:.3f} s ({ratio:.2f}x), "
                          f"{m / 2**20:.0f} MiB", file=sys.stderr, flush=True)
    lines = [f"Machine: {machine()}; float64; each scene's programs interleaved, medians of {a.repeats} rounds; "
             "× forward is the median of the rounds' ratios.", "",
             "| scene | particles | what | compile s | run s | × forward | peak memory MiB |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['scene']} | {'moving' if r['moving'] else 'fixed'} | {r['case']} | {r['compile_s']:.2f} | "
                     f"{r['run_s']:.3f} | {r['ratio']:.2f} | {r['peak_bytes'] / 2**20:.1f} |")
    print(write_report(a.out, "gradient_cost", lines, rows))


if __name__ == "__main__":
    main()
