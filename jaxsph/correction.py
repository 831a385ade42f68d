"""Corrected kernel gradients (CSPM), an effect (docs/physics.md §10).

With it every kernel gradient a particle sees is multiplied by its
correction matrix, ``∇_i W_ij -> L_i ∇_i W_ij``, ``L_i = M_i^{-1}``,
``M_i = −Σ_j V_j r_ij ⊗ ∇_i W_ij``: the pair sums then differentiate a
linear field exactly wherever the support is incomplete (an open end) or
irregular (jittered particles), and a lattice whose kernel has an inexact
first moment (the study's h/Δx = 3.25) loses its long-wave phase-speed error.
The sums are computed by :mod:`jaxsph.solver.rates` (once for fixed
particles, every evaluation for moving ones); off, no operation of it is in
the program.  The price: the pair terms are no longer antisymmetric, so
momentum is not conserved to round-off.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from .effects import Effect

__all__ = ["KernelCorrection"]


@dataclass(frozen=True)
class KernelCorrection(Effect):
    """CSPM kernel-gradient correction (Chen, Beraun & Carney 1999; the
    first-order correction of Bonet & Lok 1999)."""

    name = "kernel_correction"
    gradient_correction: ClassVar[bool] = True
