"""Monaghan artificial viscosity (PHYSICS.md §1), an effect.

    Pi_ij = (-alpha c0 mu_ij + beta mu_ij^2) / rho_bar_ij   where u_ij . r_ij < 0, else 0
    mu_ij = h u_ij . r_ij / (|r_ij|^2 + phi^2),  phi = 0.1 h,  rho_bar_ij = (rho_i + rho_j)/2

On when ``scene.viscosity == "monaghan"`` (alpha = beta = 0 with Monaghan on
is a different program from viscosity off, with the same numbers).
"""
from __future__ import annotations

import jax
import jax.numpy as jnp

from .effects import Effect, register

__all__ = ["MonaghanViscosity", "newton_passes"]


def newton_passes(scene, eps: float):
    """Newton passes that give 1/rho_bar to round-off ``eps`` for every state
    below the runaway threshold, or None (divide) where that threshold is 0.5
    relative density or more.  Each pass squares the relative error
    ``e = (rho_bar - rho0)/rho0``."""
    e_max = scene.runaway_drho / scene.rho0
    if e_max >= 0.5:
        return None
    n = 0
    while e_max ** (2**n) > eps:
        n += 1
    return n


class MonaghanViscosity(Effect):
    name = "viscosity"

    def enabled(self, scene):
        return scene.viscosity == "monaghan"

    def pair_momentum(self, scene, dtype):
        h, c0, rho0 = scene.h, scene.c0, scene.rho0
        phi2 = (0.1 * h) ** 2
        n_newton = newton_passes(scene, float(jnp.finfo(dtype).eps) / 4)

        @jax.custom_jvp
        def inv(rho_bar):
            # 1/rho_bar without a per-pair division (it cost 0.6 s of 1.3 s on
            # the propagation preset): Newton's y <- y (2 - rho_bar y) from 1/rho0
            y = 1.0 / rho0
            for _ in range(n_newton):
                y = y * (2.0 - rho_bar * y)
            return y

        @inv.defjvp
        def _inv_jvp(primals, tangents):
            # d(1/x) = -dx / x^2 from the converged y, not the derivative of
            # every Newton pass (a tangent three times as long)
            y = inv(primals[0])
            return y, -(y * y) * tangents[0]

        def inv_rho_bar(drho_i, drho_j):
            rho_bar = rho0 + 0.5 * (drho_i + drho_j)
            return 1.0 / rho_bar if n_newton is None else inv(rho_bar)

        def term(vr, r2, drho_i, drho_j, params):
            # non-zero only where u_ij . r_ij < 0, i.e. mu < 0.  A select, not
            # min(mu, 0): the derivative of min splits ties (mu = 0, every pair
            # at rest) as 1/2 through a division, a separate loop per offset
            # under jvp.  h / (|r|^2 + phi^2) first: a constant for fixed pairs.
            x = vr * (h / (r2 + phi2))
            mu = jnp.where(x < 0.0, x, 0.0)
            return (-params.alpha * c0 * mu + params.beta * mu * mu) * inv_rho_bar(drho_i, drho_j)

        return term


register(MonaghanViscosity())
