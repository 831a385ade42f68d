"""``jaxsph calibrate SCENE``: α_Π and β_Π by gradient, with what the scene can identify."""
from __future__ import annotations

import argparse
import json

from .gas import add_gas_options, cmd_calibrate_gas, is_gas
from .common import (EXIT_OK, Progress, _add_common, _add_scene_options, _float, _floats, _int, _strs, _x64,
                     build_scene, check_input_file, check_output_file)


def _grid(s: str):
    try:
        na, nb = (int(v) for v in s.lower().split("x"))
    except ValueError:
        raise ValueError(f"--landscape-grid: got {s!r}; expected AxB with whole numbers, e.g. 9x5") from None
    if na < 2 or nb < 1 or na * nb > 10_000:
        raise ValueError(f"--landscape-grid: got {s!r}; expected A >= 2, B >= 1 and A*B <= 10000")
    return na, nb


def _starts(text: str) -> list:
    """``--starts 'A,B;A,B'``: the starting points, parsed like ``--start``
    (their range is checked by :func:`~jaxsph.calibration.calibrate_starts`)."""
    out = []
    for part in text.split(";"):
        try:
            pair = _floats("--starts")(part)
        except argparse.ArgumentTypeError:
            pair = ()
        if len(pair) != 2:
            raise ValueError(f"--starts: got {part!r} in {text!r}; expected ALPHA,BETA pairs separated by ';', "
                             f"e.g. '0,0.5;0.1,1'")
        out.append(pair)
    return out


def cmd_calibrate(args) -> int:
    if is_gas(args):
        return cmd_calibrate_gas(args)
    if args.mode is None:
        args.mode = "forward"
    if args.lr is None:
        args.lr = 2.0
    _x64()
    import numpy as np

    from ..calibration import _check_free, _check_mode, _optimizer, calibrate, calibrate_starts, landscape, load_target

    scene = build_scene(args, viscous=True)
    free = _check_free(tuple(f.strip() for f in args.free.split(",") if f.strip()))
    start = None
    if args.start is not None:
        if len(args.start) != 2:
            raise ValueError(f"--start: got {args.start!r}; expected ALPHA,BETA")
        start = args.start
    starts = _starts(args.starts) if args.starts is not None else None
    if starts is not None:
        for opt, given in (("--start", args.start is not None), ("--history", bool(args.history)),
                           ("--resume", args.resume)):
            if given:
                raise ValueError(f"--starts: cannot be combined with {opt} (several starts keep no history file; "
                                 f"calibrate one start with {opt})")
    robust = _robust_scenes(scene, args)
    _optimizer(args.optimizer, args.lr if args.lr > 0 else 1.0, 1)  # its name, before any file is read
    _check_mode(args.mode)
    if args.resume and not args.history:
        raise ValueError("--resume: needs --history FILE (the history to continue)")
    if args.overwrite and not args.history:
        raise ValueError("--overwrite: replaces the --history FILE; give --history")
    if args.history:
        from ..calibration import check_history

        check_output_file("--history", args.history)
        try:
            check_history(args.history, args.resume, args.overwrite)
        except ValueError as e:
            raise ValueError("--" + str(e)) from None
    grid = _grid(args.landscape_grid)
    if args.plot:
        check_output_file("--plot", args.plot, ".png")
    target = None
    if args.target:
        check_input_file("--target", args.target)
        target = load_target(args.target)
    prog = Progress(args.quiet or args.json, delay=0.0)
    last = {}

    def show(rec):
        last.update(rec)
        g = ", ".join(f"d/d{n} {v:.3e}" for n, v in rec["grad"].items())
        prog.update(rec["iteration"] + 1, args.iterations, "iteration",
                    f"alpha {rec['alpha']:.5f} beta {rec['beta']:.4f} eps_pre {rec['eps_pre']:.6e} ({g})")

    if robust is not None:
        return _robust(robust, free, start, args, prog, show)
    cals = None
    if starts is not None:
        cals = calibrate_starts(scene, starts, free=free, optimizer=args.optimizer, learning_rate=args.lr,
                                iterations=args.iterations, mode=args.mode, target=target, force_free=args.force_free,
                                callback=lambda k, rec: show(rec) if k == len(starts) - 1 else None)
        cal = min(cals, key=lambda c: c.eps_pre)
    else:
        cal = calibrate(scene, free=free, start=start, optimizer=args.optimizer, learning_rate=args.lr,
                        iterations=args.iterations, mode=args.mode, target=target, history=args.history,
                        resume=args.resume, force_free=args.force_free, callback=show, overwrite=args.overwrite)
    prog.close()

    def summary(c):
        return dict(alpha=c.alpha, beta=c.beta, eps_pre=c.eps_pre, eps_pre_start=c.eps_pre_start,
                    iterations=c.iterations, converged=c.converged, stop=c.stop, free=list(c.free),
                    calibrated=list(c.calibrated),
                    identifiability={i.name: i.as_dict() for i in c.identifiability}, resumed_from=c.resumed_from,
                    history=[{k: r[k] for k in ("iteration", "alpha", "beta", "eps_pre", "grad")} for r in c.history])

    out = summary(cal)
    if getattr(args, "law", None):
        out["law"] = args.law  # the start came from the viscosity law
    if cals is not None:
        out["starts"] = [dict(start=list(s), **summary(c)) for s, c in zip(starts, cals)]
    if args.plot:
        from ..plotting import plot_calibration

        na, nb = grid
        amax = max(0.1, 1.5 * max(r["alpha"] for r in cal.history))
        bmax = max(2.0, 1.2 * max(r["beta"] for r in cal.history))
        A, B = np.linspace(0, amax, na), np.linspace(0, bmax, nb)
        E = landscape(scene, A, B, target) if "beta" in cal.free or nb > 1 else None
        plot_calibration(cal.history, args.plot, None if E is None else (A, B, E), title=scene.name,
                         identifiability=cal.identifiability, start=(cal.alpha, cal.beta))
    if args.json:
        print(json.dumps(out))
    else:
        print(f"{scene.name}: calibrated {', '.join(cal.calibrated) if cal.iterations else 'nothing'} in "
              f"{cal.iterations} iterations ({args.mode} mode)")
        for i in cal.identifiability:
            print("  " + _identifiability_line(i, cal))
        if cals is not None:
            for s0, c in zip(starts, cals):
                print(f"  from ({s0[0]:g}, {s0[1]:g}): alpha_Pi {c.alpha:.5f}   beta_Pi {c.beta:.4f}   "
                      f"eps_pre {c.eps_pre:.6e}   {'converged' if c.converged else 'not converged'}")
            print("  best:")
        print(f"  alpha_Pi {cal.alpha:.5f}   beta_Pi {cal.beta:.4f}")
        print(f"  eps_pre  {cal.eps_pre:.6e}  (start {cal.eps_pre_start:.6e}, "
              f"{100 * (1 - cal.eps_pre / cal.eps_pre_start):.2f}% lower)")
        print(f"  {cal.stop}")
        if args.history:
            print(f"  history  {args.history}")
        if args.plot:
            print(f"  plot     {args.plot}")
    return EXIT_OK


