"""The two time integrators (docs/physics.md §3), each with its own state and
``init`` / ``step`` / ``observe``, apart from the loop that runs them
(:mod:`jaxsph.solver.schedule`).

liu (Liu & Liu's leap-frog), state at step n: the predicted whole-step
φ^n and the half-step φ^{n−1/2} (φ = δρ, u)::

    Dφ^n      = rates(φ^n, x^n)
    φ^{n+1/2} = φ^{n−1/2} + Δt Dφ^n          (Δt/2 at n = 0, where φ^{−1/2} = φ^0)
    x^{n+1}   = x^n + Δt u^{n+1/2}
    φ^{n+1}   = φ^{n+1/2} + Δt/2 Dφ^n        (the predictor: the reported whole-step value)

symplectic (kick-drift Störmer–Verlet), state: δρ^n, x^n and u^{n−1/2}::

    u^{n+1/2} = u^{n−1/2} + Δt a(x^n, δρ^n, u^{n−1/2})     (Δt/2 at n = 0)
    x^{n+1}   = x^n + Δt u^{n+1/2}
    δρ^{n+1}  = δρ^n + Δt Dρ(x^{n+1/2}, u^{n+1/2}),   x^{n+1/2} = (x^n + x^{n+1})/2
    reported:   u^n = u^{n−1/2} + Δt/2 a^n

Drive effects (sources) set each quantity after every update, at the time it
lives at.  Both carry a :class:`Monitor`: per particle running maxima and the
first bad step, elementwise so that they fuse into the update loops.
"""
from __future__ import annotations

from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from ..analytic import initial_fields
from ..pairs import jitter_displacement
from ..scene import Scene
from .model import Model
from .rates import Rates
from .tuning import Tuning, store
from .types import Fields, dtype_of

__all__ = ["Monitor", "LiuState", "SymplecticState", "Integrator", "make_integrator"]


class Monitor(NamedTuple):
    peak: jax.Array  # (n,) running max |δρ| (kg/m³)
    bad: jax.Array  # (n,) int32 first step with |δρ| non-finite or above the threshold, -1 if none
    maxdisp: jax.Array | None  # (n,) running max |ξ| (m); moving particles only


class LiuState(NamedTuple):
    drho: jax.Array  # predicted δρ^n, (n,)
    u: jax.Array  # predicted u^n, (n, d)
    drho_h: jax.Array  # δρ^{n-1/2}
    u_h: jax.Array  # u^{n-1/2} (at n = 0: u^0)
    xi: jax.Array | None  # displacement ξ^n from the lattice site (m), (n, d); moving only
    mon: Monitor


class SymplecticState(NamedTuple):
    drho: jax.Array  # δρ^n
    u_h: jax.Array  # u^{n-1/2} (at n = 0: u^0)
    xi: jax.Array | None
    mon: Monitor


class Integrator(NamedTuple):
    """init(params) -> state;  step(state, n, params) -> state (n traced);
    observe(state, n, params) -> Fields at whole step n (static);
    positions(state) -> (N, d) (m);  density(state) -> δρ^n (N,)."""

    init: Callable
    step: Callable
    observe: Callable
    positions: Callable
    density: Callable


def _sites(lattice, dx: float, dtype):
    """The lattice sites ``index * dx`` (N, d) (m), built in the program from
    iotas over the box: a folded (N, d) constant would make compile time grow
    with the particles (24 MB of literal at 1e6 in 3D: 7.2 s of compile)."""
    first = np.asarray(lattice.index[0])
    shape = tuple(lattice.shape)
    cols = [((lax.broadcasted_iota(jnp.int32, shape, a) + int(first[a])).astype(dtype) * dx).reshape(-1)
            for a in range(len(shape))]
    return jnp.stack(cols, axis=-1)


