"""The steepening sine on the command line: ``jaxsph run steepening --amplitude 10 --sigma 0.5``
and ``jaxsph calibrate steepening --sigma 3 --free alpha,beta`` (docs/steepening.md).

Its options: ``--amplitude`` (u0, m/s), ``--sigma`` (the end time over the shock-formation
time), ``--eos`` (isentropic air, linear), ``--form`` (consistent, symmetric), with the gas
scenes' ``--particles`` (a wavelength's), ``--eta``, and ``--alpha``, ``--beta``, ``--courant``,
``--kernel``, ``--switch`` (``--alpha-min``, ``--alpha-max``, ``--ell``), ``--float32``; every other
scene option is refused by name.  ``jaxsph run driven --amplitude 5000``: the propagation scene
driven loud (``--source-drive``, ``--eos``, ``--form``, ``--dx``, ``--eta``, ``--end-time``,
``--alpha``, ``--beta``, ``--courant``, ``--kernel``, ``--float32``), run only.
"""
from __future__ import annotations

import json
import time

from .common import EXIT_OK, MAP_ACOUSTIC, Progress, _x64, check_output_file, refuse_options

__all__ = ["WAVE_SCENES", "is_wave", "build_wave_scene", "build_driven_scene", "cmd_run_driven", "cmd_run_wave", "cmd_calibrate_wave", "cmd_map_wave",
           "cmd_cost_wave"]

WAVE_SCENES = ("steepening", "driven")
#: the options the steepening sine takes (argparse dest -> its field)
_WAVE_FIELDS = (("amplitude", "amplitude"), ("sigma", "sigma_end"), ("eos_kind", "eos"), ("form", "form"),
                ("particles", "particles"), ("eta", "eta"), ("alpha", "alpha"), ("beta", "beta"),
                ("courant", "courant"), ("kernel", "kernel"), ("switch", "switch"), ("alpha_min", "alpha_min"),
                ("alpha_max", "alpha_max"), ("ell", "ell"))

#: the options the driven scene takes (argparse dest -> its field)
_DRIVEN_FIELDS = (("amplitude", "amplitude"), ("eos_kind", "eos"), ("form", "form"), ("dx", "dx"), ("eta", "eta"),
                  ("end_time", "end_time"), ("source_drive", "source_drive"), ("alpha", "alpha"), ("beta", "beta"),
                  ("courant", "courant"), ("kernel", "kernel"))


def is_wave(args) -> bool:
    return getattr(args, "scene", None) in WAVE_SCENES


def build_driven_scene(args):
    """The driven scene with the options given (``ValueError`` naming a bad field, or an option
    the scene does not take)."""
    from ..gas.driven import driven

    refuse_options(args, "driven", "driven")
    if getattr(args, "alpha", None) == "law":
        raise ValueError("--alpha: the viscosity law is the acoustic scenes'; give the driven scene a number")
    ch = {field: getattr(args, dest) for dest, field in _DRIVEN_FIELDS if getattr(args, dest, None) is not None}
    if getattr(args, "float32", False):
        ch["dtype"] = "float32"
    return driven(**ch)


def _run_only(args, command):
    if args.scene == "driven":
        raise ValueError(f"{command}: the driven scene is run against its exact solution (jaxsph run driven); "
                         "calibrate, map and cost take the steepening sine")


def build_wave_scene(args):
    """The steepening preset with the options given (``ValueError`` naming a bad field, or an
    option the scene does not take)."""
    from ..gas.steepening import steepening

    if args.scene == "driven":
        return build_driven_scene(args)
    refuse_options(args, "steepening", "steepening")
    if getattr(args, "alpha", None) == "law":
        raise ValueError("--alpha: the viscosity law is the acoustic scenes'; give the steepening sine a number")
    ch = {field: getattr(args, dest) for dest, field in _WAVE_FIELDS if getattr(args, dest, None) is not None}
    if any(k in ch for k in ("alpha_min", "alpha_max", "ell")):
        ch["switch"] = True                     # a switch parameter turns it on, as for the tubes
    if getattr(args, "float32", False):
        ch["dtype"] = "float32"
    return steepening(**ch)