def _robust_scenes(scene, args):
    """The scenes of a robust calibration (``--also``, ``--omegas``), or None."""
    import dataclasses

    if not args.also and not args.omegas:
        if args.robust is not None:
            raise ValueError("--robust: calibrates one alpha for several scenes; give --also SCENES or --omegas")
        return None
    for opt, given in (("--starts", args.starts is not None), ("--history", bool(args.history)),
                       ("--resume", args.resume), ("--target", bool(args.target)), ("--plot", bool(args.plot))):
        if given:
            raise ValueError(f"--also/--omegas: cannot be combined with {opt} (a robust calibration of several "
                             f"scenes keeps none)")
    from ..calibration import OBJECTIVES
    from .common import build_scene

    if (args.robust or "mean") not in OBJECTIVES:
        raise ValueError(f"--robust: got {args.robust!r}; valid objectives are {', '.join(OBJECTIVES)}")
    scenes = [scene] + [build_scene(argparse.Namespace(**{**vars(args), "scene": name}), viscous=True)
                        for name in (args.also or ())]
    if args.omegas:
        for w in args.omegas:
            if not w > 0:
                raise ValueError(f"--omegas: got {w:g}; expected angular frequencies > 0 (rad/s)")
        band = []
        for sc in scenes:
            if not sc.sources:
                raise ValueError(f"--omegas: the scene {sc.name!r} has no sources whose frequency could vary")
            f0 = sc.sources[0].omega
            band += [sc.replace(sources=tuple(dataclasses.replace(s, omega=s.omega * w / f0) for s in sc.sources))
                     for w in args.omegas]
        scenes = band
    if len(scenes) < 2:
        raise ValueError("--also/--omegas: a robust calibration needs at least two scenes or frequencies")
    return scenes


