"""α_Π, β_Π of the steepening sine found by gradient against the weak-shock solution
(docs/steepening.md): its errors as an objective handed to :func:`jaxsph.optimise.minimise`.

The declared objective: ``J(θ) = L1(u)/u0 = mean_i |u_i − u_exact(x_i)|/u0`` at the scene's
σ_end, differentiable through the run and through the exact solution's slope at the
particles' positions (:func:`exact_u`; the shock's jump, a delta function, left out: the
derivative almost everywhere).  The harmonics and the peak are reported beside it
(:func:`wave_metrics`), not fitted.
"""
from __future__ import annotations

from types import MappingProxyType
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..exact_wave import simple_wave
from ..optimise import Objective, minimise
from .steepening import SteepeningScene, check_steepening, make_wave_run, wave_errors, wave_params

__all__ = ["WAVE_FREE", "SWITCH_FREE", "WAVE_SCALE", "exact_u", "wave_metrics", "wave_objective", "calibrate_wave",
           "WaveCalibration"]

WAVE_FREE = ("alpha", "beta", "alpha_min", "alpha_max", "ell")
#: the switch's parameters (free only where the scene's switch is on, which leaves ``alpha`` unused)
SWITCH_FREE = ("alpha_min", "alpha_max", "ell")
#: the optimiser's coordinates are θ / scale
WAVE_SCALE = MappingProxyType({"alpha": 0.1, "beta": 0.5, "alpha_min": 0.1, "alpha_max": 0.1, "ell": 0.05})


def exact_u(scene: SteepeningScene, x, sigma: float):
    """The exact u (m/s) at positions x (traced; m) and time σ, differentiable in x almost
    everywhere (the branch's slope ``u0 k dw/dξ``)."""
    t = sigma * scene.t_shock

    def sample(xs):
        shape = jax.ShapeDtypeStruct(xs.shape, xs.dtype)

        def f(v):
            w, dw = simple_wave(scene.k * (np.asarray(v) - scene.c0 * t), sigma, derivative=True)
            return (np.asarray(scene.amplitude * w, v.dtype), np.asarray(scene.amplitude * scene.k * dw, v.dtype))

        return jax.pure_callback(f, (shape, shape), xs)

    @jax.custom_jvp
    def at(xs):
        return sample(xs)[0]

    @at.defjvp
    def _jvp(primals, tangents):
        (xs,), (dx,) = primals, tangents
        u, du = sample(xs)
        return u, du * dx

    return at(x)


def wave_metrics(scene: SteepeningScene, res, n_harmonics: int = 3) -> dict:
    """``l1_u`` (mean |u − u_exact|/u0), ``harmonics`` ((n,) sine amplitudes of u/u0 by the
    trapezoidal rule over the particles' closed periodic loop) and ``peak`` (max u/u0): jnp,
    differentiable through the run."""
    x, u = res.x, res.u
    u0 = scene.amplitude
    l1 = jnp.mean(jnp.abs(u - exact_u(scene, x, scene.sigma_end))) / u0
    xi = scene.k * (x - scene.c0 * scene.t_end)
    xi_c = jnp.concatenate([xi, xi[:1] + 2 * jnp.pi])          # ordered, one period
    w = jnp.concatenate([u, u[:1]]) / u0
    n = jnp.arange(1, n_harmonics + 1)[:, None]
    g = w[None, :] * jnp.sin(n * xi_c[None, :])
    b = jnp.sum(0.5 * (g[:, 1:] + g[:, :-1]) * jnp.diff(xi_c)[None, :], axis=1) / jnp.pi
    return {"l1_u": l1, "harmonics": b, "peak": jnp.max(u) / u0}


def _objective_fn(scene: SteepeningScene, free: tuple):
    run = make_wave_run(scene)
    base = wave_params(scene)

    def f(theta):
        params = base._replace(**{k: theta[i].astype(base.dt.dtype) for i, k in enumerate(free)})
        res = run(params)
        return wave_metrics(scene, res)["l1_u"], res

    return f


