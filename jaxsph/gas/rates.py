"""The compressible gas's SPH rates (docs/physics.md §12), each equation in one
function, and :func:`make_rates`, which composes the ones a scene declares.

Shapes: per-particle arrays are ``(N,)``; pair arrays are ``(R, M)``: rows
of M neighbour slots, each row one particle's (:mod:`jaxsph.gas.neighbours`:
a near row per particle, and far rows for the few that reach further),
invalid slots carry zero kernel weight.  ``Σ_j`` is ``nb.sum`` (the rows'
sums added into their particles); a row particle's value is ``nb.own(a)``
``(R, 1)``, its neighbours' ``nb.of(a)``.  Units:
SI throughout (positions m, ρ kg/m³, u m/s, p Pa, e J/kg, h m).  The gather
convention: ``G_ij(h) = ∂W(|x_i − x_j|, h)/∂x_i`` (m⁻², in 1D) with either
particle's h; ``Ḡ_ij`` their mean.

What is compiled follows the scene: the energy equation only for an ideal
gas, Ω_i only with adaptive h, the summation only with summation density, the
switch and the conductivity only where declared; each inside its own
``jax.named_scope`` (the tests read the names in the jaxpr).
"""
from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from .neighbours import SKIN, neighbours, skin_exceeded
from .scene import GasScene

__all__ = ["GasParams", "smoothing_length", "kernel_terms", "summation_density", "grad_h_omega", "continuity_rate",
           "momentum_rate", "energy_rate", "monaghan_pi", "switch_rate", "conductivity_rate", "make_rates",
           "FAR"]

#: distance given to invalid pair slots (m): every kernel is zero there.
FAR = 1e30


class GasParams(NamedTuple):
    """Traced inputs of a gas run (changing them never recompiles).

    alpha, beta: Monaghan α_Π, β_Π (with the switch, β_Π is the value at α_max).
    dt: the time step (s).  alpha_min, alpha_max, ell: the switch's (None without it).
    alpha_u: artificial conductivity's coefficient (None without it)."""

    alpha: jax.Array
    beta: jax.Array
    dt: jax.Array
    alpha_min: jax.Array | None = None
    alpha_max: jax.Array | None = None
    ell: jax.Array | None = None
    alpha_u: jax.Array | None = None


def smoothing_length(eta, m, rho):
    """``h_i = η m_i/ρ_i`` (1D; ``η (m_i/ρ_i)^(1/d)`` in d dimensions): (N,) m."""
    return eta * m / rho


class KernelTerms(NamedTuple):
    """Pair kernel values, ``(R, M)``: ``W_i = W(r_ij, h_i)`` (m⁻¹),
    ``G_i = ∂W(r_ij, h_i)/∂x_i`` and ``G_j`` the same with h_j (m⁻²),
    ``D = ½ (W'(r, h_i) + W'(r, h_j))`` (m⁻², ≤ 0), ``dWdh_i = ∂W(r_ij, h_i)/∂h`` (m⁻²)."""

    W_i: jax.Array
    G_i: jax.Array
    G_j: jax.Array
    D: jax.Array
    dWdh_i: jax.Array


def kernel_terms(kernel, dx, valid, h_i, h_j, need_w: bool) -> KernelTerms:
    """The kernel at each pair: ``dx = x_i − x_j`` (R, M) m, ``h_i`` (R, 1),
    ``h_j`` (R, M).  ``W(r, h) = c₁ w(r/h)/h``, ``∂W/∂h = −c₁ (w + q w′)/h²``
    (1D).  Invalid slots are placed at :data:`FAR` (zero weight)."""
    r = jnp.where(valid, jnp.abs(dx), FAR)
    c1 = kernel.norms[0]
    unit = jnp.sign(dx)
    dw_i = c1 * kernel.dw(r / h_i) / h_i**2
    dw_j = c1 * kernel.dw(r / h_j) / h_j**2
    W_i = dWdh = None
    if need_w:
        q = r / h_i
        w = kernel.w(q)
        W_i = c1 * w / h_i
        dWdh = -c1 * (w + q * kernel.dw(q)) / h_i**2
    return KernelTerms(W_i, dw_i * unit, dw_j * unit, 0.5 * (dw_i + dw_j), dWdh)


def summation_density(nb, m_j, W_i, m, h, kernel):
    """``ρ_i = Σ_j m_j W(r_ij, h_i) + m_i W(0, h_i)`` (kg/m³): (N,)."""
    return nb.sum(m_j * W_i) + m * kernel.norms[0] * kernel.w(jnp.zeros_like(h)) / h


