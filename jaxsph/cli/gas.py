"""The gas scenes on the command line: ``jaxsph run sod``, ``jaxsph calibrate
sod --free alpha,beta`` (noh, strong_tube likewise).

The subcommands ``run`` and ``calibrate`` hand a gas preset's name here; its
options are :func:`add_gas_options`' (the acoustic scenes' own that mean
nothing for a tube are refused by name).
"""
from __future__ import annotations

import json
import time

from .common import EXIT_OK, MAP_ACOUSTIC, Progress, _float, _int, _x64, check_output_file, refuse_options

__all__ = ["GAS_SCENES", "is_gas", "add_gas_options", "build_gas_scene", "cmd_run_gas", "cmd_calibrate_gas",
           "cmd_cost_gas", "cmd_map_gas"]

GAS_SCENES = ("sod", "noh", "strong_tube")


def is_gas(args) -> bool:
    """A gas tube or the steepening sine (which :mod:`jaxsph.cli.wave` runs)."""
    from .wave import WAVE_SCENES

    return getattr(args, "scene", None) in GAS_SCENES + WAVE_SCENES




def add_gas_options(p) -> None:
    """The tube's own options (every one also a :class:`~jaxsph.gas.GasScene` field)."""
    g = p.add_argument_group("gas scenes (sod, noh, strong_tube)")
    g.add_argument("--particles", type=_int("--particles"), metavar="N",
                   help="gas: particles left of the diaphragm; the right side keeps the preset's ratio")
    g.add_argument("--eta", type=_float("--eta"), help="gas: h = eta m/rho (h/dx; default 1.2)")
    g.add_argument("--smoothing", choices=["fixed", "adaptive"], help="gas: h fixed per particle or adaptive (grad-h)")
    g.add_argument("--density", choices=["continuity", "summation"], help="gas: density by continuity or summation")
    g.add_argument("--energy", choices=["symmetric", "asymmetric"], help="gas: form of the thermal-energy equation")
    g.add_argument("--switch", action="store_true", help="gas: the Morris-Monaghan viscosity switch (alpha_i per particle)")
    g.add_argument("--alpha-min", dest="alpha_min", type=_float("--alpha-min"), help="gas: the switch's alpha_min (0.1; steepening 0)")
    g.add_argument("--alpha-max", dest="alpha_max", type=_float("--alpha-max"), help="gas: the switch's alpha_max (1)")
    g.add_argument("--ell", type=_float("--ell"), help="gas: the switch's decay constant (0.1)")
    g.add_argument("--alpha-u", dest="alpha_u", type=_float("--alpha-u"), help="gas: artificial conductivity (Price 2008)")
    g.add_argument("--t-end", dest="t_end", type=_float("--t-end"), help="gas: end time (s)")
    g.add_argument("--window", type=_int("--window"), help="gas: index offsets each side (default sized from the scene)")
    g.add_argument("--near", type=_int("--near"), help="gas: offsets each side every particle holds (default sized; "
                   "the rest of the window in far rows)")
    g.add_argument("--far-capacity", dest="far_capacity", type=_int("--far-capacity"),
                   help="gas: particles the far rows hold (default sized from the exact solution)")
    w = p.add_argument_group("the steepening sine (steepening)")
    w.add_argument("--amplitude", type=_float("--amplitude"), help="steepening: velocity amplitude u0 (m/s; 10); "
                   "driven: the source strip's pressure amplitude P_A (Pa; 5000)")
    w.add_argument("--sigma", type=_float("--sigma"), help="steepening: end time over the shock-formation time (0.5)")
    w.add_argument("--eos", dest="eos_kind", choices=["isentropic", "linear"],
                   help="steepening: isentropic air (default) or the linear equation of state")
    w.add_argument("--form", choices=["consistent", "symmetric"], help="steepening: the momentum and continuity form")


def build_gas_scene(args):
    """The gas preset with the options given (``ValueError`` naming a bad field or a foreign option)."""
    from .. import gas

    refuse_options(args, "tube", args.scene)
    if getattr(args, "alpha", None) == "law":
        raise ValueError("--alpha: the viscosity law is the acoustic scenes'; give the gas scene a number")
    ref = gas.GAS_PRESETS[args.scene]()
    ch = {}
    for k in ("eta", "density", "energy", "alpha_u", "t_end", "window", "near", "far_capacity", "courant", "kernel", "integrator", "alpha",
              "beta"):
        v = getattr(args, k, None)
        if v is not None:
            ch[k] = v
    if getattr(args, "smoothing", None):
        ch["h"] = args.smoothing
    if getattr(args, "particles", None) is not None:
        n = args.particles
        if n < 1:
            raise ValueError(f"--particles: got {n}; expected an integer >= 1")
        ch["n_left"] = n
        ch["n_right"] = max(1, round(n * ref.n_right / ref.n_left))
    if getattr(args, "float32", False):
        ch["dtype"] = "float32"
    sw = {k: getattr(args, k) for k in ("alpha_min", "alpha_max", "ell") if getattr(args, k, None) is not None}
    if sw or getattr(args, "switch", False):
        ch["switch"] = gas.Switch(**sw)
    return ref.replace(**ch)


