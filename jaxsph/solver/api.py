"""The solver's API: :func:`make_run` (the pure function ``Params -> Result``),
:func:`simulate` (compiled once per program, cached), :func:`problems`.

Data flow: :class:`~jaxsph.scene.Scene` and its effects → lattice and pairs
(:mod:`.model`) → :func:`~.rates.make_rates` → :func:`~.integrators.make_integrator`
→ the run schedule (:mod:`.schedule`) → :class:`~.types.Result`.  Every Python
``if`` on the scene or the effects runs at trace time.
"""
from __future__ import annotations

import functools
import statistics
import time
import warnings
from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax
from jax.experimental import io_callback

from ..scene import RUNAWAY_FACTOR, Scene
from ..sensors import Sensors
from ..sources import SourceStrips
from ..absorbing import AbsorbingLayer
from ..correction import KernelCorrection
from ..viscosity import MonaghanViscosity
from .integrators import make_integrator
from .model import make_model
from .rates import make_rates
from .progress import Reporter, first_report_step
from .schedule import Stepper, execute, execute_count, make_plan
from .sharding import check_devices, check_slabs, constrain, halo_form, halo_rates, slab_mesh
from .tuning import Tuning, default_tuning
from .types import NO_BAD_STEP, Params, Result, SimulationError, default_params, dtype_of
from .tuning import jit as _jit

__all__ = ["default_effects", "effect_names", "make_run", "compiled", "simulate", "simulate_timed", "problems",
           "static_key", "Timing", "UnstableCourantWarning", "diagnose", "status"]


def default_effects(scene: Scene) -> tuple:
    """The effects the scene's fields declare: Monaghan viscosity
    (``viscosity = "monaghan"``), the CSPM gradient correction
    (``kernel_correction = "cspm"``), the absorbing layers (``absorber``), the
    source strips (``sources``) and the pressure sensors (``sensors``), in
    that order.  Walls are no effect: they are the padding of the fields
    (:mod:`jaxsph.solver.backends`), compiled only when declared."""
    out = []
    if scene.viscosity == "monaghan":
        out.append(MonaghanViscosity())
    if scene.kernel_correction == "cspm":
        out.append(KernelCorrection())
    if scene.absorber is not None:
        out.append(AbsorbingLayer())
    if scene.sources:
        out.append(SourceStrips())
    if scene.sensors:
        out.append(Sensors())
    return tuple(out)


def effect_names(scene: Scene, effects=None) -> tuple:
    """Names of what the compiled program contains beyond standard SPH on
    fixed particles: the effects, then ``motion`` and ``snapshots``."""
    effects = default_effects(scene) if effects is None else effects
    names = [e.name for e in effects]
    if scene.moving:
        names.append("motion")
    if scene.snapshots:
        names.append("snapshots")
    return tuple(names)