def grad_h_omega(nb, m_j, dWdh_i, m, rho, h, kernel):
    """The grad-h term ``Ω_i = 1 − (∂h_i/∂ρ_i) Σ_j m_j ∂W_ij(h_i)/∂h_i`` with
    ``∂h/∂ρ = −h/(d ρ)`` (the self term included): dimensionless (N,)."""
    self_dwdh = -m * kernel.norms[0] * kernel.w(jnp.zeros_like(h)) / h**2
    s = nb.sum(m_j * dWdh_i) + self_dwdh
    return 1.0 + h / rho * s


def continuity_rate(nb, m_j, u_ij, G_i, omega):
    """``dρ_i/dt = (1/Ω_i) Σ_j m_j u_ij G_ij(h_i)`` (kg/m³/s): (N,); Ω = 1 with fixed h."""
    return nb.sum(m_j * u_ij * G_i) / omega


def monaghan_pi(vr, r2, h_bar, c_bar, rho_bar, alpha_ij, beta_ij):
    """Monaghan (1992): ``Π_ij = (−α c̄ μ + β μ²)/ρ̄`` where ``u_ij·r_ij < 0``, else 0;
    ``μ = h̄ u_ij·r_ij/(r² + φ²)``, ``φ = 0.1 h̄``.  vr = u_ij·r_ij (m²/s), r2 (m²),
    h̄ (m), c̄ (m/s), ρ̄ (kg/m³); α, β dimensionless.  Returns (R, M) in m⁵/(kg s²)."""
    mu = h_bar * vr / (r2 + 0.01 * h_bar**2)
    return jnp.where(vr < 0.0, (-alpha_ij * c_bar * mu + beta_ij * mu * mu) / rho_bar, 0.0)


def momentum_rate(nb, m_j, P_i, P_j, pi, G_i, G_j):
    """``du_i/dt = −Σ_j m_j (P_i G_ij(h_i) + P_j G_ij(h_j) + Π_ij Ḡ_ij)`` with
    ``P = p/(Ω ρ²)`` (m/s²): (N,).  Antisymmetric in i, j: momentum is conserved."""
    return -nb.sum(m_j * (P_i * G_i + P_j * G_j + pi * 0.5 * (G_i + G_j)))


def energy_rate(nb, form, m_j, u_ij, P, P_i, P_j, pi, G_i, G_j):
    """The thermal-energy equation (J/kg/s), (N,):
    ``symmetric`` (the reading): ``de_i/dt = ½ Σ_j m_j (P_i G_i + P_j G_j + Π Ḡ) u_ij``;
    ``asymmetric``: ``de_i/dt = P_i Σ_j m_j u_ij G_i + ½ Σ_j m_j Π u_ij Ḡ``.
    Both conserve the total energy with :func:`momentum_rate`.  P: (N,), P_i = ``nb.own(P)``."""
    visc = 0.5 * nb.sum(m_j * pi * 0.5 * (G_i + G_j) * u_ij)
    if form == "symmetric":
        return 0.5 * nb.sum(m_j * (P_i * G_i + P_j * G_j) * u_ij) + visc
    return P * nb.sum(m_j * u_ij * G_i) + visc


def switch_rate(alpha, alpha_min, alpha_max, ell, c, h, div_u):
    """Morris & Monaghan (1997): ``dα_i/dt = −(α_i − α_min) ℓ c_i/h_i + max(−∇·u_i, 0)(α_max − α_i)`` (1/s), (N,)."""
    return -(alpha - alpha_min) * ell * c / h + jnp.maximum(-div_u, 0.0) * (alpha_max - alpha)


def conductivity_rate(nb, m_j, alpha_u, p_i, p_j, rho_bar, e_i, e_j, D):
    """Price (2008): ``de_i/dt = Σ_j m_j α_u v_u (e_i − e_j) W′_ij/ρ̄_ij``,
    ``v_u = sqrt(|p_i − p_j|/ρ̄)`` (J/kg/s), (N,); ``W′ ≤ 0``: heat flows to the colder particle."""
    v_u = jnp.sqrt(jnp.abs(p_i - p_j) / rho_bar + 1e-300)
    return nb.sum(m_j * alpha_u * v_u * (e_i - e_j) * D / rho_bar)


#: Newton iterations of the adaptive h–ρ fixed point per evaluation, from the last density
#: (Sod, 360 particles: within 1.2e-9 kg/m³ of five iterations' density at the end; docs/physics.md §12).
SUMMATION_NEWTON = 3


