"""Finite-amplitude sound that steepens into a shock (docs/physics.md §13): a right-going
sine of velocity amplitude u0 in a periodic box of one wavelength, its exact solution
(:mod:`jaxsph.exact_wave`: Fubini's before the shock, the weak-shock solution after it), and
the SPH forms that carry it.

The perturbation is what is evolved: the density as ``δρ = ρ − ρ0`` and the pressure as
``δp = p(ρ0 + δρ) − P0`` (the isentropic gas's through ``expm1``/``log1p``), so that a 0.1 m/s
wave (δρ/ρ0 ~ 3e-4) keeps its digits in float32 as well.  Two momentum and continuity forms,
each a scene setting (``form``):

- ``consistent`` (the default): first-order consistent,
  ``du_i/dt = −(1/ρ_i) Σ_j V_j (p_j − p_i) g̃_ij``, ``dρ_i/dt = −ρ_i Σ_j V_j (u_j − u_i) g̃_ij``,
  ``V_j = m_j/ρ_j``, ``g̃_ij = ∂W_ij/∂x_i / L_i``, ``L_i = Σ_j V_j (x_j − x_i) ∂W_ij/∂x_i`` (so
  a linear field's gradient is exact): only pressure *differences* enter;
- ``symmetric``: today's gas form, ``du_i/dt = −Σ_j m_j (p_i/ρ_i² + p_j/ρ_j²) ∂W_ij/∂x_i`` with the
  absolute pressure ``P0 + δp`` (linear EOS: ``ρ0 c0² + c0² δρ``), ``dρ_i/dt = Σ_j m_j u_ij ∂W_ij/∂x_i``.

Both add Monaghan's viscosity ``−Σ_j m_j Π_ij ∂W_ij/∂x_i`` (α_Π, β_Π traced; zero by default:
before the shock the exact solution has no dissipation).  Pairs: every particle's ``±1 .. ±K``
index offsets, periodic (the minimum image), K from the kernel's support; the particles keep
their order (checked every step: a crossing or a non-finite value is a ``SimulationError``
naming the step).
"""
from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from ..exact_wave import riemann_invariant_state, shock_formation_time, simple_wave
from ..kernels import get_kernel
from ..solver.types import NO_BAD_STEP, SimulationError

__all__ = ["SteepeningScene", "steepening", "check_steepening", "WaveParams", "WaveResult", "wave_params",
           "make_wave_run", "wave_rates", "switch_rate", "simulate_wave", "raise_if_bad_wave", "wave_errors", "FORMS", "AIR"]

FORMS = ("consistent", "symmetric")
#: air at 20 °C: γ, P0 (Pa), ρ0 (kg/m³)
AIR = (1.4, 101325.0, 1.2)


