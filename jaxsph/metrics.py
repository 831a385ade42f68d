"""Error norms against the theory, and the acoustic energy (docs/physics.md §6).

All functions take JAX or numpy arrays and are differentiable.
"""
from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from .absorbing import layer_depth
from .analytic import images, initial_fields, theory_at, theory_pressure
from .pairs import make_lattice
from .scene import Scene
from .sources import make_sources

__all__ = ["eps_pre", "rms_error", "l2_relative", "linf_over_P", "acoustic_energy", "error_mask", "errors",
           "evaluate", "scene_error_mask", "reflected_energy", "wall_weights", "pipe_resonances", "phase_speed_error", "mode_phase_speed_error", "fitted_order"]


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


def acoustic_energy(p, u, scene: Scene, weights=None):
    """``E = sum_j w_j m (p_j^2 / (2 rho0^2 c0^2) + |u_j|^2 / 2)`` (J per unit cross-section in 1D).

    ``p``: (..., N) pressure (Pa); ``u``: (..., N, d) velocity (m/s);
    ``weights``: (N,) ``w_j`` (default 1; :func:`wall_weights` for the share
    of the particles on a wall that lies inside the domain).
    """
    m = scene.mass
    e = p**2 / (2 * scene.rho0**2 * scene.c0**2) + 0.5 * jnp.sum(u**2, axis=-1)
    return m * jnp.sum(e if weights is None else e * jnp.asarray(weights, e.dtype), axis=-1)


def wall_weights(scene: Scene, x0) -> np.ndarray:
    """(N,) the part of each particle inside the walls: 1/2 for one sitting on
    a rigid or soft wall (its mirror image is itself), 1/4 in a corner; 1 else.
    With these the energy of a walled domain is half that of the mirrored one."""
    x0 = np.asarray(x0, np.float64)
    w = np.ones(len(x0))
    for a, (pair, (lo, hi)) in enumerate(zip(scene.faces, scene.domain)):
        for kind, x in zip(pair, (lo, hi)):
            if kind in ("rigid", "soft"):
                w *= np.where(np.abs(x0[:, a] - x) < 1e-6 * scene.dx, 0.5, 1.0)
    return w


def reflected_energy(scene: Scene, result) -> float:
    """The energy outside the absorbing layers at the end of the run over the
    energy there at the start (:func:`acoustic_energy`): the fraction the
    layers reflected, once the waves have gone into them and whatever they
    sent back is out again (the ``absorber`` preset's end time)."""
    if scene.absorber is None:
        raise ValueError("reflected_energy: the scene has no absorbing layer")
    x0 = make_lattice(scene).x0
    out = np.nonzero(layer_depth(scene, x0) == 0)[0]
    p0, u0 = initial_fields(scene, x0)
    w = wall_weights(scene, x0)[out]
    e0 = acoustic_energy(p0[out], u0[out], scene, w)
    e1 = acoustic_energy(result.final.p[..., out], result.final.u[..., out, :], scene, w)
    return e1 / e0


def error_mask(scene: Scene, x0, is_source) -> np.ndarray:
    """Boolean (N,) mask of the particles in the error region (by initial
    position: ``error_region`` along axis 0; with radial pulses, the union of
    the discs or balls of radius ``c0 T + 4 sigma`` around their centres and
    those of their images across walls), source particles and absorbing
    layers excluded."""
    x0 = np.asarray(x0)
    x = x0[:, 0]
    mask = ~np.asarray(is_source)
    if scene.radial_pulses:
        inside = np.zeros(len(x), bool)
        for rp0 in scene.radial_pulses:
            R = scene.c0 * scene.end_time + 4 * rp0.sigma
            for rp, _ in images(scene, rp0):
                inside |= np.sum((x0 - np.asarray(rp.center)) ** 2, axis=1) <= R * R * (1 + 1e-12)
        mask &= inside
    if scene.absorber is not None:
        mask &= layer_depth(scene, x0) == 0
    if scene.error_region is not None:
        lo, hi = scene.error_region
        eps = 1e-9 * scene.dx
        mask &= (x >= lo - eps) & (x <= hi + eps)
    return mask


def scene_error_mask(scene: Scene) -> np.ndarray:
    """:func:`error_mask` of the scene's own lattice and source strips."""
    x0 = make_lattice(scene).x0
    return error_mask(scene, x0, make_sources(scene, x0).is_source)


def errors(scene: Scene, p, x, t, mask, idx=None) -> dict:
    """ε_pre, RMS (Pa), relative L2 and L∞/P of the pressure ``p`` (N,) at
    positions ``x`` (N, d) and time ``t`` against the theory, over ``mask``
    (N,) bool, or the particles ``idx`` (n,) int."""
    if idx is None:
        idx = np.nonzero(np.asarray(mask))[0]
    return _norms(scene, p[..., idx], theory_pressure(scene, x[..., idx, :], t))


def _norms(scene: Scene, pm, pth) -> dict:
    """The four error norms of the pressure ``pm`` against the theory ``pth``."""
    return {
        "eps_pre": eps_pre(pm, pth, scene.error_P),
        "rms": rms_error(pm, pth),
        "l2_rel": l2_relative(pm, pth),
        "linf": linf_over_P(pm, pth, scene.error_P),
    }


