"""``jaxsph advise SCENE --rms X``: the cheapest settings for an accuracy."""
from __future__ import annotations

import argparse
import json
import sys

from .common import (EXIT_OK, EXIT_UNSTABLE, Progress, _add_common, _float, _floats, _int,
                     _SCENE_FIELDS, _strs, _x64, build_scene, check_output_file)


def _space_from_args(args, dim):
    from ..advise import Space

    kw = {}
    if args.kernels:
        kw["kernels"] = tuple(args.kernels)
    if args.integrators:
        kw["integrators"] = tuple(args.integrators)
    if args.motion:
        if args.motion not in ("fixed", "moving", "both"):
            raise ValueError(f"--motion: got {args.motion!r}; valid values are fixed, moving and both")
        kw["motions"] = {"fixed": (False,), "moving": (True,), "both": (False, True)}[args.motion]
    if args.precisions:
        kw["dtypes"] = ("float64", "float32") if tuple(args.precisions) == ("both",) else tuple(args.precisions)
    if args.dx_factors:
        kw["dx_factors"] = tuple(args.dx_factors)
    if args.ratios:
        kw["ratios"] = tuple(args.ratios)
    if args.courant_fractions:
        kw["courant_fractions"] = tuple(args.courant_fractions)
    try:
        return Space(**kw)
    except ValueError as e:
        name = str(e).split(":", 1)[0]
        opt = {"kernels": "--kernels", "integrators": "--integrators", "dtypes": "--precisions",
               "dx_factors": "--dx-factors", "ratios": "--ratios", "courant_fractions": "--courant-fractions",
               "motions": "--motion"}.get(name, name)
        raise ValueError(f"{opt}:{str(e).split(':', 1)[1]}") from None


def cmd_advise(args) -> int:
    _x64()
    from ..advise import advice_dict, advise, plot_advice

    if (args.rms is None) == (args.eps_pre is None):
        raise ValueError("--rms/--eps-pre: give exactly one accuracy target (an RMS error in Pa, or an eps_pre)")
    metric, target = ("rms", args.rms) if args.rms is not None else ("eps_pre", args.eps_pre)
    if not target > 0:
        raise ValueError(f"--{metric.replace('_', '-')}: got {target:g}; expected a positive number")
    for opt, v, lo in (("--verify", args.verify, 1), ("--max-verify", args.max_verify, 1), ("--repeats", args.repeats, 1),
                       ("--calibration-runs", args.calibration_runs, 1)):
        if v < lo:
            raise ValueError(f"{opt}: got {v}; expected an integer >= {lo}")
    if args.plot:
        check_output_file("--plot", args.plot, ".png")
    scene = build_scene(argparse.Namespace(**{**vars(args), "alpha": None}))  # the law's alpha is applied after
    space = _space_from_args(args, scene.dim)
    prog = Progress(args.quiet or args.json, delay=0.0, every=5.0)
    adv = advise(scene, target, metric, space, verify=args.verify, max_verify=args.max_verify,
                 calibration_runs=args.calibration_runs, repeats=args.repeats, progress=prog.say)
    prog.close()
    out = advice_dict(adv, args.scene)
    if args.plot:
        plot_advice(adv, args.plot)
    unit = " Pa" if metric == "rms" else ""
    if not args.json:
        top = adv.winner or adv.best
        if adv.met:
            w = out["winner"]
            print(f"{scene.name}: {metric} <= {target:g}{unit} in the least run time:")
        else:
            w = out["best"]
            print(f"{scene.name}: no candidate in the searched ranges reaches {metric} <= {target:g}{unit}; the best found:")
        if top is not None:
            print(f"  settings     {top.candidate.label()}")
            print(f"  measured     {metric} {w[metric]:.4g}{unit}   run {w['run_s'] * 1e3:.3g} ms   "
                  f"({w['n_particles']} particles, {w['n_steps']} steps)")
            print(f"  predicted    {metric} {w['predicted']:.4g}{unit}   run {w['predicted_s'] * 1e3:.3g} ms")
            print(f"  command      {out['command']}")
        for r in out["runners_up"]:
            print(f"  runner-up    {r['kernel']} dx={r['dx']:g} h/dx={r['h_over_dx']:g} {r['integrator']} "
                  f"C={r['courant']:.4g} {'moving' if r['moving'] else 'fixed'} {r['dtype']}: {metric} {r[metric]:.4g}, "
                  f"{r['run_s'] * 1e3:.3g} ms")
        pe = adv.prediction_error
        if pe["error_median"] is not None:
            print(f"  prediction   measured/predicted error {pe['error_median']:.3g} (from {pe['error_min']:.3g} to "
                  f"{pe['error_max']:.3g}), time {pe['time_median']:.3g} ({pe['time_min']:.3g} to {pe['time_max']:.3g})")
        print(f"  searched     {adv.searched} candidates, {adv.predicted} predicted, {len(adv.verified)} run "
              f"({sum(r.role == 'calibration' for r in adv.verified)} to calibrate), {adv.seconds:.0f} s")
        if args.plot:
            print(f"  plot         {args.plot}")
    if args.alpha == "law" and top is not None:
        law = _law_at_winner(adv, top, args)
        out["law"] = law
        if not args.json:
            print(f"  law          alpha_Pi {law['alpha']:.4g} (beta_Pi {law['beta']:g}) at these settings: {metric} "
                  f"{law[metric]:.4g}{unit} against {law[metric + '_without']:.4g}{unit} without viscosity "
                  f"({100 * law['buys']:+.2f}%; the law expected {100 * law['expected_gain']:+.2f}% in eps_pre)")
    if args.json:
        print(json.dumps(out))
    if not adv.met:
        best = "nothing ran stably" if adv.best is None else f"the best found has {metric} {adv.best.value(metric):.4g}"
        print(f"jaxsph: no candidate reaches {metric} <= {target:g}; {best} ({adv.best.candidate.label() if adv.best else ''})",
              file=sys.stderr)
        return EXIT_UNSTABLE
    return EXIT_OK


