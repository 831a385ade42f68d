"""What every subcommand shares: the exit codes and the error contract
(:mod:`jaxsph.cli`), progress on stderr, the option values, the checks of
output and input paths, and the scene options with the scene they build."""
from __future__ import annotations

from types import MappingProxyType

import argparse
import json
import os
import sys
import tempfile
import time

from ..scene.presets import DEFAULT_BETA  # the one default beta_Pi (a scene file's own is kept)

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


def _numbers(name, kind, what):
    """An argparse type: comma-separated ``kind`` values (at least one)."""
    def conv(s):
        try:
            v = tuple(kind(x) for x in s.split(",") if x.strip())
        except ValueError:
            v = ()
        if not v:
            raise argparse.ArgumentTypeError(f"{name}: expected comma-separated {what}, got {s!r}")
        return v

    return conv


def _floats(name):
    return _numbers(name, float, "numbers")


def _ints(name):
    return _numbers(name, int, "whole numbers")


def _alpha(s):
    """``--alpha``: a number, or ``law`` (the shipped viscosity law's α for the scene's settings)."""
    if s.strip().lower() == "law":
        return "law"
    return _float("--alpha")(s)


def _alphas(s):
    """A sweep's ``--alpha``: comma-separated numbers and/or ``law``."""
    out = tuple(x.strip().lower() if x.strip().lower() == "law" else x for x in s.split(",") if x.strip())
    try:
        out = tuple(x if x == "law" else float(x) for x in out)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--alpha: expected comma-separated numbers and/or law, got {s!r}") from None
    if not out:
        raise argparse.ArgumentTypeError(f"--alpha: expected comma-separated numbers and/or law, got {s!r}")
    return out


def law_for(scene, quiet: bool, what: str = "alpha_Pi", extrapolate: bool = False):
    """The shipped law's α_Π (and β_Π) for ``scene``'s settings, said on stderr
    (unless ``quiet``): ``(alpha, beta, info)``; ``info`` goes in JSON outputs.
    Outside the fit the law is read at the nearest fitted setting (``info``'s
    ``clipped``), a setting the map never ran is refused (``ValueError``),
    unless ``extrapolate`` (``--extrapolate``)."""
    from ..viscosity_law import law_alpha, settings_row, shipped_law
    from ..viscosity_map import scene_kind

    law = shipped_law()
    try:
        a, gain, notes = law_alpha(scene, law, extrapolate=extrapolate)
    except ValueError as e:
        raise ValueError(f"--alpha law: {str(e).removeprefix('law: ')}") from None
    b = law.beta(scene_kind(scene))
    info = dict(alpha=a, beta=b, expected_gain=gain, kind=scene_kind(scene), extrapolated=bool(extrapolate and notes),
                clipped=not extrapolate and law.clipped(row := settings_row(scene))[0] != row,
                **({"extrapolation": notes} if extrapolate else {"notes": notes}))
    if not quiet:
        msg = (f"jaxsph: {what} = {a:.4g} from the viscosity law ({scene_kind(scene)} scenes, beta_Pi {b:g}; "
               f"expected gain {100 * gain:.1f}% over alpha_Pi = 0)")
        if notes:
            msg += ("; extrapolated (--extrapolate) outside its fit: " if extrapolate else "; ") + "; ".join(notes)
        print(msg, file=sys.stderr)
    return a, b, info


def _sensors(s):
    """``--sensors``: comma-separated positions, each ``X`` in 1D or ``X:Y`` / ``X:Y:Z`` (m) in 2D/3D."""
    out = []
    for part in (x.strip() for x in s.split(",")):
        if not part:
            continue
        try:
            v = tuple(float(c) for c in part.split(":"))
        except ValueError:
            v = ()
        if not v or len(v) > 3:
            raise argparse.ArgumentTypeError(f"--sensors: expected comma-separated positions X (1D) or X:Y[:Z] (2D/3D), "
                                             f"got {part!r} in {s!r}")
        out.append(v[0] if len(v) == 1 else v)
    if not out:
        raise argparse.ArgumentTypeError(f"--sensors: expected comma-separated positions X or X:Y[:Z], got {s!r}")
    return tuple(out)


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


