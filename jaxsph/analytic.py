"""The theoretical acoustic pressure of the scenes (docs/physics.md §4).

Knows nothing of SPH: plane waves from source strips, and the d'Alembert
solution of an initial pulse on a periodic domain.  Works on numpy or JAX
arrays (``jnp`` functions throughout, so ε_pre is differentiable through the
particle positions).
"""
from __future__ import annotations

import jax.numpy as jnp

from .scene import Pulse, Scene, Source

__all__ = ["plane_wave", "source_distance", "pulse_profile", "theory_pressure", "initial_fields"]


def source_distance(src: Source, x):
    """Distance ``s`` from the strip's inner edge into the field (m); negative inside the strip."""
    return src.direction * (x - src.edge)


def plane_wave(src: Source, s, t, c0):
    """``p = P_A sin(omega t - k s)``, ``k = omega/c0`` (Pa), without the front."""
    return src.amplitude * jnp.sin(src.omega * t - (src.omega / c0) * s)


def pulse_profile(pulse: Pulse, xi):
    """``p0 = P_A (1 - xi^2)^6`` for ``|xi| < 1`` (xi in half-widths), else 0 (Pa)."""
    z = jnp.clip(1.0 - xi**2, 0.0, None)
    return pulse.amplitude * z**6


def _wrapped(x, center, length):
    """Signed distance from ``center`` on a ring of ``length`` (m), in [-L/2, L/2)."""
    return jnp.mod(x - center + 0.5 * length, length) - 0.5 * length


def theory_pressure(scene: Scene, x, t):
    """Theoretical pressure (Pa) at positions ``x`` (m, shape (N,) along axis 0) and time ``t`` (s).

    Sources: the sum of each strip's travelling wave where ``s <= c0 t`` and 0
    ahead of its front.  Pulse: ``(p0(x - c0 t) + p0(x + c0 t)) / 2`` for
    ``direction = 0``, ``p0(x ∓ c0 t)`` for ``direction = ±1``, wrapped.
    """
    p = jnp.zeros_like(x * 1.0)
    for src in scene.sources:
        s = source_distance(src, x)
        p = p + jnp.where(s <= scene.c0 * t, plane_wave(src, s, t, scene.c0), 0.0)
    if scene.pulse is not None:
        pl = scene.pulse
        lo, hi = scene.domain[0]
        L = hi - lo
        ct = scene.c0 * t
        right = pulse_profile(pl, _wrapped(x - ct, pl.center, L) / pl.half_width)
        left = pulse_profile(pl, _wrapped(x + ct, pl.center, L) / pl.half_width)
        if pl.direction == 0:
            p = p + 0.5 * (right + left)
        elif pl.direction > 0:
            p = p + right
        else:
            p = p + left
    return p


def initial_fields(scene: Scene, x):
    """Initial ``(p, u_x)`` of the pulse (Pa, m/s) at positions ``x`` (axis 0); zeros without a pulse."""
    p = jnp.zeros_like(x * 1.0)
    u = jnp.zeros_like(x * 1.0)
    if scene.pulse is not None:
        pl = scene.pulse
        lo, hi = scene.domain[0]
        p = pulse_profile(pl, _wrapped(x, pl.center, hi - lo) / pl.half_width)
        u = pl.direction * p / (scene.rho0 * scene.c0)
    return p, u
