"""Linear analysis of the scheme: discrete dispersion and von Neumann stability.

For fixed particles on a uniform periodic 1D lattice, linearised about rest and
without viscosity, a Fourier mode ``exp(i k x_j)`` sees the SPH pair sums as

    dδρ/dt = -i rho0 k_e u,   du/dt = -i (c0^2/rho0) k_e δρ,
    k_e(k) = -2 dx sum_{l>0} W'(l dx) sin(k l dx)

(the continuity sum and the symmetric momentum sum give the same k_e), so the
semi-discrete frequency is ``omega = c0 k_e``: the phase-speed error is
``k_e/k - 1`` (zero for k_e = k).  Each integrator then maps ``z = i omega dt``
to an amplification factor G per step:

- ``liu`` (predictor, rate, update; docs/physics.md §3): the state (φ^{n-1/2}, φ^{n-1})
  evolves by [[1+z, z^2/2], [1, z/2]]; its physical root has
  ``|G| = 1 + θ^4/4 + ...`` (θ = omega dt): **weakly unstable at every
  Courant number**, the growth per step falling as θ^4.
- ``symplectic`` (Störmer-Verlet): G^2 - (2 - θ^2) G + 1 = 0, |G| = 1 for
  θ <= 2 and unstable beyond: a sharp limit C* = 2 / (max_k k_e * scale).

In d dimensions (docs/physics.md §8) the pair sums act on ``exp(i k·x)`` as
``i k_e(k)`` with the vector

    k_e(k) = −Σ_{l ≠ 0} Δx^d ∇W(l Δx) sin(k · l Δx)

over every lattice offset ``l`` in the support: the semi-discrete frequency is
``c0 |k_e|``, the phase-speed error ``|k_e|/|k| − 1`` depends on the angle of
``k`` as well as on ``|k| Δx``, and ``k_e`` turns away from ``k`` except along
the axes and the diagonals.  The integrators' limits follow from
``max_k |k_e|`` over the Brillouin zone, which is larger than in 1D.

Knows no solver: kernels only.
"""
from __future__ import annotations

import functools

import jax
import numpy as np

from .kernels import get_kernel

__all__ = ["effective_wavenumber", "amplification", "dispersion", "stability_limit", "liu_practical_limit",
           "lattice_offsets", "effective_wavevector", "anisotropy", "max_effective_wavenumber",
           "discrete_phase_error", "viscous_damping_rate"]


@functools.lru_cache(maxsize=None)
def _dwdr(kernel: str, dim: int):
    """``dW/dr (r, h)`` of ``kernel`` in ``dim`` dimensions as one compiled
    function (numpy in, numpy out): op by op, the spline's dozen operations
    would each compile for every new number of offsets."""
    f = jax.jit(lambda r, h: get_kernel(kernel).dWdr(r, h, dim))
    return lambda r, h: np.asarray(f(np.asarray(r, float), float(h)))


def effective_wavenumber(kernel: str, h_over_dx: float, k_dx):
    """``k_e dx`` for ``k dx`` (array, in (0, pi]) with kernel at ``h/dx``."""
    kern = get_kernel(kernel)
    h = float(h_over_dx)  # in units of dx
    lmax = int(np.floor(kern.support * h))
    l = np.arange(1, lmax + 1)
    dW = _dwdr(kernel, 1)(l.astype(float), h)  # dx = 1
    kd = np.atleast_1d(np.asarray(k_dx, float))
    return -2.0 * np.sum(dW[None, :] * np.sin(kd[:, None] * l[None, :]), axis=1)


def lattice_offsets(kernel: str, h_over_dx: float, dim: int) -> np.ndarray:
    """Every nonzero integer offset ``l`` (in units of Δx) inside the kernel's support, (L, d)."""
    R = get_kernel(kernel).support * float(h_over_dx)
    m = int(np.floor(R))
    grid = np.stack(np.meshgrid(*[np.arange(-m, m + 1)] * dim, indexing="ij"), axis=-1).reshape(-1, dim)
    r = np.sqrt(np.sum(grid * grid, axis=1))
    return grid[(r > 0) & (r < R * (1 + 1e-12))]


