"""Calibration of a gas scene's viscosity against its exact solution: the
shock norms as an objective handed to :func:`jaxsph.optimise.minimise`.

The declared objective (docs/calibration.md, "Shocks"):

    J(θ) = L1(ρ) + w · max(TV_excess(u), 0),

``L1(ρ) = ∫|ρ − ρ_exact| dx`` over the tube and ``TV_excess(u)`` the total
variation of u in excess of the exact solution's (:mod:`jaxsph.gas.metrics`).
L1 alone barely sees β_Π (PySPH's Sod at α 0.5: the same L1(ρ) at β 0 and 2
within 4%, its excess total variation 0.78 against 0.17); the weight ``w``
(:data:`TV_WEIGHT`) prices the post-shock noise in units of density error.

The free parameters are any of :data:`GAS_FREE` that the scene declares
(``alpha_min``, ``alpha_max``, ``ell`` need its switch, ``alpha_u`` its
conductivity).  Each one's sensitivity at the start, ``s_k = scale_k ·
∂J/∂θ_k / J``, is measured and reported (β_Π's next to α_Π's).
"""
from __future__ import annotations

from types import MappingProxyType
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..optimise import Objective, minimise
from ..solver.tuning import jit as _jit
from .metrics import errors
from .scene import GasScene, check
from .solver import default_params, make_run, raise_if_bad

__all__ = ["GAS_FREE", "GAS_SCALE", "TV_WEIGHT", "GasCalibration", "shock_objective", "calibrate_gas",
           "check_free"]

GAS_FREE = ("alpha", "beta", "alpha_min", "alpha_max", "ell", "alpha_u")
#: the optimiser's coordinates are θ / scale: one learning rate for all of them.
GAS_SCALE = MappingProxyType({"alpha": 0.2, "beta": 0.5, "alpha_min": 0.05, "alpha_max": 0.2, "ell": 0.05,
                              "alpha_u": 0.2})
#: the weight on the excess total variation of u (per m/s, in units of L1(ρ), kg/m²):
#: 0.02 makes the excess of a standard α 1, β 2 Sod run (0.06-0.08 at 720 particles)
#: weigh 1.1-1.6e-3, about its L1(ρ): noise and smearing are priced alike (docs/shocks.md).
TV_WEIGHT = 0.02


def check_free(scene: GasScene, free) -> tuple:
    """The free parameters, checked against what the scene declares (``ValueError`` otherwise)."""
    free = tuple(free)
    if not free:
        raise ValueError(f"free: name at least one of {list(GAS_FREE)}")
    for f in free:
        if f not in GAS_FREE:
            raise ValueError(f"free: got {f!r}; valid parameters are {list(GAS_FREE)}")
        if f in ("alpha_min", "alpha_max", "ell") and scene.switch is None:
            raise ValueError(f"free: {f} is the switch's; this scene has no switch (give it one: --switch)")
        if f == "alpha" and scene.switch is not None:
            raise ValueError("free: with the switch on, alpha is alpha_i per particle; free alpha_min, alpha_max, ell")
        if f == "alpha_u" and scene.alpha_u is None:
            raise ValueError("free: alpha_u is the conductivity's; this scene has none (give it one: --alpha-u)")
    if len(set(free)) != len(free):
        raise ValueError(f"free: a parameter is named twice in {list(free)}")
    return free


def _objective_fn(scene: GasScene, free: tuple, weight: float):
    run = make_run(scene)
    base = default_params(scene)

    def f(theta):
        params = base._replace(**{k: theta[i].astype(base.dt.dtype) for i, k in enumerate(free)})
        res = run(params)
        err = errors(scene, res)
        return err["l1_rho"] + weight * jnp.maximum(err["tv_excess_u"], 0.0), res

    return f


