"""Effects: what a scene may switch on, each decided in Python at trace time.

An effect is an object with a ``name``, an ``enabled(scene)`` test, and any of
three hooks the solver calls while it builds the step (never inside it):

- ``pair_momentum(scene)`` -> ``f(vr, r2, drho_i, drho_j, params)``: an extra
  term added to ``p_i/rho_i^2 + p_j/rho_j^2`` in the momentum equation's pair
  sum (``vr = u_ij . r_ij``, ``r2 = |r_ij|^2``).  Monaghan viscosity is one.
- ``drive(scene, model)`` -> ``f(drho, u, t) -> (drho, u)``: called after every
  update with the time each quantity lives at (either field may be None).
  Source strips are one.
- ``recorder(scene, model)`` -> :class:`Recorder`: values recorded every
  ``stride`` steps from the whole-step state, returned stacked in the result
  (memory: records x values, never particles x steps).  Sensors are one.

An effect that is not enabled is never asked for its hooks, so it leaves no
operation in the compiled program.  Each hook runs inside
``jax.named_scope(effect.name)``, which names its operations in the jaxpr and
the HLO (the tests use that to prove an effect that is off is absent).

Adding an effect is one module that defines it and calls :func:`register`
(see README, "Extending jaxsph").
"""
from __future__ import annotations

from typing import Callable, NamedTuple

__all__ = ["Effect", "Recorder", "register", "registered", "active_effects"]


class Recorder(NamedTuple):
    """What a recording effect contributes.

    stride: record at the whole steps ``n = 0, stride, 2 stride, ...`` (<= n_steps).
    record: ``f(p, drho, u, x) -> pytree`` of the values to keep at one step
      (p, drho (N,); u, x (N, d)).
    meta: static numpy data returned beside the records (e.g. sensor positions).
    """

    stride: int
    record: Callable
    meta: dict


class Effect:
    """Base class; override ``enabled`` and the hooks the effect needs."""

    name: str = "effect"

    def enabled(self, scene) -> bool:  # pragma: no cover - overridden
        return False

    pair_momentum = None
    drive = None
    recorder = None


_REGISTRY: dict[str, Effect] = {}


def register(effect: Effect) -> Effect:
    """Add ``effect`` to the registry (a later one of the same name replaces it)."""
    _REGISTRY[effect.name] = effect
    return effect


def registered() -> dict:
    return dict(_REGISTRY)


def active_effects(scene) -> list[Effect]:
    """The registered effects that ``scene`` switches on, in registration order."""
    _load_builtin()
    return [e for e in _REGISTRY.values() if e.enabled(scene)]


def _load_builtin():
    # the built-in effects register themselves on import
    from . import sensors, sources, viscosity  # noqa: F401