def effective_wavevector(kernel: str, h_over_dx: float, k_dx) -> np.ndarray:
    """``k_e Δx`` (..., d) for wavevectors ``k Δx`` (..., d) on the d-dimensional
    lattice (d = the last axis of ``k_dx``), with the kernel at ``h/Δx``."""
    kd = np.asarray(k_dx, float)
    dim = kd.shape[-1]
    h = float(h_over_dx)  # in units of dx
    l = lattice_offsets(kernel, h, dim).astype(float)
    r = np.sqrt(np.sum(l * l, axis=1))
    grad = (_dwdr(kernel, dim)(r, h) / r)[:, None] * l  # ∇W(l), dx = 1
    return -np.tensordot(np.sin(kd @ l.T), grad, axes=([-1], [0]))


def anisotropy(kernel: str, h_over_dx: float, k_dx: float, angles) -> dict:
    """The 2D semi-discrete dispersion at ``|k| Δx = k_dx`` against the angle
    of ``k`` to axis 0 (radians): ``phase_error`` ``|k_e|/|k| − 1`` and
    ``turn``, the angle (radians, signed) from ``k`` to ``k_e``."""
    a = np.asarray(angles, float)
    k = k_dx * np.stack([np.cos(a), np.sin(a)], axis=-1)
    ke = effective_wavevector(kernel, h_over_dx, k)
    turn = np.arctan2(ke[:, 1], ke[:, 0]) - a
    return dict(angle=a, phase_error=np.linalg.norm(ke, axis=-1) / k_dx - 1, turn=np.angle(np.exp(1j * turn)))