def _summary(scene) -> dict:
    from ..gas.scene import signal_speed

    return {"scene": scene.name, "n_particles": scene.n, "n_left": scene.n_left, "n_right": scene.n_right,
            "eos": scene.eos.kind, "gamma": scene.gamma, "kernel": scene.kernel, "eta": scene.eta,
            "smoothing": scene.h, "density": scene.density, "energy": scene.energy, "integrator": scene.integrator,
            "alpha": scene.alpha, "beta": scene.beta,
            "switch": None if scene.switch is None else dict(alpha_min=scene.switch.alpha_min,
                                                              alpha_max=scene.switch.alpha_max, ell=scene.switch.ell),
            "alpha_u": scene.alpha_u, "t_end": scene.t_end, "courant": scene.courant, "dt": scene.dt,
            "n_steps": scene.n_steps, "signal_speed": signal_speed(scene), "window": scene.n_window,
            "near": scene.n_near, "far_capacity": scene.n_far_capacity,
            "dtype": scene.dtype}


def _pair_rate(scene, res, run_s: float) -> dict:
    """The run's pairs inside a support (the mean of its first and last states', unique pairs) per
    second, and the slots its program evaluates for them each step."""
    from ..gas.neighbours import n_slots, pairs_inside
    from ..gas.particles import particles

    pt, support = particles(scene), scene.kernel_obj.support
    pairs = 0.5 * (pairs_inside(pt.x, pt.h, support) + pairs_inside(res.x, res.h, support))
    return {"pairs_per_step": pairs, "pairs_per_s": scene.n_steps * pairs / run_s,
            "pair_slots_per_step": n_slots(pt.x.size, scene.n_window, scene.n_near, scene.n_far_capacity),
            "far_most": int(res.max_far)}


def cmd_run_gas(args) -> int:
    from .wave import cmd_run_wave, is_wave

    if is_wave(args):
        return cmd_run_wave(args)
    jax = _x64()
    import numpy as np

    from .. import gas
    from ..io import atomic_savez

    scene = build_gas_scene(args)
    if getattr(args, "save", None):
        check_output_file("--save", args.save, ".npz")
    if getattr(args, "plot", None):
        check_output_file("--plot", args.plot, ".png")
    run = gas.solver._program(scene)
    params = gas.default_params(scene)
    t0 = time.perf_counter()
    compiled = run.lower(params).compile()
    t1 = time.perf_counter()
    compiled_s = t1 - t0
    res = compiled(params)
    jax.block_until_ready(res)
    t2 = time.perf_counter()
    first = t2 - t1
    reps = []
    for _ in range(max(0, getattr(args, "repeats", 0) or 0)):
        ta = time.perf_counter()
        jax.block_until_ready(compiled(params))
        reps.append(time.perf_counter() - ta)
    if reps:
        t1, t2 = 0.0, float(np.median(reps))
    gas.raise_if_bad(scene, res)
    err = {k: float(v) for k, v in gas.errors(scene, res).items()} if scene.exact != "none" else {}
    out = {**_summary(scene), **err, "compile_s": compiled_s, "run_s": t2 - t1, "first_run_s": first,
           "run_repeats": len(reps),
           **_pair_rate(scene, res, t2 - t1)}
    if getattr(args, "save", None):
        atomic_savez(args.save, **{k: np.asarray(v) for k, v in res._asdict().items() if v is not None},
                     inside=gas.particles(scene).inside)
    if getattr(args, "plot", None):
        from ..gas.plot import plot_gas

        plot_gas(scene, res, args.plot)
    if args.json:
        print(json.dumps(out, indent=1))
    else:
        print(f"{scene.name}: {scene.n} particles, {scene.n_steps} steps to t = {scene.t_end:g} s "
              f"(dt {scene.dt:.3g} s from C {scene.courant:g} on the signal speed {out['signal_speed']:.4g} m/s)")
        if err:
            print("  L1 integral (∫|f - f_exact| dx): " + ", ".join(f"{f} {err['l1_' + f]:.4e}" for f in gas.metrics.FIELDS))
            print("  L1 particle mean:               " + ", ".join(f"{f} {err['mean_' + f]:.4e}" for f in gas.metrics.FIELDS))
            print(f"  total variation of u: {err['tv_u']:.4f} (exact {err['tv_exact_u']:.4f}, "
                  f"excess {err['tv_excess_u']:.4f})")
        print(f"  compile {out['compile_s']:.2f} s, run {out['run_s']:.3f} s")
    return EXIT_OK


