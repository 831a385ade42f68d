"""A gas scene: a 1D tube of particles with two initial states, its equation
of state, what its step computes, and its exact solution (docs/physics.md §12).

A :class:`GasScene` is a frozen dataclass: everything static about a run.
What it declares decides what is compiled: the energy equation only for an
ideal gas, summation density or the continuity equation, fixed or adaptive
(grad-h) smoothing lengths, the Morris & Monaghan switch and artificial
conductivity only where their fields are set.  :func:`check` validates every
field before anything is computed (``ValueError`` naming the field, the
value, what would be valid).

Particles: ``n_left`` equally spaced particles on ``[x_min, x_diaphragm)`` and
``n_right`` on ``[x_diaphragm, x_max)``, each side's mass ``ρ Δx`` (Sod with
640 | 80 is equal-mass: 8× wider spacing on the right).  ``buffer`` more
particles of each end state continue the lattice past each end: they move at
their own velocity and keep their state (a reservoir, so that the ends of the
tube stay quiet), and they are never part of an error norm.
"""
from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np

from ..kernels import get_kernel
from .eos import EOS_KINDS, IdealGas, Linear
from .neighbours import far_need

__all__ = ["GasScene", "Switch", "sod", "noh", "strong_tube", "GAS_PRESETS", "check", "exact", "signal_speed",
           "density_range"]

H_MODES = ("fixed", "adaptive")
DENSITY_MODES = ("continuity", "summation")
ENERGY_FORMS = ("symmetric", "asymmetric")
INTEGRATORS = ("kdk", "liu")
EXACT_KINDS = ("riemann", "noh", "none")


@dataclass(frozen=True)
class Switch:
    """Morris & Monaghan (1997) viscosity switch: each particle carries α_i,

        dα_i/dt = −(α_i − α_min) ℓ c_i / h_i + max(−∇·u_i, 0) (α_max − α_i),

    starting at ``alpha_start`` (default α_max).  α_min, α_max, ℓ are the
    scene's values; a run traces them (:class:`~jaxsph.gas.solver.GasParams`)."""

    alpha_min: float = 0.1
    alpha_max: float = 1.0
    ell: float = 0.1
    alpha_start: float | None = None


