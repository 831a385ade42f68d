"""Exact solutions of the compressible gas (docs/physics.md §12): the Riemann
problem of an ideal gas and Noh's planar implosion.

Knows nothing of SPH and works on numpy arrays (the exact solution is a
target, never differentiated through its parameters; its value at the
particles' positions is what an error norm compares with).  Re-exported by
:mod:`jaxsph.analytic`.

States are ``(rho, u, p)``: density (kg/m³), velocity (m/s), pressure (Pa);
the specific internal energy of an ideal gas is ``e = p / ((gamma - 1) rho)``
(J/kg).
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

__all__ = ["RiemannStar", "riemann_star", "riemann_sample", "noh_sample", "sod_exact"]


class RiemannStar(NamedTuple):
    """The star region of a Riemann problem: pressure ``p`` and velocity ``u``
    between the two nonlinear waves, the densities left and right of the
    contact, and the wave speeds (m/s): ``left`` is the shock speed or the
    rarefaction's (head, tail), likewise ``right``."""

    p: float
    u: float
    rho_left: float
    rho_right: float
    left: tuple
    right: tuple
    left_shock: bool
    right_shock: bool


def _wave(p, rho, pk, ck, gamma):
    """Toro's pressure function ``f_K(p)`` across one wave and its derivative:
    a shock where ``p > p_K`` (Rankine–Hugoniot), a rarefaction otherwise
    (isentropic).  Units: m/s and (m/s)/Pa."""
    if p > pk:
        a = 2.0 / ((gamma + 1.0) * rho)
        b = (gamma - 1.0) / (gamma + 1.0) * pk
        s = math.sqrt(a / (p + b))
        return (p - pk) * s, s * (1.0 - 0.5 * (p - pk) / (p + b))
    r = p / pk
    f = 2.0 * ck / (gamma - 1.0) * (r ** ((gamma - 1.0) / (2.0 * gamma)) - 1.0)
    return f, r ** (-(gamma + 1.0) / (2.0 * gamma)) / (rho * ck)


def riemann_star(left, right, gamma: float, tol: float = 1e-15, max_iter: int = 200) -> RiemannStar:
    """Solve the Riemann problem of an ideal gas exactly (Toro, *Riemann
    Solvers and Numerical Methods for Fluid Dynamics*, 3rd ed., ch. 4):
    Newton's method on ``f(p) = f_L(p) + f_R(p) + (u_R - u_L) = 0`` from the
    two-rarefaction guess, to ``|Δp| <= tol · p``.

    left, right: ``(rho, u, p)`` states; gamma: ratio of specific heats.
    ``ValueError`` where the data generate a vacuum (no star region)."""
    (rl, ul, pl), (rr, ur, pr) = map(lambda s: tuple(float(v) for v in s), (left, right))
    for name, (r, p) in (("left", (rl, pl)), ("right", (rr, pr))):
        if not (r > 0 and p > 0 and math.isfinite(r) and math.isfinite(p)):
            raise ValueError(f"riemann: the {name} state needs rho > 0 and p > 0; got rho={r!r}, p={p!r}")
    cl, cr = math.sqrt(gamma * pl / rl), math.sqrt(gamma * pr / rr)
    du = ur - ul
    if 2.0 * (cl + cr) / (gamma - 1.0) <= du:
        raise ValueError("riemann: the states generate a vacuum (2 (c_L + c_R)/(gamma - 1) <= u_R - u_L)")
    z = (gamma - 1.0) / (2.0 * gamma)
    p = ((cl + cr - 0.5 * (gamma - 1.0) * du) / (cl / pl**z + cr / pr**z)) ** (1.0 / z)  # two-rarefaction guess
    for _ in range(max_iter):
        fl, dl = _wave(p, rl, pl, cl, gamma)
        fr, dr = _wave(p, rr, pr, cr, gamma)
        step = (fl + fr + du) / (dl + dr)
        p_new = max(p - step, 1e-3 * p)
        if abs(p_new - p) <= tol * p:
            p = p_new
            break
        p = p_new
    else:  # pragma: no cover - Newton on this convex function converges in a few steps
        raise RuntimeError("riemann: Newton's method did not converge")
    fl, _ = _wave(p, rl, pl, cl, gamma)
    fr, _ = _wave(p, rr, pr, cr, gamma)
    u = 0.5 * (ul + ur) + 0.5 * (fr - fl)
    g1, g2 = (gamma - 1.0) / (gamma + 1.0), (gamma + 1.0) / (2.0 * gamma)

    def side(rk, uk, pk, ck, sign):
        if p > pk:  # shock
            rho = rk * (p / pk + g1) / (g1 * p / pk + 1.0)
            speed = uk + sign * ck * math.sqrt(g2 * p / pk + (gamma - 1.0) / (2.0 * gamma))
            return rho, (speed,), True
        rho = rk * (p / pk) ** (1.0 / gamma)
        c_star = ck * (p / pk) ** z
        return rho, (uk + sign * ck, u + sign * c_star), False

    rho_l, wl, sl = side(rl, ul, pl, cl, -1.0)
    rho_r, wr, sr = side(rr, ur, pr, cr, +1.0)
    return RiemannStar(p, u, rho_l, rho_r, wl, wr, sl, sr)


