"""Errors of a gas run against its exact solution (docs/physics.md §12).

Both L1 forms of each field, named apart:
- ``l1_<f>``: the integral ``∫|f − f_exact| dx ≈ Σ_i V_i |f_i − f_exact(x_i)|``
  over the tube's particles, ``V_i = m_i/ρ_i`` (the SPH literature's
  ``∫|ρ − ρ_exact| dx``, in the field's units times m);
- ``mean_<f>``: the particle mean ``(1/n) Σ_i |f_i − f_exact(x_i)|``.
And the post-shock noise: ``tv_excess_u = TV(u) − TV(u_exact)``, the total
variation ``Σ_i |u_{i+1} − u_i|`` over the ordered tube particles in excess
of the exact solution's at the same positions (m/s): oscillations behind a
shock add to it, a smeared monotone profile does not.

Everything is ``jnp`` so that an objective built on these is differentiable
through the particles; the exact values are sampled in numpy at the
positions with ``jax.pure_callback``, and differentiated through the
positions by the exact solution's own x-derivative (a ``custom_jvp``: the
fan's slope counts, the jumps' delta functions do not).
"""
from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from .particles import particles
from .scene import GasScene, exact

__all__ = ["exact_at", "errors", "FIELDS", "total_variation"]

FIELDS = ("rho", "u", "p")


def exact_at(scene: GasScene, x, t: float | None = None):
    """The exact ``(ρ, u, p)`` at the positions ``x`` (traced or not) at ``t``
    (default: the end time); differentiable in ``x`` almost everywhere."""
    t = scene.t_end if t is None else t

    def sample(xs):
        shape = jax.ShapeDtypeStruct(xs.shape, xs.dtype)

        def f(v):
            return tuple(np.asarray(a, v.dtype) for a in exact(scene, np.asarray(v), t, derivative=True))

        return jax.pure_callback(f, (shape,) * 6, xs)

    @jax.custom_jvp
    def at(xs):
        return sample(xs)[:3]

    @at.defjvp
    def _jvp(primals, tangents):
        (xs,), (dx,) = primals, tangents
        r, u, p, dr, du, dp = sample(xs)
        return (r, u, p), (dr * dx, du * dx, dp * dx)

    return at(x)


def total_variation(f):
    """``Σ_i |f_{i+1} − f_i|`` over an ordered (n,) array."""
    return jnp.sum(jnp.abs(jnp.diff(f)))


def errors(scene: GasScene, res, t: float | None = None) -> dict:
    """The named errors of a run (:class:`~jaxsph.gas.solver.GasResult`) over
    its tube particles: ``l1_rho``, ``l1_u``, ``l1_p``, ``mean_rho``,
    ``mean_u``, ``mean_p``, ``tv_excess_u``, ``tv_u``, ``tv_exact_u``
    (scalars, jnp; differentiable through the run)."""
    pt = particles(scene)
    inside = np.flatnonzero(pt.inside)
    x = res.x[inside]
    vol = jnp.asarray(pt.m[inside], x.dtype) / res.rho[inside]
    ex = exact_at(scene, x, t)
    out = {}
    for f, e in zip(FIELDS, ex):
        d = jnp.abs(getattr(res, f)[inside] - e)
        out[f"l1_{f}"] = jnp.sum(vol * d)
        out[f"mean_{f}"] = jnp.mean(d)
    tv = total_variation(res.u[inside])
    tv_ex = total_variation(ex[1])
    out.update(tv_u=tv, tv_exact_u=tv_ex, tv_excess_u=tv - tv_ex)
    return out