@dataclass(frozen=True)
class GasScene:
    """A 1D gas tube (every field checked by :func:`check`).

    name: the preset's name.  eos: :class:`~jaxsph.gas.eos.Linear`,
      :class:`~jaxsph.gas.eos.Isentropic` or :class:`~jaxsph.gas.eos.IdealGas`.
    left, right: initial ``(ρ, u, p)`` either side of ``x_diaphragm`` (kg/m³, m/s, Pa).
    x_min, x_max, x_diaphragm: the tube (m).  n_left, n_right: particles each side.
    t_end: end time (s).  courant: ``Δt = C h_min / v_max`` with ``v_max`` the
      largest ``c + |u|`` of the exact solution and ``h_min`` the smallest
      smoothing length it implies (:func:`signal_speed`).
    kernel, eta: the kernel and ``h_i = η m_i/ρ_i`` (η is h/Δx).
    h: ``"fixed"`` (each particle's h from its initial density) or
      ``"adaptive"`` (from its current density, with the grad-h terms Ω_i).
    density: ``"continuity"`` (the reading: dρ/dt) or ``"summation"`` (ρ = Σ m W).
    energy: ``"symmetric"`` (the reading: ½ Σ m (P_i + P_j + Π) u·∇W) or ``"asymmetric"``.
    alpha, beta: Monaghan α_Π, β_Π (the switch's β at α_max when it is on).
    switch: a :class:`Switch`, or None.  alpha_u: artificial conductivity
      coefficient (Price 2008; ideal gas only), or None (off).
    integrator: ``"kdk"`` (kick-drift-kick leap-frog, one rate evaluation a
      step) or ``"liu"`` (Liu & Liu's leap-frog, docs/physics.md §3).
    exact: ``"riemann"``, ``"noh"`` (what the errors compare with) or ``"none"``
      (a tube without an exact solution: the signal speed and the density
      range are its initial states', so give ``window`` where it compresses).
    window: index offsets each side a particle looks at (None: sized from
      the scene's density range, :func:`window_for`).  buffer: reservoir
      particles past each end (None: the window).
    dtype: ``"float64"`` or ``"float32"``.
    """

    name: str = "sod"
    eos: object = field(default_factory=lambda: IdealGas(1.4))
    left: tuple = (1.0, 0.0, 1.0)
    right: tuple = (0.125, 0.0, 0.1)
    x_min: float = -0.5
    x_max: float = 0.5
    x_diaphragm: float = 0.0
    n_left: int = 320
    n_right: int = 40
    t_end: float = 0.2
    courant: float = 0.25
    kernel: str = "cubic"
    eta: float = 1.2
    h: str = "adaptive"
    density: str = "continuity"
    energy: str = "symmetric"
    alpha: float = 1.0
    beta: float = 2.0
    switch: Switch | None = None
    alpha_u: float | None = None
    integrator: str = "kdk"
    exact: str = "riemann"
    window: int | None = None
    near: int | None = None
    far_capacity: int | None = None
    buffer: int | None = None
    dtype: str = "float64"

    def replace(self, **changes) -> "GasScene":
        return check(dataclasses.replace(self, **changes))

    # ----- derived, static -----
    @property
    def gamma(self) -> float:
        return float(getattr(self.eos, "gamma", 1.0))

    @property
    def n(self) -> int:
        """Particles inside the tube (the error norms' particles)."""
        return self.n_left + self.n_right

    @property
    def spacings(self) -> tuple[float, float]:
        return ((self.x_diaphragm - self.x_min) / self.n_left, (self.x_max - self.x_diaphragm) / self.n_right)

    @property
    def kernel_obj(self):
        return get_kernel(self.kernel)

    @property
    def n_window(self) -> int:
        return window_for(self) if self.window is None else int(self.window)

    @property
    def n_near(self) -> int:
        """Offsets each side every particle holds (the rest of the window in far rows)."""
        return _pair_rows(self)[0]

    @property
    def n_far_capacity(self) -> int:
        """Particles the far rows hold (0 where the near rows are the whole window)."""
        return _pair_rows(self)[1]

    @property
    def n_buffer(self) -> int:
        return self.n_window + 1 if self.buffer is None else int(self.buffer)

    @property
    def dt_nominal(self) -> float:
        return self.courant * h_min(self) / signal_speed(self)

    @property
    def n_steps(self) -> int:
        return max(1, int(math.ceil(self.t_end / self.dt_nominal - 1e-9)))

    @property
    def dt(self) -> float:
        """``t_end / n_steps``: the run ends exactly at ``t_end``."""
        return self.t_end / self.n_steps

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["eos"] = dict(kind=self.eos.kind, **dataclasses.asdict(self.eos))
        return d


# ---------------------------------------------------------------- the exact solution, as the scene needs it
def _states(scene: GasScene):
    """Every state the exact solution passes through: ``[(ρ, u, p), ...]``."""
    from ..exact_gas import riemann_star

    if scene.exact == "none":
        return [tuple(scene.left), tuple(scene.right)]
    if scene.exact == "noh":
        g = scene.gamma
        rho0, u0 = scene.left[0], abs(scene.left[1])
        d = 0.5 * (g - 1.0) * u0
        return [tuple(scene.left), tuple(scene.right), (rho0 * (u0 + d) / d, 0.0, rho0 * u0 * (u0 + d))]
    s = riemann_star(scene.left, scene.right, scene.gamma)
    return [tuple(scene.left), tuple(scene.right), (s.rho_left, s.u, s.p), (s.rho_right, s.u, s.p)]


def _sound(scene: GasScene, rho, p) -> float:
    if isinstance(scene.eos, Linear):
        return scene.eos.c0
    return math.sqrt(scene.gamma * max(p, 0.0) / rho)


def signal_speed(scene: GasScene) -> float:
    """The largest signal speed the run meets (m/s): the largest sound speed
    plus the largest velocity difference over the states of the exact
    solution, ``max c + (max u − min u)`` (``c + |u|`` where the gas meets a
    wall at rest or a stream its mirror image; a rarefaction's states lie
    between its end states, so these bound it)."""
    st = _states(scene)
    us = [u for _, u, _ in st]
    return max(_sound(scene, r, p) for r, _, p in st) + (max(us) - min(us))


def density_range(scene: GasScene) -> tuple[float, float]:
    """Smallest and largest density (kg/m³) the exact solution reaches."""
    rhos = [r for r, _, _ in _states(scene)]
    return min(rhos), max(rhos)


def _masses(scene: GasScene) -> tuple[float, float]:
    dl, dr = scene.spacings
    return scene.left[0] * dl, scene.right[0] * dr


def h_min(scene: GasScene) -> float:
    """The smallest smoothing length of the run (m): ``η m/ρ_max`` (adaptive)
    or the smallest initial one (fixed)."""
    ml, mr = _masses(scene)
    if scene.h == "adaptive":
        return scene.eta * min(ml, mr) / density_range(scene)[1]
    return scene.eta * min(scene.spacings)