# ----------------------------------------------------------------- clusters
def cluster_client(address: str):
    """A ``dask.distributed.Client`` on the scheduler at ``address`` (``--cluster``),
    ``ValueError`` for a malformed address, a missing package or no scheduler."""
    if not address.startswith(("tcp://", "tls://", "inproc://", "ucx://")):
        raise ValueError(f"--cluster: got {address!r}; expected a scheduler address like tcp://HOST:8786")
    try:
        from distributed import Client
    except ImportError:
        raise ValueError("--cluster: needs dask.distributed: pip install -e '.[cluster]'") from None
    try:
        return Client(address, timeout=20)
    except (OSError, TimeoutError) as e:
        raise ValueError(f"--cluster: cannot reach a Dask scheduler at {address!r}: {e}") from None


# ----------------------------------------------------------------- scenes
def _add_common(p):
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.add_argument("--debug", action="store_true", help="show an unexpected error's traceback instead of logging it")


def _preset_names() -> tuple:
    from ..scene import PRESETS

    return tuple(PRESETS)


def _scene_help() -> str:
    """The scene argument's help, from the one table of presets."""
    return (f"a preset ({', '.join(_preset_names())}) or a TOML file; run and calibrate also take a gas "
            "tube (sod, noh, strong_tube) and the steepening sine (steepening)")


#: one rule for --dx in every subcommand: the scene's h/dx is kept (h scales with dx) unless --h is given
DX_HELP = "particle spacing (m); h scales with it (the scene's h/dx is kept) unless --h is given"


def _add_scene_options(p, positional=True):
    if positional:
        p.add_argument("scene", help=_scene_help())
    p.add_argument("--alpha", type=_alpha, help="Monaghan alpha_Pi (turns viscosity on), or law: the viscosity law's "
                   "alpha for the scene's settings")
    p.add_argument("--extrapolate", action="store_true", help="with --alpha law: evaluate the law outside its fit "
                   "(default: read it at the nearest fitted setting; refuse a setting the map never ran)")
    p.add_argument("--beta", type=_float("--beta"), help=f"Monaghan beta_Pi (turns viscosity on; default {DEFAULT_BETA:g} "
                   "where viscosity is on, unless the scene file declares its own)")
    p.add_argument("--viscosity", choices=["off", "monaghan"], help="off or monaghan: force artificial viscosity off or on")
    p.add_argument("--courant", type=_float("--courant"), help="Courant number C")
    p.add_argument("--dx", type=_float("--dx"), help=DX_HELP)
    p.add_argument("--h", type=_float("--h"), help="smoothing length (m); default the scene's h/dx times --dx")
    p.add_argument("--kernel", help="cubic, quintic or gaussian")
    p.add_argument("--integrator", help="liu or symplectic")
    p.add_argument("--source-drive", dest="source_drive", help="pu (set p and u) or p (set p only); driven: pu or riemann (density of the simple wave)")
    p.add_argument("--dt-scale", dest="dt_scale", help="h (dt = C h/c0) or dx (dt = C dx/c0)")
    p.add_argument("--end-time", dest="end_time", type=_float("--end-time"), help="end time T (s)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--fixed", dest="moving", action="store_false", default=None, help="particles fixed at their sites")
    g.add_argument("--moving", dest="moving", action="store_true", default=None, help="Lagrangian particles")
    p.add_argument("--float32", action="store_true", help="run in float32 (default float64)")
    p.add_argument("--sensors", type=_sensors, help="sensor positions (m), comma-separated: X1,X2 in 1D, X:Y or X:Y:Z "
                   "points in 2D/3D (e.g. 1:2,3:0.5): pressure over time")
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


