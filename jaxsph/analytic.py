"""The theoretical acoustic pressure of the scenes (docs/physics.md §4, §8).

Knows nothing of SPH: plane waves from source strips, the d'Alembert solution
of a 1D pulse on a periodic domain, radial Gaussian pulses in 1, 2 and 3
dimensions and standing modes in a periodic box.  Works on numpy or JAX arrays
(``jnp`` functions throughout, so ε_pre is differentiable through the particle
positions and the time).

Positions ``x`` are ``(..., d)`` arrays (m); a 1D scene also takes ``(...,)``.
"""
from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from .scene import Pulse, RadialPulse, Scene, Source

__all__ = ["plane_wave", "source_distance", "pulse_profile", "theory_pressure", "theory_at", "initial_fields",
           "radial_pulse_pressure", "hankel_table", "mode_wavevector", "images"]


def source_distance(src: Source, x):
    """Distance ``s`` from the strip's inner edge into the field (m); negative inside the strip."""
    return src.direction * (x - src.edge)


def plane_wave(src: Source, s, t, c0, omega_scale=None):
    """``p = P_A sin(omega t - k s)``, ``k = omega/c0`` (Pa), without the front;
    ``omega_scale`` (traced, dimensionless): the wave at ``omega_scale * omega``."""
    phase = src.omega * t - (src.omega / c0) * s
    return src.amplitude * jnp.sin(phase if omega_scale is None else omega_scale * phase)


def pulse_profile(pulse: Pulse, xi):
    """``p0 = P_A (1 - xi^2)^6`` for ``|xi| < 1`` (xi in half-widths), else 0 (Pa)."""
    z = jnp.clip(1.0 - xi**2, 0.0, None)
    return pulse.amplitude * z**6


def _wrapped(x, center, length):
    """Signed distance from ``center`` on a ring of ``length`` (m), in [-L/2, L/2)."""
    return jnp.mod(x - center + 0.5 * length, length) - 0.5 * length


def _coords(scene: Scene, x):
    """The position components ``[x_0, ..., x_{d-1}]`` of ``x`` ((..., d), or (...,) in 1D)."""
    x = jnp.asarray(x)
    if scene.dim == 1 and (x.ndim == 0 or x.shape[-1] != 1):
        return [x]
    if x.shape[-1] != scene.dim:
        raise ValueError(f"x: got positions of shape {x.shape}; expected (..., {scene.dim}) for a {scene.dim}D scene")
    return [x[..., a] for a in range(scene.dim)]


def _gauss(rp: RadialPulse, s):
    return rp.amplitude * jnp.exp(-(s * s) / (2 * rp.sigma**2))


@functools.lru_cache(maxsize=16)
def hankel_table(sigma: float, c0: float, r_max: float, t_max: float):
    """Quadrature tables of the 2D radial pulse (per unit amplitude):

        p(r, t) = σ² ∫₀^∞ exp(−k²σ²/2) cos(c0 k t) J0(k r) k dk

    by Gauss–Legendre on ``k ∈ [0, 8.6/σ]`` (the Gaussian is below 1e-16
    beyond), with as many nodes as the oscillation of ``J0(k r) cos(c0 k t)``
    over ``r + c0 t <= r_max + c0 t_max`` needs.  Returns ``(dr, k, w, J0,
    dJ0)``: a radial grid step (m), nodes (1/m), weights × σ² k exp(−k²σ²/2),
    and the matrices ``J0(k r_g)`` and ``d/dr J0(k r_g) = −k J1(k r_g)`` on the
    grid ``r_g = 0, dr, ...`` past ``r_max``."""
    from scipy.special import j0, j1

    k_max = 8.6 / sigma
    n_k = int(max(200, 0.8 * k_max * (r_max + c0 * t_max))) + 40
    z, w = np.polynomial.legendre.leggauss(n_k)
    k = 0.5 * k_max * (z + 1.0)
    w = 0.5 * k_max * w * sigma**2 * k * np.exp(-0.5 * (k * sigma) ** 2)
    dr = sigma / 200.0
    r = np.arange(int(np.ceil(r_max / dr)) + 3) * dr
    kr = r[:, None] * k[None, :]
    return dr, k, w, j0(kr), -k[None, :] * j1(kr)