#: SPH overshoots the exact density at a shock and a wall: the window allows 25% more.
WINDOW_MARGIN = 1.25


def window_for(scene: GasScene) -> int:
    """Index offsets each side that hold every neighbour at the largest
    compression: a particle's support ``R h`` spans ``R η ρ_max/ρ_min``
    spacings at most (its h and its neighbours' differ by the density ratio),
    times :data:`WINDOW_MARGIN`, plus one."""
    lo, hi = density_range(scene)
    ml, mr = _masses(scene)
    ratio = (hi / lo) * max(ml, mr) / min(ml, mr)
    return int(math.ceil(WINDOW_MARGIN * scene.kernel_obj.support * scene.eta * ratio)) + 1


def near_for(scene: GasScene) -> int:
    """Offsets each side every particle holds: a support ``R h`` with the far
    selection's skin (:data:`~jaxsph.gas.neighbours.SKIN`) spans ``R η SKIN``
    spacings of gas whose density is locally uniform, plus one."""
    from .neighbours import SKIN

    return int(math.ceil(scene.kernel_obj.support * scene.eta * SKIN - 1e-9)) + 1


#: the far rows hold this many times the most particles the exact solution has needing them
FAR_MARGIN = 1.5


def lattice(scene: GasScene):
    """The initial positions (m, numpy (N,)): ``n_left`` and ``n_right`` cell centres either side
    of the diaphragm, each side continued by ``n_buffer`` reservoir particles; and the mask of the
    left side's."""
    dl, dr = scene.spacings
    b = scene.n_buffer
    xl = scene.x_min + (np.arange(-b, scene.n_left) + 0.5) * dl
    xr = scene.x_diaphragm + (np.arange(0, scene.n_right + b) + 0.5) * dr
    x = np.concatenate([xl, xr])
    return x, np.arange(x.size) < xl.size


#: the whole window's slot-steps (particles x 2 window x steps) from which a scene's default pairs are
#: near and far rows: those compile in about twice the time (3.4-4.2 s against 2.1 s for a 180-particle
#: Sod) and run Sod 2.2-2.9x faster, so below this a run (or a short calibration) is quicker whole
#: (docs/shocks.md, Speed); Sod 180 particles to t 0.2 has 5.4e6, 360 1.9e7, 640 | 80 to t 0.15 5.4e7
FAR_ROWS_FROM = 1e7


@functools.lru_cache(maxsize=64)
def _pair_rows(scene: GasScene) -> tuple[int, int]:
    """``(near, far capacity)``: the scene's, or sized (:func:`near_for`,
    :func:`far_capacity_for`); the whole window in near rows for a short run
    (:data:`FAR_ROWS_FROM`) and where the far rows would hold more than a
    quarter of the particles (they then cost more than the offsets they leave
    out)."""
    window = scene.n_window
    n_all = scene.n + 2 * scene.n_buffer
    if scene.near is None and n_all * 2 * window * scene.n_steps < FAR_ROWS_FROM:
        return window, 0
    near = min(window, near_for(scene) if scene.near is None else int(scene.near))
    if near >= window:
        return window, 0
    cap = far_capacity_for(scene, near) if scene.far_capacity is None else int(scene.far_capacity)
    if scene.near is None and scene.far_capacity is None and 4 * cap > scene.n + 2 * scene.n_buffer:
        return window, 0
    return near, cap


def far_capacity_for(scene: GasScene, near: int | None = None) -> int:
    """Particles the far rows hold: :data:`FAR_MARGIN` times the most that
    need far pairs (:func:`~jaxsph.gas.neighbours.far_need`, with its skin)
    when the particles sit where the exact solution carries them, at
    t = 0, ¼, ½, ¾ and 1 of ``t_end`` (each particle at its mass coordinate in
    the exact density, its h from that density): the exact jumps are sharper
    than SPH's, so this bounds what the run meets.  At least 8."""
    from .neighbours import SKIN

    x0, left = lattice(scene)
    dl, dr = scene.spacings
    rho0 = np.where(left, scene.left[0], scene.right[0])
    m = rho0 * np.where(left, dl, dr)
    near, window = (scene.n_near if near is None else near), scene.n_window
    reach = scene.kernel_obj.support * SKIN
    mu = np.cumsum(m) - 0.5 * m                            # each particle's mass coordinate
    most = 0
    times = (0.0,) if scene.exact == "none" else tuple(f * scene.t_end for f in (0.0, 0.25, 0.5, 0.75, 1.0))
    for t in times:
        if t == 0.0:
            x, rho = x0, rho0
        else:
            lo = x0[0] - 0.5 * dl + scene.left[1] * t       # the ends move with their own states
            hi = x0[-1] + 0.5 * dr + scene.right[1] * t
            g = np.linspace(lo, hi, 32 * x0.size + 1)
            rg = exact(scene, g, t)[0]
            cum = np.concatenate([[0.0], np.cumsum(0.5 * (rg[1:] + rg[:-1]) * np.diff(g))])
            x = np.interp(mu, cum, g)
            rho = exact(scene, x, t)[0]
        h = scene.eta * m / (rho if scene.h == "adaptive" else rho0)
        most = max(most, int(np.sum(np.asarray(far_need(x, h, near, window, reach)))))
    return max(8, int(math.ceil(FAR_MARGIN * most)))


