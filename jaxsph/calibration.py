"""Gradient calibration of the Monaghan viscosity (α_Π, β_Π) against ε_pre.

The loss is ε_pre (docs/physics.md §6) of the run's final pressure against the
analytic solution, or against a reference loaded from a file (a finer run's
saved field, or recorded sensor traces).  Its gradient is taken in forward
mode by default (two parameters: ``jacfwd`` pushes both tangents through one
primal run, memory independent of run length), or in reverse mode with
``jax.checkpoint`` over blocks of steps.

α_Π, β_Π >= 0 is kept by **projection** (clip at 0 after each update): the
best α_Π can sit on the bound (standard SPH) and projection reaches it
exactly, where a positive reparametrisation (softplus, exp) only approaches
it, with a gradient that vanishes there.

The optimiser works in scaled coordinates ``z = θ / scale`` (default scale
0.01 for α_Π, 0.5 for β_Π), so one learning rate suits both.
"""
from __future__ import annotations

from types import MappingProxyType

import dataclasses
import functools
import json
import os
from pathlib import Path
from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax

from .analytic import theory_pressure
from .metrics import eps_pre, scene_error_mask
from .scene import Scene
from .sensors import sensor_sites
from .solver import SimulationError, Tuning, default_params, default_tuning, diagnose, make_model, make_run, static_key

__all__ = ["Target", "load_target", "make_loss", "value_and_grad", "value_and_grad_lanes", "calibrate",
           "calibrate_starts", "landscape", "Calibration",
           "PARAMS", "DEFAULT_SCALE", "gradient_tuning", "CalibrationUnstable"]

PARAMS = ("alpha", "beta")
DEFAULT_SCALE = MappingProxyType({"alpha": 0.01, "beta": 0.5})


@dataclasses.dataclass(frozen=True, eq=False)
class Target:
    """A reference to fit instead of the analytic solution.

    kind ``"field"``: pressure ``p`` (N_ref,) at positions ``x`` (N_ref,) at the
    end time (e.g. a finer run's ``--save`` file); interpolated onto the
    run's particles in the error region.
    kind ``"sensors"``: traces ``p`` (records, sensors) at times ``t`` and
    positions ``x`` (sensors,); the scene must have sensors at those positions.
    """

    kind: str
    p: np.ndarray
    x: np.ndarray
    t: np.ndarray | None = None
    source: str = ""


def load_target(path) -> Target:
    """Load a reference from an npz written by ``jaxsph run --save`` (or the same keys):
    sensor traces (``sensor_t``, ``sensor_p``, ``sensor_x``) if present, else the final field (``p``, ``x``)."""
    path = str(path)
    try:
        d = np.load(path)
    except (OSError, ValueError) as e:
        raise ValueError(f"target: cannot read {path!r}: {e}") from None
    if "sensor_p" in d:
        return Target("sensors", np.asarray(d["sensor_p"]), np.asarray(d["sensor_x"]), np.asarray(d["sensor_t"]), path)
    if "p" in d and "x" in d:
        x = np.asarray(d["x"])
        return Target("field", np.asarray(d["p"]), x[:, 0] if x.ndim == 2 else x, None, path)
    raise ValueError(f"target: {path!r} has neither sensor_p/sensor_x/sensor_t nor p/x arrays")


def gradient_tuning(scene: Scene, mode: str = "forward") -> Tuning:
    """The tuning of a differentiated run: one step per loop iteration (two
    made forward mode with moving particles 13% slower, reverse mode 16%)
    and, in forward mode, tangents computed inside the storing conditional."""
    return default_tuning(scene).replace(unroll=1, tangents_in_branch=mode == "forward")