@dataclass(frozen=True)
class SteepeningScene:
    """A right-going sine in a periodic box of one wavelength (every field checked by
    :func:`check_steepening`).

    eos: ``"isentropic"`` (air, γ = 1.4, P0 = 101,325 Pa, ρ0 = 1.2 kg/m³; nonlinearity
      β = (γ + 1)/2 = 1.2) or ``"linear"`` (``p = c0² δρ``, the same c0 and ρ0; β = 1).
    amplitude: u0 (m/s).  wavelength: λ (m).  particles: per wavelength.
    sigma_end: the end time over the shock-formation time ``t_s = 1/(β k u0)``.
    courant: ``Δt = C h/(c0 + 2 u0)``.  kernel, eta: the kernel and h/Δx (fixed h).
    form: ``"consistent"`` or ``"symmetric"``.  alpha, beta: Monaghan α_Π, β_Π.
    dtype: ``"float64"`` or ``"float32"``.  switch: the Morris & Monaghan switch on
    (:func:`switch_rate`): each particle's α_i starts at ``alpha_min`` (the sine starts smooth)
    and α_Π is ``(α_i + α_j)/2``, β_Π ``beta`` times that over ``alpha_max``; ``alpha`` is then
    unused.  alpha_min, alpha_max, ell: the switch's parameters (traced)."""

    name: str = "steepening"
    eos: str = "isentropic"
    amplitude: float = 10.0
    wavelength: float = 4.0
    particles: int = 400
    sigma_end: float = 0.5
    courant: float = 0.25
    kernel: str = "cubic"
    eta: float = 1.0
    form: str = "consistent"
    alpha: float = 0.0
    beta: float = 0.0
    dtype: str = "float64"
    switch: bool = False
    alpha_min: float = 0.0
    alpha_max: float = 1.0
    ell: float = 0.1

    def replace(self, **changes) -> "SteepeningScene":
        return check_steepening(dataclasses.replace(self, **changes))

    @property
    def gamma(self) -> float:
        return AIR[0]

    @property
    def rho0(self) -> float:
        return AIR[2]

    @property
    def p0(self) -> float:
        """The background pressure P0 (Pa)."""
        return AIR[1]

    @property
    def c0(self) -> float:
        """The small-signal sound speed ``sqrt(γ P0/ρ0)`` (m/s), the linear EOS's too."""
        return math.sqrt(AIR[0] * AIR[1] / AIR[2])

    @property
    def beta_nl(self) -> float:
        """The coefficient of nonlinearity: ``(γ + 1)/2`` (isentropic) or 1 (linear EOS)."""
        return 0.5 * (self.gamma + 1.0) if self.eos == "isentropic" else 1.0

    @property
    def k(self) -> float:
        return 2.0 * math.pi / self.wavelength

    @property
    def dx(self) -> float:
        return self.wavelength / self.particles

    @property
    def h(self) -> float:
        return self.eta * self.dx

    @property
    def t_shock(self) -> float:
        return shock_formation_time(self.amplitude, self.k, self.beta_nl)

    @property
    def t_end(self) -> float:
        return self.sigma_end * self.t_shock

    @property
    def n_steps(self) -> int:
        return max(1, int(math.ceil(self.t_end / (self.courant * self.h / (self.c0 + 2 * self.amplitude)) - 1e-9)))

    @property
    def dt(self) -> float:
        return self.t_end / self.n_steps

    @property
    def window(self) -> int:
        """Offsets each side: the support ``R h`` in spacings (the density changes by
        ``u0/c0``: a few percent at most), plus one."""
        return int(math.ceil(get_kernel(self.kernel).support * self.eta * (1.0 + 2 * self.amplitude / self.c0))) + 1


def _bad(field, value, valid):
    return ValueError(f"{field}: {valid}; got {value!r}")


def check_steepening(scene: SteepeningScene) -> SteepeningScene:
    """Every field valid, or a ``ValueError`` naming it, its value and what would be valid."""
    def num(field, lo, hi=math.inf, integer=False):
        v = getattr(scene, field)
        ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and lo < v <= hi
        if not ok or (integer and int(v) != v):
            kind = "an integer" if integer else "a number"
            raise _bad(field, v, f"must be {kind} in ({lo:g}, {hi:g}]")

    if scene.eos not in ("isentropic", "linear"):
        raise _bad("eos", scene.eos, "one of 'isentropic', 'linear'")
    if scene.form not in FORMS:
        raise _bad("form", scene.form, f"one of {', '.join(map(repr, FORMS))}")
    if scene.dtype not in ("float64", "float32"):
        raise _bad("dtype", scene.dtype, "one of 'float64', 'float32'")
    get_kernel(scene.kernel)
    num("amplitude", 0.0, 0.2 * scene.c0)
    num("wavelength", 0.0)
    num("particles", 15, 10**6, integer=True)
    num("sigma_end", 0.0, 100.0)
    num("courant", 0.0, 2.0)
    num("eta", 0.0, 10.0)
    for f in ("alpha", "beta", "alpha_min", "alpha_max", "ell"):
        v = getattr(scene, f)
        if not (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v >= 0):
            raise _bad(f, v, "must be a finite number >= 0")
    if not isinstance(scene.switch, bool):
        raise _bad("switch", scene.switch, "must be True or False")
    if scene.switch and not scene.alpha_min <= scene.alpha_max:
        raise _bad("alpha_max", scene.alpha_max, f"must be at least alpha_min = {scene.alpha_min:g}")
    if 2 * scene.window + 1 > scene.particles:
        raise _bad("particles", scene.particles, f"must exceed the support's 2 x {scene.window} + 1 neighbours")
    if scene.n_steps > 10**7:
        raise _bad("courant", scene.courant, f"needs {scene.n_steps} steps; the most a run takes is 1e7")
    return scene


def steepening(**changes) -> SteepeningScene:
    """The steepening sine: air, u0 = 10 m/s, λ = 4 m, 400 particles a wavelength, h = 2Δx, to σ = 0.5."""
    return check_steepening(dataclasses.replace(SteepeningScene(), **changes))


class WaveParams(NamedTuple):
    """Traced inputs: Monaghan α_Π, β_Π, the time step Δt (s), and the switch's α_min, α_max
    and ℓ (used where the scene's switch is on)."""

    alpha: jax.Array
    beta: jax.Array
    dt: jax.Array
    alpha_min: jax.Array = 0.0
    alpha_max: jax.Array = 1.0
    ell: jax.Array = 0.1


