"""The absorbing layer (docs/physics.md §9), an effect.

Inside a layer of thickness ``D`` next to each face declared ``"absorbing"``
the linearised equations gain a damping of both fields,

    dδρ/dt = (SPH) − σ(x) δρ,    du/dt = (SPH) − σ(x) u,
    σ = (c0 / D) Σ_q a_q ξ^q,   ξ = depth into the layer / D ∈ [0, 1],

which in 1D damps each travelling wave ``p ± ρ0 c0 u`` on its own: the
continuous layer reflects nothing, whatever its profile; what comes back is
the discretisation's reflection where σ varies and the remainder of the
wave that crossed the layer twice, ``exp(−2 Σ_q a_q / (q + 1))`` in
amplitude, after the rigid wall behind it.  The coefficients ``a_q`` are
traced (``Params.absorber``; the scene's :class:`~jaxsph.scene.Absorber`
gives their default), so the profile can be optimised by gradient.
"""
from __future__ import annotations

from dataclasses import dataclass

import jax.numpy as jnp
import numpy as np

from .effects import Effect
from .pairs import make_lattice
from .scene import Scene

__all__ = ["AbsorbingLayer", "layer_depth", "damping_rate"]


def layer_depth(scene: Scene, x0) -> np.ndarray:
    """``ξ`` (N,): each site's depth into the absorbing layers as a fraction
    of their thickness (0 outside and at a layer's inner edge, 1 at the
    face); where layers cross (corners) the deepest counts."""
    x0 = np.asarray(x0, np.float64)
    D = scene.absorber.thickness
    xi = np.zeros(len(x0))
    for a, (pair, (lo, hi)) in enumerate(zip(scene.faces, scene.domain)):
        if pair[0] == "absorbing":
            xi = np.maximum(xi, np.clip((lo + D - x0[:, a]) / D, 0.0, 1.0))
        if pair[1] == "absorbing":
            xi = np.maximum(xi, np.clip((x0[:, a] - (hi - D)) / D, 0.0, 1.0))
    return xi


def damping_rate(scene: Scene, xi, coefficients):
    """``σ = (c0 / D) Σ_{q=1..4} a_q ξ^q`` (1/s) at depths ``xi`` (any shape),
    ``coefficients``: ``(a_1, .., a_4)`` (dimensionless, traced)."""
    a = jnp.asarray(coefficients)
    xi = jnp.asarray(xi)
    powers = jnp.stack([xi**q for q in (1, 2, 3, 4)], axis=-1)
    return (scene.c0 / scene.absorber.thickness) * (powers @ a.astype(powers.dtype))


@dataclass(frozen=True)
class AbsorbingLayer(Effect):
    """The damping ``−σ δρ``, ``−σ u`` of the scene's absorbing layers."""

    name = "absorber"

    def local_rates(self, scene, n, dtype):
        xi = layer_depth(scene, make_lattice(scene).x0)
        xi = np.concatenate([xi, np.zeros(n - len(xi))])  # spares: no damping
        default = jnp.asarray(scene.absorber.coefficients, dtype)
        xi_c = jnp.asarray(xi, dtype)

        def f(drho, u, params):
            a = default if params is None or params.absorber is None else params.absorber
            sigma = damping_rate(scene, xi_c, a).astype(dtype)
            d_drho = 0.0 if drho is None else -sigma * drho
            d_u = 0.0 if u is None else -sigma[:, None] * u
            return d_drho, d_u

        return f
