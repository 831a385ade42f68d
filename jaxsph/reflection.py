"""How much an absorbing layer reflects, and a profile optimised by gradient
(docs/boundaries.md).  Stands on the solver, like :mod:`jaxsph.calibration`.

The measurement (1D): a Gaussian pulse with ``u = 0`` splits into two
halves that run into the layers at both ends; once whatever the layers send
back is out again, the field outside the layers is the reflected wave.
Its energy over the energy there at the start is the reflected fraction
(:func:`jaxsph.metrics.reflected_energy`); per wavenumber, the reflection
coefficient of the energy is

    R(k) = (|P_left(k)|² + |P_right(k)|²) / (|P_0(k)|² / 2),

``P_0`` the spectrum of the initial pressure (both halves, each carrying
half of it) and ``P_left``, ``P_right`` those of the final pressure on
either side of the pulse's centre (outside the layers).
"""
from __future__ import annotations

from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax

from .absorbing import layer_depth
from .analytic import initial_fields
from .metrics import reflected_energy
from .pairs import make_lattice
from .scene import Scene
from .solver import default_params, make_run
from .solver.tuning import jit as _jit

__all__ = ["reflection_spectrum", "band", "AbsorberFit", "optimise_absorber"]


def band(scene: Scene, floor: float = 1e-3) -> float:
    """The largest wavenumber (1/m) the scene's pulse carries: where its
    energy spectrum ``exp(-k² σ²)`` falls to ``floor`` of its peak
    (``k σ = 2.63`` for 1e-3); the band is ``0 < k <= band``."""
    sigma = min(rp.sigma for rp in scene.radial_pulses)
    return float(np.sqrt(-np.log(floor)) / sigma)


def reflection_spectrum(scene: Scene, result, pad: int = 8):
    """``(k, R)``: wavenumbers (1/m, ``0 < k <= band(scene)``) and the
    reflection coefficient of the energy at each (1D scenes with one radial
    pulse and absorbing layers; see the module docstring)."""
    if scene.dim != 1 or scene.absorber is None or len(scene.radial_pulses) != 1:
        raise ValueError("reflection_spectrum: needs a 1D scene with absorbing layers and one radial pulse")
    x0 = make_lattice(scene).x0
    x = x0[:, 0]
    outside = layer_depth(scene, x0) == 0
    c = scene.radial_pulses[0].center[0]
    p0 = np.asarray(initial_fields(scene, x0)[0])
    p1 = np.asarray(result.final.p)
    n = pad * int(2 ** np.ceil(np.log2(len(x))))
    spec = lambda f: np.abs(np.fft.rfft(f, n)) ** 2  # noqa: E731
    k = 2 * np.pi * np.fft.rfftfreq(n, scene.dx)
    keep = (k > 0) & (k <= band(scene))
    refl = spec(np.where(outside & (x < c), p1, 0.0)) + spec(np.where(outside & (x > c), p1, 0.0))
    return k[keep], refl[keep] / (0.5 * spec(np.where(outside, p0, 0.0))[keep])


class AbsorberFit(NamedTuple):
    """What :func:`optimise_absorber` returns: the coefficients ``(a_1, .., a_4)``
    at each iteration (I + 1, 4) and the reflected energy of each (I + 1,)."""

    coefficients: np.ndarray
    reflected: np.ndarray


def optimise_absorber(scene: Scene, iterations: int = 30, learning_rate: float = 0.5,
                      progress: Callable[[int, float], None] | None = None) -> AbsorberFit:
    """Minimise the reflected energy of ``scene``'s absorbing layers over the
    profile coefficients ``a_q`` by gradient (reverse mode through the whole
    run; Adam on ``log`` of :func:`jaxsph.metrics.reflected_energy`),
    starting from the scene's own profile.  ``progress(i, reflected)`` after
    each iteration."""
    if scene.absorber is None:
        raise ValueError("optimise_absorber: the scene has no absorbing layer")
    run = make_run(scene)
    p0 = default_params(scene)

    def loss(a):
        return jnp.log(reflected_energy(scene, run(p0._replace(absorber=a))))

    vg = _jit(jax.value_and_grad(loss))
    opt = optax.adam(learning_rate)
    a = p0.absorber
    state = opt.init(a)
    coefs, refl = [], []
    for i in range(iterations + 1):
        v, g = vg(a)
        coefs.append(np.asarray(a))
        refl.append(float(jnp.exp(v)))
        if progress is not None:
            progress(i, refl[-1])
        if i < iterations:
            up, state = opt.update(g, state)
            a = optax.apply_updates(a, up)
    return AbsorberFit(np.array(coefs), np.array(refl))
