"""SPH against the grid baseline (FDTD) on the study's scenes, in one process, interleaved (docs/cost.md).

    python scripts/grid_baseline.py --out grid          # ~3 min on the project's 2-core VM
    python scripts/grid_baseline.py --quick --out grid  # end times / 10, 2 rounds

For propagation and interference: SPH at the study's settings and at the
fastest settings jaxsph cost found for that accuracy (symplectic, C = 1.73,
moving and fixed particles), and the staggered-grid FDTD of orders 2 and 4
at 0.9 of their Courant limits over spacings 0.32 .. 0.02 m; each program
compiled once, then all timed in turn for several rounds (medians, and the
ratios of each round).  Writes OUT/grid.md (and .json) and OUT/cost_grid.png
(RMS error against run time, both methods).
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import jaxsph as js  # noqa: E402
from jaxsph.fdtd import fdtd_run, fdtd_stability_limit  # noqa: E402
from jaxsph.io import atomic_savefig  # noqa: E402
from jaxsph.metrics import errors, evaluate, scene_error_mask  # noqa: E402
from jaxsph.solver import compiled, default_params, make_model  # noqa: E402
from timing import compile_fn, machine, medians, paired_ratio, report_args, time_interleaved, write_report  # noqa: E402


def programs(preset, quick):
    base = js.PRESETS[preset](snapshots=())
    if quick:
        base = base.replace(end_time=base.end_time / 10)
    out = {}
    for label, sc in (("SPH study settings (moving)", base),
                      ("SPH symplectic C=1.73 (moving)", base.replace(integrator="symplectic", courant=1.73)),
                      ("SPH symplectic C=1.73 (fixed)", base.replace(integrator="symplectic", courant=1.73, moving=False))):
        exe, c = compile_fn(compiled(sc).fn, (default_params(sc),))
        out[label] = dict(method="sph", scene=sc, exe=exe, args=(default_params(sc),), compile_s=c,
                          n=make_model(sc).lattice.n, steps=sc.n_steps)
    for q in (2, 4):
        for dx in ((0.32, 0.08) if quick else (0.32, 0.16, 0.08, 0.04, 0.02)):
            sc = base.replace(dx=dx, h=max(base.h, 1.3 * dx), moving=False)
            C = 0.9 * fdtd_stability_limit(q)
            fn = jax.jit(lambda sc=sc, q=q, C=C: fdtd_run(sc, q, C).p)
            exe, c = compile_fn(fn, ())
            out[f"FDTD{q} dx={dx:g}"] = dict(method="fdtd", scene=sc, exe=exe, args=(), compile_s=c, order=q,
                                              n=make_model(sc).lattice.n, steps=fdtd_run(sc, q, C).n_steps)
    return out


def measure(preset, quick, show):
    progs = programs(preset, quick)
    times, outs = time_interleaved({k: (v["exe"], v["args"]) for k, v in progs.items()}, repeats=2 if quick else 7)
    med = medians(times)
    ref = "SPH study settings (moving)"
    rows = []
    for k, v in progs.items():
        sc = v["scene"]
        if v["method"] == "sph":
            rms = evaluate(sc, outs[k])["rms"]
        else:
            x = make_model(sc).lattice.x0
            rms = float(errors(sc, outs[k], x, sc.end_time, scene_error_mask(sc))["rms"])
        rows.append(dict(preset=preset, label=k, method=v["method"], order=v.get("order"), n=v["n"], steps=v["steps"],
                         rms=rms, run_s=med[k], vs_study=paired_ratio(times, k, ref), compile_s=v["compile_s"]))
    show(f"{preset}: {len(rows)} programs timed")
    return rows


def plot(path, allrows):
    presets = sorted({r["preset"] for r in allrows})
    fig, axes = plt.subplots(1, len(presets), figsize=(6 * len(presets), 4.5), squeeze=False)
    for ax, preset in zip(axes[0], presets):
        rows = [r for r in allrows if r["preset"] == preset]
        for r in rows:
            if r["method"] == "sph":
                ax.loglog(r["run_s"], r["rms"], "o", color="C3", ms=6)
                ax.annotate(r["label"][4:], (r["run_s"], r["rms"]), fontsize=7, xytext=(3, 2), textcoords="offset points")
        for q, col in ((2, "C2"), (4, "C4")):
            g = sorted((r for r in rows if r["order"] == q), key=lambda r: r["run_s"])
            ax.loglog([r["run_s"] for r in g], [r["rms"] for r in g], "s-", color=col, ms=4, label=f"FDTD order {q}")
        ax.set_xlabel("run time (s, median, interleaved)")
        ax.set_ylabel("RMS pressure error (Pa)")
        ax.set_title(f"{preset}: SPH (red) and the grid baseline")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=110)
    plt.close(fig)


def main(argv=None):
    a, show = report_args(__doc__, "grid", argv)
    t0 = time.perf_counter()
    rows = measure("propagation", a.quick, show) + measure("interference", a.quick, show)
    plot(Path(a.out) / "cost_grid.png", rows)
    L = [f"Machine: {machine()}; {time.perf_counter() - t0:.0f} s{' (quick: end times / 10)' if a.quick else ''}; "
         f"medians of {2 if a.quick else 7} interleaved rounds, ratios per round.", ""]
    for preset in ("propagation", "interference"):
        pr = [r for r in rows if r["preset"] == preset]
        study = next(r for r in pr if r["label"] == "SPH study settings (moving)")
        ok = [r for r in pr if r["method"] == "fdtd" and r["rms"] <= study["rms"]]
        L += [f"### {preset}", ""]
        if ok:
            g = min(ok, key=lambda r: r["run_s"])
            sph = min((r for r in pr if r["method"] == "sph" and r["rms"] <= study["rms"] * 1.0001), key=lambda r: r["run_s"])
            L += [f"At the study's accuracy (RMS {study['rms']:.4g} Pa): SPH's fastest {sph['run_s']:.4f} s ({sph['label']}), "
                  f"the grid's {g['run_s']:.4f} s ({g['label']}, RMS {g['rms']:.4g} Pa).", ""]
        L += ["| program | nodes / particles | steps | RMS (Pa) | run s | x study settings' time | compile s |",
              "|---|---|---|---|---|---|---|"]
        L += [f"| {r['label']} | {r['n']} | {r['steps']} | {r['rms']:.4g} | {r['run_s']:.4f} | {r['vs_study']:.4f} | "
              f"{r['compile_s']:.2f} |" for r in pr]
        L.append("")
    print(write_report(a.out, "grid", L, dict(rows=rows, machine=machine())))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