def _summary(scene) -> dict:
    return {"scene": scene.name, "eos": scene.eos, "form": scene.form, "amplitude": scene.amplitude,
            **({"switch": {"alpha_min": scene.alpha_min, "alpha_max": scene.alpha_max, "ell": scene.ell}}
               if scene.switch else {}),
            "mach": scene.amplitude / scene.c0, "wavelength": scene.wavelength, "particles": scene.particles,
            "kernel": scene.kernel, "eta": scene.eta, "alpha": scene.alpha, "beta": scene.beta,
            "sigma": scene.sigma_end, "t_shock": scene.t_shock, "t_end": scene.t_end, "n_steps": scene.n_steps,
            "dt": scene.dt, "courant": scene.courant, "dtype": scene.dtype}


def _timed_run(args, scene, program, params, raise_if_bad, errors):
    """Check ``--plot``, compile, run (timed apart), raise a bad run's ``SimulationError``:
    ``(result, errors, compile_s, run_s)``."""
    jax = _x64()
    if getattr(args, "plot", None):
        check_output_file("--plot", args.plot, ".png")
    t0 = time.perf_counter()
    compiled = program.lower(params).compile()
    t1 = time.perf_counter()
    res = jax.block_until_ready(compiled(params))
    t2 = time.perf_counter()
    raise_if_bad(scene, res)
    return res, errors(scene, res), t1 - t0, t2 - t1


def _report(args, out: dict, plot, lines: list) -> int:
    """Draw ``--plot`` (``plot(path)``), then print ``out`` as JSON (``--json``) or ``lines`` and
    the timings."""
    if getattr(args, "plot", None):
        plot(args.plot)
    if args.json:
        print(json.dumps(out, indent=1))
    else:
        print("\n".join(lines + [f"  compile {out['compile_s']:.2f} s, run {out['run_s']:.3f} s"]))
    return EXIT_OK


def cmd_run_driven(args) -> int:
    """``jaxsph run driven --amplitude 5000``: the propagation scene driven loud, against its
    exact finite-amplitude solution (docs/steepening.md)."""
    _x64()
    from ..gas.driven import _driven_program, driven_errors, driven_params, raise_if_bad_driven

    scene = build_driven_scene(args)
    res, err, compile_s, run_s = _timed_run(args, scene, _driven_program(scene), driven_params(scene),
                                            raise_if_bad_driven, driven_errors)
    out = {"scene": scene.name, "eos": scene.eos, "source_drive": scene.source_drive, "form": scene.form,
           "amplitude": scene.amplitude, "u0": scene.u0, "omega": scene.omega, "dx": scene.dx, "eta": scene.eta,
           "alpha": scene.alpha, "beta": scene.beta, "end_time": scene.end_time, "n_steps": scene.n_steps,
           "n_particles": int(scene.sites.size), "dtype": scene.dtype, **err,
           "compile_s": compile_s, "run_s": run_s}
    from ..gas.plot import plot_driven

    lines = [f"driven: P_A {scene.amplitude:g} Pa (u0 {scene.u0:.4g} m/s, Mach {err['mach']:.3g}), drive "
             f"{scene.source_drive}, x_bar {scene.x_bar:.4g} m, {out['n_particles']} particles, {scene.n_steps} steps",
             f"  over [0, {err['x_max']:.4g}] m: RMS(u - u_exact)/u0 {err['rms_u']:.4e}, RMS(p - p_exact)/P_A "
             f"{err['rms_p']:.4e}; the linear wave is off by {err['rms_linear']:.4e}, Fubini (retarded time) "
             f"by {err['rms_fubini']:.4e}"]
    lines += [f"  x {q['x']:g} m (sigma {q['sigma']:.3f}): |B1-B3| " + ", ".join(
        f"{b:.4f} ({e:.4f}, Fubini {f:.4f})" for b, e, f in
        zip(q["harmonics"][:3], q["harmonics_exact"][:3], q["harmonics_fubini"][:3])) for q in err["sensors"]]
    return _report(args, out, lambda path: plot_driven(scene, res, err, path), lines)


