"""Command line: ``jaxsph {run,calibrate,sweep,study,cost,advise} ...``.

One contract for every subcommand:

- every user error (a bad value, a bad combination, a path that cannot be
  written or read) is found before anything is compiled and gives one line on
  stderr (what, which value, what would be valid) and exit 2, no traceback,
  nothing on stdout, no output file;
- a run that goes unstable or whose moving particles leave their pairs is a
  status, never a number: exit 3, saying which;
- anything unexpected is caught here: its traceback goes to a log file whose
  path the message names, exit 1 (``--debug`` shows it instead).

Progress goes to stderr (off with ``--quiet``): on a terminal one line updated
in place; otherwise at most a line every few seconds; nothing for work that
ends within two seconds.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
import traceback

__all__ = ["main", "make_parser", "build_scene", "Progress"]

EXIT_OK, EXIT_INTERNAL, EXIT_USAGE, EXIT_UNSTABLE = 0, 1, 2, 3


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2
        print(f"jaxsph: error: {message} (see '{self.prog} --help')", file=sys.stderr)
        raise SystemExit(EXIT_USAGE)


class Unstable(RuntimeError):
    """A run (or some of a sweep's lanes, or a calibration's iteration) cannot be trusted: exit 3."""


# ----------------------------------------------------------------- progress
class Progress:
    """Progress on stderr: one line updated in place on a terminal, else a line
    at most every ``every`` seconds; nothing before ``delay`` seconds."""

    def __init__(self, quiet: bool, delay: float = 2.0, every: float = 5.0, stream=None):
        self.quiet = quiet
        self.stream = sys.stderr if stream is None else stream
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.t0 = time.perf_counter()
        self.t_work, self.done0 = self.t0, 0
        self.delay, self.every = delay, every
        self.last = -1e9
        self.open_line = False

    def update(self, done: int, total: int, what: str = "steps", note: str = ""):
        """``done`` of ``total``; ``done`` 0 marks the start of the work (its
        rate and time left are measured from there, so a compilation before
        it is never counted)."""
        if self.quiet:
            return
        now = time.perf_counter()
        if done == 0:
            self.t_work, self.done0 = now, 0
            return
        el = now - self.t0
        if el < self.delay or (not self.tty and now - self.last < self.every and done < total):
            return
        self.last = now
        work = now - self.t_work
        rate = (done - self.done0) / work if work > 0 else 0.0
        left = (total - done) / rate if rate > 0 else float("nan")
        line = f"  {what} {done}/{total} ({100 * done / max(total, 1):.0f}%), {rate:,.3g}/s, {left:.0f} s left"
        if note:
            line += f"; {note}"
        if self.tty:
            self.stream.write("\r" + line[:120].ljust(120))
            self.open_line = done < total
            if not self.open_line:
                self.stream.write("\n")
        else:
            self.stream.write(line + "\n")
        self.stream.flush()

    def say(self, message: str):
        """A stage's message (same gating as :meth:`update`)."""
        if self.quiet:
            return
        now = time.perf_counter()
        if now - self.t0 < self.delay or (not self.tty and now - self.last < self.every):
            return
        self.last = now
        if self.open_line:
            self.stream.write("\n")
            self.open_line = False
        self.stream.write(f"  [{now - self.t0:5.0f} s] {message}\n")
        self.stream.flush()

    def close(self):
        if self.open_line and not self.quiet:
            self.stream.write("\n")
            self.open_line = False


# ----------------------------------------------------------------- values
def _float(name):
    def conv(s):
        try:
            return float(s)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name}: expected a number, got {s!r}") from None

    return conv


def _floats(name):
    def conv(s):
        try:
            v = tuple(float(x) for x in s.split(",") if x.strip())
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name}: expected comma-separated numbers, got {s!r}") from None
        if not v:
            raise argparse.ArgumentTypeError(f"{name}: expected comma-separated numbers, got {s!r}")
        return v

    return conv