def _hermite(dr, f, df, r):
    """Cubic Hermite interpolation of the grid values ``f`` and slopes ``df``
    (spacing ``dr``) at ``r`` (differentiable in ``r`` and in ``f``, ``df``)."""
    s = r / dr
    i = jnp.clip(jnp.floor(s).astype(jnp.int32), 0, f.shape[0] - 2)
    u = s - i
    u2, u3 = u * u, u * u * u
    h00, h10 = 2 * u3 - 3 * u2 + 1, u3 - 2 * u2 + u
    h01, h11 = -2 * u3 + 3 * u2, u3 - u2
    return h00 * f[i] + h10 * dr * df[i] + h01 * f[i + 1] + h11 * dr * df[i + 1]


def radial_pulse_pressure(rp: RadialPulse, dim: int, r, t, c0: float, r_max: float, t_max: float):
    """The pressure (Pa) at distance ``r`` (m, ≥ 0; signed in 1D) from a radial
    Gaussian pulse's centre at time ``t`` (s), ``f(s) = A exp(−s²/(2σ²))``:

    - 1D: ``(f(r − c0 t) + f(r + c0 t)) / 2``;
    - 2D: ``A σ² ∫₀^∞ exp(−k²σ²/2) cos(c0 k t) J0(k r) k dk`` (Hankel
      transform of order 0, :func:`hankel_table`, interpolated in ``r`` by
      cubic Hermite with exact slopes on a grid of σ/200: 1e-11 of A);
    - 3D: ``[(r − c0 t) f(r − c0 t) + (r + c0 t) f(r + c0 t)] / (2 r)``, and
      ``f(c0 t) + c0 t f′(c0 t)`` at ``r = 0``.

    ``r_max``, ``t_max``: the largest distance and time asked for (2D table size)."""
    ct = c0 * t
    if dim == 1:
        return 0.5 * (_gauss(rp, r - ct) + _gauss(rp, r + ct))
    if dim == 3:
        small = r < 1e-6 * rp.sigma
        rs = jnp.where(small, 1.0, r)  # the removable singularity, kept out of the gradient
        far = ((rs - ct) * _gauss(rp, rs - ct) + (rs + ct) * _gauss(rp, rs + ct)) / (2 * rs)
        g = _gauss(rp, ct)
        centre = g - ct * ct / rp.sigma**2 * g  # f(ct) + ct f'(ct)
        return jnp.where(small, centre, far)
    dr, k, w, J0, dJ0 = hankel_table(rp.sigma, c0, float(r_max), float(t_max))
    wt = jnp.asarray(w) * jnp.cos(c0 * jnp.asarray(k) * t)
    f = jnp.asarray(J0) @ wt
    df = jnp.asarray(dJ0) @ wt
    return rp.amplitude * _hermite(dr, f, df, r)


def mode_wavevector(scene: Scene) -> np.ndarray:
    """``k = 2π (m/L_0, n/L_1, l/L_2)`` of the scene's standing mode (1/m)."""
    return np.array([2 * np.pi * q / (hi - lo) for q, (lo, hi) in zip(scene.mode.numbers, scene.domain)])


@functools.lru_cache(maxsize=64)
def images(scene: Scene, rp: RadialPulse) -> tuple:
    """The pulse and its images (docs/physics.md §9): ``((pulse, sign), ...)``,
    the pulse first with sign +1.  Each image is the reflection of another
    across a rigid (sign kept) or soft (sign flipped) face, or its copy one
    period along a periodic axis; they repeat (a pipe's images form a row) as
    long as the image lies within ``c0 T + 8 sigma`` of the domain, beyond
    which its wave cannot reach it by ``T``.  Absorbing faces have none (the
    ideal layer)."""
    faces = [(a, x, {"rigid": 1, "soft": -1}[kind]) for a, (pair, (lo, hi)) in enumerate(zip(scene.faces, scene.domain))
             for kind, x in zip(pair, (lo, hi)) if kind in ("rigid", "soft") and not scene.periodic_axes[a]]
    periods = [(a, hi - lo) for a, (lo, hi) in enumerate(scene.domain) if scene.periodic_axes[a]]
    reach = scene.c0 * scene.end_time + 8 * rp.sigma
    key = lambda c: tuple(round(v / scene.dx * 1e6) for v in c)  # noqa: E731

    def near(c):
        gap2 = sum(max(lo - v, 0.0, v - hi) ** 2 for v, (lo, hi) in zip(c, scene.domain))
        return gap2 <= reach * reach

    out, seen, todo = [(tuple(rp.center), 1)], {key(rp.center)}, [(tuple(rp.center), 1)]
    while todo:
        c, sgn = todo.pop()
        moves = [(a, lambda v, x=x: 2 * x - v, s) for a, x, s in faces]
        moves += [(a, lambda v, L=L, q=q: v + q * L, 1) for a, L in periods for q in (-1, 1)]
        for a, f, s in moves:
            m = list(c)
            m[a] = f(c[a])
            m = tuple(m)
            if key(m) not in seen and near(m):
                seen.add(key(m))
                out.append((m, sgn * s))
                todo.append((m, sgn * s))
    return tuple((dataclasses.replace(rp, center=c, amplitude=sgn * rp.amplitude), sgn) for c, sgn in out)


