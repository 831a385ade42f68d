"""``jaxsph map SCENE``: the calibrated α_Π over a grid of settings, and the law fitted to it."""
from __future__ import annotations

import json
import os
from types import MappingProxyType

from .gas import cmd_map_gas, is_gas
from .common import (EXIT_OK, Progress, Unstable, _add_common, cluster_client, _float, _floats, _int, _ints, _scene_help, _strs, _x64,
                     check_output_dir)

_BOOLS = MappingProxyType({"true": (True,), "moving": (True,), "false": (False,), "fixed": (False,),
                           "both": (True, False)})


def _bools(s):
    import argparse

    try:
        return tuple(dict.fromkeys(v for x in s.split(",") if x.strip() for v in _BOOLS[x.strip().lower()]))
    except KeyError:
        raise argparse.ArgumentTypeError(f"--motion: expected moving and/or fixed (comma-separated), got {s!r}") from None


def _base(args):
    from ..scene import PRESETS, load_scene
    from .common import check_input_file

    over = {"end_time": args.end_time} if args.end_time is not None else {}
    if args.float32:
        over["dtype"] = "float32"
    if args.scene in PRESETS:
        return (args.scene, over) if over else args.scene
    if args.scene.endswith(".toml") or os.path.exists(args.scene):
        check_input_file("scene", args.scene)
        sc = load_scene(args.scene)
        return sc.replace(**over) if over else sc
    raise ValueError(f"scene: got {args.scene!r}; valid scenes are {sorted(PRESETS)} or a TOML file")


def cmd_map(args) -> int:
    if is_gas(args):
        return cmd_map_gas(args)
    if args.m_particles is not None or args.iterations is not None:
        raise ValueError(f"{'--particles' if args.m_particles is not None else '--iterations'}: an option of the "
                         f"gas scenes' map (sod, noh, strong_tube, steepening), not of {args.scene!r}")
    if args.m_amplitude is not None or args.periods is not None:
        raise ValueError(f"{'--amplitude' if args.m_amplitude is not None else '--periods'}: an option of the "
                         f"steepening sine's map, not of {args.scene!r}")
    _x64()
    from ..io import atomic_write_csv, atomic_write_text
    from ..viscosity_law import fit_law
    from ..viscosity_map import MAP_COLUMNS, MapGrid, point_scene, viscosity_map

    grid = MapGrid.of(dx=args.m_dx, h_ratio=args.h_ratio, kernel=args.m_kernel, courant=args.m_courant,
                      integrator=args.m_integrator, moving=args.m_moving, jitter=args.m_jitter, omega=args.omega,
                      dim=args.m_dim)
    base = _base(args)
    if not (args.beta >= 0):
        raise ValueError(f"--beta: got {args.beta!r}; expected a number >= 0")
    for s in grid.points():
        point_scene(base, s, args.beta)  # every point valid before anything runs
    if args.resume and not args.out:
        raise ValueError("--resume: continues the map in --out DIR; give --out")
    if args.out:
        check_output_dir("--out", args.out)
    client = cluster_client(args.cluster) if args.cluster else None
    prog = Progress(args.quiet or args.json)
    journal = os.path.join(args.out, "points.jsonl") if args.out else None
    try:
        rows = viscosity_map(base, grid, beta=args.beta, journal=journal, resume=args.resume, client=client,
                             free_beta=args.free_beta, progress=lambda d, n: prog.update(d, n, "points"))
    finally:
        if client is not None:
            client.close()
    prog.close()
    ok = [r for r in rows if r["status"] == "ok"]
    law = None
    try:
        law = fit_law(rows) if ok else None
    except ValueError as e:
        law_error = str(e)
    else:
        law_error = None
    if args.out:
        atomic_write_csv(os.path.join(args.out, "map.csv"), rows, MAP_COLUMNS)
        if law is not None:
            atomic_write_text(os.path.join(args.out, "law.json"), json.dumps(law.to_dict(), indent=1))
        from ..plotting import plot_map

        plot_map(rows, os.path.join(args.out, "map.png"), law=law, title=f"viscosity map: {rows[0]['scene']}")
    bad = [r for r in rows if r["status"].startswith("unstable")]
    if args.json:
        print(json.dumps(dict(rows=rows, law=None if law is None else law.to_dict(), law_error=law_error)))
        return _unstable(bad, len(rows))
    held = (f"beta_Pi = {args.beta:g} held where the scene cannot identify it, calibrated with alpha_Pi where it can"
            if args.free_beta else f"beta_Pi = {args.beta:g} held")
    print(f"{rows[0]['scene']}: {len(rows)} points, {held}")
    print("  (ppw: particles per wavelength; alpha*: the calibrated alpha_Pi, +- where eps_pre rises 0.1%; eps: eps_pre "
          "at alpha* and at 0; gain: 1 - their ratio; S_beta: how much beta_Pi's range moves eps_pre, as calibrate "
          "prints it)")
    print(f"  {'kernel':8s} {'d':>1s} {'dx':>6s} {'h/dx':>5s} {'C':>6s} {'ppw':>7s} {'alpha*':>8s} {'+-':>7s} "
          f"{'eps(alpha*)':>11s} {'eps(0)':>11s} {'gain':>6s} {'S_beta':>8s}" + (f" {'beta*':>6s}" if args.free_beta else ""))
    for r in rows:
        if r["status"] != "ok":
            print(f"  {r['kernel']:8s} {r['dim']:1d} {r['dx']:6.3g} {r['h_ratio']:5.3g} {r['courant']:6.3g} {r['ppw']:7.4g}  "
                  f"{r['status']}")
            continue
        u = r["alpha_uncertainty"]
        print(f"  {r['kernel']:8s} {r['dim']:1d} {r['dx']:6.3g} {r['h_ratio']:5.3g} {r['courant']:6.3g} {r['ppw']:7.4g} "
              f"{r['alpha_star']:8.4f} {(u if u is not None else float('nan')):7.4f} {r['eps_star']:11.5e} "
              f"{r['eps_zero']:11.5e} {100 * r['gain']:5.2f}% {100 * (r['beta_sensitivity'] or float('nan')):7.2g}%"
              + ((f" {r['beta']:6.3g}" if r["beta_free"] else f" {'held':>6s}") if args.free_beta else ""))
    ok_rows = [r for r in rows if r["status"] == "ok"]
    loose = [r for r in ok_rows if r.get("converged") is False]
    if ok_rows:
        print(f"  {len(ok_rows) - len(loose)} of {len(ok_rows)} points converged"
              + ("".join(f"; dx={r['dx']:g} h/dx={r['h_ratio']:g} C={r['courant']:g}: {r['stop']}" for r in loose)))
    if law_error:
        print(f"  no law: {law_error}")
    elif law is not None:
        for kind, f in law.fits.items():
            if f["alpha_coef"] is None:
                print(f"  law ({kind}): alpha = 0 ({f['note']})")
            else:
                print(f"  law ({kind}): {len(f['alpha_coef'])} coefficients over {f['n']} points, alpha residual "
                      f"RMS {f['alpha_rms']:.4f}, gain residual RMS {100 * f['gain_rms']:.2f}%")
        for kind, why in law.unfitted.items():
            print(f"  no law ({kind}): {why}")
    if args.out:
        print(f"  written {os.path.join(args.out, 'map.csv')}, map.png" + (", law.json" if law else "")
              + " (points.jsonl: the journal --resume reads)")
    return _unstable(bad, len(rows))


