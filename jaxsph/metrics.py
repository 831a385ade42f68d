"""Error norms against the theory, and the acoustic energy (docs/physics.md §6).

All functions take JAX or numpy arrays and are differentiable.
"""
from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from .analytic import theory_pressure
from .pairs import make_lattice
from .scene import Scene
from .sources import make_sources

__all__ = ["eps_pre", "rms_error", "l2_relative", "linf_over_P", "acoustic_energy", "error_mask", "errors",
           "evaluate", "scene_error_mask", "phase_speed_error", "mode_phase_speed_error", "fitted_order"]


def eps_pre(p, p_th, P):
    """The study's Eq. 18 (reading): ``(1/n) sqrt(sum(((p - p_th)/P)^2))`` over n particles.

    Note ε_pre = RMS / (P sqrt(n)): it rises by sqrt of the spacing ratio on a
    coarser lattice with no change in the RMS error.
    """
    n = p.shape[-1]
    return jnp.sqrt(jnp.sum(((p - p_th) / P) ** 2, axis=-1)) / n


def rms_error(p, p_th):
    """Root-mean-square pressure error (Pa)."""
    return jnp.sqrt(jnp.mean((p - p_th) ** 2, axis=-1))


def l2_relative(p, p_th):
    """``||p - p_th||_2 / ||p_th||_2`` (dimensionless)."""
    return jnp.sqrt(jnp.sum((p - p_th) ** 2, axis=-1) / jnp.sum(p_th**2, axis=-1))


def linf_over_P(p, p_th, P):
    """``max|p - p_th| / P`` (dimensionless)."""
    return jnp.max(jnp.abs(p - p_th), axis=-1) / P


def acoustic_energy(p, u, scene: Scene):
    """``E = sum_j m_j (p_j^2 / (2 rho0^2 c0^2) + |u_j|^2 / 2)`` (J per unit cross-section in 1D).

    ``p``: (..., N) pressure (Pa); ``u``: (..., N, d) velocity (m/s).
    """
    m = scene.mass
    return m * jnp.sum(p**2 / (2 * scene.rho0**2 * scene.c0**2) + 0.5 * jnp.sum(u**2, axis=-1), axis=-1)


def error_mask(scene: Scene, x0, is_source) -> np.ndarray:
    """Boolean (N,) mask of the particles in the error region (by initial
    position: ``error_region`` along axis 0; with radial pulses, the union of
    the discs or balls of radius ``c0 T + 4 sigma`` around their centres),
    source particles excluded."""
    x0 = np.asarray(x0)
    x = x0[:, 0]
    mask = ~np.asarray(is_source)
    if scene.radial_pulses:
        inside = np.zeros(len(x), bool)
        for rp in scene.radial_pulses:
            R = scene.c0 * scene.end_time + 4 * rp.sigma
            inside |= np.sum((x0 - np.asarray(rp.center)) ** 2, axis=1) <= R * R * (1 + 1e-12)
        mask &= inside
    if scene.error_region is not None:
        lo, hi = scene.error_region
        eps = 1e-9 * scene.dx
        mask &= (x >= lo - eps) & (x <= hi + eps)
    return mask


def scene_error_mask(scene: Scene) -> np.ndarray:
    """:func:`error_mask` of the scene's own lattice and source strips."""
    x0 = make_lattice(scene).x0
    return error_mask(scene, x0, make_sources(scene, x0).is_source)


def errors(scene: Scene, p, x, t, mask) -> dict:
    """ε_pre, RMS (Pa), relative L2 and L∞/P of the pressure ``p`` (N,) at
    positions ``x`` (N, d) and time ``t`` against the theory, over ``mask``."""
    idx = np.nonzero(np.asarray(mask))[0]
    pm = p[..., idx]
    pth = theory_pressure(scene, x[..., idx, :], t)
    return {
        "eps_pre": eps_pre(pm, pth, scene.error_P),
        "rms": rms_error(pm, pth),
        "l2_rel": l2_relative(pm, pth),
        "linf": linf_over_P(pm, pth, scene.error_P),
    }


def evaluate(scene: Scene, result) -> dict:
    """ε_pre, RMS, L2, L∞ of a :class:`~jaxsph.solver.Result`'s final pressure
    against the theory, and the final acoustic energy, as Python floats."""
    mask = scene_error_mask(scene)
    out = {k: float(v) for k, v in errors(scene, result.final.p, result.final.x, result.t, mask).items()}
    out["energy"] = float(acoustic_energy(result.final.p, result.final.u, scene))
    out["n_error"] = int(mask.sum())
    return out


def phase_speed_error(scene: Scene, result) -> float:
    """Relative phase-speed error ``(c - c0)/c0`` of a pulse run: the shift of
    the theory that best aligns it with the final pressure (least squares
    over shifts of ±0.05 m, refined by a parabola), over ``c0 t``."""
    x = np.asarray(result.final.x[:, 0])
    p = np.asarray(result.final.p)
    t = float(result.t)
    shifts = np.linspace(-0.05, 0.05, 2001)
    err = [np.sum((p - np.asarray(theory_pressure(scene, x - s, t))) ** 2) for s in shifts]
    k = int(np.argmin(err))
    if 0 < k < len(shifts) - 1:
        y0, y1, y2 = err[k - 1], err[k], err[k + 1]
        s = shifts[k] + 0.5 * (y0 - y2) / (y0 - 2 * y1 + y2) * (shifts[1] - shifts[0])
    else:
        s = shifts[k]
    return float(s / (scene.c0 * t))


def mode_phase_speed_error(scene: Scene, result) -> float:
    """The phase-speed error ``ω / (c0 |k|) − 1`` of a standing-mode run,
    measured from the run itself: the mode's amplitude at each snapshot,
    ``a(t) = Σ p cos(k·(x − lo)) / Σ cos²``, fitted by ``a(0) cos(ω t)``
    (least squares in ω: a scan over 0.05 to 1.5 times ``c0 |k|``, refined
    around its best).  Needs snapshots spanning a good part of a period."""
    from scipy.optimize import minimize_scalar

    from .analytic import mode_wavevector

    if scene.mode is None or result.snapshots is None or len(scene.snapshots) < 4:
        raise ValueError("mode_phase_speed_error: needs a standing-mode scene with at least 4 snapshots")
    k = mode_wavevector(scene)
    lo = np.array([a for a, _ in scene.domain])
    x = np.asarray(result.snapshots.x)  # (S, N, d)
    c = np.cos(np.sum((x - lo) * k, axis=-1))
    a = np.sum(np.asarray(result.snapshots.p) * c, axis=-1) / np.sum(c * c, axis=-1)
    t = np.asarray(result.snapshot_times)
    w0 = scene.c0 * float(np.linalg.norm(k))
    cost = lambda w: float(np.sum((a - a[0] * np.cos(w * t)) ** 2))  # noqa: E731
    grid = np.linspace(0.05, 1.5, 2901) * w0  # a scan first: the misfit has side minima
    best = grid[int(np.argmin([cost(w) for w in grid]))]
    step = grid[1] - grid[0]
    res = minimize_scalar(cost, bounds=(best - step, best + step), method="bounded", options=dict(xatol=1e-12 * w0))
    return float(res.x / w0 - 1)


def fitted_order(h, err) -> float:
    """The slope of ``log err`` against ``log h`` by least squares: the convergence order."""
    return float(np.polyfit(np.log(np.asarray(h, float)), np.log(np.asarray(err, float)), 1)[0])
