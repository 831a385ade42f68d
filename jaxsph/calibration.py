"""Gradient calibration of the Monaghan viscosity (α_Π, β_Π) against ε_pre.

The loss and its gradient are :mod:`jaxsph.gradients`' (forward mode by
default, reverse mode with ``jax.checkpoint`` over blocks of steps).  Before
the first step, :mod:`jaxsph.identify` measures each free parameter's
sensitivity: one the scene cannot identify is held at its start (unless
forced free), and each parameter's step is scaled by its sensitivity, so a
flat direction cannot drift; at the optimum the curvature gives each
calibrated value's uncertainty.

α_Π, β_Π >= 0 is kept by **projection** (clip at 0 after each update): the
best α_Π can sit on the bound (standard SPH) and projection reaches it
exactly, where a positive reparametrisation (softplus, exp) only approaches
it, with a gradient that vanishes there.

The optimiser works in scaled coordinates ``z = θ / scale`` (default scale
0.01 for α_Π, 0.5 for β_Π), so one learning rate suits both.
"""
from __future__ import annotations

import json
import os
from pathlib import Path
from types import MappingProxyType
from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from . import identify
from .optimise import (CONVERGE_XTOL, Objective, convergence, make_optimizer as _optimizer, minimise,  # noqa: F401
                       update)  # CONVERGE_XTOL: re-exported
from .gradients import (PARAMS, Target, _check_free, _check_mode, frequency_bands, gradient_tuning, landscape,
                        load_target, loss_lanes, make_loss, value_and_grad, value_and_grad_lanes)
from .scene import Scene
from .solver import SimulationError

__all__ = ["Target", "load_target", "make_loss", "value_and_grad", "value_and_grad_lanes", "calibrate",
           "calibrate_starts", "landscape", "Calibration",
           "PARAMS", "DEFAULT_SCALE", "gradient_tuning", "CalibrationUnstable", "calibrate_robust", "frequency_bands",
           "RobustCalibration", "OBJECTIVES"]

DEFAULT_SCALE = MappingProxyType({"alpha": 0.01, "beta": 0.5})


class CalibrationUnstable(SimulationError):
    """A calibration's run went unstable or left its pairs: the message names
    the iteration and the parameters; the history keeps the iterations before."""


class Calibration(NamedTuple):
    """Result of :func:`calibrate`: the best point seen, the start, the history
    (one dict per iteration) and what the scene can identify."""

    alpha: float
    beta: float
    eps_pre: float
    eps_pre_start: float
    iterations: int
    history: list
    free: tuple  # the parameters asked to be free
    resumed_from: int | None
    identifiability: tuple = ()  # an :class:`~jaxsph.identify.Identifiability` per parameter of ``free``
    converged: bool = False  # the stopping rule (:func:`convergence`) was met
    stop: str = ""  # why the iteration stopped: the rule met, or the iterations spent and how far it still moved

    @property
    def calibrated(self) -> tuple:
        """The parameters the optimiser moved (``free`` less those held)."""
        return tuple(i.name for i in self.identifiability if not i.held) or self.free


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


def _update(opt, state, theta, v, g, free, sc_free, it, weights=None):
    """One optimiser step of a calibration's (α_Π, β_Π) ``theta`` with ε_pre
    ``v`` and gradient ``g`` of the ``free`` parameters (:func:`jaxsph.optimise.update`:
    scaled coordinates, step weights, projection onto >= 0); returns the next
    point, the optimiser state and the iteration's history record."""
    idx = [PARAMS.index(f) for f in free]
    held = {f: float(theta[PARAMS.index(f)]) for f in PARAMS if f not in free}
    z_new, state, rec = update(opt, state, theta[idx], v, g, free, sc_free, np.zeros(len(free)), it,
                               weights=weights, fixed=held, order=PARAMS, value_name="eps_pre")
    new = theta.copy()
    new[idx] = z_new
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


def _held(free, sens_rows, force_free: bool) -> tuple:
    """The free parameters no start can identify (held at their start unless ``force_free``)."""
    if force_free:
        return ()
    return tuple(f for f in free if all(row[f] < identify.THRESHOLD for row in sens_rows))