def _radial_extent(scene: Scene, rp: RadialPulse) -> float:
    """The farthest distance from the pulse's centre to a corner of the box (m)."""
    return float(np.sqrt(sum(max(c - lo, hi - c) ** 2 for c, (lo, hi) in zip(rp.center, scene.domain))))


def theory_pressure(scene: Scene, x, t, omega_scale=None):
    """Theoretical pressure (Pa) at positions ``x`` (m, (..., d); (...,) in 1D)
    and time ``t`` (s): the sum of

    - each source strip's travelling wave where ``s <= c0 t``, 0 ahead of its
      front (at ``omega_scale`` times its frequency where that is given:
      ``Params.omega_scale``);
    - a 1D pulse: ``(p0(x - c0 t) + p0(x + c0 t)) / 2`` for ``direction = 0``,
      ``p0(x ∓ c0 t)`` for ``direction = ±1``, wrapped (along axis 0);
    - each radial pulse (:func:`radial_pulse_pressure`) and its images
      across the walls (:func:`images`);
    - the standing mode ``A cos(k·(x − lo)) cos(c0 |k| t)``.
    """
    xs = _coords(scene, x)
    x0 = xs[0]
    p = jnp.zeros_like(x0 * 1.0)
    for src in scene.sources:
        s = source_distance(src, x0)
        p = p + jnp.where(s <= scene.c0 * t, plane_wave(src, s, t, scene.c0, omega_scale), 0.0)
    if scene.pulse is not None:
        pl = scene.pulse
        lo, hi = scene.domain[0]
        L = hi - lo
        ct = scene.c0 * t
        right = pulse_profile(pl, _wrapped(x0 - ct, pl.center, L) / pl.half_width)
        left = pulse_profile(pl, _wrapped(x0 + ct, pl.center, L) / pl.half_width)
        if pl.direction == 0:
            p = p + 0.5 * (right + left)
        elif pl.direction > 0:
            p = p + right
        else:
            p = p + left
    for rp0 in scene.radial_pulses:
        imgs = images(scene, rp0)
        r_max = max(_radial_extent(scene, rp) for rp, _ in imgs)  # one 2D table for all images

        def image_pressure(rp, centre):
            if scene.dim == 1:
                r = x0 - centre[0]
            else:
                # |x - centre| with a zero derivative at the centre (p is even in r there), where
                # sqrt's is infinite: a moving particle at the centre stays there by symmetry
                r2 = sum((xa - centre[a]) ** 2 for a, xa in enumerate(xs))
                r = jnp.where(r2 > 0, jnp.sqrt(jnp.where(r2 > 0, r2, 1.0)), 0.0)
            return radial_pulse_pressure(rp, scene.dim, r, t, scene.c0, r_max, scene.end_time)

        p = _sum_images(p, imgs, image_pressure)
    if scene.mode is not None:
        k = mode_wavevector(scene)
        phase = sum(float(ka) * (xa - lo) for ka, xa, (lo, _) in zip(k, xs, scene.domain))
        p = p + scene.mode.amplitude * jnp.cos(phase) * jnp.cos(scene.c0 * float(np.linalg.norm(k)) * t)
    return p


@functools.lru_cache(maxsize=64)
def _theory_program(scene: Scene):
    return jax.jit(lambda x, t: theory_pressure(scene, x, t))