def _walls(s):
    """``LO,HI[;LO,HI...]``: one pair of face kinds per axis."""
    pairs = tuple(tuple(k.strip() for k in axis.split(",")) for axis in s.split(";") if axis.strip())
    if not pairs or any(len(p) != 2 for p in pairs):
        raise argparse.ArgumentTypeError(f"--walls: expected LO,HI per axis (axes separated by ';'), e.g. rigid,open; got {s!r}")
    return pairs


def _int(name):
    def conv(s):
        try:
            return int(s)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name}: expected an integer, got {s!r}") from None

    return conv


def _strs(name):
    def conv(s):
        v = tuple(x.strip() for x in s.split(",") if x.strip())
        if not v:
            raise argparse.ArgumentTypeError(f"{name}: expected a comma-separated list, got {s!r}")
        return v

    return conv


# ----------------------------------------------------------------- paths
def _probe_write(option: str, folder: str, path: str):
    """Create and remove a file in ``folder``: the only check that holds as
    root, where permission bits say yes to /proc and read-only mounts."""
    try:
        fd, probe = tempfile.mkstemp(prefix=".jaxsph-probe-", dir=folder)
    except OSError as e:
        raise ValueError(f"{option}: cannot write in the folder {folder!r} (for {path!r}): "
                         f"{e.strerror or e}") from None
    os.close(fd)
    try:
        os.unlink(probe)
    except OSError:
        pass


def check_output_file(option: str, path: str, suffix: str | None = None):
    """``path`` can be written as a file: not a directory, its folder exists
    and a file can be created in it (tried), and, with ``suffix``, it ends in it.
    Outputs are written atomically (a file beside, renamed), so a folder that
    takes a new file takes the output."""
    if suffix and not path.lower().endswith(suffix):
        raise ValueError(f"{option}: got {path!r}; expected a file name ending in {suffix}")
    if os.path.isdir(path):
        raise ValueError(f"{option}: {path!r} is a directory; give a file name")
    parent = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(parent):
        raise ValueError(f"{option}: the folder {parent!r} of {path!r} does not exist")
    _probe_write(option, parent, path)


def check_output_dir(option: str, path: str):
    """``path`` is, or can be made, a directory a file can be created in (tried
    in it, or in its nearest existing ancestor)."""
    if os.path.exists(path) and not os.path.isdir(path):
        raise ValueError(f"{option}: {path!r} exists and is not a directory")
    probe = os.path.abspath(path)
    while not os.path.exists(probe):
        probe = os.path.dirname(probe)
    if not os.path.isdir(probe):
        raise ValueError(f"{option}: {probe!r} is not a directory (for {path!r})")
    _probe_write(option, probe, path)


def check_input_file(option: str, path: str):
    if not os.path.exists(path):
        raise ValueError(f"{option}: {path!r} does not exist")
    if not os.path.isfile(path):
        raise ValueError(f"{option}: {path!r} is not a file")
    if not os.access(path, os.R_OK):
        raise ValueError(f"{option}: {path!r} is not readable")


# ----------------------------------------------------------------- scenes
def _add_common(p):
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.add_argument("--debug", action="store_true", help="show an unexpected error's traceback instead of logging it")


def _preset_names() -> tuple:
    from .scene import PRESETS

    return tuple(PRESETS)


def _scene_help() -> str:
    """The scene argument's help, from the one table of presets."""
    return f"a preset ({', '.join(_preset_names())}) or a TOML file"