def make_loss(scene: Scene, target: Target | None = None, remat_block: int | None = None,
              tuning: Tuning | None = None, with_monitors: bool = False) -> Callable:
    """``loss(alpha, beta) -> ε_pre`` (traced, differentiable).

    ``with_monitors``: return ``(ε_pre, (first_bad_step, max_displacement,
    finite))`` instead, the run's own monitors (:func:`jaxsph.solver.diagnose`
    reads them), so that a differentiated run that blew up or left its pairs
    is caught like a forward run.

    ``tuning``: the run's performance devices; default
    ``gradient_tuning(scene, "reverse")``, right for any differentiation
    (:func:`value_and_grad` passes the forward-mode one where it applies; pass
    the forward run's :func:`jaxsph.solver.default_tuning` for a loss only evaluated).

    Theory: ``(1/n) sqrt(Σ((p - p_th)/P)^2)`` over the error region at the end
    time, theory at the particles' positions.  Field target: the same against
    the reference interpolated (linearly) at the particles' positions.
    Sensor target: the same over all records and sensors.
    """
    if scene.viscosity != "monaghan":
        scene = scene.replace(viscosity="monaghan")
    run = make_run(scene, tuning=gradient_tuning(scene, "reverse") if tuning is None else tuning,
                   remat_block=remat_block)
    base = default_params(scene)
    mask = np.nonzero(scene_error_mask(scene))[0]
    if target is not None and scene.dim > 1:
        raise ValueError(f"target: reference fields and sensor traces are compared in 1D scenes only; this scene is "
                         f"{scene.dim}D: calibrate against the theory (no target)")
    if target is not None and target.kind == "sensors":
        if not scene.sensors:
            raise ValueError("target: a sensor-trace target needs a scene with sensors at the traces' positions")
        x0 = make_model(scene).lattice.x0
        xs = x0[sensor_sites(scene, x0), 0]
        if len(xs) != len(target.x) or np.max(np.abs(xs - target.x)) > scene.dx:
            raise ValueError(f"target: sensor positions {list(target.x)} do not match the scene's sensors {list(xs)}")

    def loss(alpha, beta):
        r = run(base._replace(alpha=alpha, beta=beta))
        e = _eps(r)
        if not with_monitors:
            return e
        return e, (r.first_bad_step, r.max_displacement, jnp.all(jnp.isfinite(r.final.p)))

    def _eps(r):
        if target is None:
            pm = r.final.p[mask]
            return eps_pre(pm, theory_pressure(scene, r.final.x[mask], r.t), scene.error_P)
        if target.kind == "field":
            xm = r.final.x[mask, 0]
            ref = jnp.interp(xm, jnp.asarray(target.x), jnp.asarray(target.p))
            return eps_pre(r.final.p[mask], ref, scene.error_P)
        p = r.records["sensors"]  # (R, S)
        ref = jnp.stack([jnp.interp(r.record_times, jnp.asarray(target.t), jnp.asarray(target.p[:, k]))
                         for k in range(target.p.shape[1])], axis=1)
        return eps_pre(p.reshape(-1), ref.reshape(-1), scene.error_P)

    return loss


@functools.lru_cache(maxsize=32)
def _vg(key: Scene, free: tuple, mode: str, target: Target | None, remat_block: int | None, monitored: bool = True):
    """The compiled :func:`_vg_fn`."""
    return jax.jit(_vg_fn(key, free, mode, target, remat_block, monitored))


@functools.lru_cache(maxsize=32)
def _vg_batched(key: Scene, free: tuple, mode: str, target: Target | None, remat_block: int | None,
                monitored: bool = True):
    """The compiled :func:`_vg_fn` over lanes of starts (both arguments with a leading lane axis)."""
    return jax.jit(jax.vmap(_vg_fn(key, free, mode, target, remat_block, monitored)))


