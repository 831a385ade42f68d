"""The SPH rates of linearised acoustics (docs/physics.md §1), written once
for both pair backends.

With ``m = ρ0 Δx^d``, ``r_ij = x_i − x_j``, ``u_ij = u_i − u_j``, ``g_ij = ∇_i W_ij``
and the acoustic pressure ``p = c0² δρ``:

    continuity   dδρ_i/dt = Σ_j m u_ij · g_ij
    momentum     du_i/dt  = −Σ_j m (p_i/ρ_i² + p_j/ρ_j² + Π_ij) g_ij,   ρ = ρ0 + δρ

``Π_ij`` is the sum of the pair terms of the effects passed in (Monaghan's
artificial viscosity is one; none: standard SPH).  Each unordered pair is
visited once: ``g_ji = −g_ij`` and ``u_ji = −u_ij``, so its continuity term goes
to both particles with the same sign and its momentum term with opposite signs.
"""
from __future__ import annotations

from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..pairs import Pairs
from ..scene import Scene
from .backends import Grid, Stencil, make_backend
from .tuning import Tuning, store
from .types import dtype_of

__all__ = ["Rates", "make_rates"]


class Rates(NamedTuple):
    """The traced pair sums of a scene (see :func:`make_rates`).

    geometry(xi) -> per pair group (r_ij, g_ij, w_ij): separations (m), kernel
      gradients (1/m^(d+1)) and the pair weight (1 for a pair, 0 for a frame
      entry that is not one; None where the gradient is already masked); for
      fixed particles r and g are computed once, constants.
    continuity(geom, u) -> dδρ/dt, (n,) (kg/m³/s).
    acceleration(geom, drho, u, params, keep=None) -> du/dt, (n, d) (m/s²).
    rates(geom, drho, u, params, keep=None) -> both.
    n: entries per stored field (N and spares that stay 0).
    ``keep``: the always-true traced predicate of the storing conditional, or
    None (:mod:`jaxsph.solver.tuning`).
    """

    geometry: Callable
    continuity: Callable
    acceleration: Callable
    rates: Callable
    n: int


def make_rates(scene: Scene, pairs: Pairs, effects=(), tuning: Tuning = Tuning()) -> Rates:
    """Pair sums of the SPH equations for ``scene`` over ``pairs``, with the
    momentum pair terms of ``effects`` added to the pressure term."""
    dtype = dtype_of(scene)
    kern = scene.kernel_obj
    dim, h, m, c0, rho0 = scene.dim, scene.h, scene.mass, scene.c0, scene.rho0
    B = make_backend(scene, pairs, tuning.pad_multiple)
    stencil = isinstance(B, Stencil)
    lattice = stencil or isinstance(B, Grid)

    valid = B.valid or [None] * len(B.groups)  # pairs past a free end: gradient masked to 0

    if scene.moving:
        if stencil:
            valid = [None if v is None else jnp.asarray(v, dtype) for v in valid]

        @jax.named_scope("kernel_evaluation")
        def geometry(xi):
            xi = B.pad(B.components(xi))
            out = []
            for g in B.groups:
                xi_i, xi_j = B.pick(g, xi)
                r = jnp.asarray(B.r0[g], dtype) + (xi_i - xi_j)
                if stencil:
                    out.append((r, B.masked(B.grad(kern, r, h, dim), valid[g], dtype), None))
                else:
                    out.append((r, B.grad(kern, r, h, dim), B.weight(valid[g], dtype)))
            return out
    else:
        fixed = []
        for g in B.groups:
            r = np.asarray(B.r0[g], np.float64)
            grad = np.asarray(B.grad(kern, r, h, dim))
            if stencil:  # a 1D frame's mask is folded in once
                grad = np.asarray(B.masked(grad, valid[g], np.float64))
            if tuning.literal_separations and lattice:
                r_c = float(r[0]) if stencil else tuple(float(c) for c in r.ravel())
            else:
                r_c = jnp.asarray(r, dtype)
            fixed.append((r_c, jnp.asarray(grad, dtype)))

        def geometry(xi):
            if stencil:
                return [(r, g, None) for r, g in fixed]
            return [(r, g, B.weight(v, dtype)) for (r, g), v in zip(fixed, valid)]

    pair_terms_of_effects = [(e.name, e.pair_momentum(scene, dtype, tuning)) for e in effects
                             if getattr(e, "pair_momentum", None) is not None]
    # store each pair's momentum term once for both particles where it is dear
    store_pairs = lattice and (bool(pair_terms_of_effects) or scene.moving) and B.n <= tuning.store_pairs_max

    def continuity(geom, u):
        upad = B.pad(B.components(u))
        out = 0.0
        for grp, (r, g, w) in zip(B.groups, geom):
            u_i, u_j = B.pick(grp, upad)
            c = m * B.dot(u_i - u_j, g)
            if w is not None:
                c = c * w
            out = out + B.to_first(grp, c) + B.to_second(grp, c)
        return B.mask_out(out, dtype)

    def momentum_pair_terms(geom, upad, Ppad, dpad, params):
        """Per group: m (p_i/ρ_i² + p_j/ρ_j² + Π_ij) g_ij."""
        terms = []
        for grp, (r, g, w) in zip(B.groups, geom):
            u_i, u_j = B.pick(grp, upad)
            P_i, P_j = B.pick(grp, Ppad)
            coef = P_i + P_j
            for name, term in pair_terms_of_effects:
                with jax.named_scope(name):
                    d_i, d_j = B.pick(grp, dpad)
                    coef = coef + term(B.dot(u_i - u_j, r), B.r2(r), d_i, d_j, params)
            terms.append(B.times(m * coef if w is None else (m * coef) * w, g))
        return terms

    def acceleration(geom, drho, u, params, keep=None):
        upad = B.pad(B.components(u))
        Ppad = B.pad(c0**2 * drho / (rho0 + drho) ** 2)  # p / ρ²
        dpad = B.pad(drho) if pair_terms_of_effects else None
        args = (geom, upad, Ppad, dpad, params)
        if store_pairs and keep is not None:
            A = store(tuning, momentum_pair_terms, keep, args, fixed=not scene.moving)
        else:
            A = momentum_pair_terms(*args)
        out = 0.0
        for grp, a in zip(B.groups, A):
            out = out + B.to_second(grp, a) - B.to_first(grp, a)
        return B.vector(B.mask_out(out, dtype))

    def rates(geom, drho, u, params, keep=None):
        return continuity(geom, u), acceleration(geom, drho, u, params, keep)

    return Rates(geometry, continuity, acceleration, rates, B.n)