def exact(scene: GasScene, x, t: float, derivative: bool = False):
    """The exact ``(ρ, u, p)`` at positions ``x`` (m) and time ``t`` (s), numpy
    (and their x-derivatives, almost everywhere, with ``derivative``)."""
    from ..exact_gas import noh_sample, riemann_sample

    if scene.exact == "none":
        raise ValueError(f"exact: the scene {scene.name!r} declares no exact solution (exact='none')")
    if scene.exact == "noh":
        return noh_sample(np.asarray(x) - scene.x_diaphragm, t, scene.gamma, scene.left[0], abs(scene.left[1]),
                          scene.left[2], derivative=derivative)
    return riemann_sample(scene.left, scene.right, scene.gamma, x, t, scene.x_diaphragm, derivative=derivative)


# ---------------------------------------------------------------- validation
def _num(name, v, lo=None, hi=None, strict_lo=True, integer=False):
    ok_type = isinstance(v, int) if integer else isinstance(v, (int, float))
    if isinstance(v, bool) or not ok_type or not math.isfinite(v):
        raise ValueError(f"{name}: must be a finite {'integer' if integer else 'number'}; got {v!r}")
    if lo is not None and (v <= lo if strict_lo else v < lo):
        raise ValueError(f"{name}: must be {'>' if strict_lo else '>='} {lo}; got {v!r}")
    if hi is not None and v > hi:
        raise ValueError(f"{name}: must be <= {hi}; got {v!r}")


def _choice(name, v, valid):
    if v not in valid:
        raise ValueError(f"{name}: got {v!r}; valid values are {list(valid)}")