def make_rates(scene: GasScene, m, h_fixed, live):
    """The rate function of the scene: ``f(state, params, whole_window=False) -> (rates, derived)``.

    state: dict of (N,) arrays — ``x``, ``u``; ``rho`` (continuity density, or
    the last summation density with adaptive h, where it starts the h–ρ
    iteration); ``e`` (ideal gas); ``alpha`` (switch).  rates: the time
    derivatives of the integrated quantities (``u``, and ``rho``, ``e``,
    ``alpha`` as declared; the integrator drifts ``x`` with ``u``), zero on the
    frozen reservoir particles (``live`` = 0).  derived: ``rho``, ``p``, ``c``, ``h`` at this evaluation,
    and the pairs' own account: ``n_far`` (particles that needed far rows) and ``h_past_skin`` ((N,) bool:
    an h grown past the far selection's skin, :func:`~jaxsph.gas.neighbours.skin_exceeded`).
    whole_window: every particle holds the whole window (no far rows; the run's first evaluation,
    whose summation density may move h past the far selection's skin: the initial density is
    the states', not yet the particles' own sum).
    m, h_fixed, live: (N,) masses (kg/m²: per unit cross-section in 1D), fixed
    smoothing lengths (m; unused with adaptive h) and the live mask."""
    kernel = scene.kernel_obj
    eos = scene.eos
    window, near, capacity = scene.n_window, scene.n_near, scene.n_far_capacity
    reach = kernel.support * SKIN
    adaptive = scene.h == "adaptive"
    summation = scene.density == "summation"
    switch = scene.switch is not None
    conduct = scene.alpha_u is not None
    energy = eos.energy

    def rates(state, params: GasParams, whole_window: bool = False):
        x, u = state["x"], state["u"]
        h_start = smoothing_length(scene.eta, m, state["rho"]) if adaptive else h_fixed
        nb = neighbours(x, h_start, window, window if whole_window else near, capacity, reach)
        valid, of, own = nb.valid, nb.of, nb.own
        dx = own(x) - of(x)
        m_j = jnp.where(valid, of(m), 0.0)

        def terms(h, need_w):
            return kernel_terms(kernel, dx, valid, own(h), of(h), need_w)

        if summation:
            with jax.named_scope("summation"):
                if adaptive:
                    rho = state["rho"]
                    for _ in range(SUMMATION_NEWTON):
                        h = smoothing_length(scene.eta, m, rho)
                        kt = terms(h, True)
                        f = rho - summation_density(nb, m_j, kt.W_i, m, h, kernel)
                        rho = rho - f / grad_h_omega(nb, m_j, kt.dWdh_i, m, rho, h, kernel)
                else:
                    kt0 = terms(h_fixed, True)
                    rho = summation_density(nb, m_j, kt0.W_i, m, h_fixed, kernel)
                rho = jnp.where(live > 0, rho, state["rho"])
        else:
            rho = state["rho"]
        h = smoothing_length(scene.eta, m, rho) if adaptive else h_fixed
        kt = terms(h, adaptive)
        if adaptive:
            with jax.named_scope("grad_h"):
                omega = grad_h_omega(nb, m_j, kt.dWdh_i, m, rho, h, kernel)
        else:
            omega = jnp.ones_like(rho)
        with jax.named_scope("eos"):
            p = eos.pressure(rho, state.get("e"))
            c = eos.sound_speed(rho, p)
        u_ij = own(u) - of(u)
        rho_bar = 0.5 * (own(rho) + of(rho))
        with jax.named_scope("viscosity"):
            h_bar = 0.5 * (own(h) + of(h))
            c_bar = 0.5 * (own(c) + of(c))
            if switch:
                a_ij = 0.5 * (own(state["alpha"]) + of(state["alpha"]))
                b_ij = params.beta * a_ij / params.alpha_max
            else:
                a_ij, b_ij = params.alpha, params.beta
            pi = jnp.where(valid, monaghan_pi(u_ij * dx, dx * dx, h_bar, c_bar, rho_bar, a_ij, b_ij), 0.0)
        P = p / (omega * rho * rho)
        P_i, P_j = own(P), of(P)
        out = {"u": momentum_rate(nb, m_j, P_i, P_j, pi, kt.G_i, kt.G_j)}
        need_div = switch or not summation
        if need_div:
            drho = continuity_rate(nb, m_j, u_ij, kt.G_i, omega)
            if not summation:
                out["rho"] = drho
        if energy:
            with jax.named_scope("energy"):
                de = energy_rate(nb, scene.energy, m_j, u_ij, P, P_i, P_j, pi, kt.G_i, kt.G_j)
                if conduct:
                    with jax.named_scope("conductivity"):
                        e = state["e"]
                        de = de + conductivity_rate(nb, m_j, params.alpha_u, own(p), of(p), rho_bar,
                                                    own(e), of(e), kt.D)
                out["e"] = de
        if switch:
            with jax.named_scope("switch"):
                out["alpha"] = switch_rate(state["alpha"], params.alpha_min, params.alpha_max, params.ell, c, h,
                                           -drho / rho)
        out = {k: v * live for k, v in out.items()}
        # only the summation's Newton steps change h within an evaluation; otherwise the selection's h is the final one
        missed = skin_exceeded(h_start, h, nb) if (summation and adaptive) else jnp.zeros(x.shape, bool)
        return out, {"rho": rho, "p": p, "c": c, "h": h, "n_far": nb.n_far, "h_past_skin": missed}

    return rates