class WaveResult(NamedTuple):
    """The state at the end: x (m, unwrapped), u (m/s), drho (kg/m³), dp (Pa), all (N,);
    first_bad_step (``NO_BAD_STEP`` if none) and bad_code (0 crossed, 1 not finite); alpha:
    the switch's α_i (N,) (empty without it)."""

    x: jax.Array
    u: jax.Array
    drho: jax.Array
    dp: jax.Array
    first_bad_step: jax.Array
    bad_code: jax.Array
    alpha: jax.Array = None


def _dtype(scene):
    return jnp.float64 if scene.dtype == "float64" else jnp.float32


def wave_params(scene: SteepeningScene) -> WaveParams:
    f = functools.partial(jnp.asarray, dtype=_dtype(scene))
    return WaveParams(f(scene.alpha), f(scene.beta), f(scene.dt), f(scene.alpha_min), f(scene.alpha_max),
                      f(scene.ell))


def initial_wave(scene: SteepeningScene):
    """Particles at cell centres, ``u = u0 sin(kx)``, δρ and δp from the Riemann invariant,
    masses ``ρ Δx``: numpy (x, u, drho, dp, m)."""
    x = (np.arange(scene.particles) + 0.5) * scene.dx
    u = scene.amplitude * np.sin(scene.k * x)
    rho, p = riemann_invariant_state(u, scene.eos, scene.c0, scene.rho0, scene.gamma, scene.p0)
    dp = p - scene.p0 if scene.eos == "isentropic" else p
    return x, u, rho - scene.rho0, dp, rho * scene.dx


def pressure_perturbation(scene: SteepeningScene, drho):
    """``δp = p(ρ0 + δρ) − P0`` (Pa): isentropic ``P0 expm1(γ log1p(δρ/ρ0))``, linear ``c0² δρ``."""
    if scene.eos == "isentropic":
        return scene.p0 * jnp.expm1(scene.gamma * jnp.log1p(drho / scene.rho0))
    return scene.c0**2 * drho


def sound_speed(scene: SteepeningScene, drho, dp):
    """Local sound speed (m/s): ``sqrt(γ (P0 + δp)/(ρ0 + δρ))`` or c0."""
    if scene.eos == "isentropic":
        return jnp.sqrt(scene.gamma * (scene.p0 + dp) / (scene.rho0 + drho))
    return jnp.full_like(drho, scene.c0)


def consistent_rates(m_j, V_j, dx, G, u_ij, dp_i, dp_j, rho):
    """The first-order consistent form: ``L_i = Σ_j V_j (x_j − x_i) G_ij`` (≈ 1),
    ``du_i/dt = −(1/ρ_i) Σ_j V_j (p_j − p_i) G_ij/L_i`` (m/s²) and
    ``dρ_i/dt = −ρ_i Σ_j V_j (u_j − u_i) G_ij/L_i`` (kg/m³/s).  Pair arrays (N, M), dx =
    ``x_i − x_j``, ``G_ij = ∂W/∂x_i`` (m⁻²), ``u_ij = u_i − u_j``; rho (N,)."""
    L = jnp.sum(V_j * (-dx) * G, axis=1)
    du = -jnp.sum(V_j * (dp_j - dp_i) * G, axis=1) / (L * rho)
    drho = -rho * jnp.sum(V_j * (-u_ij) * G, axis=1) / L
    return du, drho


def symmetric_rates(m_j, P_i, P_j, G, u_ij):
    """The symmetric form with the absolute pressure: ``du_i/dt = −Σ_j m_j (P_i + P_j) G_ij``,
    ``P = p/ρ²``, and ``dρ_i/dt = Σ_j m_j u_ij G_ij`` ((N,) each)."""
    return -jnp.sum(m_j * (P_i + P_j) * G, axis=1), jnp.sum(m_j * u_ij * G, axis=1)


def viscous_acceleration(m_j, pi, G):
    """``−Σ_j m_j Π_ij G_ij`` (m/s²), (N,), Π from :func:`jaxsph.gas.rates.monaghan_pi`."""
    return -jnp.sum(m_j * pi * G, axis=1)


def switch_rate(alpha_i, div_u, c, h, alpha_min, alpha_max, ell):
    """Morris & Monaghan (1997): ``dα_i/dt = −(α_i − α_min) ℓ c_i/h + max(−∇·u_i, 0)(α_max − α_i)``
    (1/s), (N,): α_i, ∇·u_i (1/s), c_i (m/s) (N,); h (m); α_min, α_max, ℓ dimensionless."""
    return -(alpha_i - alpha_min) * ell * c / h + jnp.maximum(-div_u, 0.0) * (alpha_max - alpha_i)