def make_integrator(scene: Scene, model: Model, rates: Rates, drives=(), tuning: Tuning = Tuning()) -> Integrator:
    """The scene's integrator over ``rates``; ``drives``: ``(name, f(drho, u, t, params))``
    of the drive effects, applied in order after every update."""
    dtype = dtype_of(scene)
    R = rates
    moving = scene.moving
    limit = scene.runaway_drho
    n_part, dim = model.lattice.x0.shape
    n_store = R.n
    jit0 = jitter_displacement(scene, model.lattice)  # (N, d), zeros on the lattice
    # fixed particles sit at site + jitter for good; moving ones start there
    def x0():
        """The particles' fixed positions (fixed) or sites (moving), (N, d), traced."""
        if moving or not scene.jitter:
            return _sites(model.lattice, scene.dx, dtype)
        return jnp.asarray(model.lattice.x0 + jit0, dtype)

    def real(a):
        """The particles' entries of a stored field."""
        return a if n_store == n_part else a[:n_part]

    def stored(a):
        return a if n_store == n_part else jnp.concatenate([a, jnp.zeros((n_store - n_part,) + a.shape[1:], a.dtype)])

    def drive(drho, u, t, params):
        for name, d in drives:
            with jax.named_scope(name):
                drho, u = d(drho, u, t, params)
        return drho, u

    def monitor(mon: Monitor, drho, xi, n):
        a = jnp.abs(drho)
        peak = jnp.maximum(mon.peak, a)
        bad = jnp.where((mon.bad < 0) & ~(a <= limit), n, mon.bad)
        maxdisp = jnp.maximum(mon.maxdisp, jnp.max(jnp.abs(xi), axis=-1)) if moving else None
        return Monitor(peak, bad, maxdisp)

    def move(xi, dt, u_h):
        """x^{n+1} = x^n + Δt u^{n+1/2}, as the displacement ξ."""
        if not moving:
            return None
        with jax.named_scope("position_update"):
            return xi + dt * u_h

    def start(params):
        p0, u0 = initial_fields(scene, x0() + (jnp.asarray(jit0, dtype) if moving and scene.jitter else 0.0))
        u = stored(u0.astype(dtype))
        drho, u = drive(stored(p0 / scene.c0**2), u, 0.0 * params.dt, params)
        xi = stored(jnp.asarray(jit0, dtype)) if moving else None
        mon = Monitor(jnp.abs(drho), jnp.full((n_store,), -1, jnp.int32),
                      jnp.zeros((n_store,), dtype) if moving else None)
        return drho, u, xi, mon

    def first_factor(n, dt):
        return jnp.where(n == 0, 0.5, 1.0).astype(dtype) * dt

    def positions(s):
        return x0() + real(s.xi) if moving else x0()

    def density(s):
        return real(s.drho)

    def fields(drho, u, s):
        drho = real(drho)
        return Fields(scene.c0**2 * drho, drho, real(u), positions(s))

    if scene.integrator == "liu":
        def init(params):
            drho, u, xi, mon = start(params)
            return LiuState(drho, u, drho, u, xi, mon)

        def step(s: LiuState, n, params):
            dt = params.dt
            t = n.astype(dtype) * dt
            geom = R.geometry(s.xi)
            keep = n >= 0  # the storing conditional's always-true predicate
            if tuning.store_rates:  # the rates feed two updates: stored once
                Drho, Du = store(tuning, R.rates, keep, (geom, s.drho, s.u, params, keep), fixed=not moving)
            else:
                Drho, Du = R.rates(geom, s.drho, s.u, params, keep)
            f = first_factor(n, dt)
            drho_h, u_h = drive(s.drho_h + f * Drho, s.u_h + f * Du, t + 0.5 * dt, params)
            xi = move(s.xi, dt, u_h)
            drho, u = drive(drho_h + 0.5 * dt * Drho, u_h + 0.5 * dt * Du, t + dt, params)
            return LiuState(drho, u, drho_h, u_h, xi, monitor(s.mon, drho, xi, n + 1))

        def observe(s: LiuState, n: int, params) -> Fields:
            return fields(s.drho, s.u, s)

        return Integrator(init, step, observe, positions, density)

    def init(params):
        drho, u, xi, mon = start(params)
        return SymplecticState(drho, u, xi, mon)

    def step(s: SymplecticState, n, params):
        dt = params.dt
        t = n.astype(dtype) * dt
        a = R.acceleration(R.geometry(s.xi), s.drho, s.u_h, params, n >= 0)
        u_h = drive(None, s.u_h + first_factor(n, dt) * a, t + 0.5 * dt, params)[1]
        if moving:
            xi = move(s.xi, dt, u_h)
            geom_mid = R.geometry(0.5 * (s.xi + xi))
        else:
            xi, geom_mid = None, R.geometry(None)
        drho = drive(s.drho + dt * R.continuity(geom_mid, u_h, s.drho, params), None, t + dt, params)[0]
        return SymplecticState(drho, u_h, xi, monitor(s.mon, drho, xi, n + 1))

    def observe(s: SymplecticState, n: int, params) -> Fields:
        if n == 0:
            u = s.u_h
        else:
            a = R.acceleration(R.geometry(s.xi), s.drho, s.u_h, params)
            u = drive(None, s.u_h + 0.5 * params.dt * a, jnp.asarray(n, dtype) * params.dt, params)[1]
        return fields(s.drho, u, s)

    return Integrator(init, step, observe, positions, density)