def _vg_fn(key: Scene, free: tuple, mode: str, target: Target | None, remat_block: int | None, monitored: bool = True):
    """``vg(theta_free, theta_all) -> (ε_pre, gradient, monitors)``.
    ``monitored``: the run's monitors (first bad step, largest displacement,
    finite) come out beside the gradient; without them they are
    dead code that XLA removes (measured cheaper with moving particles:
    docs/performance.md), and ``monitors`` is None."""
    loss = make_loss(key, target, remat_block, gradient_tuning(key, mode), with_monitors=True)
    idx = [PARAMS.index(f) for f in free]

    def f(theta_free, theta_all):
        th = theta_all.at[jnp.array(idx)].set(theta_free)
        e, mons = loss(th[0], th[1])
        return e, (mons if monitored else None)

    if mode == "forward":
        def vg(theta_free, theta_all):
            # one primal run, all tangents pushed through it together (vmap of jvp)
            basis = jnp.eye(len(idx), dtype=theta_free.dtype)
            vals, grads, mons = jax.vmap(
                lambda v: jax.jvp(lambda z: f(z, theta_all), (theta_free,), (v,), has_aux=True))(basis)
            return vals[0], grads, jax.tree.map(lambda m: m[0], mons)
    elif mode == "reverse":
        def vg(theta_free, theta_all):
            (v, mons), g = jax.value_and_grad(f, has_aux=True)(theta_free, theta_all)
            return v, g, mons
    else:
        raise ValueError(f"mode: got {mode!r}; valid modes are 'forward' and 'reverse'")
    return vg


def _check_mode(mode):
    if mode not in ("forward", "reverse"):
        raise ValueError(f"mode: got {mode!r}; valid modes are 'forward' and 'reverse'")
    return mode


def _check_free(free):
    free = tuple(free)
    if not free or any(f not in PARAMS for f in free) or len(set(free)) != len(free):
        raise ValueError(f"free: got {free!r}; choose a non-empty subset of {PARAMS}")
    return tuple(f for f in PARAMS if f in free)


def value_and_grad(scene: Scene, alpha, beta, *, free=PARAMS, mode="forward", target: Target | None = None,
                   remat_block: int | None = None, check: bool = True):
    """ε_pre at (alpha, beta) and its gradient with respect to the ``free``
    parameters (array in ``PARAMS`` order).  Compiled once per static scene.
    With ``check`` (default) a run that went unstable, left its pairs or gave
    a non-finite value or gradient raises :class:`~jaxsph.SimulationError`;
    ``check=False`` compiles the gradient without the run's monitors (cheaper
    with moving particles) and checks nothing."""
    free = _check_free(free)
    _check_mode(mode)
    dt = jnp.float64 if scene.dtype == "float64" else jnp.float32
    theta = jnp.asarray([alpha, beta], dt)
    fn = _vg(*_vg_key(scene, free, mode, target, remat_block, check))
    v, g, mons = fn(theta[jnp.array([PARAMS.index(f) for f in free])], theta)
    if check:
        _raise_if_bad(scene, alpha, beta, v, g, mons)
    return v, g


def _vg_key(scene, free, mode, target, remat_block, check) -> tuple:
    """The compile key of :func:`_vg` / :func:`_vg_batched`: reverse mode
    checkpoints every ``remat_block`` steps (default about ``sqrt(n_steps)``),
    forward mode never."""
    if mode == "reverse" and remat_block is None:
        remat_block = max(1, int(np.sqrt(scene.n_steps)))
    return static_key(scene), free, mode, target, remat_block if mode == "reverse" else None, check


def _raise_if_bad(scene, alpha, beta, v, g, mons):
    bad, md, finite = mons
    sc = scene if scene.viscosity == "monaghan" else scene.replace(viscosity="monaghan")
    msgs = diagnose(sc.replace(alpha=float(alpha), beta=float(beta)), int(bad), float(md), bool(finite))
    if not msgs and not (np.isfinite(float(v)) and np.all(np.isfinite(np.asarray(g)))):
        msgs = ["eps_pre or its gradient is not finite"]
    if msgs:
        raise SimulationError("; ".join(msgs))