def _add_scene_options(p, positional=True):
    if positional:
        p.add_argument("scene", help=_scene_help())
    p.add_argument("--alpha", type=_float("--alpha"), help="Monaghan alpha_Pi (turns viscosity on)")
    p.add_argument("--beta", type=_float("--beta"), help="Monaghan beta_Pi (turns viscosity on)")
    p.add_argument("--viscosity", choices=["off", "monaghan"], help="off or monaghan: force artificial viscosity off or on")
    p.add_argument("--courant", type=_float("--courant"), help="Courant number C")
    p.add_argument("--dx", type=_float("--dx"), help="particle spacing (m)")
    p.add_argument("--h", type=_float("--h"), help="smoothing length (m)")
    p.add_argument("--kernel", help="cubic, quintic or gaussian")
    p.add_argument("--integrator", help="liu or symplectic")
    p.add_argument("--source-drive", dest="source_drive", help="pu (set p and u) or p (set p only)")
    p.add_argument("--dt-scale", dest="dt_scale", help="h (dt = C h/c0) or dx (dt = C dx/c0)")
    p.add_argument("--end-time", dest="end_time", type=_float("--end-time"), help="end time T (s)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--fixed", dest="moving", action="store_false", default=None, help="particles fixed at their sites")
    g.add_argument("--moving", dest="moving", action="store_true", default=None, help="Lagrangian particles")
    p.add_argument("--float32", action="store_true", help="run in float32 (default float64)")
    p.add_argument("--sensors", type=_floats("--sensors"), help="sensor positions X1,X2,... (m): pressure over time")
    p.add_argument("--sensor-stride", dest="sensor_stride", type=_int("--sensor-stride"),
                   help="record the sensors every N steps (default 1)")
    p.add_argument("--snapshots", type=_floats("--snapshots"), help="snapshot times T1,T2,... (s)")
    p.add_argument("--walls", type=_walls, help="the faces per axis, LO,HI[;LO,HI]: open, rigid, soft or absorbing "
                   "(an absorbing face needs --absorber)")
    p.add_argument("--absorber", type=_floats("--absorber"), metavar="THICKNESS,STRENGTH[,ORDER]",
                   help="the layer of every absorbing face: thickness (m), strength, profile order 1-4 (default 2)")
    p.add_argument("--kernel-correction", dest="kernel_correction", help="off or cspm (corrected kernel gradients)")
    p.add_argument("--jitter", type=_float("--jitter"), help="start the particles up to this fraction of dx off their sites")


_SCENE_FIELDS = ("courant", "dx", "h", "kernel", "integrator", "source_drive", "dt_scale", "end_time", "moving",
                 "sensors", "sensor_stride", "snapshots", "walls", "kernel_correction", "jitter")


def build_scene(args):
    """The scene named by ``args`` with its overrides (``ValueError`` if invalid)."""
    from . import scene as S

    if args.scene in S.PRESETS:
        base = None
    elif args.scene.endswith(".toml") or os.path.exists(args.scene):
        check_input_file("scene", args.scene)
        base = S.load_scene(args.scene)
    else:
        raise ValueError(f"scene: got {args.scene!r}; valid scenes are {sorted(S.PRESETS)} or a TOML file")
    ch = {k: getattr(args, k) for k in _SCENE_FIELDS if getattr(args, k, None) is not None}
    ref = S.PRESETS[args.scene]() if base is None else base
    if getattr(args, "alpha", None) is not None or getattr(args, "beta", None) is not None:
        ch["viscosity"] = "monaghan"
        ch["alpha"] = args.alpha if args.alpha is not None else (ref.alpha if ref.viscosity == "monaghan" else 0.0)
        ch["beta"] = args.beta if args.beta is not None else (ref.beta if ref.viscosity == "monaghan" else 0.0)
    if getattr(args, "viscosity", None) is not None:
        ch["viscosity"] = args.viscosity
    if getattr(args, "float32", False):
        ch["dtype"] = "float32"
    if getattr(args, "absorber", None) is not None:
        v = args.absorber
        if len(v) not in (2, 3) or (len(v) == 3 and v[2] != int(v[2])):
            raise ValueError(f"--absorber: got {','.join(f'{x:g}' for x in v)}; expected THICKNESS,STRENGTH or "
                             f"THICKNESS,STRENGTH,ORDER with a whole ORDER, e.g. 2.4,8 or 2.4,8,2")
        ch["absorber"] = S.Absorber(v[0], v[1], *([int(v[2])] if len(v) == 3 else []))
    if base is None:  # a preset adapts its own settings to what was changed
        return S.PRESETS[args.scene](**ch)
    return base.replace(**ch) if ch else base


def _x64():
    import jax

    jax.config.update("jax_enable_x64", True)
    return jax