def cmd_run_wave(args) -> int:
    if args.scene == "driven":
        return cmd_run_driven(args)
    _x64()
    from ..gas.steepening import _wave_program, raise_if_bad_wave, wave_errors, wave_params

    scene = build_wave_scene(args)
    res, err, compile_s, run_s = _timed_run(args, scene, _wave_program(scene), wave_params(scene),
                                            raise_if_bad_wave, wave_errors)
    out = {**_summary(scene), **err, "compile_s": compile_s, "run_s": run_s}
    from ..gas.plot import plot_wave

    lines = [f"{scene.name}: u0 {scene.amplitude:g} m/s (Mach {out['mach']:.3g}), {scene.particles} particles a "
             f"wavelength, {scene.n_steps} steps to sigma {scene.sigma_end:g} (t {scene.t_end:.4g} s)",
             f"  RMS(u - u_exact)/u0 {err['rms_u']:.4e}, RMS(p - p_exact)/(rho0 c0 u0) {err['rms_p']:.4e}, "
             f"L1(u)/u0 {err['l1_u']:.4e}, peak {err['peak']:.4f} (exact {err['peak_exact']:.4f})",
             "  harmonics B1-B3: " + ", ".join(f"{b:.4f} ({e:.4f})" for b, e in
                                             zip(err["harmonics"][:3], err["harmonics_exact"][:3]))]
    return _report(args, out, lambda path: plot_wave(scene, res, err, path), lines)


def cmd_calibrate_wave(args) -> int:
    _run_only(args, "calibrate")
    _x64()
    from ..gas.wave_calibrate import calibrate_wave

    scene = build_wave_scene(args)
    free = tuple(f.strip() for f in args.free.split(",") if f.strip())
    if args.iterations < 1:
        raise ValueError(f"--iterations: got {args.iterations}; expected an integer >= 1")
    lr = 0.5 if args.lr is None else args.lr
    if not lr > 0:
        raise ValueError(f"--lr: got {lr}; expected a number > 0")
    if getattr(args, "mode", None) not in (None, "reverse"):
        raise ValueError(f"--mode: the steepening sine's gradient is reverse mode; got {args.mode!r}")
    prog = Progress(args.quiet or args.json)
    prog.update(0, args.iterations, "iterations")

    def cb(rec):
        prog.update(rec["iteration"] + 1, args.iterations, "iterations", note=f"L1(u)/u0 {rec['l1_u']:.4e}")

    cal = calibrate_wave(scene, free, start=args.start, iterations=args.iterations, learning_rate=lr,
                         optimizer=args.optimizer, callback=cb)
    prog.close()
    out = {"scene": scene.name, "free": list(free), "values": cal.values, "l1_u": cal.l1_u,
           "l1_u_start": cal.l1_u_start, "sensitivity": cal.sensitivity, "errors": cal.errors,
           "errors_start": cal.errors_start, "iterations": len(cal.history), "converged": cal.converged,
           "stop": cal.stop, "setup": _summary(scene)}
    if args.json:
        print(json.dumps(out, indent=1))
    else:
        print(f"{scene.name}: " + ", ".join(f"{k} = {v:.4g}" for k, v in cal.values.items())
              + f"  (L1(u)/u0 {cal.l1_u:.4e}, from {cal.l1_u_start:.4e})")
        print("  sensitivity (scale * dJ/dtheta / J at the start): "
              + ", ".join(f"{k} {v:+.3g}" for k, v in cal.sensitivity.items()))
        print(f"  {cal.stop}")
    return EXIT_OK