def _robust(scenes, free, start, args, prog, show) -> int:
    from ..calibration import calibrate_robust

    cal = calibrate_robust(scenes, objective=args.robust or "mean", free=free, start=start, optimizer=args.optimizer,
                           learning_rate=args.lr, iterations=args.iterations, mode=args.mode,
                           force_free=args.force_free, callback=show)
    prog.close()

    def label(sc):
        return sc.name + (f" (omega {sc.sources[0].omega:g} rad/s)" if args.omegas else "")

    out = dict(alpha=cal.alpha, beta=cal.beta, objective=cal.objective, value=cal.value, value_start=cal.value_start,
               scenes=[dict(scene=label(sc), eps_pre=e, eps_pre_start=e0)
                       for sc, e, e0 in zip(scenes, cal.eps_pre, cal.eps_pre_start)],
               iterations=cal.iterations, converged=cal.converged, stop=cal.stop, free=list(cal.free),
               calibrated=list(cal.calibrated), identifiability={i.name: i.as_dict() for i in cal.identifiability},
               history=[{k: r[k] for k in ("iteration", "alpha", "beta", "eps_pre", "grad", "eps_pre_scenes")}
                        for r in cal.history])
    if getattr(args, "law", None):
        out["law"] = args.law
    if args.json:
        print(json.dumps(out))
        return EXIT_OK
    print(f"{len(scenes)} scenes: calibrated {', '.join(cal.calibrated) if cal.iterations else 'nothing'} for the "
          f"{cal.objective} eps_pre in {cal.iterations} iterations ({args.mode} mode)")
    for i in cal.identifiability:
        print("  " + _identifiability_line(i, cal))
    print(f"  alpha_Pi {cal.alpha:.5f}   beta_Pi {cal.beta:.4f}   {cal.objective} eps_pre {cal.value:.6e} "
          f"(start {cal.value_start:.6e})")
    for sc, e, e0 in zip(scenes, cal.eps_pre, cal.eps_pre_start):
        print(f"  {label(sc):40s} eps_pre {e:.6e}  (start {e0:.6e}, {100 * (1 - e / e0):+.2f}%)")
    print(f"  {cal.stop}")
    return EXIT_OK


def _identifiability_line(i, cal) -> str:
    from ..identify import THRESHOLD, TOLERANCE

    sym = {"alpha": "alpha_Pi", "beta": "beta_Pi"}[i.name]
    s = "inf (a range end is unstable)" if i.sensitivity == float("inf") else f"{100 * i.sensitivity:.3g}%"
    if i.held:
        return (f"{sym:9s} not identifiable on this scene: its range moves eps_pre by {s} (< {100 * THRESHOLD:g}%); "
                f"held at {getattr(cal, i.name):g} (--force-free frees it)")
    unc = "" if i.uncertainty is None else (f", +- {i.uncertainty:.3g} (eps_pre within {100 * TOLERANCE:g}% of "
                                            f"its minimum)")
    tag = "identifiable" if i.identifiable else "not identifiable, forced free"
    return f"{sym:9s} {tag}: its range moves eps_pre by {s}{unc}"


def add_parser(sub):
    """The subcommand's parser (its ``func`` is set by :func:`jaxsph.cli.make_parser`)."""
    c = sub.add_parser("calibrate", help="fit alpha_Pi, beta_Pi by gradient descent on eps_pre")
    _add_scene_options(c)
    c.add_argument("--free", default="alpha,beta", help="parameters to fit: alpha, beta or alpha,beta")
    c.add_argument("--start", type=_floats("--start"), help="starting point ALPHA,BETA (default the scene's)")
    c.add_argument("--starts", help="several starting points 'A,B;A,B;...', calibrated together as lanes of one "
                                    "program; reports each and the best (no --history)")
    c.add_argument("--optimizer", default="adam", help="adam (default), sgd, adabelief, rmsprop, lion")
    c.add_argument("--lr", type=_float("--lr"),
                   help="learning rate in scaled units (alpha/0.01, beta/0.5; default 2; the gas tubes': 0.5)")
    c.add_argument("--iterations", type=_int("--iterations"), default=40,
                   help="at most this many (default 40); it stops early when the secant's estimate of the distance "
                        "to the minimum is under 1e-4 in alpha_Pi and 5e-3 in beta_Pi, and says whether it converged")
    c.add_argument("--mode", help="gradient mode: forward (the acoustic scenes' default) or reverse (the gas tubes')")
    c.add_argument("--target", metavar="FILE.npz", help="fit a reference (jaxsph run --save output) instead of theory")
    c.add_argument("--force-free", dest="force_free", action="store_true",
                   help="keep free a parameter the scene cannot identify (default: held at its start)")
    c.add_argument("--history", metavar="FILE.jsonl", help="write every iteration, synced, to this new file "
                   "(an existing one: --resume continues it, --overwrite replaces it)")
    c.add_argument("--resume", action="store_true", help="continue after the last complete line of --history")
    c.add_argument("--overwrite", action="store_true", help="replace an existing --history file")
    c.add_argument("--plot", metavar="FILE.png", help="eps_pre and parameters per iteration, path over the landscape")
    c.add_argument("--landscape-grid", dest="landscape_grid", default="9x5", help="landscape grid for --plot, AxB")
    c.add_argument("--also", type=_strs("--also"), metavar="SCENES",
                   help="more scenes (comma-separated presets or TOML files, the same options): one alpha for all")
    c.add_argument("--omegas", type=_floats("--omegas"), metavar="W1,W2,...",
                   help="a band of source angular frequencies (rad/s), the lanes of one program: one alpha for the scene at each")
    c.add_argument("--robust", help="with --also/--omegas: minimise the mean (default) or the worst eps_pre")
    c.add_argument("--weight", type=_float("--weight"),
                   help="gas scenes: the objective's weight on the excess total variation of u (default 0.02)")
    c.add_argument("--json", action="store_true")
    add_gas_options(c)
    _add_common(c)
    return c
