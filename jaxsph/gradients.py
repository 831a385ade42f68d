"""The loss and its gradients: ε_pre of a run as a differentiable function of
(α_Π, β_Π), its value and gradient compiled once per static scene (forward
mode by default, reverse mode with ``jax.checkpoint`` over blocks of steps),
at many points as lanes of one program, and the ε_pre landscape on a grid.

The loss is ε_pre (docs/physics.md §6) of the run's final pressure against the
analytic solution, or against a reference loaded from a file (a finer run's
saved field, or recorded sensor traces).  In forward mode ``jacfwd`` pushes
both tangents through one primal run (memory independent of run length).
:mod:`jaxsph.calibration` moves the parameters downhill on it;
:mod:`jaxsph.identify` measures what the scene can tell about each.
"""
from __future__ import annotations

import dataclasses
import functools
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np

from .analytic import theory_pressure
from .metrics import eps_pre, scene_error_mask
from .scene import Scene
from .sensors import sensor_sites
from .solver import SimulationError, Tuning, default_params, default_tuning, diagnose, make_model, make_run, static_key
from .solver.tuning import jit as _jit

__all__ = ["Target", "load_target", "make_loss", "value_and_grad", "value_and_grad_lanes", "loss_lanes", "courant_lanes",
           "frequency_bands", "landscape", "PARAMS", "gradient_tuning"]