def make_run(scene: Scene, effects=None, tuning: Tuning | None = None, *,
             progress: Callable[[int], int] | None = None, chunk: int | None = None,
             first_report: int = 1, remat_block: int | None = None, masked: bool = False, devices: int | None = None):
    """The whole run as a pure function ``run(params) -> Result`` (jit, jvp, vmap-able).

    effects: the tuple of effect objects (default :func:`default_effects`).
    tuning: the performance devices (default :func:`~.tuning.default_tuning`).
    progress: the host side of progress reports, ``progress(steps_done) ->
      next step to report at`` (a :class:`.progress.Reporter`); the program
      checks every ``chunk`` steps (default 1/200 of the run) whether it has
      reached that step and only then calls the host (``io_callback``), first
      at step ``first_report``.  None (default): no check, no callback: the
      quiet program.
    remat_block: for reverse-mode gradients, the steps are scanned in blocks
      of this many under ``jax.checkpoint``: memory grows with
      ``n_steps / remat_block + remat_block`` states instead of ``n_steps``.
    masked: the step count is traced, ``params.n_active`` (so runs that
      differ only in Courant number share one program): ``run(params)`` takes
      exactly that many steps of ``params.dt``; ``run(params, n_steps)``
      takes ``n_steps`` steps (traced) but updates only while
      ``n < params.n_active``, the form ``jax.vmap(run, in_axes=(0, None))``
      batches lanes of different lengths with (:mod:`.lanes`).  No snapshots,
      recorders or reverse-mode checkpointing.
    devices: shard the particles over this many devices along the lattice's
      axis 0 (:mod:`.sharding`); None or 1: one device.
    """
    effects = default_effects(scene) if effects is None else tuple(effects)
    tuning = default_tuning(scene) if tuning is None else tuning
    if masked and (scene.snapshots or scene.sensors):
        raise ValueError("snapshots/sensors: a masked (Courant-sweep) run records neither; their step "
                         "indices differ per lane; sweep without them or over alpha and beta only")
    if masked and remat_block is not None:
        raise ValueError("remat_block: a masked run's step count is traced; checkpointed blocks need a static one")
    model = make_model(scene)
    ndev = check_devices(devices)
    check_slabs(model.lattice.shape[0], ndev)
    if ndev is not None and tuning.halo_exchange and halo_form(scene, effects):  # each slab its own sums, halos
        rates, tuning = halo_rates(scene, model.pairs, effects, tuning, slab_mesh(ndev))
    else:
        rates = make_rates(scene, model.pairs, effects, tuning)
    drives = [(e.name, e.drive(scene, model.lattice, tuning)) for e in effects if e.drive is not None]
    integ = make_integrator(scene, model, rates, drives, tuning)
    if ndev is not None:  # the state sharded in slabs of axis 0, from its start, after every step, and the fields
        mesh, n_part = slab_mesh(ndev), model.lattice.n
        init0, step0, observe0 = integ.init, integ.step, integ.observe
        integ = integ._replace(init=lambda p: constrain(init0(p), mesh, n_part),
                               step=lambda s, n, p: constrain(step0(s, n, p), mesh, n_part),
                               observe=lambda s, n, p: constrain(observe0(s, n, p), mesh, n_part))
    recs = [(e.name, e.recorder(scene, model.lattice)) for e in effects if e.recorder is not None]
    strides = {r.stride for _, r in recs}
    if len(strides) > 1:
        raise ValueError(f"recorders: effects {[n for n, _ in recs]} ask for different strides {sorted(strides)}")
    stride = strides.pop() if strides else None
    N = scene.n_steps
    if progress is not None and chunk is None:
        chunk = max(1, N // 200)
    plan = make_plan(N, scene.snapshot_steps, stride, chunk if progress is not None else None)
    c0sq = scene.c0**2

    def record(state):
        drho = integ.density(state)
        x = integ.positions(state)
        return {name: r.record(c0sq * drho, drho, x) for name, r in recs}

    def report(done, carry):
        # carry: (state, the next step to report at); the host is called only
        # there, with the state's first value riding along so it waits for the block
        state, due = carry

        def call(_):
            return io_callback(lambda d, _v: np.int32(progress(int(d))), jax.ShapeDtypeStruct((), jnp.int32),
                               done, state.drho[0], ordered=False)

        return state, lax.cond(done >= due, call, lambda d: d, due)

    def result(state, final, t, snapshots=None, times=None, rec_out=None, rec_times=None) -> Result:
        mon = state.mon
        return Result(
            t=t,
            final=final,
            snapshots=snapshots,
            snapshot_times=times,
            peak_drho=jnp.max(mon.peak),
            first_bad_step=jnp.min(jnp.where(mon.bad < 0, NO_BAD_STEP, mon.bad)),
            max_displacement=jnp.max(mon.maxdisp) if scene.moving else jnp.zeros((), final.p.dtype),
            records=rec_out,
            record_times=rec_times,
        )

    def run_counted(params: Params, n_steps=None) -> Result:
        def step(state, n):
            new = integ.step(state, n, params)
            if n_steps is not None:  # a lane whose own steps are done keeps its state
                live = n < params.n_active
                new = jax.tree.map(lambda a, b: jnp.where(live, a, b), new, state)
            return new

        count = params.n_active if n_steps is None else n_steps
        state = execute_count(Stepper(step, None, None, tuning.unroll, None), integ.init(params), count)
        return result(state, integ.observe(state, N, params), params.n_active * params.dt)

    def run(params: Params) -> Result:
        def step(state, n):
            return integ.step(state, n, params)

        if progress is None:
            stepper = Stepper(step, record if recs else None, None, tuning.unroll, remat_block)
            state = integ.init(params)
        else:  # the stepper carries the next report step beside the state
            stepper = Stepper(lambda c, n: (step(c[0], n), c[1]), (lambda c: record(c[0])) if recs else None,
                              report, tuning.unroll, remat_block)
            state = (integ.init(params), jnp.asarray(first_report, jnp.int32))
        snaps, records = [], []
        for k, seg in enumerate(plan.segments):
            for stretch in seg:
                state, y = execute(stepper, state, stretch)
                if y is not None:
                    records.append(y)
            if k < len(plan.snapshots):
                snaps.append(integ.observe(state if progress is None else state[0], plan.snapshots[k], params))
        if progress is not None:
            state = state[0]
        if plan.record_last:
            records.append(jax.tree.map(lambda a: a[None], record(state)))
        final = integ.observe(state, N, params)
        dt = params.dt
        if snaps:
            snapshots = jax.tree.map(lambda *a: jnp.stack(a), *snaps)
            times = jnp.stack([jnp.asarray(s, dt.dtype) * dt for s in plan.snapshots])
        else:
            snapshots = times = None
        if recs:
            rec_out = jax.tree.map(lambda *a: jnp.concatenate(a), *records)
            rec_times = jnp.arange(0, N + 1, stride, dtype=jnp.int32).astype(dt.dtype) * dt
        else:
            rec_out = rec_times = None
        return result(state, final, N * dt, snapshots, times, rec_out, rec_times)

    return run_counted if masked else run


def static_key(scene: Scene) -> Scene:
    """The scene's part of the compile key: :meth:`Scene.static_key`."""
    return scene.static_key()


class _Compiled(NamedTuple):
    """A cached program and, with progress, the :class:`~.progress.Reporter`
    its host callback calls (one per program: XLA calls host callbacks from
    its own threads); ``reporter`` None: the quiet program."""

    fn: Callable
    reporter: Reporter | None


@functools.lru_cache(maxsize=32)
def _compile(key: Scene, effects: tuple, tuning: Tuning, with_progress: bool, devices: int | None = None) -> _Compiled:
    if with_progress:
        N = key.n_steps
        first = first_report_step(key.dim, make_model(key).pairs.n_pairs, N)
        if first < N:
            rep = Reporter(N, first)
            return _Compiled(_jit(make_run(key, effects, tuning, progress=rep, first_report=first,
                                              devices=devices), pipeline=tuning.pipeline), rep)
    return _quiet(key, effects, tuning, devices)


@functools.lru_cache(maxsize=32)
def _quiet(key: Scene, effects: tuple, tuning: Tuning, devices: int | None = None) -> _Compiled:
    return _Compiled(_jit(make_run(key, effects, tuning, devices=devices), pipeline=tuning.pipeline), None)


def compiled(scene: Scene, effects=None, tuning: Tuning | None = None, with_progress: bool = False,
             devices: int | None = None):
    """The jitted ``run(params)`` of a program, cached on everything that
    changes it: the static scene, the effects, the tuning and the devices.
    With ``with_progress`` the program reports by time (:mod:`.progress`),
    unless the run is expected to end before its first report: then it is
    the quiet program, the same object as without progress."""
    effects = default_effects(scene) if effects is None else tuple(effects)
    tuning = default_tuning(scene) if tuning is None else tuning
    return _compile(static_key(scene), effects, tuning, with_progress, check_devices(devices))


def _params(scene, params, alpha, beta, dt):
    p = default_params(scene) if params is None else params
    dtype = dtype_of(scene)
    return Params(*(jnp.asarray(v if o is None else o, dtype) for v, o in zip(p[:3], (alpha, beta, dt))),
                  absorber=None if p.absorber is None else jnp.asarray(p.absorber, dtype),
                  omega_scale=None if p.omega_scale is None else jnp.asarray(p.omega_scale, dtype))


def _call(c: _Compiled, fn, p, progress, total: int):
    """Call the program: ``(output, seconds of the call)``.  ``progress`` hears
    ``(0, total)`` when it starts, the program's reports, and ``(total,
    total)`` when it ends; the host's own announcements are outside the
    seconds, the program's reports inside them (they are the program)."""
    if progress is None:
        t0 = time.perf_counter()
        out = jax.block_until_ready(fn(p))
        return out, time.perf_counter() - t0
    if c.reporter is None:
        progress(0, total)
        t0 = time.perf_counter()
        out = jax.block_until_ready(fn(p))
        t = time.perf_counter() - t0
        progress(total, total)
        return out, t
    c.reporter.start(progress)  # the clock starts here: compilation is never counted
    try:
        t0 = time.perf_counter()
        out = jax.block_until_ready(fn(p))
        t = time.perf_counter() - t0
    finally:
        last = c.reporter.stop()
    if last < total:
        progress(total, total)
    return out, t


def _check(scene, res, check):
    if check:
        msgs = problems(scene, res)
        if msgs:
            raise SimulationError("; ".join(msgs))


def simulate(scene: Scene, params: Params | None = None, *, alpha=None, beta=None, dt=None, effects=None,
             tuning: Tuning | None = None, progress: Callable[[int, int], None] | None = None,
             check: bool = True, devices: int | None = None) -> Result:
    """Run ``scene`` (jit-compiled once per program, cached).

    ``alpha``, ``beta``, ``dt`` override the scene's defaults (or pass a whole
    :class:`Params`); none of them recompiles.  ``effects``, ``tuning``: as
    :func:`make_run`.  ``progress(done, total)`` is called from the host when
    the run starts (``done`` 0) and about every
    :data:`~.progress.REPORT_INTERVAL_S` seconds of it (:mod:`.progress`);
    without it the program has no callback.  With ``check`` (default) a run that went unstable or left the
    validity of its pairs raises :class:`SimulationError` naming the step and
    the quantity.  ``devices``: shard the particles over this many devices
    (:mod:`.sharding`; the same numbers to round-off).
    """
    p = _params(scene, params, alpha, beta, dt)
    _warn_courant(scene)
    c = compiled(scene, effects, tuning, progress is not None, devices)
    res, _ = _call(c, c.fn, p, progress, scene.n_steps)
    _check(scene, res, check)
    return res


class Timing(NamedTuple):
    """compile_s: compiling the program; first_run_s: its first call;
    run_s: the median of ``repeats`` later calls, or the first call when
    ``repeats`` is 0 (the first call of a program can differ from later ones:
    its buffers and threads are set up then)."""

    compile_s: float
    run_s: float
    first_run_s: float
    repeats: int


def simulate_timed(scene: Scene, params: Params | None = None, *, effects=None, tuning: Tuning | None = None,
                   progress=None, check: bool = True, repeats: int = 0, devices: int | None = None):
    """Like :func:`simulate`, but compiles explicitly and times compile and
    run apart; ``repeats`` more calls of the compiled program give the median
    :attr:`Timing.run_s` (progress is reported on the first call only).
    Returns ``(Result, Timing)``."""
    if isinstance(repeats, bool) or not isinstance(repeats, int) or repeats < 0:
        raise ValueError(f"repeats: got {repeats!r}; expected an integer >= 0 (calls timed after the first)")
    p = _params(scene, params, None, None, None)
    _warn_courant(scene)
    c = compiled(scene, effects, tuning, progress is not None, devices)
    t0 = time.perf_counter()
    exe = c.fn.lower(p).compile()
    compile_s = time.perf_counter() - t0
    res, first = _call(c, exe, p, progress, scene.n_steps)
    _check(scene, res, check)
    more = []
    for _ in range(repeats):
        t = time.perf_counter()
        jax.block_until_ready(exe(p))
        more.append(time.perf_counter() - t)
    run_s = statistics.median(more) if more else first
    return res, Timing(compile_s, run_s, first, repeats)


def problems(scene: Scene, result: Result) -> list[str]:
    """Plain-language reasons why ``result`` should not be trusted (empty if none)."""
    return diagnose(scene, int(result.first_bad_step), float(result.max_displacement),
                    bool(np.isfinite(np.asarray(result.final.p)).all()))


def status(scene: Scene, first_bad_step: int, max_displacement: float, finite: bool = True) -> str:
    """``"ok"``, ``"unstable"`` (a bad step, or non-finite fields) or ``"left pairs"``
    (moving particles displaced past half the pair skin), the worst first."""
    if first_bad_step != NO_BAD_STEP or not finite:
        return "unstable"
    if scene.moving and not 2 * max_displacement < make_model(scene).pairs.skin:
        return "left pairs"
    return "ok"


def diagnose(scene: Scene, first_bad_step: int, max_displacement: float, finite: bool = True) -> list[str]:
    """:func:`problems` from a run's monitors: the first bad step (or
    :data:`NO_BAD_STEP`), the largest displacement (m) and whether the final
    pressure is finite."""
    from ..analysis import courant_warning

    out = []
    bad = first_bad_step
    if bad != NO_BAD_STEP:
        limit = RUNAWAY_FACTOR * scene.amplitude_scale
        why = courant_warning(scene)
        cause = (f"likely cause: {why.split(': ', 1)[1]}" if why else
                 f"likely cause: not the Courant number ({scene.courant:g} is inside the analysed limit); "
                 f"the amplitude, a source driven with p alone, or too little viscosity for this scene")
        out.append(
            f"the run went unstable at step {bad} of {scene.n_steps} (t = {bad * scene.dt:.4g} s): the pressure "
            f"became non-finite or exceeded {limit:g} Pa ({RUNAWAY_FACTOR:g}x the driven amplitude); {cause}"
        )
    elif not finite:
        out.append("the final pressure has non-finite values")
    if scene.moving:
        skin = make_model(scene).pairs.skin
        md = max_displacement
        if not 2 * md < skin:
            out.append(
                f"moving particles left the validity of their fixed pairs: max displacement {md:g} m, "
                f"but it must stay below half the pair skin ({skin / 2:g} m); use fixed particles or a smaller amplitude"
            )
    return out


class UnstableCourantWarning(UserWarning):
    """The scene's Courant number is above its integrator's analysed limit."""


def _warn_courant(scene: Scene):
    from ..analysis import courant_warning

    msg = courant_warning(scene)
    if msg:
        warnings.warn(msg, UnstableCourantWarning, stacklevel=3)
