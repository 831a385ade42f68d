"""``jaxsph run SCENE``: one run against its theory, its timings, saved fields and plot."""
from __future__ import annotations

import json

from .gas import add_gas_options, cmd_run_gas, is_gas
from .common import (EXIT_OK, Progress, Unstable, _add_common, _add_scene_options, _int, _secs, _x64,
                     build_scene, check_output_file)


def cmd_run(args) -> int:
    if is_gas(args):
        return cmd_run_gas(args)
    jax = _x64()
    import numpy as np

    from .. import __version__
    from ..analytic import theory_at
    from ..io import atomic_save_vtu, atomic_savez, have_meshio
    from ..metrics import evaluate, pipe_resonances, scene_error_mask
    from ..sensors import sensor_sites
    from ..solver import default_params, effect_names, make_model, problems, simulate_timed
    from ..sources import make_sources

    scene = build_scene(args)
    if args.repeats < 0:
        raise ValueError(f"--repeats: got {args.repeats}; expected an integer >= 0 (calls timed after the first)")
    if args.save:
        if args.save.lower().endswith(".vtu"):
            check_output_file("--save", args.save, ".vtu")
            if not have_meshio():
                raise ValueError(f"--save: {args.save!r} is a ParaView file, whose writer is an optional extra: "
                                 "pip install 'jaxsph[paraview]' (meshio), or save an .npz")
        else:
            check_output_file("--save", args.save, ".npz")
    if args.plot:
        check_output_file("--plot", args.plot, ".png")
    scene, devices = _devices(args.devices, scene)
    model = make_model(scene)
    params = default_params(scene)
    prog = Progress(args.quiet or args.json)
    res, tm = simulate_timed(scene, params, progress=None if prog.quiet else (lambda d, n: prog.update(d, n)),
                             check=False, repeats=args.repeats, devices=devices)
    prog.close()
    msgs = problems(scene, res)
    if msgs:
        raise Unstable("the run cannot be trusted: " + "; ".join(msgs))
    ev = evaluate(scene, res)
    n, N = model.lattice.n, scene.n_steps
    out = {
        "scene": scene.name,
        **{k: ev[k] for k in ("eps_pre", "rms", "l2_rel", "linf", "energy")},
        **({"reflected_energy": ev["reflected_energy"]} if "reflected_energy" in ev else {}),
        **({"walls": [list(f) for f in scene.walls]} if scene.walls else {}),
        **({"resonances": pipe_resonances(scene, res, 8)}
           if scene.faces[0] == ("rigid", "rigid") and scene.sensors and scene.n_steps // scene.sensor_stride >= 16
           and scene.end_time >= 16 * (scene.domain[0][1] - scene.domain[0][0]) / scene.c0 else {}),
        "n_particles": n,
        "n_pairs": model.pairs.n_pairs,
        "n_steps": N,
        "dt": scene.dt,
        "compile_s": tm.compile_s,
        "run_s": tm.run_s,
        "first_run_s": tm.first_run_s,
        "run_repeats": tm.repeats,
        "particle_steps_per_s": n * N / tm.run_s,
        "devices": devices or 1,
        "alpha": scene.alpha if scene.viscosity == "monaghan" else 0.0,
        "beta": scene.beta if scene.viscosity == "monaghan" else 0.0,
        "viscosity": scene.viscosity,
        "courant": scene.courant,
        "kernel": scene.kernel,
        "integrator": scene.integrator,
        "source_drive": scene.source_drive,
        "dx": scene.dx,
        "h": scene.h,
        "moving": scene.moving,
        "end_time": scene.end_time,
        "effects": list(effect_names(scene)),
        **({"law": args.law} if getattr(args, "law", None) else {}),
        "provenance": {
            "jaxsph": __version__,
            "jax": jax.__version__,
            "dtype": scene.dtype,
            "device": str(jax.devices()[0].device_kind),
            "platform": jax.default_backend(),
        },
    }
    if args.save and args.save.lower().endswith(".vtu"):
        p_th = theory_at(scene, res.final.x, res.t)
        atomic_save_vtu(args.save, np.asarray(res.final.x), p=np.asarray(res.final.p), p_theory=p_th,
                        error=np.asarray(res.final.p) - p_th, drho=np.asarray(res.final.drho),
                        u=np.asarray(res.final.u), error_region=scene_error_mask(scene).astype(np.float64))
    elif args.save:
        arrays = dict(
            t=np.asarray(res.t), p=np.asarray(res.final.p), drho=np.asarray(res.final.drho),
            u=np.asarray(res.final.u), x=np.asarray(res.final.x), x0=model.lattice.x0,
            is_source=make_sources(scene, model.lattice.x0).is_source, error_mask=scene_error_mask(scene),
            p_theory=theory_at(scene, res.final.x, res.t),
        )
        if res.snapshots is not None:
            arrays.update(snapshot_times=np.asarray(res.snapshot_times), snapshot_p=np.asarray(res.snapshots.p),
                          snapshot_drho=np.asarray(res.snapshots.drho), snapshot_u=np.asarray(res.snapshots.u),
                          snapshot_x=np.asarray(res.snapshots.x))
        if res.records is not None and "sensors" in res.records:
            idx = sensor_sites(scene, model.lattice.x0)
            arrays.update(sensor_t=np.asarray(res.record_times), sensor_p=np.asarray(res.records["sensors"]),
                          sensor_x=model.lattice.x0[idx, 0] if scene.dim == 1 else model.lattice.x0[idx])
        atomic_savez(args.save, **arrays)
    if args.plot:
        from ..plotting import plot_field, plot_field_nd

        if scene.dim == 1:
            plot_field(scene, res.final.x, res.final.p, res.t, args.plot)
        else:
            plot_field_nd(scene, model.lattice.x0, model.lattice.shape, res.final.x, res.final.p, res.t, args.plot)
    if args.json:
        print(json.dumps(out))
    else:
        vis = f"Monaghan alpha={out['alpha']:g} beta={out['beta']:g}" if scene.viscosity == "monaghan" else "off"
        print(f"{scene.name}: {scene.kernel} kernel, {scene.integrator}, {'moving' if scene.moving else 'fixed'} "
              f"particles, viscosity {vis}, {scene.dtype}")
        print(f"  eps_pre      {out['eps_pre']:.4e}")
        l2 = "n/a" if out["l2_rel"] is None else f"{out['l2_rel']:.4g}"
        print(f"  RMS error    {out['rms']:.4g} Pa   L2 rel {l2}   Linf/P {out['linf']:.4g}")
        if "reflected_energy" in out:
            print(f"  reflected    {out['reflected_energy']:.3e} of the energy outside the absorbing layers")
        if "resonances" in out:
            print("  resonances   n   n c0/2L (Hz)   measured (Hz)   error     analysis")
            for m in out["resonances"]:
                print(f"               {m['n']:<3d} {m['f_theory']:12.4f}   {m['f_measured']:13.4f}   "
                      f"{m['error']:+.2e}  {m['predicted_error']:+.2e}")
        print(f"  particles    {n}   steps {N}   dt {scene.dt:.4g} s   C {scene.courant:g}")
        when = (f"median of {tm.repeats} calls after the first, which took {_secs(tm.first_run_s)}" if tm.repeats
                else "one call")
        print(f"  compile      {tm.compile_s:.2f} s   run {_secs(tm.run_s)} ({when})   "
              f"{out['particle_steps_per_s']:.3g} particle-steps/s")
        if args.save:
            print(f"  saved        {args.save}")
        if args.plot:
            print(f"  plot         {args.plot}")
    return EXIT_OK


