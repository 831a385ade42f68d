"""A finite-amplitude sine that steepens into a shock (docs/physics.md §13): its exact
solution before the shock (Fubini's series, and the implicit simple-wave solution it sums) and
after it (the weak-shock solution), their harmonic amplitudes, and the sawtooth's amplitude.

The wave: in a periodic box of one wavelength λ (k = 2π/λ), a right-going simple wave that
starts as ``u = u0 sin(kx)``.  Each value of u travels at ``c0 + β u`` (β the coefficient of
nonlinearity: (γ + 1)/2 for the isentropic gas, 1 for the linear equation of state), so in the
phase ``ξ = k (x − c0 t)`` (the frame moving at c0) and the time ``σ = t/t_s``,
``t_s = 1/(β k u0)`` (the shock-formation time), ``w = u/u0`` solves

    w = sin(ξ − σ w),

single-valued for σ < 1.  Parameterised by ``φ = ξ − σ w``: ``ξ = φ + σ sin φ``,
``w = sin φ``.  For σ > 1 the parameterisation folds over; the weak-shock solution keeps the
branch through ``ξ = 0`` and puts the shock where u falls through zero, at ``ξ = ±π`` (the
equal-area rule, by the sine's symmetry), where the branch ends at ``φ*``, the root in (0, π] of
``φ + σ sin φ = π`` (π itself for σ <= 1): the shock jumps from ``u0 sin φ*`` to ``−u0 sin φ*``.

numpy, float64; scipy for the Bessel functions of Fubini's series.
"""
from __future__ import annotations

import numpy as np

__all__ = ["shock_formation_time", "sawtooth_phase", "sawtooth_amplitude", "simple_wave", "fubini",
           "fubini_harmonics", "wave_harmonics", "harmonics_of", "riemann_invariant_state", "riemann_part", "harmonic_magnitudes",
           "driven_wave", "fubini_retarded"]


def shock_formation_time(u0: float, k: float, beta: float) -> float:
    """``t_s = 1/(β k u0)`` (s): the time a sine of velocity amplitude u0 (m/s) and wavenumber k
    (1/m) takes to form a shock, nonlinearity β (dimensionless)."""
    if not (u0 > 0 and k > 0 and beta > 0):
        raise ValueError(f"shock_formation_time: u0, k and beta must be > 0; got {u0!r}, {k!r}, {beta!r}")
    return 1.0 / (beta * k * u0)


def sawtooth_phase(sigma: float) -> float:
    """``φ*``: the root in (0, π] of ``φ + σ sin φ = π`` (π for σ <= 1), where the branch of the
    weak-shock solution ends at the shock.  Bisection to round-off (the left side is
    increasing on the bracket)."""
    sigma = float(sigma)
    if sigma < 0:
        raise ValueError(f"sigma: must be >= 0; got {sigma!r}")
    if sigma <= 1.0:
        return float(np.pi)
    lo, hi = 0.0, np.pi - np.arccos(1.0 / sigma)  # f increases on [0, π − arccos(1/σ)], f(hi) >= π
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid + sigma * np.sin(mid) < np.pi:
            lo = mid
        else:
            hi = mid
        if hi - lo < 1e-16:
            break
    return 0.5 * (lo + hi)


def sawtooth_amplitude(sigma: float) -> float:
    """The shock's amplitude over u0 (the jump is twice it): ``sin φ*`` (0 before the shock
    forms: there is none), tending to ``π/(1 + σ)``."""
    return 0.0 if sigma <= 1.0 else float(np.sin(sawtooth_phase(sigma)))


def _phi_of_xi(xi, sigma: float):
    """φ in [0, φ*] with ``φ + σ sin φ = ξ`` for ξ in [0, π]: bisection (vectorised), then two
    Newton steps."""
    xi = np.asarray(xi, np.float64)
    top = sawtooth_phase(sigma)
    lo, hi = np.zeros_like(xi), np.full_like(xi, top)
    for _ in range(64):
        mid = 0.5 * (lo + hi)
        below = mid + sigma * np.sin(mid) < xi
        lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
    phi = 0.5 * (lo + hi)
    for _ in range(2):
        d = 1.0 + sigma * np.cos(phi)
        step = np.where(np.abs(d) > 1e-3, (phi + sigma * np.sin(phi) - xi) / np.where(d == 0, 1, d), 0.0)
        phi = np.clip(phi - step, 0.0, top)
    return phi


def simple_wave(xi, sigma: float, derivative: bool = False):
    """``u/u0`` of the exact solution at phases ``xi = k (x − c0 t)`` (any shape, radians) and
    time σ: the implicit solution before the shock, the weak-shock solution after it (the value
    at ``ξ = ±π`` itself, on the shock, is 0: the jump's mean).  derivative: also ``dw/dξ =
    cos φ/(1 + σ cos φ)`` (the shock's delta function left out: almost everywhere)."""
    xi = np.asarray(xi, np.float64)
    z = np.mod(xi + np.pi, 2 * np.pi) - np.pi                   # (−π, π]
    s = np.sign(z)
    a = np.abs(z)
    phi = _phi_of_xi(np.minimum(a, np.pi), float(sigma))
    w = np.where(a >= np.pi, 0.0, s * np.sin(phi))
    if not derivative:
        return w
    d = 1.0 + sigma * np.cos(phi)
    return w, np.where((a >= np.pi) | (d <= 0), 0.0, np.cos(phi) / np.where(d <= 0, 1.0, d))


