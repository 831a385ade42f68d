"""The gas solver: initial particles, the two integrators' ``init``/``step``,
one ``lax.scan`` to the end time, and the run's honesty (docs/physics.md §12).

Data flows one way: :class:`~jaxsph.gas.scene.GasScene` → particles → rates
(:mod:`jaxsph.gas.rates`, pairs that follow the particles) → step → scan →
:class:`GasResult` → :mod:`jaxsph.gas.metrics`.  Every step checks the run:
particles that cross, a window that misses a neighbour, a value that is not
finite, a density or an energy that is not positive.  The first such step is
carried through the scan and :func:`simulate` raises
:class:`~jaxsph.SimulationError` naming it (the CLI's exit 3): a bad run is a
status, never a number.  ``make_run`` gives the raw program (its result
carries ``first_bad_step``) for gradients and lanes.
"""
from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import lax

from ..solver.tuning import jit as _jit
from ..solver.types import NO_BAD_STEP, SimulationError
from .neighbours import window_check
from .particles import Particles, particles
from .rates import GasParams, make_rates
from .scene import GasScene, check

__all__ = ["GasResult", "Particles", "particles", "default_params", "make_run", "simulate", "BAD_WHAT",
           "raise_if_bad"]

#: what a bad step's code means (the order of the checks).
BAD_WHAT = ("particles crossed (their order is lost: the viscosity did not keep the streams apart)",
            "a neighbour left the pair window (the compression exceeds what the window holds: raise `window`)",
            "the density is not finite", "the velocity is not finite", "the thermal energy is not finite",
            "the density is not positive", "the thermal energy is negative",
            "more particles needed far pairs than the far rows hold (raise `far_capacity`)",
            "an h grew past the far rows' skin within one step (a far pair may be missing: raise `near`)")


class GasResult(NamedTuple):
    """A run at its end time; arrays (N,) over every particle (``inside``
    marks the tube's).  x (m), u (m/s), rho (kg/m³), p (Pa), e (J/kg; None
    without the energy equation), alpha (the switch's α_i, or None), h (m).
    first_bad_step: the first step a check failed (``NO_BAD_STEP`` if none),
    bad_code: which check (:data:`BAD_WHAT`), bad_index: the particle (index
    into these arrays) for a crossing, a window overflow or a missed far pair.
    max_far: the most particles that needed far rows at one evaluation (of
    ``scene.n_far_capacity``: how full the far rows ran)."""

    x: jax.Array
    u: jax.Array
    rho: jax.Array
    p: jax.Array
    e: jax.Array | None
    alpha: jax.Array | None
    h: jax.Array
    first_bad_step: jax.Array
    bad_code: jax.Array
    bad_index: jax.Array
    max_far: jax.Array


def _dtype(scene: GasScene):
    from ..solver.types import dtype_of

    return dtype_of(scene)


def default_params(scene: GasScene) -> GasParams:
    """The scene's α_Π, β_Π, Δt (and the switch's and conductivity's values) as traced parameters."""
    dt = _dtype(scene)
    sw = scene.switch
    f = functools.partial(jnp.asarray, dtype=dt)
    return GasParams(f(scene.alpha), f(scene.beta), f(scene.dt),
                     None if sw is None else f(sw.alpha_min), None if sw is None else f(sw.alpha_max),
                     None if sw is None else f(sw.ell), None if scene.alpha_u is None else f(scene.alpha_u))


def _initial_state(scene: GasScene, pt: Particles, dtype):
    s = {"x": pt.x, "u": pt.u, "rho": pt.rho}
    if scene.eos.energy:
        s["e"] = pt.p / ((scene.gamma - 1.0) * pt.rho)
    if scene.switch is not None:
        a0 = scene.switch.alpha_max if scene.switch.alpha_start is None else scene.switch.alpha_start
        s["alpha"] = jnp.full(pt.x.size, a0)
    return {k: jnp.asarray(v, dtype) for k, v in s.items()}


def _checks(scene, state, d):
    """The run's checks at one evaluation (``d``: the rates' derived values): a (9,) bool vector
    (:data:`BAD_WHAT`) and the particle of a pair check."""
    crossed, overflow = window_check(state["x"], d["h"], scene.n_window, scene.kernel_obj.support)
    missed = d["h_past_skin"]
    e = state.get("e")
    fin = [jnp.all(jnp.isfinite(state["rho"])), jnp.all(jnp.isfinite(state["u"])),
           jnp.all(jnp.isfinite(e)) if e is not None else jnp.asarray(True)]
    any_crossed, any_overflow = jnp.any(crossed), jnp.any(overflow)
    flags = jnp.stack([any_crossed, any_overflow, ~fin[0], ~fin[1], ~fin[2], jnp.any(state["rho"] <= 0),
                       jnp.any(e < 0) if e is not None else jnp.asarray(False),
                       d["n_far"] > scene.n_far_capacity, jnp.any(missed)])
    where = jnp.where(any_crossed, jnp.argmax(crossed), jnp.argmax(overflow) if overflow.size else 0)
    where = jnp.where(any_crossed | any_overflow, where, jnp.argmax(missed))
    return flags, where.astype(jnp.int32)