def check(scene: GasScene) -> GasScene:
    """Validate every field (``ValueError``: which field, what value, what is valid); returns the scene."""
    if not isinstance(scene.eos, tuple(EOS_KINDS.values())):
        raise ValueError(f"eos: got {scene.eos!r}; valid kinds are {sorted(EOS_KINDS)}")
    scene.eos.check()
    for side in ("left", "right"):
        st = getattr(scene, side)
        if not (isinstance(st, (tuple, list)) and len(st) == 3):
            raise ValueError(f"{side}: must be a (rho, u, p) triple; got {st!r}")
        _num(f"{side}.rho", st[0], 0.0)
        _num(f"{side}.u", st[1])
        _num(f"{side}.p", st[2], 0.0 if not isinstance(scene.eos, Linear) else None)
    for f in ("x_min", "x_max", "x_diaphragm"):
        _num(f, getattr(scene, f))
    if not scene.x_min < scene.x_diaphragm < scene.x_max:
        raise ValueError(f"x_diaphragm: must lie inside (x_min, x_max) = ({scene.x_min}, {scene.x_max}); "
                         f"got {scene.x_diaphragm!r}")
    _num("n_left", scene.n_left, 1, 10**7, strict_lo=False, integer=True)
    _num("n_right", scene.n_right, 1, 10**7, strict_lo=False, integer=True)
    _num("t_end", scene.t_end, 0.0)
    _num("courant", scene.courant, 0.0, 2.0)
    get_kernel(scene.kernel)
    _num("eta", scene.eta, 0.0, 6.0)
    _choice("h", scene.h, H_MODES)
    _choice("density", scene.density, DENSITY_MODES)
    _choice("energy", scene.energy, ENERGY_FORMS)
    _choice("integrator", scene.integrator, INTEGRATORS)
    _choice("exact", scene.exact, EXACT_KINDS)
    _choice("dtype", scene.dtype, ("float64", "float32"))
    _num("alpha", scene.alpha, 0.0, strict_lo=False)
    _num("beta", scene.beta, 0.0, strict_lo=False)
    if scene.switch is not None:
        sw = scene.switch
        if not isinstance(sw, Switch):
            raise ValueError(f"switch: must be a Switch or None; got {sw!r}")
        _num("switch.alpha_min", sw.alpha_min, 0.0, strict_lo=False)
        _num("switch.alpha_max", sw.alpha_max, 0.0)
        _num("switch.ell", sw.ell, 0.0)
        if sw.alpha_min > sw.alpha_max:
            raise ValueError(f"switch.alpha_min: must be <= alpha_max ({sw.alpha_max}); got {sw.alpha_min!r}")
        if sw.alpha_start is not None:
            _num("switch.alpha_start", sw.alpha_start, 0.0, strict_lo=False)
    if scene.alpha_u is not None:
        _num("alpha_u", scene.alpha_u, 0.0, strict_lo=False)
        if not scene.eos.energy:
            raise ValueError(f"alpha_u: artificial conductivity acts on the thermal energy, which only the "
                             f"ideal_gas equation of state evolves; this scene's eos is {scene.eos.kind}")
    if scene.exact == "noh":
        if not isinstance(scene.eos, IdealGas):
            raise ValueError(f"exact: noh is the ideal gas's problem; this scene's eos is {scene.eos.kind}")
        if not (scene.left[1] > 0 and scene.right[1] == -scene.left[1] and scene.left[0] == scene.right[0]):
            raise ValueError("exact: noh needs two equal streams meeting at the diaphragm: left u > 0, "
                             f"right u = -left u, equal densities; got left={scene.left}, right={scene.right}")
    elif scene.exact == "riemann" and not isinstance(scene.eos, IdealGas):
        raise ValueError(f"exact: the Riemann solution is the ideal gas's; this scene's eos is {scene.eos.kind} "
                         "(choose eos ideal_gas, or run it without an exact solution)")
    if scene.window is not None:
        _num("window", scene.window, 1, 10**4, strict_lo=False, integer=True)
    if scene.near is not None:
        _num("near", scene.near, 1, 10**4, strict_lo=False, integer=True)
    if scene.far_capacity is not None:
        _num("far_capacity", scene.far_capacity, 1, 10**6, strict_lo=False, integer=True)
    if scene.buffer is not None:
        _num("buffer", scene.buffer, 0, 10**4, strict_lo=False, integer=True)
    if scene.n_steps > 10**7:
        raise ValueError(f"courant: {scene.courant} needs {scene.n_steps} steps to t_end={scene.t_end}; "
                         "the most a run takes is 1e7")
    return scene


# ---------------------------------------------------------------- presets
def sod(**changes) -> GasScene:
    """Sod's shock tube (γ = 1.4, (1, 0, 1) | (0.125, 0, 0.1), x in [−0.5, 0.5],
    t = 0.2), equal-mass particles: 320 | 40 by default."""
    return check(dataclasses.replace(GasScene(), **changes))


def strong_tube(**changes) -> GasScene:
    """Toro's test 3: ρ = 1 both sides, p = 1000 | 0.01, x in [0, 1], diaphragm
    0.5, t = 0.012; equal spacing (equal mass): 200 | 200 by default.  Its energy
    equation is the asymmetric form: the symmetric one (the reading) hands the
    cold side half of the hot side's work and drives its energy negative
    within three steps (measured, docs/stability.md)."""
    base = GasScene(name="strong_tube", left=(1.0, 0.0, 1000.0), right=(1.0, 0.0, 0.01), x_min=0.0, x_max=1.0,
                    x_diaphragm=0.5, n_left=200, n_right=200, t_end=0.012, energy="asymmetric")
    return check(dataclasses.replace(base, **changes))


def noh(**changes) -> GasScene:
    """Noh's planar problem: γ = 5/3, ρ = 1, p = 1e-6, two streams u = ±1
    meeting at 0, x in [−1, 1], t = 0.6 (the shock at ±0.2; the tube's outer
    particles are still in the streams); 200 | 200."""
    base = GasScene(name="noh", eos=IdealGas(5.0 / 3.0), left=(1.0, 1.0, 1e-6), right=(1.0, -1.0, 1e-6),
                    x_min=-1.0, x_max=1.0, n_left=200, n_right=200, t_end=0.6, exact="noh")
    return check(dataclasses.replace(base, **changes))


GAS_PRESETS = MappingProxyType({"sod": sod, "noh": noh, "strong_tube": strong_tube})