def riemann_sample(left, right, gamma: float, x, t: float, x0: float = 0.0, star: RiemannStar | None = None,
                   derivative: bool = False):
    """The exact solution ``(rho, u, p)`` at positions ``x`` (m, any shape) and
    time ``t > 0`` (s) of the Riemann problem with its diaphragm at ``x0``;
    three arrays of ``x``'s shape.  ``star``: the solved star region (solved
    here if not given).  derivative: also return ``(drho/dx, du/dx, dp/dx)``
    (zero on the plateaus, the fan's own inside a rarefaction; the jumps'
    delta functions are left out: the derivative almost everywhere)."""
    if t <= 0:
        raise ValueError(f"t: the exact solution is sampled at t > 0; got {t!r}")
    s = riemann_star(left, right, gamma) if star is None else star
    (rl, ul, pl), (rr, ur, pr) = left, right
    xi = (np.asarray(x, np.float64) - x0) / t
    rho, u, p = (np.empty_like(xi) for _ in range(3))
    drho, du, dp = (np.zeros_like(xi) for _ in range(3))
    g1 = (gamma - 1.0) / (gamma + 1.0)

    def fill(mask, r, v, q):
        rho[mask], u[mask], p[mask] = r, v, q

    for sign, (rk, uk, pk), rho_s, waves, shock in ((-1.0, (rl, ul, pl), s.rho_left, s.left, s.left_shock),
                                                    (+1.0, (rr, ur, pr), s.rho_right, s.right, s.right_shock)):
        side = (xi < s.u) if sign < 0 else (xi >= s.u)
        ck = math.sqrt(gamma * pk / rk)
        if shock:
            outside = side & (sign * (xi - waves[0]) > 0)
            fill(outside, rk, uk, pk)
            fill(side & ~outside, rho_s, s.u, s.p)
            continue
        head, tail = waves
        outside = side & (sign * (xi - head) > 0)
        star_part = side & (sign * (xi - tail) <= 0)
        fan = side & ~outside & ~star_part
        fill(outside, rk, uk, pk)
        fill(star_part, rho_s, s.u, s.p)
        # inside the fan (Toro 4.56, 4.63): the characteristics through the origin
        c = 2.0 / (gamma + 1.0) * ck - sign * g1 * (uk - xi[fan])
        rho[fan] = rk * (c / ck) ** (2.0 / (gamma - 1.0))
        u[fan] = 2.0 / (gamma + 1.0) * (-sign * ck + 0.5 * (gamma - 1.0) * uk + xi[fan])
        p[fan] = pk * (c / ck) ** (2.0 * gamma / (gamma - 1.0))
        dc = sign * g1 / t  # dc/dx in the fan
        drho[fan] = rho[fan] * 2.0 / (gamma - 1.0) * dc / c
        du[fan] = 2.0 / (gamma + 1.0) / t
        dp[fan] = p[fan] * 2.0 * gamma / (gamma - 1.0) * dc / c
    if derivative:
        return rho, u, p, drho, du, dp
    return rho, u, p


def noh_sample(x, t: float, gamma: float = 5.0 / 3.0, rho0: float = 1.0, u0: float = 1.0, p0: float = 0.0,
               derivative: bool = False):
    """Noh's planar problem: two cold streams ``u = -u0 sign(x)`` meeting at
    ``x = 0`` (the plane of symmetry acts as a rigid wall).  A shock leaves the
    plane at speed ``D = (gamma - 1) u0 / 2`` (1/3 for gamma = 5/3); behind it
    the gas is at rest with, from mass and momentum across the shock in the
    strong-shock limit ``p0 -> 0``, ``rho1 = rho0 (u0 + D)/D`` (4) and
    ``p1 = rho0 u0 (u0 + D)`` (4/3 for rho0 = u0 = 1).  Ahead of it the streams
    are untouched (planar: ``rho = rho0``, ``p = p0``).  Returns ``(rho, u, p)``
    at ``x`` (m) and ``t`` (s); ``derivative`` as :func:`riemann_sample`."""
    x = np.asarray(x, np.float64)
    d = 0.5 * (gamma - 1.0) * u0
    inside = np.abs(x) < d * t
    rho = np.where(inside, rho0 * (u0 + d) / d, rho0)
    u = np.where(inside, 0.0, -u0 * np.sign(x))
    p = np.where(inside, rho0 * u0 * (u0 + d), p0)
    if derivative:  # piecewise constant: zero almost everywhere
        return rho, u, p, *(np.zeros_like(x) for _ in range(3))
    return rho, u, p


def sod_exact(x, t: float):
    """Sod's tube (γ = 1.4, (1, 0, 1) | (0.125, 0, 0.1), diaphragm at 0): a
    convenience over :func:`riemann_sample`."""
    return riemann_sample((1.0, 0.0, 1.0), (0.125, 0.0, 0.1), 1.4, x, t)