def make_run(scene: GasScene):
    """The run's program: ``run(params) -> GasResult`` (pure; jit it, grad it).

    The integrator is the scene's: ``kdk`` (u, ρ, e, α kicked half a step
    with the old rates, x drifted a whole step, the rates evaluated at the
    predicted state, kicked again: one evaluation a step, second order) or
    ``liu`` (docs/physics.md §3: every rate quantity on half steps, reported
    by its predictor at the end)."""
    scene = check(scene)
    dtype = _dtype(scene)
    pt = particles(scene)
    m, h0, live = (jnp.asarray(a, dtype) for a in (pt.m, pt.h, pt.live))
    rates = make_rates(scene, m, h0, live)
    n_steps = scene.n_steps
    summation = scene.density == "summation"
    integrated = ["u"] + (["rho"] if not summation else []) + (["e"] if scene.eos.energy else []) \
        + (["alpha"] if scene.switch is not None else [])

    def bad_update(bad, n, state, d):
        step, code, idx, most = bad
        flags, where = _checks(scene, state, d)
        hit = jnp.any(flags) & (step == NO_BAD_STEP)
        return (jnp.where(hit, n, step), jnp.where(hit, jnp.argmax(flags).astype(jnp.int32), code),
                jnp.where(hit, where, idx), jnp.maximum(most, d["n_far"]))

    def run(params: GasParams) -> GasResult:
        dt = params.dt
        s0 = _initial_state(scene, pt, dtype)
        r0, d0 = rates(s0, params, whole_window=True)
        if summation:
            s0 = dict(s0, rho=d0["rho"])
        bad0 = tuple(jnp.asarray(v, jnp.int32) for v in (NO_BAD_STEP, 0, 0, 0))
        bad0 = bad_update(bad0, jnp.asarray(0, jnp.int32), s0, d0)

        if scene.integrator == "kdk":
            @jax.checkpoint  # under reverse mode only the carries are stored: memory flat in the pair count
            def step(carry, n):
                s, r, bad = carry
                half = {k: s[k] + 0.5 * dt * r[k] for k in integrated}
                x = s["x"] + dt * half["u"]
                pred = dict(s, x=x, **{k: half[k] + 0.5 * dt * r[k] for k in integrated})
                r_new, d = rates(pred, params)
                new = dict(pred, **{k: half[k] + 0.5 * dt * r_new[k] for k in integrated})
                if summation:
                    new["rho"] = d["rho"]
                return (new, r_new, bad_update(bad, n, new, d)), None

            (s, _, bad), _ = lax.scan(step, (s0, r0, bad0), jnp.arange(1, n_steps + 1, dtype=jnp.int32))
        else:
            half0 = {k: s0[k] + 0.5 * dt * r0[k] for k in integrated}
            x1 = s0["x"] + dt * half0["u"]

            @jax.checkpoint
            def step(carry, n):
                half, x, r_prev, bad = carry
                now = dict(s0, x=x, **{k: half[k] + 0.5 * dt * r_prev[k] for k in integrated})
                if summation:
                    now["rho"] = half.get("_rho", s0["rho"])
                r, d = rates(now, params)
                new_half = {k: half[k] + dt * r[k] for k in integrated}
                if summation:
                    new_half["_rho"] = d["rho"]
                return (new_half, x + dt * new_half["u"], r, bad_update(bad, n, dict(now, rho=d["rho"]), d)), None

            if summation:
                half0["_rho"] = s0["rho"]
            (half, x, r_prev, bad), _ = lax.scan(step, (half0, x1, r0, bad0),
                                                 jnp.arange(1, n_steps, dtype=jnp.int32))
            s = dict(s0, x=x, **{k: half[k] + 0.5 * dt * r_prev[k] for k in integrated})
            if summation:
                s["rho"] = half["_rho"]
        _, d = rates(s, params)
        bad = bad_update(bad, jnp.asarray(n_steps, jnp.int32), dict(s, rho=d["rho"]), d)
        return GasResult(s["x"], s["u"], d["rho"], d["p"], s.get("e"), s.get("alpha"), d["h"], *bad)

    return run


@functools.lru_cache(maxsize=32)
def _program(scene: GasScene):
    return _jit(make_run(scene))


def raise_if_bad(scene: GasScene, res: GasResult) -> GasResult:
    """``SimulationError`` naming the first bad step and what went wrong; the result otherwise."""
    step = int(res.first_bad_step)
    if step == NO_BAD_STEP:
        return res
    code, idx = int(res.bad_code), int(res.bad_index)
    where = f" (particles {idx} and {idx + (1 if code == 0 else scene.n_window + 1)})" if code in (0, 1) else ""
    if code == 7:
        where = f" ({int(res.max_far)} particles at once; the far rows hold {scene.n_far_capacity})"
    elif code == 8:
        where = f" (particle {idx}; near = {scene.n_near} offsets)"
    raise SimulationError(f"{scene.name}: the run went bad at step {step} of {scene.n_steps} "
                          f"(t = {step * scene.dt:.4g} s): {BAD_WHAT[code]}{where}")


def simulate(scene: GasScene, params: GasParams | None = None) -> GasResult:
    """Run the scene to its end time (compiled once per scene; ``params``
    traced: the scene's by default).  ``SimulationError`` where a check failed."""
    scene = check(scene)
    res = _program(scene)(default_params(scene) if params is None else params)
    return raise_if_bad(scene, res)