def _result(scene, hist, free, start, resumed_from, sens, held, active, scale, mode, target, strategy="auto"):
    """The :class:`Calibration` from a history: the best point seen and, at it,
    each calibrated parameter's uncertainty.  ``start``: ``(alpha, beta,
    eps_pre)`` of the start, the answer when nothing was left free."""
    if hist:
        best = min(hist, key=lambda r: r["eps_pre"])
        a, b, e = best["alpha"], best["beta"], best["eps_pre"]
    else:
        a, b, e = start
    unc = identify.uncertainties(scene, (a, b), e, active, scale, mode=mode, target=target,
                                 strategy=strategy) if active and hist else {}
    e0 = hist[0]["eps_pre"] if hist else e
    ok, why = convergence(hist, active, scale)
    return Calibration(a, b, e, e0, len(hist), hist, free, resumed_from, identify.report(free, sens, held, unc),
                       ok, why)


def calibrate_starts(scene: Scene, starts, *, free=PARAMS, optimizer: str = "adam", learning_rate: float = 2.0,
                     iterations: int = 40, mode: str = "forward", target: Target | None = None, scale=None,
                     strategy: str = "auto", force_free: bool = False,
                     callback: Callable | None = None) -> list[Calibration]:
    """:func:`calibrate` from each ``(alpha, beta)`` of ``starts`` at once: every
    iteration evaluates all starts' ε_pre and gradient as lanes of one program
    (:func:`value_and_grad_lanes`, ``strategy`` as there), then steps each
    start's own optimiser.  The same iterates as calibrating each start alone
    (no history file: use :func:`calibrate` for one start with a history).
    A parameter is held when no start can identify it.
    ``callback(k, record)`` after each start's iteration."""
    starts = [(float(a), float(b)) for a, b in starts]
    if not starts:
        raise ValueError("starts: got none; give at least one (alpha, beta)")
    free = _check_calibration(free, mode, iterations, learning_rate, starts)
    if scene.viscosity != "monaghan":
        scene = scene.replace(viscosity="monaghan")
    scale = dict(DEFAULT_SCALE if scale is None else scale)
    sens, e_starts = identify.measure(scene, starts, free, target, strategy)
    held = _held(free, sens, force_free)
    active = tuple(f for f in free if f not in held)
    hists: list[list] = [[] for _ in starts]
    if active:
        sc_free = np.array([scale[f] for f in active])
        idx = [PARAMS.index(f) for f in active]
        opt = _optimizer(optimizer, learning_rate, iterations)
        thetas = [np.array(s, np.float64) for s in starts]
        states = [opt.init(jnp.asarray(th[idx] / sc_free)) for th in thetas]
        weights = [identify.step_weights(row, active) for row in sens]
        going = list(range(len(starts)))  # the starts whose rule is not met yet
        for it in range(iterations):
            if not going:
                break
            try:
                vgs, _ = value_and_grad_lanes(scene, [tuple(thetas[k]) for k in going], free=active, mode=mode,
                                              target=target, strategy=strategy)
            except SimulationError as e:
                raise CalibrationUnstable(f"calibration: a run of iteration {it} cannot be trusted: {e}") from None
            for k, (v, g) in zip(going, vgs):
                thetas[k], states[k], rec = _update(opt, states[k], thetas[k], v, g, active, sc_free, it, weights[k])
                hists[k].append(rec)
                if callback is not None:
                    callback(k, rec)
            going = [k for k in going if not convergence(hists[k], active, scale)[0]]
    return [_result(scene, h, free, (*s, e), None, row, held, active, scale, mode, target, strategy)
            for h, s, e, row in zip(hists, starts, e_starts, sens)]


def _default_start(scene: Scene) -> tuple[float, float]:
    """The scene's (α_Π, β_Π) where its viscosity is on, else (0, the one default β_Π)."""
    from .scene.presets import DEFAULT_BETA

    return (scene.alpha, scene.beta) if scene.viscosity == "monaghan" else (0.0, DEFAULT_BETA)