def wave_rates(scene, x, u, drho, m, m_j, J, valid, params, period=None, alpha_i=None):
    """The rates ``(du/dt (m/s²), dδρ/dt (kg/m³/s), dα/dt (1/s) or None)``, (N,) each, of the
    scene's form (:func:`consistent_rates` or :func:`symmetric_rates`) plus Monaghan's viscosity
    (:func:`viscous_acceleration`), over the pairs ``(i, J[i, k])``: x, u, drho, m (N,);
    m_j = m[J], J (N, M) int; valid (N, M) bool or None (every pair); period: the box length
    for the minimum image, or None (open ends).  h is the scene's ``h`` (fixed); ``params``
    carries α_Π, β_Π.  alpha_i: the switch's α per particle (N,), or None (α_Π constant):
    then α_Π = (α_i + α_j)/2, β_Π = β α_Π/α_max, and dα/dt is :func:`switch_rate` with
    ``∇·u_i = −(dδρ_i/dt)/ρ_i``."""
    from .rates import monaghan_pi

    kern = get_kernel(scene.kernel)
    h, rho0 = scene.h, scene.rho0
    d = x[:, None] - x[J]
    dx = d if period is None else d - period * jnp.round(d / period)      # the minimum image
    r = jnp.abs(dx)
    G = kern.norms[0] * kern.dw(r / h) / h**2 * jnp.sign(dx)
    if valid is not None:
        G = jnp.where(valid, G, 0.0)
    dp = pressure_perturbation(scene, drho)
    rho = rho0 + drho
    u_ij = u[:, None] - u[J]
    if scene.form == "consistent":
        du, ddrho = consistent_rates(m_j, (m / rho)[J], dx, G, u_ij, dp[:, None], dp[J], rho)
    else:
        p_abs = (scene.p0 if scene.eos == "isentropic" else rho0 * scene.c0**2) + dp
        P = p_abs / rho**2
        du, ddrho = symmetric_rates(m_j, P[:, None], P[J], G, u_ij)
    c = sound_speed(scene, drho, dp)
    if alpha_i is None:
        a_ij, b_ij, dalpha = params.alpha, params.beta, None
    else:
        a_ij = 0.5 * (alpha_i[:, None] + alpha_i[J])
        b_ij = params.beta * a_ij / jnp.maximum(params.alpha_max, 1e-30)
        dalpha = switch_rate(alpha_i, -ddrho / rho, c, h, params.alpha_min, params.alpha_max, params.ell)
    pi = monaghan_pi(u_ij * dx, dx * dx, h, 0.5 * (c[:, None] + c[J]), 0.5 * (rho[:, None] + rho[J]), a_ij, b_ij)
    return du + viscous_acceleration(m_j, pi, G), ddrho, dalpha


def make_wave_run(scene: SteepeningScene):
    """``run(params) -> WaveResult``: the kick-drift-kick leap-frog (u and δρ kicked half a
    step with the old rates, x drifted a whole step, the rates at the predicted state, kicked
    again) over ``scene.n_steps`` steps in one ``lax.scan``; pure, jit and grad it."""
    scene = check_steepening(scene)
    dtype = _dtype(scene)
    x0, u0, drho0, _, m = (jnp.asarray(a, dtype) for a in initial_wave(scene))
    n, K, L = scene.particles, scene.window, scene.wavelength
    offs = np.concatenate([np.arange(-K, 0), np.arange(1, K + 1)])
    J = jnp.asarray((np.arange(n)[:, None] + offs[None, :]) % n, jnp.int32)
    m_j = m[J]
    rho0 = scene.rho0

    def rates(x, u, drho, alpha_i, params):
        return wave_rates(scene, x, u, drho, m, m_j, J, None, params, period=L, alpha_i=alpha_i)

    def bad(state, n_step, flag):
        x, u, drho = state
        step, code = flag
        gap = jnp.diff(x)
        crossed = jnp.any(gap <= 0) | (x[0] + L <= x[-1])
        finite = jnp.all(jnp.isfinite(u)) & jnp.all(jnp.isfinite(drho)) & jnp.all(drho > -rho0)
        hit = (crossed | ~finite) & (step == NO_BAD_STEP)
        return (jnp.where(hit, n_step, step), jnp.where(hit, jnp.where(crossed, 0, 1), code).astype(jnp.int32))

    def run(params: WaveParams) -> WaveResult:
        dt = params.dt
        al0 = jnp.full(n, params.alpha_min, dtype) if scene.switch else None
        a0, r0, s0 = rates(x0, u0, drho0, al0, params)

        def half(v, rate):                      # a half kick; the switch's alpha is None without it
            return None if v is None else v + 0.5 * dt * rate

        @jax.checkpoint
        def step(carry, k):
            x, u, drho, al, a, r, sa, flag = carry
            uh, rh, alh = half(u, a), half(drho, r), half(al, sa)
            x = x + dt * uh
            a_new, r_new, s_new = rates(x, half(uh, a), half(rh, r), half(alh, sa), params)
            u, drho, al = half(uh, a_new), half(rh, r_new), half(alh, s_new)
            return (x, u, drho, al, a_new, r_new, s_new, bad((x, u, drho), k, flag)), None

        flag0 = (jnp.asarray(NO_BAD_STEP, jnp.int32), jnp.asarray(0, jnp.int32))
        (x, u, drho, al, _, _, _, flag), _ = lax.scan(step, (x0, u0, drho0, al0, a0, r0, s0, flag0),
                                                      jnp.arange(1, scene.n_steps + 1, dtype=jnp.int32))
        return WaveResult(x, u, drho, pressure_perturbation(scene, drho), *flag,
                          alpha=jnp.zeros(0, dtype) if al is None else al)

    return run