@functools.lru_cache(maxsize=64)
def _evaluator(scene: Scene):
    """The error mask's indices, the energy's weights and one compiled program
    of :func:`errors`, the theory's RMS and :func:`acoustic_energy` for
    ``scene`` (α_Π, β_Π zeroed: the theory does not depend on them).  One
    program, not the thirty-odd small ones the same arithmetic compiles op by
    op for every new particle count (about 1 s on XLA:CPU)."""
    mask = scene_error_mask(scene)
    idx = np.nonzero(mask)[0]
    w = wall_weights(scene, make_lattice(scene).x0) if scene.walls else None

    @jax.jit
    def f(p, x, u, t, idx, w):
        pth = theory_pressure(scene, x[..., idx, :], t)  # traced once: the norms and its RMS
        e = _norms(scene, p[..., idx], pth)
        e["theory_rms"] = jnp.sqrt(jnp.mean(pth ** 2))
        e["energy"] = acoustic_energy(p, u, scene, w)
        return e

    return f, idx, w


def evaluate(scene: Scene, result) -> dict:
    """ε_pre, RMS, L2, L∞ of a :class:`~jaxsph.solver.Result`'s final pressure
    against the theory, the final acoustic energy (walls: :func:`wall_weights`)
    and, with an absorbing layer, ``reflected_energy``, as Python floats."""
    f, idx, w = _evaluator(scene.static_key())
    e = {k: float(v) for k, v in f(result.final.p, result.final.x, result.final.u, result.t, idx, w).items()}
    th_rms = e.pop("theory_rms")
    out = {k: e[k] for k in ("eps_pre", "rms", "l2_rel", "linf")}
    if not th_rms > 1e-9 * scene.error_P:  # the theory is silence (an absorber): no relative error
        out["l2_rel"] = None
    out["energy"] = e["energy"]
    out["n_error"] = int(len(idx))
    if scene.absorber is not None:
        out["reflected_energy"] = float(reflected_energy(scene, result))
    return out


def phase_speed_error(scene: Scene, result) -> float:
    """Relative phase-speed error ``(c - c0)/c0`` of a pulse run: the shift of
    the theory that best aligns it with the final pressure (least squares
    over shifts of ±0.05 m, refined by a parabola), over ``c0 t``."""
    x = np.asarray(result.final.x[:, 0])
    p = np.asarray(result.final.p)
    t = float(result.t)
    shifts = np.linspace(-0.05, 0.05, 2001)
    err = [np.sum((p - theory_at(scene, x - s, t)) ** 2) for s in shifts]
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


def pipe_resonances(scene: Scene, result, n_modes: int = 8) -> list:
    """The resonances of a closed pipe (rigid walls at both ends of axis 0,
    length L) read from the first sensor's pressure: per mode n = 1..n_modes,
    the peak of the Hann-windowed spectrum within ``0.4 c0 / (2 L)`` of where
    the modes below put it (the first at ``c0 / (2 L)``, then each one spacing
    past the last found: dispersion shifts the higher modes by more than a
    spacing), with 8x zero padding, refined by a parabola through the log
    magnitudes; against the
    theory ``n c0 / (2 L)`` and against the scheme's own frequency from the
    dispersion analysis at ``k = n π / L`` (the pipe's modes are the lattice's
    cosines, so the only difference is the scheme's phase-speed error).

    Returns one dict per mode: ``n``, ``f_theory``, ``f_measured``,
    ``f_predicted`` (Hz), ``error`` (measured / theory − 1) and
    ``predicted_error`` (the analysis's phase-speed error)."""
    from .analysis import discrete_phase_error

    if scene.faces[0] != ("rigid", "rigid") or result.records is None or "sensors" not in result.records:
        raise ValueError("pipe_resonances: needs rigid walls at both ends of axis 0 and a sensor")
    lo, hi = scene.domain[0]
    L = hi - lo
    p = np.asarray(result.records["sensors"])[:, 0]
    t = np.asarray(result.record_times)
    f1 = scene.c0 / (2 * L)
    if len(t) < 16 or t[-1] < 8 / f1 * (1 - 1e-6):
        raise ValueError(f"pipe_resonances: the sensor record spans {t[-1]:.3g} s; the modes {f1:.4g} Hz apart need "
                         f"at least 8 periods of the first, {8 / f1:.3g} s (8 round trips of the pipe)")
    dt = float(t[1] - t[0])
    p = (p - p.mean()) * np.hanning(len(p))
    n_fft = 8 * int(2 ** np.ceil(np.log2(len(p))))
    spec = np.abs(np.fft.rfft(p, n_fft))
    freqs = np.fft.rfftfreq(n_fft, dt)
    df = freqs[1]
    out, found = [], [0.0]
    for n in range(1, n_modes + 1):
        f_th = n * f1
        guess = found[-1] + (found[-1] - found[-2] if len(found) > 2 else f1)
        sel = np.nonzero(np.abs(freqs - guess) < 0.4 * f1)[0]
        i = min(max(int(sel[int(np.argmax(spec[sel]))]), 1), len(spec) - 2)
        y0, y1, y2 = np.log(spec[i - 1 : i + 2])
        f_meas = freqs[i] + 0.5 * (y0 - y2) / (y0 - 2 * y1 + y2) * df
        found.append(float(f_meas))
        k_dx = n * np.pi / L * scene.dx
        pred = float(discrete_phase_error(scene.kernel, scene.h / scene.dx, scene.integrator, scene.courant,
                                          [[k_dx]], scene.dt_scale)[0])
        out.append(dict(n=n, f_theory=f_th, f_measured=float(f_meas), f_predicted=f_th * (1 + pred),
                        error=float(f_meas / f_th - 1), predicted_error=pred))
    return out