def check_history(history, resume: bool, overwrite: bool) -> None:
    """A history file is continued (``resume``), replaced (``overwrite``) or new:
    ``ValueError`` for an existing one with neither, or for both asked."""
    if resume and overwrite:
        raise ValueError("history: resume continues the file and overwrite replaces it; ask for one")
    if history is not None and not resume and not overwrite and Path(history).exists():
        raise ValueError(f"history: {str(history)!r} exists; resume to continue it, or overwrite to replace it "
                         f"(--resume / --overwrite)")


def calibrate(scene: Scene, *, free=PARAMS, start=None, optimizer: str = "adam", learning_rate: float = 2.0,
              iterations: int = 40, mode: str = "forward", target: Target | None = None, scale=None,
              history=None, resume: bool = False, force_free: bool = False,
              callback: Callable | None = None, overwrite: bool = False) -> Calibration:
    """Minimise ε_pre over the ``free`` parameters with optax.

    start: ``(alpha, beta)``; default the scene's (α_Π, β_Π), or (0, 0.5)
    where its viscosity is off (the one default β_Π).  learning_rate is
    in scaled coordinates (cosine-decayed to 1% over ``iterations``).
    Before the first iteration each free parameter's sensitivity is measured
    (:mod:`jaxsph.identify`): one the scene cannot identify is held at its
    start unless ``force_free``, and every update is scaled by its
    parameter's step weight.  The result's ``identifiability`` gives, per
    parameter, the sensitivity, whether it was held and, at the optimum, the
    uncertainty of the calibrated value.
    history: a JSON-lines file; every iteration (α_Π, β_Π, ε_pre, gradient,
    the optimiser state after its update) is appended, flushed and fsynced
    before the next one (the sensitivities are in its header).  resume:
    continue exactly after the last complete line of ``history``.  An
    existing ``history`` is never replaced unless ``overwrite`` (without
    ``resume``): ``ValueError`` before anything runs.
    callback(record) is called after every iteration.
    """
    check_history(history, resume, overwrite)
    a0, b0 = _default_start(scene) if start is None else (float(start[0]), float(start[1]))
    free = _check_calibration(free, mode, iterations, learning_rate, [(a0, b0)])  # before the history is written
    if scene.viscosity != "monaghan":
        scene = scene.replace(viscosity="monaghan")
    scale = dict(DEFAULT_SCALE if scale is None else scale)
    header = dict(scene=scene.to_dict(), free=list(free), optimizer=optimizer, learning_rate=learning_rate,
                  iterations=iterations, mode=mode, scale=scale, start=[a0, b0],
                  target=None if target is None else target.source, force_free=bool(force_free))
    hist: list = []
    resumed_from = None
    path = Path(history) if history is not None else None
    old_header = None
    if path is not None and resume:
        old_header, hist = _read_history(path)
        if old_header is not None:
            mine = json.loads(json.dumps(header))
            diff = sorted(k for k in mine if mine[k] != old_header.get(k))
            if diff:
                raise ValueError(f"resume: {str(path)!r} was written by a different calibration (differs in {diff})")
    e0 = None
    if old_header is not None and "sensitivity" in old_header:
        sens = {f: float(old_header["sensitivity"][f]) for f in free}
    else:
        (sens,), (e0,) = identify.measure(scene, [(a0, b0)], free, target)
    held = _held(free, [sens], force_free)
    active = tuple(f for f in free if f not in held)
    header["sensitivity"] = {f: sens[f] for f in free}
    if not active:
        if e0 is None:  # resumed: the header kept the sensitivities, not the start's value
            e0 = float(loss_lanes(scene, [(a0, b0)], target, strategy="sequential")[0])
        return _result(scene, [], free, (a0, b0, e0), None, sens, held, active, scale, mode, target)
    sc_free = np.array([scale[f] for f in active])
    weights = identify.step_weights(sens, active)
    opt = _optimizer(optimizer, learning_rate, iterations)
    theta = np.array([a0, b0], np.float64)
    idx = [PARAMS.index(f) for f in active]
    state = opt.init(jnp.asarray(theta[idx] / sc_free))
    treedef = jax.tree.structure(state)
    first = 0
    if hist:
        last = hist[-1]
        theta = np.array([last["next"]["alpha"], last["next"]["beta"]])
        leaves = [jnp.asarray(np.asarray(v, dtype=np.asarray(ref).dtype))
                  for v, ref in zip(last["opt_state"], jax.tree.leaves(state))]
        state = jax.tree.unflatten(treedef, leaves)
        first = last["iteration"] + 1
        resumed_from = first
    held_values = {f: float(theta[PARAMS.index(f)]) for f in PARAMS if f not in active}
    done = [first]

    def full(th_active):
        th = theta.copy()
        th[idx] = th_active
        return th

    def vg(th_active):
        th = full(th_active)
        try:
            return value_and_grad(scene, th[0], th[1], free=active, mode=mode, target=target)
        except SimulationError as e:
            it = done[0]
            kept = f"iterations {first}-{it - 1} are" if it > first else "no iteration is"
            raise CalibrationUnstable(
                f"calibration: the run of iteration {it} (alpha={th[0]:g}, beta={th[1]:g}) cannot be "
                f"trusted: {e}; {kept} in the history" + (f" {str(path)!r}" if path else "")) from None

    fh = None
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        if not (resume and path.exists()):
            with open(path, "w") as f0:
                _append(f0, {"header": json.loads(json.dumps(header, allow_nan=True))})
        fh = open(path, "a")

    def record(rec):
        done[0] = rec["iteration"] + 1
        if fh is not None:
            _append(fh, rec)
        if callback is not None:
            callback(rec)

    try:
        out = minimise(Objective(active, vg, sc_free, np.zeros(len(active)), "eps_pre"), theta[idx],
                       optimizer=optimizer, learning_rate=learning_rate, iterations=iterations, weights=weights,
                       callback=record, state=state, first=first, history=hist, fixed=held_values, order=PARAMS)
    finally:
        if fh is not None:
            fh.close()
    hist = out.history
    return _result(scene, hist, free, (a0, b0, e0), resumed_from, sens, held, active, scale, mode, target)