PARAMS = ("alpha", "beta")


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
              tuning: Tuning | None = None, with_monitors: bool = False, masked: bool = False) -> Callable:
    """``loss(alpha, beta) -> ε_pre`` (traced, differentiable).

    ``masked``: ``loss(alpha, beta, dt, n, n_max=None)``, the run's Δt and step
    count traced (:func:`jaxsph.solver.make_run` ``masked=True``), so that
    runs that differ only in Courant number share one program; ``n_max``
    (traced): the form a ``vmap`` over lanes of different lengths takes.
    Theory target only.

    ``omega_scale`` (keyword, traced): the sources' frequencies scaled in the
    run and its theory (``Params.omega_scale``), so that a band of
    frequencies shares one program.  Theory target only.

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
    if masked and (target is not None or remat_block is not None):
        raise ValueError("masked: a loss over Courant lanes compares with the theory, without checkpointing")
    run = make_run(scene, tuning=gradient_tuning(scene, "reverse") if tuning is None else tuning,
                   remat_block=remat_block, masked=masked)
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

    def loss(alpha, beta, dt=None, n=None, n_max=None, omega_scale=None):
        if omega_scale is not None and (target is not None or not scene.sources):
            raise ValueError("omega_scale: scales the sources' frequencies in the run and its theory; this loss has "
                             + ("a fixed target" if target is not None else "no sources"))
        if masked:
            p = base._replace(alpha=alpha, beta=beta, dt=dt, n_active=n, omega_scale=omega_scale)
            r = run(p) if n_max is None else run(p, n_max)
        else:
            r = run(base._replace(alpha=alpha, beta=beta, omega_scale=omega_scale))
        e = _eps(r, omega_scale)
        if not with_monitors:
            return e
        return e, (r.first_bad_step, r.max_displacement, jnp.all(jnp.isfinite(r.final.p)))

    def _eps(r, omega_scale=None):
        if target is None:
            pm = r.final.p[mask]
            return eps_pre(pm, theory_pressure(scene, r.final.x[mask], r.t, omega_scale), scene.error_P)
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
    return _jit(_vg_fn(key, free, mode, target, remat_block, monitored), pipeline=default_tuning(key).pipeline)


@functools.lru_cache(maxsize=32)
def _vg_batched(key: Scene, free: tuple, mode: str, target: Target | None, remat_block: int | None,
                monitored: bool = True):
    """The compiled :func:`_vg_fn` over lanes of starts (both arguments with a leading lane axis)."""
    return _jit(jax.vmap(_vg_fn(key, free, mode, target, remat_block, monitored)),
                pipeline=default_tuning(key).pipeline)


def _vg_fn(key: Scene, free: tuple, mode: str, target: Target | None, remat_block: int | None, monitored: bool = True):
    """``vg(theta_free, theta_all, w=None) -> (ε_pre, gradient, monitors)``;
    ``w``: the traced frequency factor (``Params.omega_scale``) or None.
    ``monitored``: the run's monitors (first bad step, largest displacement,
    finite) come out beside the gradient; without them they are
    dead code that XLA removes (measured cheaper with moving particles:
    docs/performance.md), and ``monitors`` is None."""
    loss = make_loss(key, target, remat_block, gradient_tuning(key, mode), with_monitors=True)
    idx = [PARAMS.index(f) for f in free]

    def f(theta_free, theta_all, w):
        th = theta_all.at[jnp.array(idx)].set(theta_free)
        e, mons = loss(th[0], th[1], omega_scale=w)
        return e, (mons if monitored else None)

    if mode == "forward":
        def vg(theta_free, theta_all, w=None):
            return _forward(lambda z: f(z, theta_all, w), theta_free)
    elif mode == "reverse":
        def vg(theta_free, theta_all, w=None):
            (v, mons), g = jax.value_and_grad(f, has_aux=True)(theta_free, theta_all, w)
            return v, g, mons
    else:
        raise ValueError(f"mode: got {mode!r}; valid modes are 'forward' and 'reverse'")
    return vg


def _forward(f, z):
    """``(value, gradient (k,), aux)`` of ``value, aux = f(z)`` in forward mode
    at ``z`` (k,): one primal run, the k tangents pushed through it together
    (a vmap of jvp); for one parameter a plain jvp, whose trace is a third
    shorter (no batching of the scan) and whose numbers are the same."""
    if z.shape == (1,):
        v, g, aux = jax.jvp(f, (z,), (jnp.ones_like(z),), has_aux=True)
        return v, jnp.reshape(g, (1,)), aux
    basis = jnp.eye(z.shape[0], dtype=z.dtype)
    vals, grads, aux = jax.vmap(lambda v: jax.jvp(f, (z,), (v,), has_aux=True))(basis)
    return vals[0], grads, jax.tree.map(lambda m: m[0], aux)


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


def _omega_lanes(scene: Scene, omegas, n: int, dtype) -> list:
    """One traced frequency factor per lane (``omegas``: n floats > 0), or n Nones."""
    if omegas is None:
        return [None] * n
    omegas = [float(w) for w in omegas]
    if len(omegas) != n:
        raise ValueError(f"omegas: {len(omegas)} frequency factors for {n} points")
    if not scene.sources:
        raise ValueError(f"omegas: scale the sources' frequencies, and the scene {scene.name!r} has no sources")
    if not all(np.isfinite(w) and w > 0 for w in omegas):
        raise ValueError(f"omegas: got {omegas}; expected factors > 0 of the sources' frequencies")
    return [jnp.asarray(w, dtype) for w in omegas]


def frequency_bands(scenes) -> list:
    """The scenes grouped into bands: scenes that differ only by one common
    factor on all their sources' frequencies share a program (the factor
    traced, ``Params.omega_scale``).  Returns ``[(reference scene, [(index,
    factor), ...]), ...]`` in the order of first appearance, the reference's
    factor 1.0; a scene without sources is a band of one with factor None."""
    out: list = []
    for i, sc in enumerate(scenes):
        for ref, members in out:
            f = _band_factor(ref, sc)
            if f is not None:
                members.append((i, f))
                break
        else:
            out.append((sc, [(i, 1.0 if sc.sources else None)]))
    return out


def _band_factor(ref: Scene, sc: Scene):
    """``sc``'s sources' frequencies over ``ref``'s where that ratio is common
    (to 1e-12) and all else agrees, else None."""
    if not ref.sources or len(sc.sources) != len(ref.sources):
        return None
    ratios = [s.omega / r.omega for s, r in zip(sc.sources, ref.sources)]
    if max(ratios) - min(ratios) > 1e-12 * max(ratios):
        return None
    same = sc.replace(sources=tuple(dataclasses.replace(s, omega=r.omega) for s, r in zip(sc.sources, ref.sources)))
    return ratios[0] if same.static_key() == ref.static_key() else None


def value_and_grad_lanes(scene: Scene, points, *, free=PARAMS, mode="forward", target: Target | None = None,
                         strategy: str = "auto", check: bool = True, omegas=None) -> tuple[list, str]:
    """:func:`value_and_grad` at each ``(alpha, beta)`` of ``points``, the lanes of
    one program (:func:`jaxsph.solver.lanes.map_lanes`: sequential, a thread
    per core, or vmapped); the same numbers as one by one.  ``omegas``: one
    factor per point on the sources' frequencies (traced,
    ``Params.omega_scale``): the lanes of a band of frequencies, each the
    numbers of the scene at that frequency alone.  Returns
    ``([(ε_pre, gradient), ...], strategy used)``; with ``check`` a lane that
    went bad raises :class:`~jaxsph.SimulationError` naming its point."""
    from .solver.lanes import map_lanes

    free = _check_free(free)
    _check_mode(mode)
    dt = jnp.float64 if scene.dtype == "float64" else jnp.float32
    ws = _omega_lanes(scene, omegas, len(points), dt)
    key = _vg_key(scene, free, mode, target, None, check)
    single, batched = _vg(*key), _vg_batched(*key)
    ix = jnp.array([PARAMS.index(f) for f in free])
    lanes = [(th[ix], th, w) for th, w in zip((jnp.asarray([a, b], dt) for a, b in points), ws)]
    out, used, *_ = map_lanes(lambda lane: single(*lane), lambda st, _n: batched(*st), lanes,
                          [scene.n_steps] * len(lanes), strategy=strategy)
    if check:
        for q, ((a, b), (v, g, mons)) in enumerate(zip(points, out)):
            try:
                _raise_if_bad(scene, a, b, v, g, mons)
            except SimulationError as e:
                at = "" if omegas is None else f", omega x{float(omegas[q]):g}"
                raise SimulationError(f"at alpha={a:g}, beta={b:g}{at}: {e}") from None
    return [(v, g) for v, g, _ in out], used


@functools.lru_cache(maxsize=16)
def _courant_programs(key: Scene, free: tuple | None):
    """The compiled one-lane and batched programs of lanes that differ in
    Courant number (the masked loss): ``free`` None: ``ε_pre`` only; else
    forward-mode ``(ε_pre, gradient, monitors)`` with respect to ``free``.
    Lane inputs ``(theta_all (2,), dt, n)``; batched, a leading lane axis and
    the batch's longest count."""
    tuning = default_tuning(key) if free is None else gradient_tuning(key, "forward")
    loss = make_loss(key, tuning=tuning, with_monitors=True, masked=True)
    if free is None:
        def one(th, dt, n, n_max=None):
            return loss(th[0], th[1], dt, n, n_max)[0]
    else:
        idx = jnp.array([PARAMS.index(f) for f in free])

        def one(th, dt, n, n_max=None):
            def f(z):
                t = th.at[idx].set(z)
                return loss(t[0], t[1], dt, n, n_max)

            return _forward(f, th[idx])

    single = _jit(lambda lane: one(*lane))
    batched = _jit(jax.vmap(lambda lane, n_max: one(*lane, n_max), in_axes=(0, None)))
    return single, batched