_A, _T, _S, _D = "acoustic", "tube", "steepening", "driven"
#: every scene option a kind of scene may refuse: argparse dest -> (its flag, the kinds that take it).
#: The kinds: acoustic (the linear scenes), tube (sod, noh, strong_tube), steepening, driven.
#: Options every kind takes (--alpha, --beta, --courant, --kernel, --float32) are not listed.
SCENE_OPTIONS = MappingProxyType({
    **{d: (f, frozenset({_A})) for d, f in (
        ("h", "--h"), ("dt_scale", "--dt-scale"), ("moving", "--fixed/--moving"), ("sensors", "--sensors"),
        ("sensor_stride", "--sensor-stride"), ("snapshots", "--snapshots"), ("walls", "--walls"),
        ("absorber", "--absorber"), ("kernel_correction", "--kernel-correction"), ("jitter", "--jitter"),
        ("viscosity", "--viscosity"), ("law_file", "--law"), ("devices", "--devices"), ("target", "--target"),
        ("starts", "--starts"), ("also", "--also"), ("omegas", "--omegas"), ("robust", "--robust"),
        ("history", "--history"), ("resume", "--resume"))},
    "dx": ("--dx", frozenset({_A, _D})), "source_drive": ("--source-drive", frozenset({_A, _D})),
    "end_time": ("--end-time", frozenset({_A, _D})),
    **{d: (f, frozenset({_T})) for d, f in (
        ("smoothing", "--smoothing"), ("density", "--density"), ("energy", "--energy"), ("alpha_u", "--alpha-u"),
        ("t_end", "--t-end"), ("window", "--window"), ("near", "--near"), ("far_capacity", "--far-capacity"),
        ("weight", "--weight"))},
    "integrator": ("--integrator", frozenset({_A, _T})),
    **{d: (f, frozenset({_T, _S})) for d, f in (
        ("particles", "--particles"), ("switch", "--switch"), ("alpha_min", "--alpha-min"),
        ("alpha_max", "--alpha-max"), ("ell", "--ell"))},
    "eta": ("--eta", frozenset({_T, _S, _D})), "sigma": ("--sigma", frozenset({_S})),
    **{d: (f, frozenset({_S, _D})) for d, f in (("amplitude", "--amplitude"), ("eos_kind", "--eos"), ("form", "--form"))},
})


def refuse_options(args, kind: str, name: str) -> None:
    """``ValueError`` naming the first option given that a scene of ``kind`` does not take, and the
    options it does take (:data:`SCENE_OPTIONS`)."""
    for dest, (flag, kinds) in SCENE_OPTIONS.items():
        v = getattr(args, dest, None)
        if kind not in kinds and v is not None and (dest == "moving" or v is not False):
            takes = [f for f, ks in SCENE_OPTIONS.values() if kind in ks]
            raise ValueError(f"{flag}: not an option of the scene {name!r} (its options: "
                             + ", ".join(takes + ["--alpha", "--beta", "--courant", "--kernel", "--float32"]) + ")")


#: the acoustic map's options a gas map (a tube's, the steepening sine's) has no use for (argparse dest -> flag)
MAP_ACOUSTIC = MappingProxyType({"m_dx": "--dx", "m_kernel": "--kernel", "m_courant": "--courant",
                                  "m_integrator": "--integrator", "m_moving": "--motion/--moving/--fixed",
                                  "m_jitter": "--jitter", "omega": "--omega", "m_dim": "--dim",
                                  "free_beta": "--free-beta", "end_time": "--end-time", "resume": "--resume",
                                  "cluster": "--cluster"})