def max_effective_wavenumber(kernel: str, h_over_dx: float, dim: int = 1, n: int | None = None,
                             shape: tuple | None = None) -> float:
    """``max_k |k_e Δx|`` over the Brillouin zone ``[-π, π]^d`` (by the lattice's
    reflections, its first orthant suffices), on a grid of ``n`` points per axis;
    or, given a periodic lattice's ``shape`` (sites per axis), over the
    wavevectors it holds, ``k_a Δx = 2π m_a / n_a``."""
    if shape is not None:
        axes = [2 * np.pi * np.arange(0, na // 2 + 1) / na for na in shape]
        k = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, len(shape))
        return float(np.max(np.linalg.norm(effective_wavevector(kernel, h_over_dx, k), axis=-1)))
    if dim == 1:
        kd = np.linspace(1e-3, np.pi, 4096)
        return float(np.max(effective_wavenumber(kernel, h_over_dx, kd)))
    n = n or (257 if dim == 2 else 49)
    ax = np.linspace(0.0, np.pi, n)
    k = np.stack(np.meshgrid(*[ax] * dim, indexing="ij"), axis=-1).reshape(-1, dim)
    return float(np.max(np.linalg.norm(effective_wavevector(kernel, h_over_dx, k), axis=-1)))


def discrete_phase_error(kernel: str, h_over_dx: float, integrator: str, courant: float, k_dx,
                         dt_scale: str = "h") -> np.ndarray:
    """The fully discrete phase-speed error ``ω_num / (c0 |k|) − 1`` of the
    wavevectors ``k Δx`` (..., d): the integrator's step at
    ``θ = c0 |k_e| Δt``."""
    kd = np.atleast_2d(np.asarray(k_dx, float))
    ke = np.linalg.norm(effective_wavevector(kernel, h_over_dx, kd), axis=-1)
    sc = courant * _scale(h_over_dx, dt_scale)
    G, _ = amplification(integrator, ke * sc)
    return np.angle(G) / (np.linalg.norm(kd, axis=-1) * sc) - 1


def amplification(integrator: str, theta):
    """Physical-root amplification factor G(θ) per step for ``θ = omega dt`` (array)."""
    th = np.atleast_1d(np.asarray(theta, float))
    z = 1j * th
    if integrator == "liu":
        b, c = -(1 + 1.5 * z), 0.5 * z
    elif integrator == "symplectic":
        b, c = -(2 - th**2) + 0j, 1.0 + 0j
    else:
        raise ValueError(f"integrator: got {integrator!r}; valid integrators are 'liu' and 'symplectic'")
    disc = np.sqrt(b * b - 4 * c)
    r1, r2 = (-b + disc) / 2, (-b - disc) / 2
    # the physical root is the one nearest exp(i θ)
    ref = np.exp(1j * th)
    return np.where(np.abs(r1 - ref) <= np.abs(r2 - ref), r1, r2), np.maximum(np.abs(r1), np.abs(r2))


def _scale(h_over_dx, dt_scale):
    return h_over_dx if dt_scale == "h" else 1.0


def dispersion(kernel: str, h_over_dx: float, integrator: str, courant: float, dt_scale: str = "h", n_k: int = 256):
    """Discrete dispersion of the fully discrete scheme.

    Returns a dict of arrays over ``k dx`` in (0, pi]: ``k_eff`` (k_e dx),
    ``phase_error_semi`` (k_e/k - 1), ``phase_error`` (fully discrete
    omega_num/(c0 k) - 1), ``growth`` (largest |root| per step minus 1).
    """
    kd = np.linspace(np.pi / n_k, np.pi, n_k)
    ke = effective_wavenumber(kernel, h_over_dx, kd)
    theta = ke * courant * _scale(h_over_dx, dt_scale)  # omega dt = c0 k_e dt, dt = C scale dx / c0
    G, gmax = amplification(integrator, theta)
    omega_dt = np.angle(G)
    with np.errstate(divide="ignore", invalid="ignore"):
        pe = omega_dt / (kd * courant * _scale(h_over_dx, dt_scale)) - 1
    return dict(k_dx=kd, k_eff=ke, phase_error_semi=ke / kd - 1, phase_error=pe, growth=gmax - 1)


def stability_limit(kernel: str, h_over_dx: float, integrator: str, dt_scale: str = "h", dim: int = 1,
                    shape: tuple | None = None) -> dict:
    """von Neumann limit: ``{"courant": C*, "weakly_unstable": bool}``.

    symplectic: C* = 2 / (max_k |k_e| dx * scale) (max over the d-dimensional
    Brillouin zone).  liu: C* = 0 and weakly_unstable = True (|G| > 1 for
    every θ > 0); see :func:`liu_practical_limit` for the limit over a given
    number of steps.  ``shape``: the limit of one periodic lattice (its own
    wavevectors only, :func:`max_effective_wavenumber`).
    """
    kmax = max_effective_wavenumber(kernel, h_over_dx, dim, shape=shape)
    if integrator == "symplectic":
        return dict(courant=2.0 / (kmax * _scale(h_over_dx, dt_scale)), weakly_unstable=False, k_eff_max=kmax)
    if integrator == "liu":
        return dict(courant=0.0, weakly_unstable=True, k_eff_max=kmax)
    raise ValueError(f"integrator: got {integrator!r}; valid integrators are 'liu' and 'symplectic'")


def liu_practical_limit(kernel: str, h_over_dx: float, n_steps_of, growth: float = 0.01, dt_scale: str = "h",
                        dim: int = 1) -> float:
    """Largest Courant number for which the liu scheme's fastest-growing mode grows
    by at most ``growth`` (relative amplitude) over the run, where
    ``n_steps_of(C)`` gives the run's step count at Courant number C."""
    kmax = stability_limit(kernel, h_over_dx, "liu", dt_scale, dim)["k_eff_max"]

    def grows(c):
        th = kmax * c * _scale(h_over_dx, dt_scale)
        _, gmax = amplification("liu", th)
        return n_steps_of(c) * np.log(float(gmax[0])) > np.log1p(growth)

    lo, hi = 1e-4, 2.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if grows(mid) else (mid, hi)
    return lo


@functools.lru_cache(maxsize=64)
def _limit_cached(kernel, ratio, integrator, dt_scale, dim):
    return stability_limit(kernel, ratio, integrator, dt_scale, dim)


def courant_warning(scene) -> str | None:
    """A warning (not a refusal: bisections must run there) when the scene's
    Courant number is above its integrator's analysed limit, or, for the
    weakly unstable ``liu`` scheme, when its fastest mode could grow by more
    than a factor of 2 over the run.  None otherwise.  Kernel-only analysis
    (fixed particles, no viscosity, h/dx of the scene)."""
    ratio = scene.h / scene.dx
    lim = _limit_cached(scene.kernel, ratio, scene.integrator, scene.dt_scale, scene.dim)
    if scene.integrator == "symplectic":
        if scene.courant > lim["courant"]:
            return (f"courant: {scene.courant:g} is above the symplectic scheme's von Neumann limit "
                    f"{lim['courant']:.4g} for the {scene.kernel} kernel at h/dx = {ratio:g} in {scene.dim}D; "
                    "expect the run to blow up")
        return None
    th = lim["k_eff_max"] * scene.courant * (ratio if scene.dt_scale == "h" else 1.0)
    _, gmax = amplification("liu", th)
    growth = scene.n_steps * np.log(float(gmax[0]))
    if growth > np.log(2.0):
        return (f"courant: at {scene.courant:g} the liu scheme (weakly unstable at every Courant number) lets its "
                f"fastest mode grow by a factor up to {np.exp(min(growth, 700)):.3g} over {scene.n_steps} steps; "
                f"lower the Courant number or use the symplectic integrator")
    return None


def viscous_damping_rate(kernel: str, h_over_dx: float, k_dx, *, alpha: float, c0: float, h: float, dim: int = 1):
    """The amplitude decay rate (1/s) of a plane sound wave of wavenumber k
    along axis 0 that Monaghan's α_Π term causes, linearised about rest on a
    uniform d-dimensional lattice of fixed particles (β_Π μ² is second order).

    The α term adds ``du_i/dt = -α c0 h Σ_j Δx^d |∇W(r_ij)| (u_ij·x_ij) x_ij / (r_ij (r_ij² + φ²))``
    (φ = 0.1 h) on the pairs that approach, ``u_ij · x_ij < 0``.  On
    ``u = e_0 exp(i k x_0)`` the sum is a rate

        γ(k) = α c0 h Σ_{l≠0} Δx^d |W'(|l| Δx)| (l_0 Δx)² / (|l| Δx ((|l| Δx)² + φ²)) (1 - cos(k l_0 Δx)),

    over the lattice offsets ``l`` in the support (1D: twice the sum over
    l > 0 of ``Δx |W'| lΔx / ((lΔx)² + φ²)``), ∝ k² at small k Δx and largest
    near the grid's cut-off.  Off axis 0 a pair's share falls as ``(l_0/|l|)²``:
    at the same α a 2D lattice damps the plane wave 1.32-1.40 times less than
    a 1D one, a 3D lattice 1.64-1.80 times less (cubic, h/Δx 2.5-3.25, kΔx
    up to 1).  The switch keeps the pairs that approach, half of them at any
    time in a sound wave, so it dissipates half the energy a full viscosity
    would; the damping acts on u only, half the wave's energy: the amplitude
    falls as ``exp(-γ t / 4)``.  Returns γ/4 for each ``k dx`` (array)."""
    ratio = float(h_over_dx)
    dx = h / ratio
    l = lattice_offsets(kernel, ratio, dim).astype(float)
    r = np.sqrt(np.sum(l * l, axis=1)) * dx
    dW = np.abs(np.asarray(_dwdr(kernel, dim)(r, h)))
    phi2 = (0.1 * h) ** 2
    x0 = l[:, 0] * dx
    kd = np.atleast_1d(np.asarray(k_dx, float))
    w = dx**dim * dW * x0 * x0 / (r * (r * r + phi2))
    gamma = alpha * c0 * h * np.sum(w[None, :] * (1 - np.cos(kd[:, None] * l[None, :, 0])), axis=1)
    return gamma / 4.0