# ----------------------------------------------------------------- run
def cmd_run(args) -> int:
    jax = _x64()
    import numpy as np

    from . import __version__
    from .analytic import theory_pressure
    from .io import atomic_save_vtu, atomic_savez, have_meshio
    from .metrics import evaluate, pipe_resonances, scene_error_mask
    from .sensors import sensor_sites
    from .solver import default_params, effect_names, make_model, problems, simulate_timed
    from .sources import make_sources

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
    model = make_model(scene)
    params = default_params(scene)
    prog = Progress(args.quiet or args.json)
    res, tm = simulate_timed(scene, params, progress=None if prog.quiet else (lambda d, n: prog.update(d, n)),
                             check=False, repeats=args.repeats)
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
        "provenance": {
            "jaxsph": __version__,
            "jax": jax.__version__,
            "dtype": scene.dtype,
            "device": str(jax.devices()[0].device_kind),
            "platform": jax.default_backend(),
        },
    }
    if args.save and args.save.lower().endswith(".vtu"):
        p_th = np.asarray(theory_pressure(scene, res.final.x, res.t))
        atomic_save_vtu(args.save, np.asarray(res.final.x), p=np.asarray(res.final.p), p_theory=p_th,
                        error=np.asarray(res.final.p) - p_th, drho=np.asarray(res.final.drho),
                        u=np.asarray(res.final.u), error_region=scene_error_mask(scene).astype(np.float64))
    elif args.save:
        arrays = dict(
            t=np.asarray(res.t), p=np.asarray(res.final.p), drho=np.asarray(res.final.drho),
            u=np.asarray(res.final.u), x=np.asarray(res.final.x), x0=model.lattice.x0,
            is_source=make_sources(scene, model.lattice.x0).is_source, error_mask=scene_error_mask(scene),
            p_theory=np.asarray(theory_pressure(scene, res.final.x, res.t)),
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
        from .plotting import plot_field, plot_field_nd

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


def _secs(t: float) -> str:
    return f"{t * 1e3:.3g} ms" if t < 1 else f"{t:.2f} s"


# ----------------------------------------------------------------- calibrate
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
    _x64()
    import numpy as np

    from .calibration import _check_free, _check_mode, _optimizer, calibrate, calibrate_starts, landscape, load_target

    scene = build_scene(args)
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
    _optimizer(args.optimizer, args.lr if args.lr > 0 else 1.0, 1)  # its name, before any file is read
    _check_mode(args.mode)
    if args.resume and not args.history:
        raise ValueError("--resume: needs --history FILE (the history to continue)")
    if args.history:
        check_output_file("--history", args.history)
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

    cals = None
    if starts is not None:
        cals = calibrate_starts(scene, starts, free=free, optimizer=args.optimizer, learning_rate=args.lr,
                                iterations=args.iterations, mode=args.mode, target=target, force_free=args.force_free,
                                callback=lambda k, rec: show(rec) if k == len(starts) - 1 else None)
        cal = min(cals, key=lambda c: c.eps_pre)
    else:
        cal = calibrate(scene, free=free, start=start, optimizer=args.optimizer, learning_rate=args.lr,
                        iterations=args.iterations, mode=args.mode, target=target, history=args.history,
                        resume=args.resume, force_free=args.force_free, callback=show)
    prog.close()

    def summary(c):
        return dict(alpha=c.alpha, beta=c.beta, eps_pre=c.eps_pre, eps_pre_start=c.eps_pre_start,
                    iterations=c.iterations, free=list(c.free), calibrated=list(c.calibrated),
                    identifiability={i.name: i.as_dict() for i in c.identifiability}, resumed_from=c.resumed_from,
                    history=[{k: r[k] for k in ("iteration", "alpha", "beta", "eps_pre", "grad")} for r in c.history])

    out = summary(cal)
    if cals is not None:
        out["starts"] = [dict(start=list(s), **summary(c)) for s, c in zip(starts, cals)]
    if args.plot:
        from .plotting import plot_calibration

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
                      f"eps_pre {c.eps_pre:.6e}")
            print("  best:")
        print(f"  alpha_Pi {cal.alpha:.5f}   beta_Pi {cal.beta:.4f}")
        print(f"  eps_pre  {cal.eps_pre:.6e}  (start {cal.eps_pre_start:.6e}, "
              f"{100 * (1 - cal.eps_pre / cal.eps_pre_start):.2f}% lower)")
        if args.history:
            print(f"  history  {args.history}")
        if args.plot:
            print(f"  plot     {args.plot}")
    return EXIT_OK