def build_scene(args, viscous: bool = False):
    """The scene named by ``args`` with its overrides (``ValueError`` if invalid).
    ``--dx`` without ``--h`` keeps the scene's h/Δx.  Where the viscosity is
    turned on (``--alpha``/``--beta``/``--viscosity monaghan``, or ``viscous``:
    a subcommand that always runs it) β_Π is ``--beta``, else the scene
    file's own, else :data:`DEFAULT_BETA`.
    ``--alpha law``: α_Π (and β_Π unless given) from the shipped viscosity
    law at the scene's settings, said on stderr; ``args.law`` keeps what it said."""
    from .. import scene as S

    refuse_options(args, "acoustic", args.scene)
    if args.scene in S.PRESETS:
        base = None
    elif args.scene.endswith(".toml") or os.path.exists(args.scene):
        check_input_file("scene", args.scene)
        base = S.load_scene(args.scene)
    else:
        raise ValueError(f"scene: got {args.scene!r}; valid scenes are {sorted(S.PRESETS)} or a TOML file")
    ch = {k: getattr(args, k) for k in _SCENE_FIELDS if getattr(args, k, None) is not None}
    ref = S.PRESETS[args.scene]() if base is None else base
    asked = args
    law = getattr(args, "alpha", None) == "law"
    if law:
        args = argparse.Namespace(**{**vars(args), "alpha": 0.0})
    if "dx" in ch and "h" not in ch:  # one rule for --dx: h/dx kept
        ch["h"] = round(ref.h / ref.dx * ch["dx"], 12)
    viscous = (getattr(args, "alpha", None) is not None or getattr(args, "beta", None) is not None
               or getattr(args, "viscosity", None) == "monaghan" or viscous)
    if viscous:
        ch["viscosity"] = "monaghan"
        ch["alpha"] = args.alpha if getattr(args, "alpha", None) is not None else (
            ref.alpha if ref.viscosity == "monaghan" else 0.0)
        ch["beta"] = args.beta if getattr(args, "beta", None) is not None else (
            ref.beta if ref.viscosity == "monaghan" else DEFAULT_BETA)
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
        sc = S.PRESETS[args.scene](**ch)
    else:
        sc = base.replace(**ch) if ch else base
    if law:
        a, b, info = law_for(sc, getattr(args, "quiet", False) or getattr(args, "json", False),
                             extrapolate=getattr(args, "extrapolate", False))
        if getattr(args, "beta", None) is not None:
            info["beta"] = b = args.beta
        sc = sc.replace(alpha=a, beta=b)
        asked.law = info  # what the law said, for the subcommand's JSON
    return sc


def _x64():
    import jax

    jax.config.update("jax_enable_x64", True)
    return jax


def _secs(t: float) -> str:
    return f"{t * 1e3:.3g} ms" if t < 1 else f"{t:.2f} s"


def cost_rows(args, run_rows):
    """The cost commands' start: ``--repeats`` checked, ``--out`` checked, progress shown:
    ``run_rows(progress)`` -> rows."""
    if args.repeats < 1:
        raise ValueError(f"--repeats: got {args.repeats}; expected an integer >= 1 (runs timed per setting)")
    check_output_dir("--out", args.out)
    prog = Progress(args.quiet, delay=0.0)
    rows = run_rows(lambda k, n, label: prog.update(k, n, "settings", label))
    prog.close()
    return rows


def cost_outputs(out: str, stem: str, rows, cols, orders: dict, md: list, panels, title: str) -> None:
    """Write OUT/STEM.csv, .json (rows and orders), .md and .png (atomically).  panels: one
    ``(ylabel, title, curves)`` per axis, a curve ``(label, run_s list, error list, order)``:
    error against run time, log-log."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..io import atomic_savefig, atomic_write_csv, atomic_write_text

    os.makedirs(out, exist_ok=True)
    atomic_write_csv(os.path.join(out, f"{stem}.csv"), rows, cols)
    atomic_write_text(os.path.join(out, f"{stem}.json"), json.dumps(dict(rows=rows, orders=orders), indent=1))
    atomic_write_text(os.path.join(out, f"{stem}.md"), "\n".join(md) + "\n")
    one = len(panels) == 1
    fig, axes = plt.subplots(1, len(panels), figsize=(7.5, 5) if one else (6 * len(panels), 4.8), squeeze=False)
    for ax, (ylabel, sub, curves) in zip(axes[0], panels):
        for i, (label, xs, ys, o) in enumerate(curves):
            if xs:
                ax.loglog(xs, ys, "o-", color=f"C{i}", label=label + ("" if o is None else f" (order {o:.2f})"))
        ax.set_xlabel("run time (s)")
        ax.set_ylabel(ylabel)
        ax.set_title(sub)
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    atomic_savefig(fig, os.path.join(out, f"{stem}.png"), dpi=110)
    plt.close(fig)


def raise_if_rows_bad(rows, describe) -> None:
    """``Unstable`` naming the first bad rows (``describe(row)``) where any row is not ok."""
    bad = [r for r in rows if r["status"] != "ok"]
    if bad:
        raise Unstable(f"{len(bad)} of {len(rows)} settings went bad (rows and files written): "
                       + "; ".join(f"{describe(r)}: {r['problem']}" for r in bad[:3]))