def cmd_calibrate_gas(args) -> int:
    from .wave import cmd_calibrate_wave, is_wave

    if is_wave(args):
        return cmd_calibrate_wave(args)
    _x64()
    from ..gas.calibrate import calibrate_gas

    scene = build_gas_scene(args)
    free = tuple(f.strip() for f in args.free.split(",") if f.strip())
    if args.plot:
        check_output_file("--plot", args.plot, ".png")
    if args.mode is None:
        args.mode = "reverse"  # 4.75x the forward run against forward mode's 6.5x (docs/shocks.md, Speed)
    if args.mode not in ("forward", "reverse"):
        raise ValueError(f"--mode: got {args.mode!r}; valid modes are ['forward', 'reverse']")
    if args.iterations < 1:
        raise ValueError(f"--iterations: got {args.iterations}; expected an integer >= 1")
    lr = 0.5 if args.lr is None else args.lr
    if not lr > 0:
        raise ValueError(f"--lr: got {lr}; expected a number > 0")
    weight = args.weight
    if weight is not None and not weight >= 0:
        raise ValueError(f"--weight: got {weight}; expected a number >= 0")
    from ..gas.calibrate import TV_WEIGHT, check_free

    check_free(scene, free)
    prog = Progress(args.quiet or args.json)
    prog.update(0, args.iterations, "iterations")

    def cb(rec):
        prog.update(rec["iteration"] + 1, args.iterations, "iterations", note=f"J {rec['objective']:.4e}")

    cal = calibrate_gas(scene, free, weight=TV_WEIGHT if weight is None else weight,
                        start=None if args.start is None else args.start, iterations=args.iterations,
                        learning_rate=lr, optimizer=args.optimizer, mode=args.mode, callback=cb)
    prog.close()
    out = {"scene": scene.name, "free": list(free), "values": cal.values, "objective": cal.objective,
           "objective_start": cal.objective_start, "weight": cal.weight, "sensitivity": cal.sensitivity,
           "errors": cal.errors, "errors_start": cal.errors_start, "iterations": len(cal.history),
           "converged": cal.converged, "stop": cal.stop, "setup": _summary(scene)}
    if args.plot:
        from ..gas.plot import plot_gas_calibration

        plot_gas_calibration(cal.history, free, args.plot, title=f"{scene.name}: J = L1(ρ) + {cal.weight:g} TV_excess(u)")
    if args.json:
        print(json.dumps(out, indent=1))
    else:
        print(f"{scene.name}: " + ", ".join(f"{k} = {v:.4g}" for k, v in cal.values.items())
              + f"  (J {cal.objective:.4e}, from {cal.objective_start:.4e})")
        print("  sensitivity (scale * dJ/dtheta / J at the start): "
              + ", ".join(f"{k} {v:+.3g}" for k, v in cal.sensitivity.items()))
        print(f"  L1(rho) {cal.errors['l1_rho']:.4e} (start {cal.errors_start['l1_rho']:.4e}), "
              f"TV excess of u {cal.errors['tv_excess_u']:.4f} (start {cal.errors_start['tv_excess_u']:.4f})")
        print(f"  {cal.stop}")
    return EXIT_OK