class RobustCalibration(NamedTuple):
    """Result of :func:`calibrate_robust`: the best point seen for the
    objective over all scenes, each scene's ε_pre there and at the start,
    the history, and the identifiability (a parameter is held when no scene
    can identify it)."""

    alpha: float
    beta: float
    objective: str
    value: float  # the objective at (alpha, beta)
    value_start: float
    eps_pre: tuple  # each scene's ε_pre at (alpha, beta)
    eps_pre_start: tuple
    iterations: int
    history: list
    free: tuple
    identifiability: tuple
    converged: bool = False
    stop: str = ""

    @property
    def calibrated(self) -> tuple:
        return tuple(i.name for i in self.identifiability if not i.held) or self.free


OBJECTIVES = ("mean", "worst")


def calibrate_robust(scenes, *, objective: str = "mean", free=PARAMS, start=None, optimizer: str = "adam",
                     learning_rate: float = 2.0, iterations: int = 40, mode: str = "forward", scale=None,
                     force_free: bool = False, callback: Callable | None = None,
                     strategy: str = "auto") -> RobustCalibration:
    """One (α_Π, β_Π) for several scenes at once (several presets, or one
    scene over a band of source frequencies): minimise the ``"mean"`` or the
    ``"worst"`` (largest) of their ε_pre by gradient through every run.

    Every iteration evaluates each scene's ε_pre and exact gradient.  Scenes
    that differ only in their sources' frequencies (:func:`frequency_bands`)
    are the lanes of one program, the frequency factor traced
    (:func:`value_and_grad_lanes` with ``omegas``, run by ``strategy``: a
    thread per core, or vmapped); any other scene is its own program
    (:func:`value_and_grad`), those run on a thread per core.  The
    objective's gradient is the mean of theirs, or, for the worst, that of
    the scene with the largest ε_pre (a subgradient: the cosine-decayed step
    settles on the crossing where two scenes tie).  The rest is
    :func:`calibrate`'s: scaled coordinates, step weights from the
    sensitivities (the largest over the scenes), projection onto >= 0.
    start: ``(alpha, beta)``, default the first scene's.
    """
    from concurrent.futures import ThreadPoolExecutor

    from .solver.lanes import host_cores

    scenes = [s if s.viscosity == "monaghan" else s.replace(viscosity="monaghan") for s in scenes]
    if len(scenes) < 2:
        raise ValueError(f"scenes: got {len(scenes)}; a robust calibration needs at least two")
    if objective not in OBJECTIVES:
        raise ValueError(f"objective: got {objective!r}; valid objectives are {', '.join(OBJECTIVES)}")
    a0, b0 = _default_start(scenes[0]) if start is None else (float(start[0]), float(start[1]))
    free = _check_calibration(free, mode, iterations, learning_rate, [(a0, b0)])
    scale = dict(DEFAULT_SCALE if scale is None else scale)
    bands = frequency_bands(scenes)
    lanes = [(ref, m) for ref, m in bands if len(m) > 1]
    alone = [m[0][0] for _, m in bands if len(m) == 1]
    e_start, rows = [0.0] * len(scenes), []
    for ref, m in lanes:
        r, e = identify.measure(ref, [(a0, b0)] * len(m), free, strategy=strategy, omegas=[f for _, f in m])
        rows += r
        for (i, _), v in zip(m, e):
            e_start[i] = float(v)
    for i in alone:
        r, e = identify.measure(scenes[i], [(a0, b0)], free)
        rows += r
        e_start[i] = float(e[0])
    sens = {f: max(r[f] for r in rows) for f in free}
    held = _held(free, [sens], force_free)
    active = tuple(f for f in free if f not in held)
    e_start = tuple(e_start)
    combine = (lambda v: float(np.mean(v))) if objective == "mean" else (lambda v: float(np.max(v)))
    hist: list = []
    pool = ThreadPoolExecutor(max_workers=max(1, min(len(alone), host_cores()))) if alone else None

    def evaluate(th):
        vgs = [None] * len(scenes)
        for ref, m in lanes:
            out, _ = value_and_grad_lanes(ref, [th] * len(m), free=active, mode=mode, strategy=strategy,
                                          omegas=[f for _, f in m])
            for (i, _), vg in zip(m, out):
                vgs[i] = vg
        if alone:
            for i, vg in zip(alone, pool.map(lambda i: value_and_grad(scenes[i], th[0], th[1], free=active,
                                                                      mode=mode), alone)):
                vgs[i] = vg
        return vgs

    try:
        if active:
            sc_free = np.array([scale[f] for f in active])
            idx = [PARAMS.index(f) for f in active]
            theta = np.array([a0, b0], np.float64)
            weights = identify.step_weights(sens, active)
            done = [0]

            def vg(th_active):
                full = theta.copy()
                full[idx] = th_active
                th = tuple(float(v) for v in full)
                try:
                    vgs = evaluate(th)
                except SimulationError as e:
                    raise CalibrationUnstable(f"calibration: a run of iteration {done[0]} (alpha={th[0]:g}, "
                                              f"beta={th[1]:g}) cannot be trusted: {e}") from None
                vals = [float(v) for v, _ in vgs]
                grads = np.array([np.asarray(g, np.float64) for _, g in vgs])
                g = grads.mean(axis=0) if objective == "mean" else grads[int(np.argmax(vals))]
                return combine(vals), g, {"eps_pre_scenes": vals}

            def record(rec):
                done[0] = rec["iteration"] + 1
                if callback is not None:
                    callback(rec)

            hist = minimise(Objective(active, vg, sc_free, np.zeros(len(active)), "eps_pre"), theta[idx],
                            optimizer=optimizer, learning_rate=learning_rate, iterations=iterations,
                            weights=weights, callback=record,
                            fixed={f: float(theta[PARAMS.index(f)]) for f in PARAMS if f not in active},
                            order=PARAMS).history
    finally:
        if pool is not None:
            pool.shutdown()
    if hist:
        best = min(hist, key=lambda r: r["eps_pre"])
        a, b, v, per = best["alpha"], best["beta"], best["eps_pre"], tuple(best["eps_pre_scenes"])
    else:
        a, b, per = a0, b0, e_start
        v = combine(per)
    ident = identify.report(free, sens, held)
    ok, why = convergence(hist, active, scale)
    return RobustCalibration(a, b, objective, v, combine(e_start), per, e_start, len(hist), hist, free, ident, ok, why)