def courant_lanes(scene: Scene, lanes, *, free=None, strategy: str = "auto", check: bool = True) -> list:
    """ε_pre (``free`` None) or ``(ε_pre, gradient)`` (forward mode, ``free`` a
    subset of :data:`PARAMS`) at each ``(courant, alpha, beta)`` of ``lanes``:
    lanes of one program whatever their Courant numbers (each its own Δt =
    T/n and n steps, as :func:`jaxsph.sweep`'s lanes), run by ``strategy``
    (:func:`jaxsph.solver.lanes.map_lanes`).  The same numbers as the
    scene at each Courant number alone.  With ``check`` a lane that went
    bad raises :class:`~jaxsph.SimulationError` naming it."""
    from .solver.lanes import map_lanes

    if scene.viscosity != "monaghan":
        scene = scene.replace(viscosity="monaghan")
    free = None if free is None else _check_free(free)
    dt = jnp.float64 if scene.dtype == "float64" else jnp.float32
    key = static_key(scene.replace(courant=0.04))  # the Courant number is traced here
    single, batched = _courant_programs(key, free)
    ins, counts, scs = [], [], []
    for c, a, b in lanes:
        sc = scene.replace(courant=c)
        n = sc.n_steps
        ins.append((jnp.asarray([a, b], dt), jnp.asarray(sc.end_time / n, dt), jnp.asarray(n, jnp.int32)))
        counts.append(n)
        scs.append(sc.replace(alpha=float(a), beta=float(b)))
    out, *_ = map_lanes(single, batched, ins, counts, strategy=strategy)
    if free is None:
        return [float(v) for v in out]
    if check:
        for sc, (v, g, mons) in zip(scs, out):
            try:
                _raise_if_bad(sc, sc.alpha, sc.beta, v, g, mons)
            except SimulationError as e:
                raise SimulationError(f"at C={sc.courant:g}, alpha={sc.alpha:g}, beta={sc.beta:g}: {e}") from None
    return [(v, g) for v, g, _ in out]


def loss_lanes(scene: Scene, points, target: Target | None = None, progress=None, strategy: str = "auto",
               omegas=None) -> list:
    """ε_pre at each ``(alpha, beta)`` of ``points`` (floats), the lanes of one
    compiled loss (:func:`jaxsph.solver.lanes.map_lanes`; ``strategy`` as
    there); ``omegas`` as :func:`value_and_grad_lanes`'."""
    from .solver.lanes import map_lanes

    loss = make_loss(scene, target, tuning=default_tuning(scene))
    single = _jit(lambda lane: loss(lane[0][0], lane[0][1], omega_scale=lane[1]))
    batched = _jit(jax.vmap(lambda lane: loss(lane[0][0], lane[0][1], omega_scale=lane[1])))
    dt = jnp.float64 if scene.dtype == "float64" else jnp.float32
    pts = list(zip((jnp.asarray([a, b], dt) for a, b in points), _omega_lanes(scene, omegas, len(points), dt)))
    out, *_ = map_lanes(single, lambda st, _n: batched(st), pts, [scene.n_steps] * len(pts), strategy=strategy,
                          progress=progress)
    return [float(v) for v in out]


def landscape(scene: Scene, alphas, betas, target: Target | None = None, progress=None, strategy: str = "auto"):
    """ε_pre on the grid ``alphas x betas``, shape (len(alphas), len(betas)):
    the grid's points are lanes of one compiled loss (:func:`loss_lanes`)."""
    out = loss_lanes(scene, [(a, b) for a in alphas for b in betas], target, progress, strategy)
    return np.asarray(out).reshape(len(alphas), len(betas))