def _devices(devices, scene):
    """``--devices`` checked before anything is compiled: ``(scene, devices)``
    with as many devices as this process has and a lattice whose axis 0
    shares in equal slabs: a scene whose axis 0 has open faces widens its box
    above by the fewest sites that make it so (said on stderr), any other
    says which counts would do."""
    from ..solver import make_model
    from ..solver.sharding import check_devices, check_slabs

    if devices is None:
        return scene, None
    try:
        n = check_devices(devices)
    except ValueError as e:
        raise ValueError("--" + str(e)) from None
    n0 = make_model(scene).lattice.shape[0]
    if n is not None and n0 % n and scene.faces[0] == ("open", "open") and not scene.periodic_axes[0]:
        (lo, hi), rest = scene.domain[0], tuple(scene.domain[1:])
        add = n - n0 % n
        wide = scene.replace(domain=((lo, hi + add * scene.dx), *rest))
        if make_model(wide).lattice.shape[0] % n == 0:
            import sys

            print(f"jaxsph: axis 0 widened from {n0} to {n0 + add} sites (its upper face {hi:g} -> "
                  f"{hi + add * scene.dx:g} m) to share in {n} slabs", file=sys.stderr)
            return wide, n
    check_slabs(n0, n, "--devices")
    return scene, n


def add_parser(sub):
    """The subcommand's parser (its ``func`` is set by :func:`jaxsph.cli.make_parser`)."""
    r = sub.add_parser("run", help="run a scene against its analytic solution")
    _add_scene_options(r)
    r.add_argument("--plot", metavar="FILE.png", help="write the field against the theory")
    r.add_argument("--save", metavar="FILE.npz|FILE.vtu",
                   help="write the final fields, snapshots and sensor traces (.npz), or the final particles for "
                        "ParaView (.vtu; needs the paraview extra)")
    r.add_argument("--repeats", type=_int("--repeats"), default=0,
                   help="time this many more calls of the compiled run and report their median as run_s "
                        "(the first call is first_run_s; default 0: run_s is the one call)")
    r.add_argument("--devices", type=_int("--devices"), default=None,
                   help="shard the particles over this many devices in slabs of the lattice's axis 0 (2D/3D: each "
                        "device its own slab, halos exchanged; on a CPU, XLA_FLAGS="
                        "--xla_force_host_platform_device_count=N makes N host devices)")
    r.add_argument("--json", action="store_true", help="print one JSON object and nothing else")
    add_gas_options(r)
    _add_common(r)
    return r