def _law_at_winner(adv, top, args) -> dict:
    """What the viscosity law's α_Π buys at the advised settings: the winner's
    scene run with it and without viscosity (one run each), both errors."""
    from ..metrics import evaluate
    from ..solver import simulate
    from .common import law_for

    sc = top.candidate.scene(adv.scene)
    a, b, info = law_for(sc.replace(viscosity="monaghan"), args.quiet or args.json,
                         extrapolate=getattr(args, "extrapolate", False))
    with_law = evaluate(sc.replace(viscosity="monaghan", alpha=a, beta=b), simulate(sc.replace(
        viscosity="monaghan", alpha=a, beta=b)))
    off = sc.replace(viscosity="off")
    without = evaluate(off, simulate(off))
    m = adv.metric
    return dict(info, **{m: with_law[m], m + "_without": without[m], "buys": 1.0 - with_law[m] / without[m]})


def add_parser(sub):
    """The subcommand's parser (its ``func`` is set by :func:`jaxsph.cli.make_parser`)."""
    ad = sub.add_parser("advise", help="the cheapest settings that reach an accuracy (RMS or eps_pre)")
    from .. import scene as S
    from ..advise import refusal

    ok = [p for p, f in S.PRESETS.items() if refusal(f()) is None]  # what advise can advise on
    ad.add_argument("scene", help=f"a preset ({', '.join(ok)}) or a TOML file (no absorbing layer, jitter or CSPM: "
                    "the prediction is the lattice's dispersion)")
    ad.add_argument("--rms", type=_float("--rms"), help="the largest RMS pressure error wanted (Pa)")
    ad.add_argument("--eps-pre", dest="eps_pre", type=_float("--eps-pre"), help="the largest eps_pre wanted")
    ad.add_argument("--end-time", dest="end_time", type=_float("--end-time"), help="end time T (s)")
    ad.add_argument("--kernels", type=_strs("--kernels"), help="kernels searched (default cubic,quintic,gaussian)")
    ad.add_argument("--integrators", type=_strs("--integrators"), help="integrators searched (default symplectic,liu)")
    ad.add_argument("--motion", help="fixed, moving or both (default both)")
    ad.add_argument("--precisions", type=_strs("--precisions"),
                    help="float64, float32, float64,float32 or both (default both)")
    ad.add_argument("--dx-factors", dest="dx_factors", type=_floats("--dx-factors"),
                    help="spacings searched, as multiples of the scene's dx (default 0.5,...,16)")
    ad.add_argument("--ratios", type=_floats("--ratios"), help="h/dx values searched")
    ad.add_argument("--courant-fractions", dest="courant_fractions", type=_floats("--courant-fractions"),
                    help="symplectic Courant numbers searched, as fractions of the stability limit")
    ad.add_argument("--verify", type=_int("--verify"), default=3, help="stop once this many real runs meet the target")
    ad.add_argument("--max-verify", dest="max_verify", type=_int("--max-verify"), default=10,
                    help="at most this many verification runs")
    ad.add_argument("--calibration-runs", dest="calibration_runs", type=_int("--calibration-runs"), default=3)
    ad.add_argument("--repeats", type=_int("--repeats"), default=5, help="timed runs per candidate (median)")
    ad.add_argument("--plot", metavar="FILE.png", help="predicted and measured error against run time")
    ad.add_argument("--json", action="store_true", help="print one JSON object and nothing else")
    ad.add_argument("--alpha", choices=["law"], help="law: also report what the viscosity law's alpha_Pi buys at the "
                    "advised settings (two more runs)")
    ad.add_argument("--extrapolate", action="store_true", help="with --alpha law: evaluate the law outside its fit "
                    "(default: read it at the nearest fitted setting; refuse a setting the map never ran)")
    ad.set_defaults(**{k: None for k in _SCENE_FIELDS + ("beta", "viscosity", "absorber") if k != "end_time"},
                    float32=False)
    _add_common(ad)
    return ad
