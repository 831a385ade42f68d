"""Monaghan artificial viscosity (docs/physics.md §1), an effect.

    Π_ij = (−α_Π c0 μ_ij + β_Π μ_ij²) / ρ̄_ij   where u_ij · r_ij < 0, else 0
    μ_ij = h u_ij · r_ij / (|r_ij|² + φ²),  φ = 0.1 h,  ρ̄_ij = (ρ_i + ρ_j)/2

α_Π and β_Π are the traced ``params.alpha`` and ``params.beta``.  With the
effect passed and α_Π = β_Π = 0 the program differs from viscosity off, with
the same numbers.
"""
from __future__ import annotations

from dataclasses import dataclass

import jax.numpy as jnp

from .effects import Effect

__all__ = ["MonaghanViscosity"]


@dataclass(frozen=True)
class MonaghanViscosity(Effect):
    """Monaghan's Π_ij; ``phi_factor``: φ / h (0.1 in the standard form)."""

    name = "viscosity"
    phi_factor: float = 0.1

    def pair_momentum(self, scene, dtype, tuning):
        h, c0, rho0 = scene.h, scene.c0, scene.rho0
        phi2 = (self.phi_factor * h) ** 2
        # 1/ρ̄ for every state below the scene's runaway threshold
        inv = tuning.reciprocal(rho0, scene.runaway_drho / rho0, dtype)

        def term(vr, r2, drho_i, drho_j, params):
            # μ only where u_ij · r_ij < 0.  A select, not min(μ, 0): the
            # derivative of min splits ties (every pair at rest) through a division.
            x = vr * (h / (r2 + phi2))
            mu = jnp.where(x < 0.0, x, 0.0)
            rho_bar = rho0 + 0.5 * (drho_i + drho_j)
            return (-params.alpha * c0 * mu + params.beta * mu * mu) * inv(rho_bar)

        return term