def shock_objective(scene: GasScene, free=("alpha", "beta"), weight: float = TV_WEIGHT,
                    mode: str = "reverse") -> Objective:
    """The objective J over the ``free`` parameters, as :func:`~jaxsph.optimise.minimise` takes it.

    mode: ``"reverse"`` (``jax.value_and_grad``) or ``"forward"`` (``jax.jacfwd``,
    one tangent per parameter).  A run that goes bad raises
    :class:`~jaxsph.SimulationError` (never a value)."""
    scene = check(scene)
    free = check_free(scene, free)
    f = _objective_fn(scene, free, weight)
    if mode == "reverse":
        vg = _jit(jax.value_and_grad(f, has_aux=True))
    elif mode == "forward":
        def value_and_aux(th):
            v, aux = f(th)
            return v, (v, aux)

        def both(theta):
            jac, (v, aux) = jax.jacfwd(value_and_aux, has_aux=True)(theta)
            return (v, aux), jac
        vg = _jit(both)
    else:
        raise ValueError(f"mode: got {mode!r}; valid modes are ['reverse', 'forward']")

    def value_and_grad(theta):
        (v, res), g = vg(jnp.asarray(theta, base_dtype))
        raise_if_bad(scene, res)  # the run's checks: a bad run is an error, never a value
        return float(v), np.asarray(g, np.float64)

    base_dtype = default_params(scene).dt.dtype
    return Objective(free, value_and_grad, np.array([GAS_SCALE[k] for k in free]), np.zeros(len(free)), "objective")


def _scene_values(scene: GasScene, free, theta) -> dict:
    """The scene fields that hold the free parameters' values ``theta``."""
    out, sw = {}, {}
    for k, v in zip(free, theta):
        v = float(v)
        if k in ("alpha", "beta", "alpha_u"):
            out[k] = v
        else:
            sw[k] = v
    if sw:
        import dataclasses

        out["switch"] = dataclasses.replace(scene.switch, **sw)
    return out


def _start(scene: GasScene, free) -> np.ndarray:
    vals = dict(alpha=scene.alpha, beta=scene.beta, alpha_u=scene.alpha_u)
    if scene.switch is not None:
        vals.update(alpha_min=scene.switch.alpha_min, alpha_max=scene.switch.alpha_max, ell=scene.switch.ell)
    return np.array([vals[k] for k in free], np.float64)


class GasCalibration(NamedTuple):
    """Result of :func:`calibrate_gas`.  values: the calibrated parameters (a dict);
    objective, objective_start: J there and at the start; errors, errors_start:
    :func:`~jaxsph.gas.metrics.errors` (floats) there and at the start;
    sensitivity: ``scale_k ∂J/∂θ_k / J`` per parameter at the start; scene: the
    calibrated scene; history, converged, stop: the optimiser's."""

    values: dict
    objective: float
    objective_start: float
    errors: dict
    errors_start: dict
    sensitivity: dict
    scene: GasScene
    history: list
    converged: bool
    stop: str
    weight: float


def scene_errors(scene: GasScene) -> dict:
    """:func:`~jaxsph.gas.metrics.errors` of a run of ``scene``, as floats (``SimulationError`` if it went bad)."""
    from .solver import simulate

    res = simulate(scene)
    return {k: float(v) for k, v in errors(scene, res).items()}


def calibrate_gas(scene: GasScene, free=("alpha", "beta"), *, weight: float = TV_WEIGHT, start=None,
                  iterations: int = 30, learning_rate: float = 0.5, optimizer: str = "adam", mode: str = "reverse",
                  callback=None) -> GasCalibration:
    """Minimise J (module docstring) over ``free`` from ``start`` (default the
    scene's values) with :func:`~jaxsph.optimise.minimise`; every parameter
    kept >= 0 by projection.  ``SimulationError`` where an iterate's run goes bad."""
    scene = check(scene)
    free = check_free(scene, free)
    obj = shock_objective(scene, free, weight, mode)
    theta0 = _start(scene, free) if start is None else np.asarray(start, np.float64)
    if theta0.shape != (len(free),) or not np.all(np.isfinite(theta0)) or np.any(theta0 < 0):
        raise ValueError(f"start: needs {len(free)} finite values >= 0 for {list(free)}; got {start!r}")
    if not (isinstance(iterations, int) and iterations >= 1):
        raise ValueError(f"iterations: got {iterations!r}; expected an integer >= 1")
    opt = minimise(obj, theta0, optimizer=optimizer, learning_rate=learning_rate, iterations=iterations,
                   callback=callback)
    first = opt.history[0]  # iteration 0 is at the start: its value and gradient give the sensitivities
    v0 = first["objective"]
    sens = {k: float(obj.scale[i] * first["grad"][k] / v0) for i, k in enumerate(free)}
    values = dict(zip(free, map(float, opt.theta)))
    best = scene.replace(**_scene_values(scene, free, opt.theta))
    start_scene = scene.replace(**_scene_values(scene, free, theta0))
    return GasCalibration(values, float(opt.value), float(v0), scene_errors(best), scene_errors(start_scene), sens,
                          best, opt.history, opt.converged, opt.stop, float(weight))
