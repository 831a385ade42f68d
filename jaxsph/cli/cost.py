"""``jaxsph cost [PRESET]``: what accuracy costs in time."""
from __future__ import annotations

import os

from .gas import GAS_SCENES, cmd_cost_gas, is_gas
from .common import (EXIT_OK, Progress, Unstable, _add_common, _int, _x64, check_output_dir)


def cmd_cost(args) -> int:
    if is_gas(args):
        return cmd_cost_gas(args)
    _x64()
    import csv
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .. import scene as S
    from ..advise import advised, refusal
    from ..cost import accuracy_cost, fdtd_front, halving_cost, headline, plot_dispersion, scaling, stability_table
    from ..io import atomic_savefig, atomic_write_text

    if args.repeats < 1:
        raise ValueError(f"--repeats: got {args.repeats}; expected an integer >= 1 (runs timed per setting)")
    presets = [args.scene] if args.scene != "all" else ["propagation", "interference"]
    from ..cost import check_preset

    for preset in presets:
        check_preset(preset, args.quick)  # every variant a valid scene, before anything is compiled
    check_output_dir("--out", args.out)
    prog = Progress(args.quiet, delay=0.0)

    def show(k, n, label):
        prog.update(k, n, "settings", label)

    allrows, gridrows, md = [], [], []
    for preset in presets:
        prog.close()
        prog = Progress(args.quiet, delay=0.0)  # each stage its own rate and time left
        rows = accuracy_cost(preset, quick=args.quick, repeats=args.repeats, progress=show)
        allrows += rows
        grid = fdtd_front(preset, quick=args.quick, repeats=args.repeats, progress=show) if preset in (
            "propagation", "interference") else []
        gridrows += grid
        ref, best = headline(rows)
        hc = halving_cost(rows)
        why = refusal(S.PRESETS[preset]())
        adv = None
        if why is None:
            prog.say(f"{preset}: jaxsph advise at the study's RMS {ref['rms']:.4g} Pa")
            adv = advised(preset, ref["rms"], quick=args.quick, repeats=args.repeats, progress=prog.say)
        fig, ax = plt.subplots(figsize=(8, 5.5))
        if adv is not None and adv.winner is not None:
            w = adv.winner
            ax.loglog([w.run_s], [w.rms], "*", color="C1", ms=16, zorder=5,
                      label=f"advised (jaxsph advise): {w.candidate.label()}")
        for q, col in ((2, "C2"), (4, "C4")):
            g = sorted((r for r in grid if r["order"] == q), key=lambda r: r["run_s"])
            if g:
                ax.loglog([r["run_s"] for r in g], [r["rms"] for r in g], "s-", color=col, ms=4, lw=1,
                          label=f"grid baseline: FDTD order {q}")
        for r in rows:
            ax.loglog(r["run_s"], r["rms"], "o" if r["stable"] else "x", color="C3" if r["pareto"] else "C0", ms=5)
            ax.annotate(r["label"], (r["run_s"], r["rms"]), fontsize=6, xytext=(3, 2), textcoords="offset points")
        front = sorted((r for r in rows if r["pareto"]), key=lambda r: r["run_s"])
        ax.loglog([r["run_s"] for r in front], [r["rms"] for r in front], "-", color="C3", lw=1, label="Pareto front")
        ax.set_xlabel("run time (s, median)")
        ax.set_ylabel("RMS pressure error (Pa)")
        ax.set_title(f"{preset}: accuracy against cost")
        ax.legend(loc="best")
        ax.grid(alpha=0.3, which="both")
        fig.tight_layout()
        atomic_savefig(fig, os.path.join(args.out, f"cost_{preset}.png"), dpi=110)
        plt.close(fig)
        md.append(f"### {preset}")
        md.append("")
        md.append(f"At the study's settings: RMS {ref['rms']:.4g} Pa (eps_pre {ref['eps_pre']:.4e}) in {ref['run_s']:.3f} s. "
                  f"Least time to that accuracy: **{best['run_s']:.3f} s with {best['label']}** "
                  f"(RMS {best['rms']:.4g} Pa, {ref['run_s'] / best['run_s']:.2f}x faster).")
        if hc:
            md.append(f"Along the Pareto front, halving the RMS error costs x{hc:.2f} in time.")
        if adv is None:
            md.append(f"Advised: jaxsph advise does not apply to this preset ({why.split(';')[0]}).")
        elif adv.winner is not None:
            w = adv.winner
            md.append(f"Advised (`jaxsph advise {preset} --rms {ref['rms']:.4g}`, every factor at once): "
                      f"**{w.run_s * 1e3:.3g} ms with {w.candidate.label()}** (RMS {w.rms:.4g} Pa, "
                      f"{ref['run_s'] / w.run_s:.0f}x faster than the study's settings; predicted RMS "
                      f"{w.predicted_rms:.4g} Pa).")
        else:
            md.append(f"Advised: no candidate of the searched ranges reached RMS {ref['rms']:.4g} Pa.")
        gok = [r for r in grid if r["stable"] and r["rms"] <= ref["rms"] * (1 + 1e-9)]
        if gok:
            gb = min(gok, key=lambda r: r["run_s"])
            md.append(f"The grid baseline reaches that accuracy in {gb['run_s']:.4f} s with {gb['label']} "
                      f"(RMS {gb['rms']:.4g} Pa): {best['run_s'] / gb['run_s']:.2f}x the speed of SPH's best.")
        vis = next((r for r in rows if r["factor"] == "viscosity" and r.get("calibration_s") is not None), None)
        if vis:
            md.append(f"The viscosity point's alpha_Pi = {vis['alpha']:.4g} was calibrated by gradient on this preset "
                      f"(beta_Pi = 0.5, forward mode): one value + gradient {vis['gradient_s']:.3f} s, the whole "
                      f"calibration {vis['calibration_s']:.1f} s (compiles included).")
        md.append("")
        md.append("| factor | setting | particles | steps | RMS (Pa) | eps_pre | run s | compile s | Pareto |")
        md.append("|---|---|---|---|---|---|---|---|---|")
        for r in rows:
            md.append(f"| {r['factor']} | {r['label']} | {r['n_particles']} | {r['n_steps']} | {r['rms']:.4g} | "
                      f"{r['eps_pre']:.4e} | {r['run_s']:.3f} | {r['compile_s']:.2f} | {'yes' if r['pareto'] else ''}"
                      f"{'' if r['stable'] else ' (unstable)'} |")
        if grid:
            md += ["", "| grid baseline | nodes | steps | C | RMS (Pa) | eps_pre | run s | compile s |",
                   "|---|---|---|---|---|---|---|---|"]
            md += [f"| {r['label']} | {r['n_particles']} | {r['n_steps']} | {r['courant']:.3g} | {r['rms']:.4g} | "
                   f"{r['eps_pre']:.4e} | {r['run_s']:.4f} | {r['compile_s']:.2f} |" for r in grid]
        md.append("")
    if gridrows:
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=list(gridrows[0]))
        w.writeheader()
        w.writerows(gridrows)
        atomic_write_text(os.path.join(args.out, "grid.csv"), buf.getvalue())
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(allrows[0]))
    w.writeheader()
    w.writerows(allrows)
    atomic_write_text(os.path.join(args.out, "cost.csv"), buf.getvalue())
    plot_dispersion(os.path.join(args.out, "dispersion.png"))
    if not args.quick:
        prog.close()
        prog = Progress(args.quiet, delay=0.0)
        st = stability_table(progress=show)
        md += ["### Stability limits (pulse scene, 2.5 s, energy growth <= 1%, fixed particles)", "",
               "| kernel | integrator | viscosity | analysed limit | measured by bisection |", "|---|---|---|---|---|"]
        md += [f"| {r['kernel']} | {r['integrator']} | {r['viscosity']} | {r['analysed']:.4g}"
               f"{' (weakly unstable everywhere: practical limit, fastest mode +1%)' if r['weakly_unstable'] else ''} | "
               f"{r['measured']:.4g} |" for r in st]
        md.append("")
        prog.close()
        prog = Progress(args.quiet, delay=0.0)
        sc_rows = scaling(progress=show)
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=list(sc_rows[0]))
        w.writeheader()
        w.writerows(sc_rows)
        atomic_write_text(os.path.join(args.out, "scaling.csv"), buf.getvalue())
        md += ["### Scaling (pulse scene, fixed particles, float64)", "",
               "| particles | time per step (us) | compiled memory (MiB) |", "|---|---|---|"]
        md += [f"| {r['n_particles']} | {1e6 * r['s_per_step']:.1f} | {r['memory_bytes'] / 2**20:.1f} |" for r in sc_rows]
    prog.close()
    atomic_write_text(os.path.join(args.out, "cost.md"), "\n".join(md) + "\n")
    print("\n".join(md))
    bad = [r for r in allrows + gridrows if not r["stable"]]
    if bad:  # every variant is meant to be stable (Courant numbers below each integrator's limit): exit 3, as all do
        raise Unstable(f"{len(bad)} of {len(allrows) + len(gridrows)} settings went unstable (their rows say "
                       f"stable = False, kept off the Pareto front): " + ", ".join(r["label"] for r in bad))
    return EXIT_OK


def add_parser(sub):
    """The subcommand's parser (its ``func`` is set by :func:`jaxsph.cli.make_parser`)."""
    co = sub.add_parser("cost", help="what accuracy costs in time (error against run time, Pareto front)")
    from ..cost import COST_PRESETS

    full = [p for p, m in COST_PRESETS.items() if m == "full"]
    quick = [p for p, m in COST_PRESETS.items() if m == "quick"]
    co.add_argument("scene", nargs="?", default="all", choices=["all", *COST_PRESETS, *GAS_SCENES, "steepening"],
                    help=f"a preset ({', '.join(full)}; with --quick also {', '.join(quick)}), a gas tube "
                         f"({', '.join(GAS_SCENES)}), the steepening sine, or all (the default: propagation and "
                         "interference, the study's scenes)")
    co.add_argument("--quick", action="store_true", help="end time / 10 and fewer variants")
    co.add_argument("--repeats", type=_int("--repeats"), default=3)
    co.add_argument("--out", default="cost", metavar="DIR")
    _add_common(co)
    return co
