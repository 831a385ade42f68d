"""Equations of state of the gas (docs/physics.md §12), each a frozen dataclass
declared by a scene.

``pressure(rho, e)`` gives p (Pa) from the absolute density ρ (kg/m³) and the
specific thermal energy e (J/kg; read only by the ideal gas), ``sound_speed(rho,
p)`` the local sound speed c (m/s).  Arrays of any shape, elementwise.
``energy`` says whether the scene evolves e (the thermal-energy equation is
compiled only then).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from types import MappingProxyType
from typing import ClassVar

import jax.numpy as jnp

__all__ = ["Linear", "Isentropic", "IdealGas", "EOS_KINDS", "make_eos", "adiabatic_sound_speed"]


def _check_positive(eos, fields, lower=0.0):
    """Each of ``fields`` a finite number above ``lower`` (``ValueError`` naming it)."""
    for f in fields:
        v = getattr(eos, f)
        if isinstance(v, bool) or not (isinstance(v, (int, float)) and math.isfinite(v) and v > lower):
            raise ValueError(f"eos.{f}: must be a finite number > {lower:g}; got {v!r}")


def adiabatic_sound_speed(gamma, rho, p):
    """``c = sqrt(γ p/ρ)`` (m/s), elementwise; a negative pressure gives 0."""
    return jnp.sqrt(gamma * jnp.maximum(p, 0.0) / rho)


@dataclass(frozen=True)
class Linear:
    """``p = c0² (ρ − ρ0)``, ``c = c0``: the acoustic scenes' gas, at absolute density."""

    c0: float = 1.0
    rho0: float = 1.0
    kind: ClassVar[str] = "linear"
    energy: ClassVar[bool] = False

    def check(self):
        _check_positive(self, ("c0", "rho0"))

    def pressure(self, rho, e=None):
        return self.c0**2 * (rho - self.rho0)

    def sound_speed(self, rho, p):
        return jnp.full_like(rho, self.c0)


@dataclass(frozen=True)
class Isentropic:
    """``p = P0 (ρ/ρ0)^γ``, ``c = sqrt(γ p/ρ)``; no energy equation."""

    gamma: float = 1.4
    p0: float = 1.0
    rho0: float = 1.0
    kind: ClassVar[str] = "isentropic"
    energy: ClassVar[bool] = False

    def check(self):
        _check_positive(self, ("gamma",), 1.0)
        _check_positive(self, ("p0", "rho0"))

    def pressure(self, rho, e=None):
        return self.p0 * (rho / self.rho0) ** self.gamma

    def sound_speed(self, rho, p):
        return adiabatic_sound_speed(self.gamma, rho, p)


@dataclass(frozen=True)
class IdealGas:
    """``p = (γ − 1) ρ e``, ``c = sqrt(γ p/ρ)``; e evolves by the thermal-energy equation."""

    gamma: float = 1.4
    kind: ClassVar[str] = "ideal_gas"
    energy: ClassVar[bool] = True

    def check(self):
        _check_positive(self, ("gamma",), 1.0)

    def pressure(self, rho, e):
        return (self.gamma - 1.0) * rho * e

    def sound_speed(self, rho, p):
        return adiabatic_sound_speed(self.gamma, rho, p)


EOS_KINDS = MappingProxyType({"linear": Linear, "isentropic": Isentropic, "ideal_gas": IdealGas})


def make_eos(kind: str, **values):
    """An equation of state by name (``ValueError`` naming the valid kinds and fields)."""
    if kind not in EOS_KINDS:
        raise ValueError(f"eos: got {kind!r}; valid kinds are {sorted(EOS_KINDS)}")
    cls = EOS_KINDS[kind]
    fields = set(cls.__dataclass_fields__)
    bad = sorted(set(values) - fields)
    if bad:
        raise ValueError(f"eos: {kind} takes {sorted(fields)}; got {bad}")
    eos = cls(**values)
    eos.check()
    return eos