def value_and_grad_lanes(scene: Scene, points, *, free=PARAMS, mode="forward", target: Target | None = None,
                         strategy: str = "auto", check: bool = True) -> tuple[list, str]:
    """:func:`value_and_grad` at each ``(alpha, beta)`` of ``points``, the lanes of
    one program (:func:`jaxsph.solver.lanes.map_lanes`: sequential, a thread
    per core, or vmapped); the same numbers as one by one.  Returns
    ``([(ε_pre, gradient), ...], strategy used)``; with ``check`` a lane that
    went bad raises :class:`~jaxsph.SimulationError` naming its point."""
    from .solver.lanes import map_lanes

    free = _check_free(free)
    _check_mode(mode)
    dt = jnp.float64 if scene.dtype == "float64" else jnp.float32
    key = _vg_key(scene, free, mode, target, None, check)
    single, batched = _vg(*key), _vg_batched(*key)
    ix = jnp.array([PARAMS.index(f) for f in free])
    lanes = [(th[ix], th) for th in (jnp.asarray([a, b], dt) for a, b in points)]
    out, used, _ = map_lanes(lambda lane: single(*lane), lambda st, _n: batched(*st), lanes,
                          [scene.n_steps] * len(lanes), strategy=strategy)
    if check:
        for (a, b), (v, g, mons) in zip(points, out):
            try:
                _raise_if_bad(scene, a, b, v, g, mons)
            except SimulationError as e:
                raise SimulationError(f"at alpha={a:g}, beta={b:g}: {e}") from None
    return [(v, g) for v, g, _ in out], used


def landscape(scene: Scene, alphas, betas, target: Target | None = None, progress=None, strategy: str = "auto"):
    """ε_pre on the grid ``alphas x betas``, shape (len(alphas), len(betas)):
    the grid's points are lanes of one compiled loss
    (:func:`jaxsph.solver.lanes.map_lanes`; ``strategy`` as there)."""
    from .solver.lanes import map_lanes

    loss = make_loss(scene, target, tuning=default_tuning(scene))
    single = jax.jit(lambda ab: loss(ab[0], ab[1]))
    batched = jax.jit(jax.vmap(lambda ab: loss(ab[0], ab[1])))
    dt = jnp.float64 if scene.dtype == "float64" else jnp.float32
    pts = [jnp.asarray([a, b], dt) for a in alphas for b in betas]
    out, _, _ = map_lanes(single, lambda st, _n: batched(st), pts, [scene.n_steps] * len(pts), strategy=strategy,
                       progress=progress)
    return np.asarray([float(v) for v in out]).reshape(len(alphas), len(betas))


class CalibrationUnstable(SimulationError):
    """A calibration's run went unstable or left its pairs: the message names
    the iteration and the parameters; the history keeps the iterations before."""


class Calibration(NamedTuple):
    """Result of :func:`calibrate`: the best point seen, the start, the history (one dict per iteration)."""

    alpha: float
    beta: float
    eps_pre: float
    eps_pre_start: float
    iterations: int
    history: list
    free: tuple
    resumed_from: int | None


def _optimizer(name: str, lr: float, iterations: int):
    """The optax optimiser, its learning rate cosine-decayed to 1% over the run.
    Adam's first-moment decay is 0.5 rather than optax's 0.9: on these smooth,
    nearly quadratic landscapes 0.9 overshoots and circles the minimum, which
    the decay then freezes in place (measured: 3e-5 relative excess over the
    brute-force minimum after 30 iterations, against 1e-7 with 0.5).  Its
    epsilon is 1e-30, not 1e-8: ∂ε_pre/∂β_Π is of order 1e-9, and an epsilon
    above it would freeze β_Π where it starts."""
    sched = optax.cosine_decay_schedule(lr, max(1, iterations), alpha=0.01)
    makers = {"adam": lambda s: optax.adam(s, b1=0.5, eps=1e-30), "sgd": optax.sgd, "adabelief": optax.adabelief,
              "rmsprop": optax.rmsprop, "lion": optax.lion}
    if name not in makers:
        raise ValueError(f"optimizer: got {name!r}; valid optimizers are {sorted(makers)}")
    return makers[name](sched)


def _read_history(path: Path):
    """Header and the valid iteration lines of a history file; a torn last line
    is dropped (and truncated away) rather than misread."""
    if not path.exists():
        return None, []
    raw = path.read_bytes()
    lines = raw.split(b"\n")
    good, keep = [], 0
    header = None
    for k, line in enumerate(lines):
        if not line.strip():
            continue
        try:
            rec = json.loads(line)
        except json.JSONDecodeError:
            if k >= len(lines) - 2:  # the last line, torn by an interruption
                break
            raise ValueError(f"history: line {k + 1} of {str(path)!r} is corrupt (not the last line)") from None
        if "header" in rec:
            header = rec["header"]
        else:
            good.append(rec)
        keep = sum(len(x) + 1 for x in lines[: k + 1])
    if keep < len(raw):
        with open(path, "r+b") as f:
            f.truncate(keep)
    return header, good


