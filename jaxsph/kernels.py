"""SPH smoothing kernels W(r, h) in 1, 2 and 3 dimensions (docs/physics.md §2).

Each kernel is written as ``W(r) = alpha_d(h) * w(q)`` with ``q = |r|/h``.  The
gradient with respect to the first particle's position is

    grad_i W(r_ij) = (dW/dr) * r_ij / |r_ij| = F(|r_ij|) * r_ij,
    F(r) = alpha_d(h) * w'(q) / (h * r),

and the solver works with the scalar ``F`` so that no division by ``|r|`` is
needed in the loop (``F`` is finite for ``r > 0``; pairs never have ``r = 0``).

Units: ``r`` and ``h`` in metres, ``W`` in m^-d, ``F`` in m^-(d+2).

The Gaussian is truncated at ``q = 3`` and *not* renormalised: it misses
2.2e-5 (1D), 1.2e-4 (2D) and 4.4e-4 (3D) of its mass (``Kernel.mass_deficit``).
"""
from __future__ import annotations

from types import MappingProxyType

import math
from dataclasses import dataclass
from typing import Callable

import jax.numpy as jnp

__all__ = ["Kernel", "KERNELS", "get_kernel", "cubic", "quintic", "gaussian"]


def _cubic_w(q):
    q = jnp.abs(q)
    inner = 2.0 / 3.0 - q**2 + 0.5 * q**3
    outer = (2.0 - q) ** 3 / 6.0
    return jnp.where(q < 1.0, inner, jnp.where(q < 2.0, outer, 0.0))


def _cubic_dw(q):
    q = jnp.abs(q)
    inner = -2.0 * q + 1.5 * q**2
    outer = -0.5 * (2.0 - q) ** 2
    return jnp.where(q < 1.0, inner, jnp.where(q < 2.0, outer, 0.0))


def _quintic_w(q):
    q = jnp.abs(q)
    a = jnp.clip(3.0 - q, 0.0) ** 5
    b = jnp.clip(2.0 - q, 0.0) ** 5
    c = jnp.clip(1.0 - q, 0.0) ** 5
    return a - 6.0 * b + 15.0 * c


def _quintic_dw(q):
    q = jnp.abs(q)
    a = jnp.clip(3.0 - q, 0.0) ** 4
    b = jnp.clip(2.0 - q, 0.0) ** 4
    c = jnp.clip(1.0 - q, 0.0) ** 4
    return -5.0 * a + 30.0 * b - 75.0 * c


def _gauss_w(q):
    return jnp.where(jnp.abs(q) < 3.0, jnp.exp(-(q**2)), 0.0)


def _gauss_dw(q):
    return jnp.where(jnp.abs(q) < 3.0, -2.0 * q * jnp.exp(-(q**2)), 0.0)


@dataclass(frozen=True)
class Kernel:
    """A radial SPH kernel.

    Attributes:
      name: ``"cubic"``, ``"quintic"`` or ``"gaussian"``.
      support: radius of the support in units of h (``W = 0`` for ``q >= support``).
      norms: ``(c1, c2, c3)`` with ``alpha_d = c_d / h**d``.
      w, dw: the dimensionless shape ``w(q)`` and its derivative ``w'(q)``.
      mass_deficit: fraction of the mass missing because of truncation, per d.
      knots: the q where the shape changes piece (the last is the support's edge),
        for piecewise-polynomial kernels; empty otherwise.
      piece_degree: the degree of ``w'(q)`` on each piece (None: not a polynomial).
    """

    name: str
    support: float
    norms: tuple[float, float, float]
    w: Callable = None
    dw: Callable = None
    mass_deficit: tuple[float, float, float] = (0.0, 0.0, 0.0)
    knots: tuple = ()
    piece_degree: int | None = None

    def alpha(self, h, dim: int):
        """Normalisation ``alpha_d = c_d / h^d`` (m^-d)."""
        return self.norms[dim - 1] / h**dim

    def W(self, r, h, dim: int):
        """Kernel value ``W(|r|, h)`` for distances ``r`` (any shape, m) -> m^-d."""
        return self.alpha(h, dim) * self.w(r / h)

    def dWdr(self, r, h, dim: int):
        """Radial derivative ``dW/dr`` at distance ``r`` (m^-(d+1))."""
        return self.alpha(h, dim) * self.dw(r / h) / h

    def F(self, r, h, dim: int):
        """``F(r) = (dW/dr)/r`` so that ``grad_i W_ij = F(|r_ij|) r_ij`` (m^-(d+2))."""
        return self.dWdr(r, h, dim) / r

    def grad_W(self, rvec, h, dim: int):
        """Gradient of ``W`` with respect to ``x_i`` for ``rvec = x_i - x_j``, shape (..., d)."""
        r = jnp.sqrt(jnp.sum(rvec**2, axis=-1, keepdims=True))
        return self.F(r, h, dim) * rvec

    def radius(self, h):
        """Support radius in metres."""
        return self.support * h


cubic = Kernel(
    "cubic", 2.0, (1.0, 15.0 / (7.0 * math.pi), 3.0 / (2.0 * math.pi)), _cubic_w, _cubic_dw,
    knots=(1.0, 2.0), piece_degree=2,
)
quintic = Kernel(
    "quintic",
    3.0,
    (1.0 / 120.0, 7.0 / (478.0 * math.pi), 1.0 / (120.0 * math.pi)),
    _quintic_w,
    _quintic_dw,
    knots=(1.0, 2.0, 3.0),
    piece_degree=4,
)
gaussian = Kernel(
    "gaussian",
    3.0,
    (1.0 / math.sqrt(math.pi), 1.0 / math.pi, 1.0 / math.pi**1.5),
    _gauss_w,
    _gauss_dw,
    (math.erfc(3.0), math.exp(-9.0), math.erfc(3.0) + 6.0 / math.sqrt(math.pi) * math.exp(-9.0)),
)

KERNELS = MappingProxyType({k.name: k for k in (cubic, quintic, gaussian)})


def get_kernel(name: str) -> Kernel:
    """Look a kernel up by name; ``ValueError`` lists the valid names."""
    try:
        return KERNELS[name]
    except KeyError:
        raise ValueError(
            f"kernel: unknown kernel {name!r}; valid kernels are {sorted(KERNELS)}"
        ) from None