def fubini(xi, sigma: float, n_terms: int = 200):
    """Fubini's series ``u/u0 = Σ_n (−1)^(n+1) 2 J_n(nσ)/(nσ) sin(nξ)`` (σ < 1; the sum of its
    first ``n_terms`` harmonics; at σ = 0 the sine itself)."""
    if not 0 <= sigma < 1:
        raise ValueError(f"sigma: Fubini's series holds before the shock, 0 <= sigma < 1; got {sigma!r}")
    xi = np.asarray(xi, np.float64)
    b = fubini_harmonics(sigma, n_terms)
    n = np.arange(1, n_terms + 1)
    return np.sin(np.multiply.outer(xi, n)) @ b


def fubini_harmonics(sigma: float, n: int = 10):
    """Fubini's amplitudes ``B_m = (−1)^(m+1) 2 J_m(mσ)/(mσ)``, m = 1..n (σ < 1): (n,)."""
    from scipy.special import jv

    m = np.arange(1, n + 1)
    if sigma == 0:
        return np.where(m == 1, 1.0, 0.0)
    return (-1.0) ** (m + 1) * 2.0 * jv(m, m * sigma) / (m * sigma)


def wave_harmonics(sigma: float, n: int = 10, nodes: int = 400):
    """The exact solution's sine amplitudes ``B_m = (1/π) ∫ w sin(mξ) dξ`` over one period,
    m = 1..n, at any σ (before the shock Fubini's, after it the weak-shock solution's): by
    Gauss-Legendre quadrature in φ over the smooth branch, ``B_m = (2/π) ∫_0^φ* sin φ
    sin(m(φ + σ sin φ)) (1 + σ cos φ) dφ``: (n,)."""
    top = sawtooth_phase(sigma)
    t, wt = np.polynomial.legendre.leggauss(nodes)
    phi = 0.5 * top * (t + 1.0)
    wt = 0.5 * top * wt
    m = np.arange(1, n + 1)[:, None]
    f = np.sin(phi) * np.sin(m * (phi + sigma * np.sin(phi))) * (1.0 + sigma * np.cos(phi))
    return (2.0 / np.pi) * f @ wt


def harmonics_of(xi, w, n: int = 10):
    """Sine amplitudes ``B_m`` (m = 1..n) of samples ``w`` at phases ``xi`` ((N,), one period,
    unevenly spaced allowed: the trapezoidal rule on the sorted, periodically closed samples,
    exact to round-off for a band-limited field on an even grid)."""
    xi = np.mod(np.asarray(xi, np.float64), 2 * np.pi)
    order = np.argsort(xi)
    x, f = xi[order], np.asarray(w, np.float64)[order]
    x = np.concatenate([x, [x[0] + 2 * np.pi]])
    f = np.concatenate([f, [f[0]]])
    m = np.arange(1, n + 1)[:, None]
    g = f[None, :] * np.sin(m * x[None, :])
    return (1.0 / np.pi) * np.sum(0.5 * (g[:, 1:] + g[:, :-1]) * np.diff(x)[None, :], axis=1)


def harmonic_magnitudes(theta, w, n: int = 10):
    """Magnitudes ``|c_m| = |(1/π) ∫ w e^(−imθ) dθ|`` (m = 1..n) of samples ``w`` at phases
    ``theta`` ((N,), one period): :func:`harmonics_of`'s rule on both the sine and the cosine,
    so a shift of phase does not change them.  For ``w = Σ B_m sin(mθ)``, ``|B_m|``."""
    b = harmonics_of(theta, w, n)
    a = np.array([harmonics_of(np.asarray(theta, np.float64) + np.pi / (2 * m), w, n)[m - 1]
                  for m in range(1, n + 1)])
    return np.hypot(a, b)


def riemann_invariant_state(u, eos: str, c0: float, rho0: float, gamma: float = 1.4, p0: float = 0.0):
    """The density and pressure of a right-going simple wave of velocity u (m/s), from its
    Riemann invariant: isentropic ``c = c0 + (γ − 1) u/2``, ``ρ = ρ0 (c/c0)^(2/(γ−1))``,
    ``p = p0 (ρ/ρ0)^γ``; linear (``p = c0² (ρ − ρ0)``) ``ρ = ρ0 exp(u/c0)``.  Returns
    ``(ρ, p)`` (kg/m³, Pa); for the linear EOS p is the perturbation."""
    u = np.asarray(u, np.float64)
    if eos == "isentropic":
        c = c0 + 0.5 * (gamma - 1.0) * u
        rho = rho0 * (c / c0) ** (2.0 / (gamma - 1.0))
        return rho, p0 * (rho / rho0) ** gamma
    if eos == "linear":
        rho = rho0 * np.exp(u / c0)
        return rho, c0 * c0 * (rho - rho0)
    raise ValueError(f"eos: 'isentropic' or 'linear'; got {eos!r}")