def _append(f, rec: dict):
    f.write(json.dumps(rec) + "\n")
    f.flush()
    os.fsync(f.fileno())


def _update(opt, state, theta, v, g, free, sc_free, it):
    """One optimiser step from ``theta`` with ε_pre ``v`` and gradient ``g``
    (free parameters, scaled coordinates, projected onto >= 0); returns the
    next point, the optimiser state and the iteration's history record."""
    idx = [PARAMS.index(f) for f in free]
    v, g = float(v), np.asarray(g, np.float64)
    z = jnp.asarray(theta[idx] / sc_free)
    upd, state = opt.update(jnp.asarray(g * sc_free), state, z)
    z_new = np.maximum(np.asarray(optax.apply_updates(z, upd)), 0.0)  # projection onto >= 0
    new = theta.copy()
    new[idx] = z_new * sc_free
    rec = dict(iteration=it, alpha=float(theta[0]), beta=float(theta[1]), eps_pre=v,
               grad={f: float(gi) for f, gi in zip(free, g)},
               next=dict(alpha=float(new[0]), beta=float(new[1])),
               opt_state=[np.asarray(x).tolist() for x in jax.tree.leaves(state)])
    return new, state, rec


def _check_calibration(free, mode, iterations, learning_rate, starts):
    free = _check_free(free)
    _check_mode(mode)
    if isinstance(iterations, bool) or not isinstance(iterations, int) or iterations < 1:
        raise ValueError(f"iterations: got {iterations!r}; expected an integer >= 1")
    if not (isinstance(learning_rate, (int, float)) and np.isfinite(learning_rate) and learning_rate > 0):
        raise ValueError(f"learning_rate: got {learning_rate!r}; expected a finite number > 0")
    for a0, b0 in starts:
        for name, v in zip(PARAMS, (a0, b0)):
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"start: {name} = {v!r}; expected a finite number >= 0")
    return free


def calibrate_starts(scene: Scene, starts, *, free=PARAMS, optimizer: str = "adam", learning_rate: float = 2.0,
                     iterations: int = 40, mode: str = "forward", target: Target | None = None, scale=None,
                     strategy: str = "auto", callback: Callable | None = None) -> list[Calibration]:
    """:func:`calibrate` from each ``(alpha, beta)`` of ``starts`` at once: every
    iteration evaluates all starts' ε_pre and gradient as lanes of one program
    (:func:`value_and_grad_lanes`, ``strategy`` as there), then steps each
    start's own optimiser.  The same iterates as calibrating each start alone
    (no history file: use :func:`calibrate` for one start with a history).
    ``callback(k, record)`` after each start's iteration."""
    starts = [(float(a), float(b)) for a, b in starts]
    if not starts:
        raise ValueError("starts: got none; give at least one (alpha, beta)")
    free = _check_calibration(free, mode, iterations, learning_rate, starts)
    if scene.viscosity != "monaghan":
        scene = scene.replace(viscosity="monaghan")
    scale = dict(DEFAULT_SCALE if scale is None else scale)
    sc_free = np.array([scale[f] for f in free])
    idx = [PARAMS.index(f) for f in free]
    opt = _optimizer(optimizer, learning_rate, iterations)
    thetas = [np.array(s, np.float64) for s in starts]
    states = [opt.init(jnp.asarray(th[idx] / sc_free)) for th in thetas]
    hists: list[list] = [[] for _ in starts]
    for it in range(iterations):
        try:
            vgs, _ = value_and_grad_lanes(scene, [tuple(th) for th in thetas], free=free, mode=mode, target=target,
                                          strategy=strategy)
        except SimulationError as e:
            raise CalibrationUnstable(f"calibration: a run of iteration {it} cannot be trusted: {e}") from None
        for k, (v, g) in enumerate(vgs):
            thetas[k], states[k], rec = _update(opt, states[k], thetas[k], v, g, free, sc_free, it)
            hists[k].append(rec)
            if callback is not None:
                callback(k, rec)
    out = []
    for h in hists:
        best = min(h, key=lambda r: r["eps_pre"])
        out.append(Calibration(best["alpha"], best["beta"], best["eps_pre"], h[0]["eps_pre"], len(h), h, free, None))
    return out