def _identifiability_line(i, cal) -> str:
    from .identify import THRESHOLD, TOLERANCE

    sym = {"alpha": "alpha_Pi", "beta": "beta_Pi"}[i.name]
    s = "inf (a range end is unstable)" if i.sensitivity == float("inf") else f"{100 * i.sensitivity:.3g}%"
    if i.held:
        return (f"{sym:9s} not identifiable on this scene: its range moves eps_pre by {s} (< {100 * THRESHOLD:g}%); "
                f"held at {getattr(cal, i.name):g} (--force-free frees it)")
    unc = "" if i.uncertainty is None else (f", +- {i.uncertainty:.3g} (eps_pre within {100 * TOLERANCE:g}% of "
                                            f"its minimum)")
    tag = "identifiable" if i.identifiable else "not identifiable, forced free"
    return f"{sym:9s} {tag}: its range moves eps_pre by {s}{unc}"


# ----------------------------------------------------------------- sweep
def cmd_sweep(args) -> int:
    _x64()
    import csv
    import io

    from .io import atomic_write_text
    from .solver.lanes import STRATEGIES
    from .sweeps import SWEEP_COLUMNS, sweep

    lists = {k: getattr(args, "sw_" + k) for k in ("courant", "alpha", "beta", "dx", "kernel", "integrator")}
    scene = build_scene(args)
    if args.strategy not in STRATEGIES:
        raise ValueError(f"--strategy: got {args.strategy!r}; valid strategies are {', '.join(STRATEGIES)}")
    if args.out:
        check_output_dir("--out", args.out)
    prog = Progress(args.quiet or args.json)
    rows = sweep(scene, strategy=args.strategy, progress=lambda d, n: prog.update(d, n, "variants"), **lists)
    prog.close()
    if args.out:
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=list(SWEEP_COLUMNS))
        w.writeheader()
        w.writerows(rows)
        atomic_write_text(os.path.join(args.out, "sweep.csv"), buf.getvalue())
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


# ----------------------------------------------------------------- study
def cmd_study(args) -> int:
    _x64()
    from .study import run_study

    check_output_dir("--out", args.out)
    prog = Progress(args.quiet, delay=0.0)
    res = run_study(args.out, quick=args.quick, progress=prog.say)
    print(f"study written to {args.out}: table2.csv, table2.md, report.md, figures")
    for name in ("propagation", "interference"):
        r = res[name]
        print(f"  {name}: best alpha {r['best_alpha']:.2f} (eps_pre {r['best_eps']:.5e}), calibrated "
              f"{r['calibrated_alpha']:.4f}; standard SPH {r['eps_off']:.5e}")
    return EXIT_OK


# ----------------------------------------------------------------- cost
def cmd_cost(args) -> int:
    _x64()
    import csv
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from . import scene as S
    from .advise import advised, refusal
    from .cost import accuracy_cost, fdtd_front, halving_cost, headline, plot_dispersion, scaling, stability_table
    from .io import atomic_savefig, atomic_write_text

    if args.repeats < 1:
        raise ValueError(f"--repeats: got {args.repeats}; expected an integer >= 1 (runs timed per setting)")
    check_output_dir("--out", args.out)
    prog = Progress(args.quiet, delay=0.0)

    def show(k, n, label):
        prog.update(k, n, "settings", label)

    presets = [args.scene] if args.scene != "all" else ["propagation", "interference"]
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
    return EXIT_OK