def cmd_map_wave(args) -> int:
    """``jaxsph map steepening --amplitude 0.0344,34.4 --particles 100,200``: α*, β* and their
    identifiability per (amplitude, particles a wavelength) (OUT/map.csv, .json)."""
    _run_only(args, "map")
    _x64()
    import os

    from ..gas.wave_map import WAVE_MAP_COLUMNS, wave_map
    from ..io import atomic_write_csv, atomic_write_text
    from .common import Unstable, check_output_dir
    given = [f for d, f in MAP_ACOUSTIC.items() if getattr(args, d, None) not in (None, False)]
    if getattr(args, "h_ratio", None) is not None:
        given.append("--h-ratio")
    if given:
        raise ValueError(f"{given[0]}: not an option of the steepening sine's map (its options: --amplitude, "
                         "--particles, --periods, --iterations, --float32, --out, --json)")
    amplitudes = args.m_amplitude or (0.0344, 0.344, 3.44, 34.4)
    particles = args.m_particles or (100, 200, 400)
    periods = 3.0 if args.periods is None else args.periods
    iterations = 12 if args.iterations is None else args.iterations
    if iterations < 1:
        raise ValueError(f"--iterations: got {iterations}; expected an integer >= 1")
    if args.out:
        check_output_dir("--out", args.out)
    prog = Progress(args.quiet or args.json)
    rows = wave_map(amplitudes, particles, periods=periods, iterations=iterations,
                    progress=lambda k, n, label: prog.update(k, n, "points", label),
                    dtype="float32" if args.float32 else "float64")
    prog.close()
    if args.out:
        os.makedirs(args.out, exist_ok=True)
        atomic_write_csv(os.path.join(args.out, "map.csv"), rows, WAVE_MAP_COLUMNS)
        atomic_write_text(os.path.join(args.out, "map.json"), json.dumps(rows, indent=1))
    if args.json:
        print(json.dumps(rows, indent=1))
    else:
        print(f"steepening: every point {periods:g} wavelengths; dJ = relative change of L1(u)/u0 when alpha "
              "moves by 0.1, beta by 1, from the optimum")
        print("| u0 m/s | Mach | particles/wavelength | sigma | alpha* | beta* | L1(u)/u0 start -> end | dJ alpha | "
              "dJ beta | converged |")
        print("|---|---|---|---|---|---|---|---|---|---|")
        for r in rows:
            if r["status"] != "ok":
                print(f"| {r['amplitude']:g} | {r['mach']:.2g} | {r['particles']} | {r['sigma']:.3g} | "
                      f"{r['status']}: {r['problem']} |")
                continue
            print(f"| {r['amplitude']:g} | {r['mach']:.2g} | {r['particles']} | {r['sigma']:.3g} | {r['alpha']:.3g} | "
                  f"{r['beta']:.3g} | {r['l1_u_start']:.3e} -> {r['l1_u']:.3e} | {100 * r['dj_alpha']:+.2f}% | "
                  f"{100 * r['dj_beta']:+.3f}% | {'yes' if r['converged'] else 'no'} |")
    bad = [r for r in rows if r["status"] != "ok"]
    if bad:
        raise Unstable(f"{len(bad)} of {len(rows)} points went bad (rows written): {bad[0]['problem']}")
    return EXIT_OK


def cmd_cost_wave(args) -> int:
    """``jaxsph cost steepening``: the error against run time before and after the shock
    (OUT/steepening_cost.csv, .json, .md, .png)."""
    _x64()
    from ..gas.wave_cost import REGIMES, WAVE_VARIANTS, wave_cost, wave_orders
    from .common import cost_outputs, cost_rows, raise_if_rows_bad

    rows = cost_rows(args, lambda progress: wave_cost(quick=args.quick, repeats=args.repeats, progress=progress))
    order = wave_orders(rows)
    cols = ("regime", "variant", "particles", "n_steps", "status", "problem", "metric", "error", "run_s", "compile_s")
    md = [f"steepening: the error against run time (medians of {args.repeats}; before the shock RMS(u)/u0, "
          "after it L1(u)/u0)", "",
          "| regime | variant | particles/wavelength | steps | status | error | run s |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        md.append(f"| {r['regime']} | {r['variant']} | {r['particles']} | {r['n_steps']} | {r['status']} | "
                  + (f"{r['error']:.3e}" if r["status"] == "ok" else "") + f" | {r['run_s']:.3f} |")
    md += ["", "| regime, variant | convergence order |", "|---|---|"]
    md += [f"| {k} | {'-' if v is None else f'{v:.2f}'} |" for k, v in order.items()]
    panels = []
    for reg, _, metric in REGIMES:
        curves = []
        for label, _ in WAVE_VARIANTS:
            g = [r for r in rows if r["regime"] == reg and r["variant"] == label and r["status"] == "ok"]
            curves.append((label, [r["run_s"] for r in g], [r["error"] for r in g], order[f"{reg}: {label}"]))
        panels.append(("RMS(u - u_exact)/u0" if metric == "rms_u" else "L1(u)/u0", reg, curves))
    cost_outputs(args.out, "steepening_cost", rows, cols, order, md, panels, "steepening: what accuracy costs")
    print("\n".join(md))
    raise_if_rows_bad(rows, lambda r: f"{r['variant']} at {r['particles']}")
    return EXIT_OK