@functools.lru_cache(maxsize=16)
def _wave_program(scene: SteepeningScene):
    return jax.jit(make_wave_run(scene))


WAVE_BAD = ("particles crossed", "a value is not finite or the density not positive")


def simulate_wave(scene: SteepeningScene, params: WaveParams | None = None) -> WaveResult:
    """Run to σ_end (compiled once per scene); ``SimulationError`` naming the step where it went bad."""
    scene = check_steepening(scene)
    return raise_if_bad_wave(scene, _wave_program(scene)(wave_params(scene) if params is None else params))


def raise_if_bad_wave(scene: SteepeningScene, res: WaveResult) -> WaveResult:
    """``SimulationError`` naming the first bad step (and its σ) and what went wrong; the result otherwise."""
    step = int(res.first_bad_step)
    if step != NO_BAD_STEP:
        raise SimulationError(f"{scene.name}: the run went bad at step {step} of {scene.n_steps} "
                              f"(sigma = {step * scene.dt / scene.t_shock:.3g}): {WAVE_BAD[int(res.bad_code)]}")
    return res


def exact_wave_at(scene: SteepeningScene, x, sigma: float):
    """The exact u (m/s) and δp (Pa) at positions x (m) and time σ: numpy."""
    t = sigma * scene.t_shock
    w = simple_wave(scene.k * (np.asarray(x) - scene.c0 * t), sigma)
    u = scene.amplitude * w
    rho, p = riemann_invariant_state(u, scene.eos, scene.c0, scene.rho0, scene.gamma, scene.p0)
    return u, (p - scene.p0 if scene.eos == "isentropic" else p)


def wave_errors(scene: SteepeningScene, res: WaveResult, n_harmonics: int = 10) -> dict:
    """Against the exact solution at σ_end: ``rms_u`` (RMS of u − u_exact over u0), ``rms_p``
    (of δp over ρ0 c0 u0), ``l1_u`` (mean |u − u_exact| over u0), the peak ``max u/u0`` beside
    the exact one, and the first harmonics' sine amplitudes ``B_n`` of u/u0 (SPH, from the
    particles' samples, and exact)."""
    from ..exact_wave import harmonics_of, wave_harmonics

    x, u, dp = (np.asarray(a, np.float64) for a in (res.x, res.u, res.dp))
    ue, pe = exact_wave_at(scene, x, scene.sigma_end)
    u0 = scene.amplitude
    xi = scene.k * (x - scene.c0 * scene.t_end)
    return {"sigma": scene.sigma_end, "rms_u": float(np.sqrt(np.mean((u - ue) ** 2)) / u0),
            "rms_p": float(np.sqrt(np.mean((dp - pe) ** 2)) / (scene.rho0 * scene.c0 * u0)),
            "l1_u": float(np.mean(np.abs(u - ue)) / u0), "peak": float(np.max(u) / u0),
            "peak_exact": float(np.max(ue) / u0),
            "harmonics": harmonics_of(xi, u / u0, n_harmonics).tolist(),
            "harmonics_exact": wave_harmonics(scene.sigma_end, n_harmonics).tolist()}