def theory_at(scene: Scene, x, t) -> np.ndarray:
    """:func:`theory_pressure` at ``x`` (m, (..., d)) and ``t`` (s) as a numpy
    array (Pa), by one compiled program per scene and shape (α_Π, β_Π
    zeroed: the theory does not depend on them): op by op, its dozens of
    operations would each compile for every new shape (for plots, files and
    reports; inside a program call :func:`theory_pressure`)."""
    return np.asarray(_theory_program(scene.static_key())(jnp.asarray(x), t))


#: a pulse with more images than this sums them in a loop inside the program (a room's hundreds),
#: so that compile time does not grow with the images' count; fewer are unrolled
IMAGES_UNROLLED = 8


def _sum_images(p, imgs, image_pressure):
    """``p + Σ_images image_pressure(image, centre)``, in the images' order.
    ``image_pressure(rp, centre)`` is linear in ``rp.amplitude``; past
    :data:`IMAGES_UNROLLED` images it runs as one ``lax.fori_loop`` over a
    table of the images' centres and amplitudes (one body, the pulse's σ
    shared), each term ``amplitude × image_pressure(unit pulse, centre)``."""
    if len(imgs) <= IMAGES_UNROLLED:
        for rp, _ in imgs:
            p = p + image_pressure(rp, rp.center)
        return p
    unit = dataclasses.replace(imgs[0][0], amplitude=1.0)
    dtype = p.dtype
    C = jnp.asarray(np.array([rp.center for rp, _ in imgs], np.float64), dtype)  # (images, d)
    A = jnp.asarray(np.array([rp.amplitude for rp, _ in imgs], np.float64), dtype)

    def body(q, acc):
        return acc + A[q] * image_pressure(unit, C[q])

    return lax.fori_loop(0, len(imgs), body, p)


def initial_fields(scene: Scene, x):
    """Initial ``(p, u)`` (Pa (N,), m/s (N, d)) at positions ``x`` (N, d): the
    pulses (radial ones with their images across walls) and the mode at t = 0 (sources start from rest; a 1D pulse with a
    direction starts with ``u_x = ±p0/(rho0 c0)``)."""
    x = jnp.asarray(x)
    xs = _coords(scene, x)
    p = jnp.zeros_like(xs[0] * 1.0)
    ux = jnp.zeros_like(p)
    if scene.pulse is not None:
        pl = scene.pulse
        lo, hi = scene.domain[0]
        p0 = pulse_profile(pl, _wrapped(xs[0], pl.center, hi - lo) / pl.half_width)
        p, ux = p + p0, ux + pl.direction * p0 / (scene.rho0 * scene.c0)
    for rp0 in scene.radial_pulses:  # an image's tail inside the domain is part of the initial field
        def image_pressure(rp, centre):
            r2 = sum((xa - centre[a]) ** 2 for a, xa in enumerate(xs))
            return rp.amplitude * jnp.exp(-r2 / (2 * rp.sigma**2))

        p = _sum_images(p, images(scene, rp0), image_pressure)
    if scene.mode is not None:
        k = mode_wavevector(scene)
        p = p + scene.mode.amplitude * jnp.cos(sum(float(ka) * (xa - lo) for ka, xa, (lo, _) in
                                                     zip(k, xs, scene.domain)))
    u = jnp.stack([ux] + [jnp.zeros_like(ux)] * (scene.dim - 1), axis=-1)
    return p, u


# The exact solutions of the compressible gas (docs/physics.md §12) live in their own module, numpy only.
from .exact_gas import RiemannStar, noh_sample, riemann_sample, riemann_star, sod_exact  # noqa: E402

__all__ += ["RiemannStar", "riemann_star", "riemann_sample", "noh_sample", "sod_exact"]

from .exact_wave import (fubini, fubini_harmonics, harmonics_of, riemann_invariant_state, sawtooth_amplitude,  # noqa: E402
                         sawtooth_phase, shock_formation_time, simple_wave, wave_harmonics)

__all__ += ["shock_formation_time", "sawtooth_phase", "sawtooth_amplitude", "simple_wave", "fubini",
            "fubini_harmonics", "wave_harmonics", "harmonics_of", "riemann_invariant_state"]