def riemann_part(rho, eos: str, c0: float, rho0: float, gamma: float = 1.4):
    """The density's part of the right-going Riemann invariant ``J+ = u + R(ρ)``,
    ``R(ρ) = ∫_ρ0^ρ c/ρ' dρ'`` (m/s): linear EOS ``c0 ln(ρ/ρ0)``; isentropic
    ``2 (c − c0)/(γ − 1)``, ``c = c0 (ρ/ρ0)^((γ−1)/2)``.  A simple wave has ``u = R(ρ)``."""
    rho = np.asarray(rho, np.float64)
    if eos == "isentropic":
        return 2.0 * c0 * np.expm1(0.5 * (gamma - 1.0) * np.log(rho / rho0)) / (gamma - 1.0)
    if eos == "linear":
        return c0 * np.log(rho / rho0)
    raise ValueError(f"eos: 'isentropic' or 'linear'; got {eos!r}")


def driven_wave(x, t, u_edge: float, omega: float, c0: float, beta: float, emitted=None, iterations: int = 90):
    """The exact simple wave a driven boundary launches into gas at rest (docs/physics.md §13).

    The boundary (the source strip's inner edge, a Lagrangian point) starts at x = 0 at t = 0
    and moves with ``u_e(τ) = u_edge sin(ωτ)``, so it sits at ``X_e(τ) = (u_edge/ω)(1 − cos ωτ)``;
    it emits the velocity ``u_b(τ) = emitted(τ)`` (m/s; default ``u_e(τ)``), which the gas
    carries unchanged along the characteristic ``x = X_e(τ) + (c0 + β u_b(τ))(t − τ)`` (exact
    for a simple wave: the isentropic gas's ``c + u`` is ``c0 + (γ+1)u/2``, the linear EOS's
    ``c0 + u``).  For each (x, t) the emission time τ ∈ [0, t] is found by bisection (the
    characteristic's position falls monotonically with τ until characteristics cross, at about
    ``x̄ = c0²/(β ω u_edge)``).  x, t: broadcastable arrays (m, s).  Returns ``(u, tau, ok)``:
    u (m/s; 0 ahead of the front ``x ≥ c0 t``), τ (s), and ``ok`` False where the point lies
    behind the boundary or past the crossing of characteristics (there the wave has shocked)."""
    x, t = np.broadcast_arrays(np.asarray(x, np.float64), np.asarray(t, np.float64))
    ub = (lambda tau: u_edge * np.sin(omega * tau)) if emitted is None else emitted

    def pos(tau):
        return u_edge / omega * (1.0 - np.cos(omega * tau)) + (c0 + beta * ub(tau)) * (t - tau)

    lo, hi = np.zeros_like(t), t.copy()          # pos(lo) = c0 t >= x >= pos(hi) = X_e(t)
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        right = pos(mid) >= x
        lo, hi = np.where(right, mid, lo), np.where(right, hi, mid)
    tau = 0.5 * (lo + hi)
    ahead = x >= c0 * t
    tau = np.where(ahead, 0.0, tau)
    u = np.where(ahead, 0.0, ub(tau))
    eps = 1e-7 / omega
    slope = (pos(tau + eps) - pos(tau - eps)) / (2 * eps)
    behind = x < u_edge / omega * (1.0 - np.cos(omega * t))
    ok = ahead | (~behind & (slope < 0) & (np.abs(pos(tau) - x) <= 1e-9 * (1.0 + np.abs(x))))
    return u, tau, ok


def fubini_retarded(x, t, u0: float, omega: float, c0: float, beta: float, n_terms: int = 200):
    """Fubini's solution for a boundary driven at ``u0 sin(ωt)``, in retarded time
    ``θ = ω (t − x/c0)`` and distance ``σ = x/x̄``, ``x̄ = c0²/(β ω u0)``:
    ``u/u0 = Σ_n 2 J_n(nσ)/(nσ) sin(nθ)`` (0 ahead of the front θ < 0; σ < 1).  It solves
    ``w = sin(θ + σ w)``, the driven wave to first order in the Mach number u0/c0 (the boundary's
    displacement and ``1/(c0 + β u) ≈ (1 − β u/c0)/c0`` dropped).  Returns u (m/s)."""
    from scipy.special import jv

    x, t = np.broadcast_arrays(np.asarray(x, np.float64), np.asarray(t, np.float64))
    sigma = x * beta * omega * u0 / c0**2
    if np.any(sigma >= 1):
        raise ValueError(f"x: Fubini's series holds before the shock, x < x_bar = {c0**2 / (beta * omega * u0):.4g} m; "
                         f"got x up to {float(np.max(x)):.4g} m")
    theta = omega * (t - x / c0)
    n = np.arange(1, n_terms + 1)
    s = np.maximum(sigma, 1e-300)[..., None]
    b = np.where(sigma[..., None] > 0, 2.0 * jv(n, n * s) / (n * s), (n == 1).astype(np.float64))
    return np.where(theta < 0, 0.0, u0 * np.sum(b * np.sin(theta[..., None] * n), axis=-1))