def calibrate(scene: Scene, *, free=PARAMS, start=None, optimizer: str = "adam", learning_rate: float = 2.0,
              iterations: int = 40, mode: str = "forward", target: Target | None = None, scale=None,
              history=None, resume: bool = False, callback: Callable | None = None) -> Calibration:
    """Minimise ε_pre over the ``free`` parameters with optax.

    start: ``(alpha, beta)``; default the scene's (α_Π, β_Π).  learning_rate is
    in scaled coordinates (cosine-decayed to 1% over ``iterations``).
    history: a JSON-lines file; every iteration (α_Π, β_Π, ε_pre, gradient,
    the optimiser state after its update) is appended, flushed and fsynced
    before the next one.  resume: continue exactly after the last complete
    line of ``history``.  callback(record) is called after every iteration.
    """
    a0, b0 = (scene.alpha, scene.beta) if start is None else (float(start[0]), float(start[1]))
    free = _check_calibration(free, mode, iterations, learning_rate, [(a0, b0)])  # before the history is written
    if scene.viscosity != "monaghan":
        scene = scene.replace(viscosity="monaghan")
    scale = dict(DEFAULT_SCALE if scale is None else scale)
    sc_free = np.array([scale[f] for f in free])
    opt = _optimizer(optimizer, learning_rate, iterations)
    theta = np.array([a0, b0], np.float64)
    idx = [PARAMS.index(f) for f in free]
    z = jnp.asarray(theta[idx] / sc_free)
    state = opt.init(z)
    treedef = jax.tree.structure(state)
    header = dict(scene=scene.to_dict(), free=list(free), optimizer=optimizer, learning_rate=learning_rate,
                  iterations=iterations, mode=mode, scale=scale, start=[a0, b0],
                  target=None if target is None else target.source)
    hist: list = []
    first = 0
    resumed_from = None
    path = Path(history) if history is not None else None
    if path is not None and resume:
        old_header, hist = _read_history(path)
        if old_header is not None and json.loads(json.dumps(header)) != old_header:
            diff = sorted(k for k in header if json.loads(json.dumps(header[k])) != old_header.get(k))
            raise ValueError(f"resume: {str(path)!r} was written by a different calibration (differs in {diff})")
        if hist:
            last = hist[-1]
            theta = np.array([last["next"]["alpha"], last["next"]["beta"]])
            leaves = [jnp.asarray(np.asarray(v, dtype=np.asarray(ref).dtype))
                      for v, ref in zip(last["opt_state"], jax.tree.leaves(state))]
            state = jax.tree.unflatten(treedef, leaves)
            first = last["iteration"] + 1
            resumed_from = first
    fh = None
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        if not (resume and path.exists()):
            with open(path, "w") as f0:
                _append(f0, {"header": header})
        fh = open(path, "a")
    try:
        for it in range(first, iterations):
            try:
                v, g = value_and_grad(scene, theta[0], theta[1], free=free, mode=mode, target=target)
            except SimulationError as e:
                kept = f"iterations {first}-{it - 1} are" if it > first else "no iteration is"
                raise CalibrationUnstable(
                    f"calibration: the run of iteration {it} (alpha={theta[0]:g}, beta={theta[1]:g}) cannot be "
                    f"trusted: {e}; {kept} in the history" + (f" {str(path)!r}" if path else "")) from None
            new, state, rec = _update(opt, state, theta, v, g, free, sc_free, it)
            if fh is not None:
                _append(fh, rec)
            hist.append(rec)
            if callback is not None:
                callback(rec)
            theta = new
    finally:
        if fh is not None:
            fh.close()
    best = min(hist, key=lambda r: r["eps_pre"])
    return Calibration(best["alpha"], best["beta"], best["eps_pre"], hist[0]["eps_pre"], len(hist), hist, free,
                       resumed_from)