def _check_free(free, scene: SteepeningScene) -> tuple:
    free = tuple(free)
    if not free or any(f not in WAVE_FREE for f in free) or len(set(free)) != len(free):
        raise ValueError(f"free: name some of {list(WAVE_FREE)}, once each; got {list(free)}")
    if scene.switch and "alpha" in free:
        raise ValueError("free: with the switch on alpha_Pi is each particle's alpha_i; free alpha_min, alpha_max, "
                         "ell (and beta) instead of alpha")
    if not scene.switch and any(f in SWITCH_FREE for f in free):
        raise ValueError(f"free: {[f for f in free if f in SWITCH_FREE][0]} is the switch's; turn it on (switch=True, "
                         "--switch) or free alpha, beta")
    return free


def wave_objective(scene: SteepeningScene, free=("alpha", "beta")) -> Objective:
    """J over ``free`` as :func:`~jaxsph.optimise.minimise` takes it (reverse mode, the step
    rematerialised); a run that goes bad raises :class:`~jaxsph.SimulationError`."""
    from .steepening import raise_if_bad_wave

    scene = check_steepening(scene)
    free = _check_free(free, scene)
    vg = jax.jit(jax.value_and_grad(_objective_fn(scene, free), has_aux=True))
    dtype = wave_params(scene).dt.dtype

    def value_and_grad(theta):
        (v, res), g = vg(jnp.asarray(theta, dtype))
        raise_if_bad_wave(scene, res)
        return float(v), np.asarray(g, np.float64)

    return Objective(free, value_and_grad, np.array([WAVE_SCALE[k] for k in free]), np.zeros(len(free)), "l1_u")


class WaveCalibration(NamedTuple):
    """Result of :func:`calibrate_wave`: values (the calibrated α_Π, β_Π), l1_u and l1_u_start,
    errors and errors_start (:func:`~jaxsph.gas.steepening.wave_errors` there and at the
    start), sensitivity (``scale_k ∂J/∂θ_k / J`` at the start), scene, history, converged, stop."""

    values: dict
    l1_u: float
    l1_u_start: float
    errors: dict
    errors_start: dict
    sensitivity: dict
    scene: SteepeningScene
    history: list
    converged: bool
    stop: str


def calibrate_wave(scene: SteepeningScene, free=("alpha", "beta"), *, start=None, iterations: int = 20,
                   learning_rate: float = 0.5, optimizer: str = "adam", callback=None) -> WaveCalibration:
    """Minimise J (module docstring) over ``free`` from ``start`` (default the scene's values)."""
    from .steepening import simulate_wave

    scene = check_steepening(scene)
    free = _check_free(free, scene)
    obj = wave_objective(scene, free)
    theta0 = np.array([getattr(scene, k) for k in free], np.float64) if start is None \
        else np.asarray(start, np.float64)
    if theta0.shape != (len(free),) or not np.all(np.isfinite(theta0)) or np.any(theta0 < 0):
        raise ValueError(f"start: needs {len(free)} finite values >= 0 for {list(free)}; got {start!r}")
    opt = minimise(obj, theta0, optimizer=optimizer, learning_rate=learning_rate, iterations=iterations,
                   callback=callback)
    first = opt.history[0]
    sens = {k: float(obj.scale[i] * first["grad"][k] / first["l1_u"]) for i, k in enumerate(free)}
    best = scene.replace(**dict(zip(free, map(float, opt.theta))))
    start_scene = scene.replace(**dict(zip(free, map(float, theta0))))
    return WaveCalibration(dict(zip(free, map(float, opt.theta))), float(opt.value), float(first["l1_u"]),
                           wave_errors(best, simulate_wave(best)), wave_errors(start_scene, simulate_wave(start_scene)),
                           sens, best, opt.history, opt.converged, opt.stop)