# ----------------------------------------------------------------- advise
def _space_from_args(args, dim):
    from .advise import Space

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
    from .advise import advice_dict, advise, plot_advice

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
    scene = build_scene(args)
    space = _space_from_args(args, scene.dim)
    prog = Progress(args.quiet or args.json, delay=0.0, every=5.0)
    adv = advise(scene, target, metric, space, verify=args.verify, max_verify=args.max_verify,
                 calibration_runs=args.calibration_runs, repeats=args.repeats, progress=prog.say)
    prog.close()
    out = advice_dict(adv, args.scene)
    if args.plot:
        plot_advice(adv, args.plot)
    if args.json:
        print(json.dumps(out))
    else:
        unit = " Pa" if metric == "rms" else ""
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
    if not adv.met:
        best = "nothing ran stably" if adv.best is None else f"the best found has {metric} {adv.best.value(metric):.4g}"
        print(f"jaxsph: no candidate reaches {metric} <= {target:g}; {best} ({adv.best.candidate.label() if adv.best else ''})",
              file=sys.stderr)
        return EXIT_UNSTABLE
    return EXIT_OK


# ----------------------------------------------------------------- parser
def make_parser():
    p = _Parser(prog="jaxsph", description="Differentiable SPH for sound waves")
    sub = p.add_subparsers(dest="cmd", required=True, parser_class=_Parser)
    r = sub.add_parser("run", help="run a scene against its analytic solution")
    _add_scene_options(r)
    r.add_argument("--plot", metavar="FILE.png", help="write the field against the theory")
    r.add_argument("--save", metavar="FILE.npz|FILE.vtu",
                   help="write the final fields, snapshots and sensor traces (.npz), or the final particles for "
                        "ParaView (.vtu; needs the paraview extra)")
    r.add_argument("--repeats", type=_int("--repeats"), default=0,
                   help="time this many more calls of the compiled run and report their median as run_s "
                        "(the first call is first_run_s; default 0: run_s is the one call)")
    r.add_argument("--json", action="store_true", help="print one JSON object and nothing else")
    _add_common(r)
    r.set_defaults(func=cmd_run)
    c = sub.add_parser("calibrate", help="fit alpha_Pi, beta_Pi by gradient descent on eps_pre")
    _add_scene_options(c)
    c.add_argument("--free", default="alpha,beta", help="parameters to fit: alpha, beta or alpha,beta")
    c.add_argument("--start", type=_floats("--start"), help="starting point ALPHA,BETA (default the scene's)")
    c.add_argument("--starts", help="several starting points 'A,B;A,B;...', calibrated together as lanes of one "
                                    "program; reports each and the best (no --history)")
    c.add_argument("--optimizer", default="adam", help="adam (default), sgd, adabelief, rmsprop, lion")
    c.add_argument("--lr", type=_float("--lr"), default=2.0, help="learning rate in scaled units (alpha/0.01, beta/0.5)")
    c.add_argument("--iterations", type=_int("--iterations"), default=40)
    c.add_argument("--mode", default="forward", help="gradient mode: forward (default) or reverse")
    c.add_argument("--target", metavar="FILE.npz", help="fit a reference (jaxsph run --save output) instead of theory")
    c.add_argument("--force-free", dest="force_free", action="store_true",
                   help="keep free a parameter the scene cannot identify (default: held at its start)")
    c.add_argument("--history", metavar="FILE.jsonl", help="append every iteration, synced, to this file")
    c.add_argument("--resume", action="store_true", help="continue after the last complete line of --history")
    c.add_argument("--plot", metavar="FILE.png", help="eps_pre and parameters per iteration, path over the landscape")
    c.add_argument("--landscape-grid", dest="landscape_grid", default="9x5", help="landscape grid for --plot, AxB")
    c.add_argument("--json", action="store_true")
    _add_common(c)
    c.set_defaults(func=cmd_calibrate)
    w = sub.add_parser("sweep", help="eps_pre over Courant numbers, alpha, beta, dx, kernels, integrators")
    w.add_argument("scene", help=_scene_help())
    for k, conv in (("courant", _floats), ("alpha", _floats), ("beta", _floats), ("dx", _floats),
                    ("kernel", _strs), ("integrator", _strs)):
        w.add_argument(f"--{k}", dest=f"sw_{k}", type=conv(f"--{k}"), help=f"comma-separated {k} values")
    w.set_defaults(**{k: None for k in _SCENE_FIELDS + ("alpha", "beta", "viscosity", "absorber")}, float32=False)
    w.add_argument("--h", type=_float("--h"), help="smoothing length (m)")
    w.add_argument("--end-time", dest="end_time", type=_float("--end-time"))
    g = w.add_mutually_exclusive_group()
    g.add_argument("--fixed", dest="moving", action="store_false", default=None)
    g.add_argument("--moving", dest="moving", action="store_true", default=None)
    w.add_argument("--float32", action="store_true")
    w.add_argument("--strategy", default="auto", help="auto (default: the fastest predicted), sequential, parallel (a thread per core) or vmap")
    w.add_argument("--out", metavar="DIR", help="write DIR/sweep.csv and DIR/sweep.json")
    w.add_argument("--json", action="store_true")
    _add_common(w)
    w.set_defaults(func=cmd_sweep)
    st = sub.add_parser("study", help="rerun the study (docs/physics.md section 7)")
    st.add_argument("--out", default="study", metavar="DIR")
    st.add_argument("--quick", action="store_true", help="end times / 10 and coarse grids")
    _add_common(st)
    st.set_defaults(func=cmd_study)
    co = sub.add_parser("cost", help="what accuracy costs in time (error against run time, Pareto front)")
    co.add_argument("scene", nargs="?", default="all", choices=["all", *_preset_names()],
                    help=f"a preset ({', '.join(_preset_names())}), or all (default: propagation and interference)")
    co.add_argument("--quick", action="store_true", help="end time / 10 and fewer variants")
    co.add_argument("--repeats", type=_int("--repeats"), default=3)
    co.add_argument("--out", default="cost", metavar="DIR")
    _add_common(co)
    co.set_defaults(func=cmd_cost)
    ad = sub.add_parser("advise", help="the cheapest settings that reach an accuracy (RMS or eps_pre)")
    ad.add_argument("scene", help=_scene_help())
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
    ad.set_defaults(**{k: None for k in _SCENE_FIELDS + ("alpha", "beta", "viscosity", "absorber") if k != "end_time"},
                    float32=False)
    _add_common(ad)
    ad.set_defaults(func=cmd_advise)
    return p


