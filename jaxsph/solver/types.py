"""The solver's value types: what is traced (:class:`Params`), what a run
returns (:class:`Fields`, :class:`Result`), and its one exception.

Everything static about a run is the :class:`~jaxsph.scene.Scene` (a frozen
dataclass); everything here is a NamedTuple of arrays, so it passes through
``jit``, ``vmap``, ``jvp`` and ``grad`` as it is.
"""
from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..scene import Scene

__all__ = ["Params", "Fields", "Result", "SimulationError", "NO_BAD_STEP", "dtype_of", "default_params"]

#: ``Result.first_bad_step`` of a run that never went bad (the int32 maximum).
NO_BAD_STEP = int(np.iinfo(np.int32).max)


class Params(NamedTuple):
    """Traced inputs: changing them never recompiles.

    alpha, beta: Monaghan α_Π, β_Π (dimensionless; read only by a viscosity effect).
    dt: time step Δt (s) for the scene's static number of steps (normally ``T / n_steps``).
    n_active: masked runs only (``make_run(masked=True)``): the run's step
      count (int32, traced), so runs of any Courant number share a program;
      batched with a longer lane it updates only while ``n < n_active`` and
      ends at ``n_active * dt`` with the numbers it would have alone.
    absorber: the absorbing layer's profile coefficients ``(a_1, .., a_4)``
      (dimensionless, :class:`~jaxsph.scene.Absorber`), or None (the scene's).
    omega_scale: every source's angular frequency as a multiple of the
      scene's (dimensionless, ω = omega_scale · ω_scene, k = ω/c0), read by
      the source strips and the theory; None: the scene's frequencies,
      tabulated at build time.  Traced, it makes the runs of a band of
      frequencies lanes of one program.  ``metrics.evaluate`` reads the
      scene's own frequencies: evaluate a scaled run against the scaled scene.
    """

    alpha: jax.Array
    beta: jax.Array
    dt: jax.Array
    n_active: jax.Array | None = None
    absorber: jax.Array | None = None
    omega_scale: jax.Array | None = None


class Fields(NamedTuple):
    """Fields at a whole-step time.  Shapes: p, drho (..., N); u, x (..., N, d).

    p: acoustic pressure δp = c0² δρ (Pa).  drho: density perturbation δρ (kg/m³).
    u: velocity (m/s).  x: particle positions (m).
    """

    p: jax.Array
    drho: jax.Array
    u: jax.Array
    x: jax.Array


class Result(NamedTuple):
    """What a run returns.

    t: end time (s).  final: :class:`Fields` at the end.
    snapshots: :class:`Fields` with a leading axis of the scene's snapshots
      (or None); snapshot_times: their whole-step times (S,) (s).
    peak_drho: largest |δρ| seen at any whole step (kg/m³).
    first_bad_step: first step at which δρ was non-finite or above the
      scene's runaway threshold; :data:`NO_BAD_STEP` if none.
    max_displacement: largest particle displacement seen (m); 0 for fixed particles.
    records: what recording effects kept, by effect name (``records["sensors"]``:
      pressure (Pa), shape (n_records, n_sensors)); record_times: (n_records,) (s).
    """

    t: jax.Array
    final: Fields
    snapshots: Fields | None
    snapshot_times: jax.Array | None
    peak_drho: jax.Array
    first_bad_step: jax.Array
    max_displacement: jax.Array
    records: dict | None = None
    record_times: jax.Array | None = None


class SimulationError(RuntimeError):
    """A run went unstable or left the validity of its pairs."""


def dtype_of(scene: Scene):
    """The scene's JAX dtype; float64 needs JAX's x64 mode (a clear error if it is off)."""
    if scene.dtype == "float64" and not jax.config.jax_enable_x64:
        raise RuntimeError(
            "dtype: the scene asks for float64 but JAX's x64 mode is off; enable it with "
            "jax.config.update('jax_enable_x64', True) before using JAX (or set JAX_ENABLE_X64=1), "
            "or use dtype='float32'"
        )
    return jnp.float64 if scene.dtype == "float64" else jnp.float32


def default_params(scene: Scene) -> Params:
    """The scene's α_Π, β_Π, Δt (and absorber profile) as traced parameters of its dtype."""
    dt = dtype_of(scene)
    ab = None if scene.absorber is None else jnp.asarray(scene.absorber.coefficients, dt)
    return Params(jnp.asarray(scene.alpha, dt), jnp.asarray(scene.beta, dt), jnp.asarray(scene.dt, dt), None, ab)
