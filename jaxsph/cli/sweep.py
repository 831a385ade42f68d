"""``jaxsph sweep SCENE``: ε_pre over Courant numbers, α, β, spacings, kernels, integrators."""
from __future__ import annotations

import json
import os

from .common import (DEFAULT_BETA, DX_HELP, EXIT_OK, Progress, Unstable, _add_common, _alphas, _float, _floats, _scene_help,
                     _SCENE_FIELDS, _strs, _x64, build_scene, check_output_dir, cluster_client)


def cmd_sweep(args) -> int:
    _x64()
    from ..io import atomic_write_csv, atomic_write_text
    from ..solver.lanes import STRATEGIES
    from ..sweeps import SWEEP_COLUMNS, sweep

    lists = {k: getattr(args, "sw_" + k) for k in ("courant", "alpha", "beta", "dx", "kernel", "integrator")}
    scene = build_scene(args)
    if (lists["alpha"] is not None or lists["beta"] is not None) and lists["beta"] is None \
            and scene.viscosity != "monaghan":
        lists["beta"] = (DEFAULT_BETA,)  # the one default of every subcommand
    if args.strategy not in STRATEGIES:
        raise ValueError(f"--strategy: got {args.strategy!r}; valid strategies are {', '.join(STRATEGIES)}")
    if args.out:
        check_output_dir("--out", args.out)
    client = cluster_client(args.cluster) if args.cluster else None
    prog = Progress(args.quiet or args.json)
    try:
        if lists["alpha"] is not None and "law" in lists["alpha"]:
            rows = _sweep_with_law(scene, lists, args, prog, client)
        elif lists["dx"] is not None and args.h is None:
            rows = _sweep_dx_keeping_h_ratio(scene, lists, args, prog, client)
        else:
            rows = sweep(scene, strategy=args.strategy, progress=lambda d, n: prog.update(d, n, "variants"),
                         client=client, **lists)
    finally:
        if client is not None:
            client.close()
    prog.close()
    if args.out:
        atomic_write_csv(os.path.join(args.out, "sweep.csv"), rows, SWEEP_COLUMNS)
        atomic_write_text(os.path.join(args.out, "sweep.json"), json.dumps(rows, indent=1))
    if args.json:
        print(json.dumps(rows))
    else:
        print(f"{scene.name}: {len(rows)} variants")
        print(f"  {'kernel':8s} {'dx':>6s} {'integrator':10s} {'C':>6s} {'alpha':>7s} {'beta':>6s} {'steps':>6s} "
              f"{'eps_pre':>11s} {'RMS Pa':>9s}")
        for r in rows:
            err = (f"{r['eps_pre']:11.5e} {r['rms']:9.4g}" if r["status"] == "ok" else f"{r['status']:>21s}")
            print(f"  {r['kernel']:8s} {r['dx']:6.3g} {r['integrator']:10s} {r['courant']:6.3g} {r['alpha']:7.4g} "
                  f"{r['beta']:6.3g} {r['n_steps']:6d} {err}")
        if args.out:
            print(f"  written {os.path.join(args.out, 'sweep.csv')} and sweep.json")
    bad = [r for r in rows if r["status"] != "ok"]
    if bad:
        which = "; ".join(f"C={r['courant']:g} alpha={r['alpha']:g} beta={r['beta']:g} {r['kernel']} dx={r['dx']:g} "
                          f"{r['integrator']}: {r['problem']}" for r in bad)
        raise Unstable(f"{len(bad)} of {len(rows)} variants cannot be trusted (their error columns are empty): {which}")
    return EXIT_OK


def _sweep_dx_keeping_h_ratio(scene, lists, args, prog, client=None):
    """``--dx A,B`` without ``--h``: each spacing keeps the scene's h/dx (the
    rule of every subcommand's ``--dx``); one sweep per spacing, the rows in
    the usual order (spacing outermost)."""
    from ..sweeps import sweep

    ratio = scene.h / scene.dx
    rest = {k: v for k, v in lists.items() if k != "dx"}
    per = len(lists["kernel"] or (1,)) * len(lists["integrator"] or (1,)) * len(lists["courant"] or (1,)) \
        * len(lists["alpha"] or (1,)) * len(lists["beta"] or (1,))
    total = per * len(lists["dx"])
    for d in lists["dx"]:
        scene.replace(dx=d, h=round(ratio * d, 12))  # every spacing valid before anything runs
    rows = []
    for d in lists["dx"]:
        base = len(rows)
        rows += sweep(scene.replace(dx=d, h=round(ratio * d, 12)), strategy=args.strategy, client=client,
                      progress=lambda k, n, base=base: prog.update(base + k, total, "variants"), **rest)
    return rows