def _unstable(bad, n) -> int:
    """Exit 3 when some point went unstable (its row written, with its status), as every subcommand."""
    if bad:
        which = "; ".join(f"dx={r['dx']:g} h/dx={r['h_ratio']:g} C={r['courant']:g}: {r['status']}" for r in bad)
        raise Unstable(f"{len(bad)} of {n} map points cannot be trusted (their rows say so): {which}")
    return EXIT_OK


def add_parser(sub):
    """The subcommand's parser (its ``func`` is set by :func:`jaxsph.cli.make_parser`)."""
    m = sub.add_parser("map", help="the calibrated alpha_Pi over a grid of settings, and the law fitted to it")
    m.add_argument("scene", help=_scene_help())
    m.add_argument("--dx", dest="m_dx", type=_floats("--dx"), help="comma-separated spacings (m); h scales with each "
                   "(--h-ratio, default the scene's h/dx), as every subcommand's --dx keeps h/dx")
    m.add_argument("--h-ratio", dest="h_ratio", type=_floats("--h-ratio"), help="comma-separated h/dx values")
    m.add_argument("--kernel", dest="m_kernel", type=_strs("--kernel"), help="comma-separated kernels")
    m.add_argument("--courant", dest="m_courant", type=_floats("--courant"), help="comma-separated Courant numbers")
    m.add_argument("--integrator", dest="m_integrator", type=_strs("--integrator"), help="liu and/or symplectic")
    g = m.add_mutually_exclusive_group()
    g.add_argument("--moving", dest="m_moving", action="store_const", const=(True,),
                   help="Lagrangian particles (as run's --moving)")
    g.add_argument("--fixed", dest="m_moving", action="store_const", const=(False,),
                   help="particles fixed at their sites (as run's --fixed)")
    g.add_argument("--motion", dest="m_moving", type=_bools, help="moving, fixed or both, as an axis (moving,fixed)")
    m.add_argument("--jitter", dest="m_jitter", type=_floats("--jitter"), help="comma-separated jitters (fractions of dx)")
    m.add_argument("--omega", type=_floats("--omega"), help="comma-separated source angular frequencies (rad/s)")
    m.add_argument("--dim", dest="m_dim", type=_ints("--dim"),
                   help="comma-separated dimensions 1, 2, 3: a 1D plane-wave scene in a periodic strip")
    m.add_argument("--beta", type=_float("--beta"), default=0.5, help="beta_Pi, held (default 0.5)")
    m.add_argument("--free-beta", dest="free_beta", action="store_true",
                   help="calibrate beta_Pi with alpha_Pi at points whose beta_Pi is identifiable (held elsewhere)")
    m.add_argument("--end-time", dest="end_time", type=_float("--end-time"), help="end time T (s) of every point")
    m.add_argument("--float32", action="store_true", help="run in float32 (default float64)")
    m.add_argument("--out", metavar="DIR", help="write DIR/map.csv, DIR/map.png, DIR/law.json (and the journal)")
    m.add_argument("--resume", action="store_true", help="continue the map in --out DIR, keeping its finished points")
    m.add_argument("--cluster", metavar="tcp://HOST:PORT", help="run the points on this Dask scheduler's workers")
    m.add_argument("--particles", dest="m_particles", type=_ints("--particles"),
                   help="gas tubes: comma-separated particle counts left of the diaphragm (default 80,160)")
    m.add_argument("--iterations", type=_int("--iterations"),
                   help="gas tubes: calibration iterations per point (default 25)")
    m.add_argument("--amplitude", dest="m_amplitude", type=_floats("--amplitude"),
                   help="steepening: comma-separated velocity amplitudes u0 (m/s; default 0.0344,0.344,3.44,34.4)")
    m.add_argument("--periods", type=_float("--periods"),
                   help="steepening: wavelengths every point travels (default 3)")
    m.add_argument("--json", action="store_true")
    _add_common(m)
    return m
