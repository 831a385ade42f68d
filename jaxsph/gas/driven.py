"""The study's propagation scene at finite amplitude (docs/physics.md §13, "Driven"): a source
strip ``[−strip, 0]`` m drives a plane wave into gas at rest on ``[0, length]`` m, loud enough
to steepen on the way, run with the steepening sine's SPH (:func:`~jaxsph.gas.steepening.wave_rates`:
the first-order consistent form by default, δρ and δp evolved) and compared with the exact
finite-amplitude solution of the drive.

The strip, as in the study: after every update its particles are set to the plane wave at their
Lagrangian label s ≤ 0 (their initial position), ``p = P_A sin(ωt − ks)``, ``k = ω/c0``, with
``u = p/(ρ0 c0)`` (so the strip's inner edge, s = 0, moves with ``u0 sin ωt``, u0 = P_A/(ρ0 c0)).
Its density, the ``source_drive`` setting:

- ``"pu"`` (the study's): ``δρ = p/c0²``, the linear plane wave.  At finite amplitude that
  state is not on a simple wave: the strip fixes both the edge's velocity and its pressure, which
  a wave into gas at rest cannot both meet (they differ from the simple wave's pair at second
  order in u0/c0), so the edge is a discontinuity held in place every step and the drive has no
  exact solution.  It is compared with the simple wave of half the strip's right-going invariant
  ``J+ = u + R(ρ)`` (:func:`emitted_velocity`), the velocity a characteristic boundary would
  pass on; without viscosity the held discontinuity rings and the particles at the edge cross
  (measured: docs/steepening.md);
- ``"riemann"`` (the default): δρ from the right-going simple wave's invariant (``R(ρ) = u``): the strip is
  a piston's simple wave, and the field has an exact solution, the characteristics from the
  moving edge (:func:`~jaxsph.exact_wave.driven_wave`), of which Fubini's series in retarded
  time is the first order in the Mach number.

The exact solution holds until characteristics cross, at about ``x̄ = c0²/(β ω u0)`` from the
edge; the errors are taken over the field particles short of the front and of that crossing.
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

from ..exact_wave import driven_wave, fubini_retarded, harmonic_magnitudes, riemann_invariant_state, riemann_part
from ..kernels import get_kernel
from ..solver.types import NO_BAD_STEP, SimulationError
from .steepening import FORMS, WAVE_BAD, WaveParams, pressure_perturbation, wave_rates

__all__ = ["DrivenScene", "driven", "check_driven", "DrivenResult", "make_driven_run", "simulate_driven",
           "raise_if_bad_driven", "driven_errors", "emitted_velocity", "DRIVES", "driven_params"]

DRIVES = ("pu", "riemann")


@dataclass(frozen=True)
class DrivenScene:
    """The propagation scene driven loud (every field checked by :func:`check_driven`).

    eos: ``"linear"`` (``p = c0² δρ``, the study's; nonlinearity β = 1) or ``"isentropic"``
      (γ = 1.4, ``P0 = ρ0 c0²/γ``; β = 1.2).  amplitude: the strip's P_A (Pa).  omega: ω (rad/s).
    c0 (m/s), rho0 (kg/m³): the medium.  strip: the strip's width (m), ``[−strip, 0]``.
    length: the field ``[0, length]`` (m).  dx: the lattice spacing (m), sites at ``i Δx``.
    eta: h/Δx (fixed h).  end_time (s).  courant: ``Δt = C h/(c0 + 2 u0)``.
    source_drive: ``"pu"`` or ``"riemann"`` (module docstring).  kernel, form, alpha, beta,
    dtype: as :class:`~jaxsph.gas.steepening.SteepeningScene`'s.  sensors: positions (m) in the
    field whose particle's u is recorded every step (the harmonics over the last period)."""

    name: str = "driven"
    eos: str = "linear"
    amplitude: float = 5000.0
    omega: float = 50.0
    c0: float = 340.0
    rho0: float = 1.0
    strip: float = 10.0
    length: float = 90.0
    dx: float = 0.04
    eta: float = 1.0
    end_time: float = 0.25
    courant: float = 0.1
    source_drive: str = "riemann"
    kernel: str = "cubic"
    form: str = "consistent"
    alpha: float = 0.0
    beta: float = 0.0
    dtype: str = "float64"
    sensors: tuple = (10.0, 20.0, 30.0, 40.0)

    def replace(self, **changes) -> "DrivenScene":
        return check_driven(dataclasses.replace(self, **changes))

    @property
    def gamma(self) -> float:
        return 1.4

    @property
    def p0(self) -> float:
        """The background pressure (Pa): ``ρ0 c0²/γ`` (isentropic; the linear EOS has none)."""
        return self.rho0 * self.c0**2 / self.gamma

    @property
    def u0(self) -> float:
        """The strip's velocity amplitude ``P_A/(ρ0 c0)`` (m/s)."""
        return self.amplitude / (self.rho0 * self.c0)

    @property
    def beta_nl(self) -> float:
        return 0.5 * (self.gamma + 1.0) if self.eos == "isentropic" else 1.0

    @property
    def x_bar(self) -> float:
        """The shock-formation distance ``c0²/(β ω u0)`` (m)."""
        return self.c0**2 / (self.beta_nl * self.omega * self.u0)

    @property
    def h(self) -> float:
        return self.eta * self.dx

    @property
    def sites(self) -> np.ndarray:
        """The particles' initial positions ``i Δx`` inside ``[−strip, length]`` (m)."""
        lo, hi = int(math.ceil(-self.strip / self.dx - 1e-9)), int(math.floor(self.length / self.dx + 1e-9))
        return np.arange(lo, hi + 1) * self.dx

    @property
    def n_steps(self) -> int:
        return max(1, int(math.ceil(self.end_time / (self.courant * self.h / (self.c0 + 2 * self.u0)) - 1e-9)))

    @property
    def dt(self) -> float:
        return self.end_time / self.n_steps

    @property
    def window(self) -> int:
        return int(math.ceil(get_kernel(self.kernel).support * self.eta * (1.0 + 2 * self.u0 / self.c0))) + 1


def _bad(field, value, valid):
    return ValueError(f"{field}: {valid}; got {value!r}")


def check_driven(scene: DrivenScene) -> DrivenScene:
    """Every field valid, or a ``ValueError`` naming it, its value and what would be valid."""
    def num(field, lo, hi=math.inf, closed=False):
        v = getattr(scene, field)
        ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
        if not ok or not ((lo <= v if closed else lo < v) and v <= hi):
            raise _bad(field, v, f"must be a number in {'[' if closed else '('}{lo:g}, {hi:g}]")

    for field, valid in (("eos", ("isentropic", "linear")), ("source_drive", DRIVES), ("form", FORMS),
                         ("dtype", ("float64", "float32"))):
        if getattr(scene, field) not in valid:
            raise _bad(field, getattr(scene, field), "one of " + ", ".join(map(repr, valid)))
    get_kernel(scene.kernel)
    for f in ("c0", "rho0", "omega", "dx", "length", "end_time"):
        num(f, 0.0)
    num("amplitude", 0.0, 0.2 * scene.rho0 * scene.c0**2)
    num("eta", 0.0, 10.0)
    num("courant", 0.0, 2.0)
    num("alpha", 0.0, closed=True)
    num("beta", 0.0, closed=True)
    reach = get_kernel(scene.kernel).support * scene.h
    if not (isinstance(scene.strip, (int, float)) and math.isfinite(scene.strip) and scene.strip >= 2 * reach):
        raise _bad("strip", scene.strip, f"must be a width (m) of at least two supports, 2 R h = {2 * reach:g}")
    if not (isinstance(scene.sensors, tuple) and all(isinstance(s, (int, float)) and 0 < s < scene.length
                                                     for s in scene.sensors)):
        raise _bad("sensors", scene.sensors, f"must be a tuple of positions (m) inside the field (0, {scene.length:g})")
    if scene.sites.size > 10**6:
        raise _bad("dx", scene.dx, f"gives {scene.sites.size} particles; the most a run takes is 1e6")
    if scene.n_steps > 10**7:
        raise _bad("courant", scene.courant, f"needs {scene.n_steps} steps; the most a run takes is 1e7")
    return scene


def driven(**changes) -> DrivenScene:
    """The study's propagation scene (strip [−10, 0] m, field [0, 90] m, 50 rad/s, c0 340 m/s,
    ρ0 1 kg/m³, 0.25 s) at 5 kPa, Δx = 0.04 m, h = Δx, the linear EOS, the ``riemann``
    drive (the study's ``pu`` goes unstable at this amplitude without viscosity: docs/steepening.md)."""
    return check_driven(dataclasses.replace(DrivenScene(), **changes))


class DrivenResult(NamedTuple):
    """The end state: x (m), u (m/s), drho (kg/m³), dp (Pa), all (N,); the sensors' particles'
    x and u every step, (n_steps, S); first_bad_step (``NO_BAD_STEP`` if none) and bad_code."""

    x: jax.Array
    u: jax.Array
    drho: jax.Array
    dp: jax.Array
    sensor_x: jax.Array
    sensor_u: jax.Array
    first_bad_step: jax.Array
    bad_code: jax.Array


def _dtype(scene):
    return jnp.float64 if scene.dtype == "float64" else jnp.float32


def driven_params(scene: DrivenScene) -> WaveParams:
    f = functools.partial(jnp.asarray, dtype=_dtype(scene))
    return WaveParams(f(scene.alpha), f(scene.beta), f(scene.dt), f(0.0), f(1.0), f(0.1))


def strip_state(scene: DrivenScene, s, t):
    """The strip's state at labels s ≤ 0 (m) and time t (s): ``(u (m/s), δρ (kg/m³))`` of
    ``p = P_A sin(ωt − ks)``: u = p/(ρ0 c0), and δρ = p/c0² (``pu``) or the simple wave's
    ``ρ(u) − ρ0`` (``riemann``: linear EOS ``ρ0 expm1(u/c0)``, isentropic
    ``ρ0 ((1 + (γ−1)u/(2c0))^(2/(γ−1)) − 1)``).  jnp, any shape."""
    p = scene.amplitude * jnp.sin(scene.omega * t - scene.omega / scene.c0 * s)
    u = p / (scene.rho0 * scene.c0)
    if scene.source_drive == "pu":
        return u, p / scene.c0**2
    if scene.eos == "linear":
        return u, scene.rho0 * jnp.expm1(u / scene.c0)
    g = scene.gamma
    return u, scene.rho0 * jnp.expm1(2.0 / (g - 1.0) * jnp.log1p(0.5 * (g - 1.0) * u / scene.c0))


def emitted_velocity(scene: DrivenScene, tau):
    """The velocity (m/s) the strip's edge launches at time tau (s): ``u0 sin ωτ`` for the
    ``riemann`` drive; for the ``pu`` drive half the right-going invariant of the strip's state,
    ``(u_e + R(ρ0 + P_A sin(ωτ)/c0²))/2`` (:func:`~jaxsph.exact_wave.riemann_part`).  numpy."""
    ue = scene.u0 * np.sin(scene.omega * np.asarray(tau, np.float64))
    if scene.source_drive == "riemann":
        return ue
    rho = scene.rho0 + scene.rho0 * ue / scene.c0
    return 0.5 * (ue + riemann_part(rho, scene.eos, scene.c0, scene.rho0, scene.gamma))


def make_driven_run(scene: DrivenScene):
    """``run(params) -> DrivenResult``: the steepening sine's kick-drift-kick leap-frog over
    open ends (pairs ±1..±window, those past an end masked), the strip reset to
    :func:`strip_state` after each kick (the drift uses its velocity at the half step);
    pure, jit and grad it."""
    scene = check_driven(scene)
    dtype = _dtype(scene)
    s = scene.sites
    n, K = s.size, scene.window
    src = s <= 1e-9 * scene.dx
    n_src = int(src.sum())                      # the strip is the first n_src particles
    offs = np.concatenate([np.arange(-K, 0), np.arange(1, K + 1)])
    jj = np.arange(n)[:, None] + offs[None, :]
    valid = jnp.asarray((jj >= 0) & (jj < n))
    J = jnp.asarray(np.clip(jj, 0, n - 1), jnp.int32)
    m = jnp.full(n, scene.rho0 * scene.dx, dtype)
    m_j = m[J]
    s_src = jnp.asarray(s[:n_src], dtype)
    sens = jnp.asarray([int(np.argmin(np.abs(s - p))) for p in scene.sensors], jnp.int32)
    rho0 = scene.rho0

    def put(f, t, which):
        v = strip_state(scene, s_src, t)[which].astype(dtype)
        return jnp.concatenate([v, f[n_src:]])

    def rates(x, u, drho, params):
        return wave_rates(scene, x, u, drho, m, m_j, J, valid, params)[:2]

    def bad(x, u, drho, n_step, flag):
        step, code = flag
        crossed = jnp.any(jnp.diff(x) <= 0)
        finite = jnp.all(jnp.isfinite(u)) & jnp.all(jnp.isfinite(drho)) & jnp.all(drho > -rho0)
        hit = (crossed | ~finite) & (step == NO_BAD_STEP)
        return (jnp.where(hit, n_step, step), jnp.where(hit, jnp.where(crossed, 0, 1), code).astype(jnp.int32))

    def run(params: WaveParams) -> DrivenResult:
        dt = params.dt
        x0 = jnp.asarray(s, dtype)
        u0, d0 = put(jnp.zeros(n, dtype), 0.0, 0), put(jnp.zeros(n, dtype), 0.0, 1)
        a0, r0 = rates(x0, u0, d0, params)

        @jax.checkpoint
        def step(carry, k):
            x, u, drho, a, r, flag = carry
            t_half, t_new = (k - 0.5) * dt, k * dt
            uh, rh = put(u + 0.5 * dt * a, t_half, 0), drho + 0.5 * dt * r
            x = x + dt * uh
            a_new, r_new = rates(x, put(uh + 0.5 * dt * a, t_new, 0), put(rh + 0.5 * dt * r, t_new, 1), params)
            u, drho = put(uh + 0.5 * dt * a_new, t_new, 0), put(rh + 0.5 * dt * r_new, t_new, 1)
            return (x, u, drho, a_new, r_new, bad(x, u, drho, k, flag)), (x[sens], u[sens])

        flag0 = (jnp.asarray(NO_BAD_STEP, jnp.int32), jnp.asarray(0, jnp.int32))
        ks = jnp.arange(1, scene.n_steps + 1, dtype=jnp.int32)
        (x, u, drho, _, _, flag), (sx, su) = lax.scan(step, (x0, u0, d0, a0, r0, flag0), ks)
        return DrivenResult(x, u, drho, pressure_perturbation(scene, drho), sx, su, *flag)

    return run


@functools.lru_cache(maxsize=8)
def _driven_program(scene: DrivenScene):
    return jax.jit(make_driven_run(scene))


def simulate_driven(scene: DrivenScene, params: WaveParams | None = None) -> DrivenResult:
    """Run to ``end_time`` (compiled once per scene); ``SimulationError`` naming the bad step."""
    scene = check_driven(scene)
    return raise_if_bad_driven(scene, _driven_program(scene)(driven_params(scene) if params is None else params))


def raise_if_bad_driven(scene: DrivenScene, res: DrivenResult) -> DrivenResult:
    step = int(res.first_bad_step)
    if step != NO_BAD_STEP:
        raise SimulationError(f"{scene.name}: the run went bad at step {step} of {scene.n_steps} "
                              f"(t = {step * scene.dt:.4g} s): {WAVE_BAD[int(res.bad_code)]}")
    return res


def exact_driven_at(scene: DrivenScene, x, t):
    """The exact u (m/s), δp (Pa) and validity at positions x (m), times t (s) (numpy): the
    simple wave of :func:`emitted_velocity` from the moving edge, its pressure from the
    invariant (:func:`~jaxsph.exact_wave.driven_wave`)."""
    u, _, ok = driven_wave(x, t, scene.u0, scene.omega, scene.c0, scene.beta_nl,
                           emitted=lambda tau: emitted_velocity(scene, tau))
    rho, p = riemann_invariant_state(u, scene.eos, scene.c0, scene.rho0, scene.gamma, scene.p0)
    return u, (p - scene.p0 if scene.eos == "isentropic" else p), ok


def driven_errors(scene: DrivenScene, res: DrivenResult, n_harmonics: int = 5) -> dict:
    """Against the exact solution at ``end_time``, over the field particles (label > 0) whose
    point the exact solution covers (short of the crossing of characteristics; ahead of the
    front it is rest): ``rms_u`` (RMS of u − u_exact over u0), ``rms_p`` (δp over P_A),
    ``rms_linear`` (the linear wave ``u0 sin ω(t − x/c0)`` against the exact one: how nonlinear
    the field is), ``rms_fubini`` (Fubini's series in retarded time against the exact one, the
    ``riemann`` drive's first-order approximation); ``x_max`` the error region's end (m).  At each
    sensor whose last period lies behind the front and short of x̄: the harmonic magnitudes
    ``|B_n|`` of u/u0 over that period (SPH and exact at the particle's positions, and Fubini's
    ``2 J_n(nσ)/(nσ)`` at σ = x/x̄).  ``rms_u_behind``: ``rms_u`` half a wavelength and more behind
    the front (the front starts with a kink in the slope, which SPH converges to at first order)."""
    from ..exact_wave import fubini_harmonics

    x, u, dp = (np.asarray(a, np.float64) for a in (res.x, res.u, res.dp))
    field = scene.sites > 1e-9 * scene.dx
    t = scene.end_time
    ue, pe, ok = exact_driven_at(scene, x, t)
    sel = field & ok & (x < 0.95 * scene.x_bar)
    if not np.any(sel):
        raise ValueError("the exact solution covers no field particle (the wave shocks at the edge: lower amplitude)")
    u0 = scene.u0
    lin = np.where(x < scene.c0 * t, u0 * np.sin(scene.omega * (t - x / scene.c0)), 0.0)
    xs = x[sel]
    behind = sel & (x < scene.c0 * t - np.pi * scene.c0 / scene.omega)
    out = {"rms_u": float(np.sqrt(np.mean((u - ue)[sel] ** 2)) / u0),
           "rms_u_behind": float(np.sqrt(np.mean((u - ue)[behind] ** 2)) / u0) if np.any(behind) else float("nan"),
           "rms_p": float(np.sqrt(np.mean((dp - pe)[sel] ** 2)) / scene.amplitude),
           "rms_linear": float(np.sqrt(np.mean((lin - ue)[sel] ** 2)) / u0),
           "x_max": float(xs.max()), "particles_compared": int(sel.sum()), "x_bar": scene.x_bar, "mach": u0 / scene.c0}
    in_series = sel & (x < 0.99 * scene.x_bar)
    uf = fubini_retarded(x[in_series], t, u0, scene.omega, scene.c0, scene.beta_nl)
    out["rms_fubini"] = float(np.sqrt(np.mean((uf - ue[in_series]) ** 2)) / u0)
    period = 2 * np.pi / scene.omega
    times = np.arange(1, scene.n_steps + 1) * scene.dt
    last = times > t - period
    sx, su = np.asarray(res.sensor_x, np.float64), np.asarray(res.sensor_u, np.float64)
    sensors = []
    for q, pos in enumerate(scene.sensors):
        if pos / scene.c0 + period > t or pos >= 0.95 * scene.x_bar:
            continue
        theta = scene.omega * times[last]
        ues, _, oks = exact_driven_at(scene, sx[last, q], times[last])
        sigma = pos / scene.x_bar
        sensors.append({"x": pos, "sigma": sigma,
                        "harmonics": harmonic_magnitudes(theta, su[last, q] / u0, n_harmonics).tolist(),
                        "harmonics_exact": harmonic_magnitudes(theta, ues / u0, n_harmonics).tolist(),
                        "harmonics_fubini": np.abs(fubini_harmonics(sigma, n_harmonics)).tolist()})
    out["sensors"] = sensors
    return out
