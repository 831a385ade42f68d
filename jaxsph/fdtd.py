"""A grid baseline: staggered-grid finite differences in time domain (FDTD)
for the same linear acoustics (docs/physics.md §11), in 1D.

Not a second product: a reference beside SPH in the cost comparison.  The
pressure lives at the nodes ``x_i = i Δx`` (the SPH lattice's sites, so both
are measured at the same points), the velocity at the half nodes
``x_{i+1/2}``; leap-frog in time::

    u^{n+1/2}_{i+1/2} = u^{n-1/2}_{i+1/2} − (Δt/ρ0) (D p^n)_{i+1/2}
    p^{n+1}_i        = p^n_i − Δt ρ0 c0² (D u^{n+1/2})_i

with ``D`` the staggered first difference of order 2,
``(f_{i+1} − f_i)/Δx``, or 4, ``(27 (f_{i+1} − f_i) − (f_{i+2} − f_{i−1}))/(24 Δx)``.
Stable for ``c0 Δt/Δx`` up to 1 (order 2) and 6/7 (order 4).  Sources set
``p`` at their nodes and ``u = direction p/(ρ0 c0)`` at their half nodes,
each at the time it lives at (the ``"pu"`` drive); a periodic axis wraps,
a free end reads zeros beyond it (the scenes stop before their waves arrive).
The initial velocity is advanced half a step from the initial pressure, so a
pulse starts at second order in time.
"""
from __future__ import annotations

import math
from types import MappingProxyType
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .analytic import initial_fields, plane_wave, source_distance
from .pairs import make_lattice
from .scene import Scene

__all__ = ["FDTDResult", "fdtd_run", "fdtd_stability_limit"]

#: The largest stable c0 Δt/Δx of each spatial order (leap-frog).
_LIMIT = MappingProxyType({2: 1.0, 4: 6.0 / 7.0})


def fdtd_stability_limit(order: int) -> float:
    """The largest stable Courant number ``c0 Δt / Δx`` for ``order`` 2 or 4."""
    return _LIMIT[order]


class FDTDResult(NamedTuple):
    """x: the nodes (N,) (m); p: the pressure there at ``t`` (Pa); t: end time (s);
    n_steps: steps taken; dt: the step (s)."""

    x: np.ndarray
    p: jax.Array
    t: float
    n_steps: int
    dt: float


def _difference(order: int, dx: float, periodic: bool):
    """``D``: node values -> half-node differences (``forward``) and back (``backward``)."""
    def pad(f, lo, hi):
        if periodic:
            return jnp.concatenate([f[len(f) - lo:], f, f[:hi]])
        return jnp.pad(f, (lo, hi))

    def forward(p):  # at i + 1/2 from nodes
        q = pad(p, 1, 2)  # q[k] = p[k - 1]
        d1 = q[2:-1] - q[1:-2]
        if order == 2:
            return d1 / dx
        return (27.0 * d1 - (q[3:] - q[:-3])) / (24.0 * dx)

    def backward(u):  # at i from half nodes (u[k] at k + 1/2)
        q = pad(u, 2, 1)  # q[k] = u[k - 2]
        d1 = q[2:-1] - q[1:-2]
        if order == 2:
            return d1 / dx
        return (27.0 * d1 - (q[3:] - q[:-3])) / (24.0 * dx)

    return forward, backward


def fdtd_run(scene: Scene, order: int = 2, courant: float = 0.5, dtype=None) -> FDTDResult:
    """The scene's linear acoustics on the staggered grid of its lattice
    (1D scenes: source strips, pulses, radial pulses), to ``scene.end_time``
    with ``Δt = courant Δx / c0`` (rounded to a whole number of steps)."""
    if scene.dim != 1:
        raise ValueError(f"fdtd: got a {scene.dim}D scene; the grid baseline is 1D")
    if order not in _LIMIT:
        raise ValueError(f"fdtd order: got {order!r}; valid orders are 2 and 4")
    if not 0 < courant <= _LIMIT[order]:
        raise ValueError(f"fdtd courant: got {courant!r}; order {order} is stable for 0 < C <= {_LIMIT[order]:.4g}")
    if scene.walls:
        raise ValueError("fdtd: walls are not part of the grid baseline; use open faces")
    dtype = dtype or (jnp.float64 if scene.dtype == "float64" else jnp.float32)
    dx, c0, rho0 = scene.dx, scene.c0, scene.rho0
    periodic = scene.periodic_axes[0]
    x = make_lattice(scene).x0[:, 0]
    xh = x + 0.5 * dx
    n_steps = max(1, int(math.ceil(scene.end_time * c0 / (courant * dx) - 1e-9)))
    dt = scene.end_time / n_steps
    fwd, bwd = _difference(order, dx, periodic)

    # sources: nodes and half nodes inside each strip, with their distance s from the inner edge
    strips = []
    for src in scene.sources:
        for pos, kind in ((x, "p"), (xh, "u")):
            sel = np.nonzero((pos >= src.lo - 1e-9 * dx) & (pos <= src.hi + 1e-9 * dx))[0]
            strips.append((src, kind, jnp.asarray(sel), jnp.asarray(source_distance(src, pos[sel]), dtype)))

    def drive(f, kind, t):
        for src, k, sel, s in strips:
            if k == kind:
                v = plane_wave(src, s, t, c0)
                f = f.at[sel].set((v if kind == "p" else src.direction * v / (rho0 * c0)).astype(f.dtype))
        return f

    p0, u0 = initial_fields(scene, x[:, None])
    p = drive(jnp.asarray(p0, dtype), "p", 0.0)
    # u at t = dt/2: the half-node velocity of the initial field, advanced half a step
    _, uh0 = initial_fields(scene, xh[:, None])
    u = jnp.asarray(uh0[:, 0], dtype) - (0.5 * dt / rho0) * fwd(p)
    u = drive(u, "u", 0.5 * dt)

    def step(carry, n):
        p, u = carry
        t = n.astype(dtype) * dt
        p = drive(p - (dt * rho0 * c0**2) * bwd(u), "p", t + dt)
        u = drive(u - (dt / rho0) * fwd(p), "u", t + 1.5 * dt)
        return (p, u), None

    (p, u), _ = jax.lax.scan(step, (p, u), jnp.arange(n_steps))
    return FDTDResult(x, p, float(n_steps * dt), n_steps, dt)