def _log_internal_error(argv) -> str:
    fd, path = tempfile.mkstemp(prefix="jaxsph-error-", suffix=".log")
    with os.fdopen(fd, "w") as f:
        f.write(f"jaxsph {' '.join(argv)}\n\n")
        traceback.print_exc(file=f)
    return path


def main(argv=None) -> int:
    import warnings

    argv = sys.argv[1:] if argv is None else list(argv)
    args = make_parser().parse_args(argv)
    said = set()

    def warn_once(msg, cat, *a, **k):
        text = str(msg)
        if text not in said:
            said.add(text)
            print(f"jaxsph: warning: {text}", file=sys.stderr)

    from .solver.types import SimulationError

    with warnings.catch_warnings():
        warnings.simplefilter("always")
        warnings.showwarning = warn_once
        try:
            return args.func(args)
        except ValueError as e:
            print(f"jaxsph: error: {e}", file=sys.stderr)
            return EXIT_USAGE
        except (Unstable, SimulationError) as e:
            print(f"jaxsph: {e}", file=sys.stderr)
            return EXIT_UNSTABLE
        except KeyboardInterrupt:
            print("jaxsph: interrupted", file=sys.stderr)
            return 130
        except Exception as e:  # noqa: BLE001 - the top of the program: log it, never a traceback
            if getattr(args, "debug", False):
                raise
            path = _log_internal_error(argv)
            print(f"jaxsph: internal error: {type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''} "
                  f"(the traceback is in {path}; --debug shows it)", file=sys.stderr)
            return EXIT_INTERNAL


if __name__ == "__main__":
    sys.exit(main())