def _sweep_with_law(scene, lists, args, prog, client=None):
    """A sweep whose ``--alpha`` names ``law``: each spacing, kernel and
    integrator gets the law's α at its own settings (said on stderr), beside
    the numbers given; one sweep per group, the rows in the usual order."""
    import itertools

    from ..sweeps import sweep
    from .common import law_for

    groups = list(itertools.product(lists["dx"] or (scene.dx,), lists["kernel"] or (scene.kernel,),
                                    lists["integrator"] or (scene.integrator,)))
    numbers = tuple(a for a in lists["alpha"] if a != "law")
    plans = []
    ratio = scene.h / scene.dx
    for d, k, i in groups:
        h = scene.h if args.h is not None or lists["dx"] is None else round(ratio * d, 12)  # --dx keeps h/dx
        g = scene.replace(dx=d, h=h, kernel=k, integrator=i, viscosity="monaghan")
        a, b, _ = law_for(g, args.quiet or args.json, what=f"alpha_Pi at dx={d:g} {k} {i}",
                          extrapolate=getattr(args, "extrapolate", False))
        beta = lists["beta"] or (scene.beta if scene.viscosity == "monaghan" else b,)  # the law's own beta
        plans.append((g, tuple(dict.fromkeys(numbers + (a,))), beta))
    rows, total = [], sum(len(al) * len(be) * len(lists["courant"] or (1,)) for _, al, be in plans)
    for g, al, be in plans:
        base = len(rows)
        rows += sweep(g, courant=lists["courant"], alpha=al, beta=be, strategy=args.strategy, client=client,
                      progress=lambda d, n, base=base: prog.update(base + d, total, "variants"))
    return rows


def add_parser(sub):
    """The subcommand's parser (its ``func`` is set by :func:`jaxsph.cli.make_parser`)."""
    w = sub.add_parser("sweep", help="eps_pre over Courant numbers, alpha, beta, dx, kernels, integrators")
    w.add_argument("scene", help=_scene_help())
    for k, conv in (("courant", _floats), ("alpha", lambda _n: _alphas), ("beta", _floats), ("dx", _floats),
                    ("kernel", _strs), ("integrator", _strs)):
        extra = {"alpha": " (law: the viscosity law's alpha at each spacing, kernel, integrator)",
                 "beta": f" (default {DEFAULT_BETA:g} where viscosity is on, unless the scene file declares its own)",
                 "dx": f" (m): {DX_HELP}"}.get(k, "")
        w.add_argument(f"--{k}", dest=f"sw_{k}", type=conv(f"--{k}"), help=f"comma-separated {k} values" + extra)
    w.set_defaults(**{k: None for k in _SCENE_FIELDS + ("alpha", "beta", "viscosity", "absorber")}, float32=False)
    w.add_argument("--h", type=_float("--h"), help="smoothing length (m), the same for every --dx")
    w.add_argument("--end-time", dest="end_time", type=_float("--end-time"))
    g = w.add_mutually_exclusive_group()
    g.add_argument("--fixed", dest="moving", action="store_false", default=None)
    g.add_argument("--moving", dest="moving", action="store_true", default=None)
    w.add_argument("--float32", action="store_true")
    w.add_argument("--extrapolate", action="store_true", help="with --alpha law: evaluate the law outside its fit "
                   "(default: read it at the nearest fitted setting; refuse a setting the map never ran)")
    w.add_argument("--strategy", default="auto", help="auto (default: the fastest predicted), sequential, parallel (a thread per core) or vmap")
    w.add_argument("--out", metavar="DIR", help="write DIR/sweep.csv and DIR/sweep.json")
    w.add_argument("--cluster", metavar="tcp://HOST:PORT", help="run the lanes on this Dask scheduler's workers "
                   "(each group's lanes cut into a task per worker)")
    w.add_argument("--json", action="store_true")
    _add_common(w)
    return w
