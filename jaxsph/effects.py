"""Effects: what a scene may switch on, passed to the solver explicitly.

The solver is built from a scene and a tuple of effect objects
(:func:`jaxsph.default_effects` derives the usual one from the scene's
fields: viscosity, source strips, sensors).  Nothing is registered anywhere:
an effect not in the tuple leaves no operation in the compiled program, and
the compile cache keys on the tuple, so a different effect is a different
program.

An effect is a frozen dataclass (hashable by value) with a ``name`` and any
of four hooks, called while the step is built (never inside it):

- ``pair_momentum(scene, dtype, tuning) -> term(vr, r2, drho_i, drho_j, params)``:
  a pair term Π_ij added to ``p_i/ρ_i² + p_j/ρ_j²`` in the momentum sum,
  with ``vr = u_ij · r_ij`` (m²/s), ``r2 = |r_ij|²`` (m²), the pair's δρ
  (kg/m³) and the traced :class:`~jaxsph.Params`.  Shapes: one value per pair.
- ``local_rates(scene, n, dtype) -> f(drho, u, params) -> (ddrho, du)``: a
  per-particle term added to the rates (dδρ/dt in kg/m³/s, du/dt in m/s²);
  ``f`` is called with ``u = None`` for the continuity part and ``drho =
  None`` for the momentum part, and returns 0 for the part it was not given
  what it needs.  Fields are (n,) and (n, d) (spares must get 0).
- ``drive(scene, lattice, tuning) -> f(drho, u, t, params) -> (drho, u)``:
  applied after every update at the time ``t`` (s) each quantity lives at,
  with the traced :class:`~jaxsph.Params`; either field may be None (leave it alone).  Fields are (n,) and (n, d) with
  ``n >= N`` (spare entries past the particles must stay as they are).
- ``recorder(scene, lattice) -> Recorder``: values recorded every ``stride``
  steps; returned stacked in ``Result.records[name]``.

Each hook's operations run inside ``jax.named_scope(name)``, which names them
in the jaxpr and the HLO (the tests prove an effect that is off is absent).
Two things a scene switches on are not effects, by design: moving particles
change the integrator's state and every pair's geometry (the ``moving``
field picks another state and another ``geometry``), and snapshots are a
saving schedule of the loop (:mod:`jaxsph.solver.schedule`); both are still
compiled only when declared.  docs/extending.md adds an effect end to end.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, ClassVar, NamedTuple

__all__ = ["Effect", "Recorder"]


class Recorder(NamedTuple):
    """What a recording effect contributes.

    stride: record at the whole steps ``n = 0, stride, 2 stride, ...``.
    record: ``f(p, drho, x) -> pytree`` of the values kept at one step
      (p (Pa), drho (kg/m³): (N,); x (m): (N, d)).
    meta: static numpy data returned beside the records (e.g. sensor positions).
    """

    stride: int
    record: Callable
    meta: dict


@dataclass(frozen=True)
class Effect:
    """Base class of effects: a frozen dataclass; override the hooks it needs."""

    name: ClassVar[str] = "effect"
    pair_momentum: ClassVar[Callable | None] = None
    local_rates: ClassVar[Callable | None] = None
    #: True for an effect that corrects the kernel gradients (CSPM): the
    #: rates then multiply every gradient a particle sees by its matrix.
    gradient_correction: ClassVar[bool] = False
    drive: ClassVar[Callable | None] = None
    recorder: ClassVar[Callable | None] = None