def cmd_cost_gas(args) -> int:
    """``jaxsph cost sod``: L1(ρ) against run time (OUT/shock_cost.csv, .json, .md, .png)."""
    from .wave import cmd_cost_wave, is_wave

    if is_wave(args):
        return cmd_cost_wave(args)
    _x64()
    from ..gas.cost import VARIANTS, orders, shock_cost
    from .common import cost_outputs, cost_rows, raise_if_rows_bad

    rows = cost_rows(args, lambda progress: shock_cost(args.scene, quick=args.quick, repeats=args.repeats,
                                                       progress=progress))
    order = orders(rows)
    cols = ("variant", "n", "n_left", "n_steps", "status", "problem", "l1_rho", "mean_rho", "tv_excess_u", "run_s",
            "compile_s")
    md = [f"{args.scene}: L1(rho) against run time (medians of {args.repeats})", "",
          "| variant | particles | steps | status | L1(rho) | TV excess of u | run s |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        md.append(f"| {r['variant']} | {r['n']} | {r['n_steps']} | {r['status']} | "
                  + (f"{r['l1_rho']:.3e} | {r['tv_excess_u']:.4f} |" if r["status"] == "ok" else " | |")
                  + f" {r['run_s']:.3f} |")
    md += ["", "| variant | convergence order of L1(rho) |", "|---|---|"]
    md += [f"| {k} | {'-' if v is None else f'{v:.2f}'} |" for k, v in order.items()]
    curves = []
    for label, _ in VARIANTS:
        g = [r for r in rows if r["variant"] == label and r["status"] == "ok"]
        curves.append((label, [r["run_s"] for r in g], [r["l1_rho"] for r in g], order[label]))
    cost_outputs(args.out, "shock_cost", rows, cols, order, md, [("L1(ρ) = ∫|ρ − ρ_exact| dx", "", curves)],
                 f"{args.scene}: what accuracy costs")
    print("\n".join(md))
    raise_if_rows_bad(rows, lambda r: f"{r['variant']} at {r['n']}")
    return EXIT_OK


_MAP_ACOUSTIC = MAP_ACOUSTIC

def cmd_map_gas(args) -> int:
    """``jaxsph map sod --particles 160,320 --h-ratio 1.0,1.2``: α*, β* per point (OUT/map.csv, .json, .png)."""
    from .wave import cmd_map_wave, is_wave

    if is_wave(args):
        return cmd_map_wave(args)
    if getattr(args, "m_amplitude", None) is not None or getattr(args, "periods", None) is not None:
        raise ValueError(f"{'--amplitude' if args.m_amplitude is not None else '--periods'}: an option of the "
                         f"steepening sine's map, not of {args.scene!r}")
    _x64()
    import os

    from ..gas.map import MAP_COLUMNS, gas_map
    from ..io import atomic_write_csv, atomic_write_text
    from .common import Unstable, check_output_dir

    given = [f for d, f in _MAP_ACOUSTIC.items() if getattr(args, d, None) not in (None, False)]
    if given:
        raise ValueError(f"{given[0]}: not an option of the gas map (its options: --particles, --h-ratio, "
                         "--iterations, --out, --json)")
    particles = args.m_particles or (80, 160)
    etas = args.h_ratio or (1.0, 1.2)
    for n in particles:
        if n < 1:
            raise ValueError(f"--particles: got {n}; expected integers >= 1")
    for e in etas:
        if not 0 < e <= 6:
            raise ValueError(f"--h-ratio: got {e}; expected h/dx in (0, 6] for a gas tube")
    iterations = 25 if args.iterations is None else args.iterations
    if iterations < 1:
        raise ValueError(f"--iterations: got {iterations}; expected an integer >= 1")
    if args.out:
        check_output_dir("--out", args.out)
    prog = Progress(args.quiet or args.json)
    rows = gas_map(args.scene, particles, etas, iterations=iterations,
                   progress=lambda k, n, label: prog.update(k, n, "points", label),
                   density="summation", dtype="float32" if args.float32 else "float64")
    prog.close()
    if args.out:
        os.makedirs(args.out, exist_ok=True)
        atomic_write_csv(os.path.join(args.out, "map.csv"), rows, MAP_COLUMNS)
        atomic_write_text(os.path.join(args.out, "map.json"), json.dumps(rows, indent=1))
    if args.json:
        print(json.dumps(rows, indent=1))
    else:
        print("| particles | h/dx | alpha* | beta* | J start -> end | L1(rho) | TV excess | S_alpha | S_beta |")
        print("|---|---|---|---|---|---|---|---|---|")
        for r in rows:
            if r["status"] != "ok":
                print(f"| {r['n_left']} \\| {r['n_right']} | {r['eta']:g} | {r['status']}: {r['problem']} |")
                continue
            print(f"| {r['n_left']} \\| {r['n_right']} | {r['eta']:g} | {r['alpha']:.3g} | {r['beta']:.3g} | "
                  f"{r['objective_start']:.3e} -> {r['objective']:.3e} | {r['l1_rho']:.3e} | "
                  f"{r['tv_excess_u']:.4f} | {100 * r['sensitivity_alpha']:+.2f}% | {100 * r['sensitivity_beta']:+.2f}% |")
    bad = [r for r in rows if r["status"] != "ok"]
    if bad:
        raise Unstable(f"{len(bad)} of {len(rows)} points went bad (rows written): {bad[0]['problem']}")
    return EXIT_OK
