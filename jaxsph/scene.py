"""The static description of a simulation: :class:`Scene` (docs/physics.md §1-§5).

A ``Scene`` is a frozen, hashable dataclass: everything that fixes the shape
and the structure of the compiled program lives here (domain, spacing, kernel,
integrator, the effects that are on, sources, snapshot times, dtype).  It is
validated when it is made: a bad field raises ``ValueError`` naming the field,
the value given and what would be valid, before anything is compiled.

The traced parameters (alpha_Pi, beta_Pi and the time step for a given number
of steps) have their defaults here but are passed to the solver as
:class:`jaxsph.solver.Params`, so changing them never recompiles.

Units are SI throughout: metres, seconds, kg/m^3, Pa, rad/s.
"""
from __future__ import annotations

import dataclasses
import math
import warnings
import tomllib
from types import MappingProxyType
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .kernels import KERNELS, get_kernel

__all__ = [
    "Source",
    "Pulse",
    "RadialPulse",
    "StandingMode",
    "Absorber",
    "WALL_KINDS",
    "Scene",
    "propagation",
    "interference",
    "pulse",
    "convergence_pulse",
    "pulse2d",
    "pulses2d",
    "pulse3d",
    "mode2d",
    "propagation2d",
    "rigid_end",
    "soft_end",
    "pipe",
    "absorber",
    "room2d",
    "load_scene",
    "scene_from_dict",
    "PRESETS",
    "RUNAWAY_FACTOR",
    "PresetAdjusted",
]

_TOL = 1e-9  # relative tolerance used when matching positions to lattice sites

#: A run is flagged unstable once |δρ| exceeds this many times the scene's
#: amplitude scale / c0^2 (a linear acoustic field never exceeds ~2x).
RUNAWAY_FACTOR = 10.0

#: Largest particle count and step count a scene may ask for. Beyond these a
#: run cannot fit the memory or the time of any machine this targets; they also
#: catch sizes so small that ``C * h / c0`` underflows.
MAX_PARTICLES = 10**8
MAX_STEPS = 10**9
#: Most lattice sites within the kernel's support along an axis (the compiled
#: step has one pair group per lattice offset: its size and compile time grow
#: with them), and the most memory a scene's pair arrays may need.
MAX_REACH = 64
MAX_PAIR_BYTES = 8 * 2**30


def _bad(field_name: str, value: Any, valid: str) -> ValueError:
    return ValueError(f"{field_name}: got {value!r}; {valid}")


def _real(field_name: str, value: Any, *, positive=False, nonneg=False) -> float:
    """Check that ``value`` is a finite real number (not bool, not str)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _bad(field_name, value, "expected a finite real number")
    v = float(value)
    if not math.isfinite(v):
        raise _bad(field_name, value, "expected a finite real number")
    if positive and not v > 0:
        raise _bad(field_name, value, "must be > 0")
    if nonneg and not v >= 0:
        raise _bad(field_name, value, "must be >= 0")
    return v


def _choice(field_name: str, value: Any, choices) -> str:
    if not isinstance(value, str) or value not in choices:
        raise _bad(field_name, value, f"valid values are {sorted(choices)}")
    return value


def _bool(field_name: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise _bad(field_name, value, "expected true or false")
    return value


def _interval(field_name: str, value: Any) -> tuple[float, float]:
    if not isinstance(value, (tuple, list)) or len(value) != 2:
        raise _bad(field_name, value, "expected an interval [lo, hi]")
    lo = _real(f"{field_name}[0]", value[0])
    hi = _real(f"{field_name}[1]", value[1])
    if not lo < hi:
        raise _bad(field_name, value, "expected lo < hi")
    return (lo, hi)


@dataclass(frozen=True)
class Source:
    """A plane-wave source strip ``lo <= x <= hi`` (along axis 0).

    After every update its particles are set to the travelling wave
    ``p = amplitude * sin(omega t - k s)``, ``k = omega / c0``, where ``s`` is
    the distance from the strip's inner edge into the field (negative inside
    the strip); ``u = direction * p / (rho0 c0)`` and ``delta_rho = p / c0^2``.

    Attributes:
      lo, hi: strip bounds (m).
      amplitude: P_A (Pa).
      omega: angular frequency (rad/s).
      direction: +1 for a right-going wave (inner edge ``hi``), -1 for
        left-going (inner edge ``lo``).
    """

    lo: float
    hi: float
    amplitude: float
    omega: float
    direction: int = 1

    def __post_init__(self):
        lo, hi = _interval("sources.[lo, hi]", (self.lo, self.hi))
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)
        object.__setattr__(self, "amplitude", _real("sources.amplitude", self.amplitude))
        object.__setattr__(self, "omega", _real("sources.omega", self.omega, positive=True))
        if isinstance(self.direction, bool) or self.direction not in (1, -1):
            raise _bad("sources.direction", self.direction, "valid values are +1 (right) and -1 (left)")
        object.__setattr__(self, "direction", int(self.direction))

    @property
    def edge(self) -> float:
        """The inner edge, where ``s = 0`` (m)."""
        return self.hi if self.direction > 0 else self.lo


@dataclass(frozen=True)
class Pulse:
    """A smooth compact initial pulse on a periodic domain (docs/physics.md §4).

    ``p0(x) = amplitude * (1 - xi^2)^6`` for ``|xi| < 1``, ``xi = (x - center)/half_width``,
    else 0 (C^5 smooth).  ``direction = 0`` starts with ``u = 0`` (two halves
    travelling each way); ``+1`` / ``-1`` start with ``u = ±p0/(rho0 c0)``
    (one pulse travelling right / left).
    """

    center: float
    half_width: float
    amplitude: float
    direction: int = 0

    def __post_init__(self):
        object.__setattr__(self, "center", _real("pulse.center", self.center))
        object.__setattr__(self, "half_width", _real("pulse.half_width", self.half_width, positive=True))
        object.__setattr__(self, "amplitude", _real("pulse.amplitude", self.amplitude))
        if isinstance(self.direction, bool) or self.direction not in (-1, 0, 1):
            raise _bad("pulse.direction", self.direction, "valid values are -1, 0 and +1")
        object.__setattr__(self, "direction", int(self.direction))


def _point(field_name: str, value: Any, dim: int | None = None) -> tuple[float, ...]:
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        value = (value,)
    if not isinstance(value, (tuple, list)) or not 1 <= len(value) <= 3 or (dim is not None and len(value) != dim):
        want = f"{dim} coordinates" if dim is not None else "1 to 3 coordinates"
        raise _bad(field_name, value, f"expected a point: {want} (m)")
    return tuple(_real(f"{field_name}[{a}]", v) for a, v in enumerate(value))


@dataclass(frozen=True)
class RadialPulse:
    """A radial Gaussian pulse ``p0(r) = amplitude * exp(-r^2 / (2 sigma^2))``,
    ``r = |x - center|``, ``u0 = 0`` (docs/physics.md §8), in any dimension.

    Its theory is exact in 1, 2 and 3 dimensions (with images across walls
    and periods); the scene's box must keep the wave away from its open
    faces until the end time.

    Attributes:
      center: one coordinate per axis (m).
      sigma: the Gaussian's width σ (m).
      amplitude: A (Pa).
    """

    center: tuple
    sigma: float
    amplitude: float

    def __post_init__(self):
        object.__setattr__(self, "center", _point("radial_pulses.center", self.center))
        object.__setattr__(self, "sigma", _real("radial_pulses.sigma", self.sigma, positive=True))
        object.__setattr__(self, "amplitude", _real("radial_pulses.amplitude", self.amplitude))


@dataclass(frozen=True)
class StandingMode:
    """A plane standing mode in a periodic box, ``p0 = amplitude * cos(k . (x - lo))``,
    ``u0 = 0``, ``k = 2 pi (m/L_0, n/L_1, l/L_2)`` (docs/physics.md §8).

    Attributes:
      numbers: the whole numbers ``(m[, n[, l]])``, one per axis, not all 0.
      amplitude: A (Pa).
    """

    numbers: tuple
    amplitude: float

    def __post_init__(self):
        nums = self.numbers
        if isinstance(nums, int) and not isinstance(nums, bool):
            nums = (nums,)
        if (not isinstance(nums, (tuple, list)) or not 1 <= len(nums) <= 3
                or any(isinstance(v, bool) or not isinstance(v, int) for v in nums) or not any(nums)):
            raise _bad("mode.numbers", self.numbers, "expected one whole number per axis, not all 0")
        object.__setattr__(self, "numbers", tuple(int(v) for v in nums))
        object.__setattr__(self, "amplitude", _real("mode.amplitude", self.amplitude))


@dataclass(frozen=True)
class Absorber:
    """The absorbing layer of every face declared ``"absorbing"`` (docs/physics.md §9).

    Inside a layer of thickness ``thickness`` next to its face the equations
    gain the damping ``dδρ/dt -= σ δρ`` and ``du/dt -= σ u``, with

        σ(ξ) = (c0 / thickness) · Σ_q a_q ξ^q,   q = 1 .. 4,

    ``ξ`` the depth into the layer as a fraction of its thickness (0 at its
    inner edge, 1 at the face); behind the layer the face is a rigid wall.
    The hand-chosen profile is ``a_order = strength`` (the others 0); the
    coefficients are traced (``Params.absorber``), so they can be optimised.

    Attributes:
      thickness: layer thickness (m).
      strength: ``a_order`` (dimensionless; the wave's amplitude falls by
        ``exp(-strength / (order + 1))`` on one crossing of the layer).
      order: the profile's power, 1 to 4.
    """

    thickness: float
    strength: float
    order: int = 2

    def __post_init__(self):
        object.__setattr__(self, "thickness", _real("absorber.thickness", self.thickness, positive=True))
        object.__setattr__(self, "strength", _real("absorber.strength", self.strength, nonneg=True))
        if isinstance(self.order, bool) or self.order not in (1, 2, 3, 4):
            raise _bad("absorber.order", self.order, "valid values are 1, 2, 3 and 4")
        object.__setattr__(self, "order", int(self.order))

    @property
    def coefficients(self) -> tuple:
        """The profile's ``(a_1, a_2, a_3, a_4)``."""
        return tuple(self.strength if q == self.order else 0.0 for q in (1, 2, 3, 4))


#: What a domain face may be: ``open`` (the domain just ends: a particle there
#: misses part of its support), ``rigid`` (u·n = 0, ∂p/∂n = 0), ``soft``
#: (pressure release, p = 0) or ``absorbing`` (a damping layer, then rigid).
WALL_KINDS = ("open", "rigid", "soft", "absorbing")

_CHOICES = MappingProxyType({
    "integrator": ("liu", "symplectic"),
    "dt_scale": ("h", "dx"),
    "source_drive": ("pu", "p"),
    "viscosity": ("off", "monaghan"),
    "dtype": ("float64", "float32"),
    "pair_path": ("auto", "lattice", "general"),
    "kernel_correction": ("off", "cspm"),
})


@dataclass(frozen=True)
class Scene:
    """Everything static about a run.  Frozen and hashable.

    Attributes (SI units):
      name: a label.
      domain: ``((lo, hi),)`` per axis (m); 1D scenes have one axis.  A 1D
        domain may be given as ``(lo, hi)``.  Particles sit at the lattice
        sites ``i * dx`` inside it (anchored at x = 0).
      periodic: pairs wrap around (domain ``[lo, hi)``, length a multiple of dx):
        one bool for every axis, or one per axis (``(False, True)``: a strip
        along axis 0 in a box periodic along axis 1).
      dx: particle spacing Δx (m).  h: smoothing length (m), ``dx <= h``.
      kernel: ``"cubic"``, ``"quintic"`` or ``"gaussian"``.
      c0: sound speed (m/s).  rho0: rest density (kg/m^3).
      end_time: T (s).  courant: C.
      dt_scale: **reading** ``"h"``: Δt = C h / c0 (default); ``"dx"``: Δt = C Δx / c0.
        Then ``n_steps = round(T/Δt)`` and Δt = T / n_steps.
      integrator: ``"liu"`` (Liu & Liu leap-frog, default) or ``"symplectic"``
        (kick-drift Störmer-Verlet).
      sources: tuple of :class:`Source`.
      source_drive: **reading** ``"pu"``: sources set p (δρ) and u (default);
        ``"p"``: sources set p (δρ) only, u evolves by SPH.
      pulse: an initial :class:`Pulse` (periodic verification scenes) or None.
      radial_pulses: tuple of :class:`RadialPulse` (Gaussian pulses, any dimension).
      mode: an initial :class:`StandingMode` (a periodic box) or None.
      error_region: ``(lo, hi)`` along axis 0 where ε_pre is measured (source
        particles excluded); None means the whole domain.  With radial pulses
        the error is measured in the discs (balls) of radius ``c0 T + 4 sigma``
        around their centres (and inside ``error_region`` if it is given).
      error_P: the reference pressure P of ε_pre (Pa).
      viscosity: ``"off"`` (standard SPH, Π = 0) or ``"monaghan"``.
      alpha, beta: default α_Π, β_Π (traced: overridable per run without recompiling).
      moving: **reading** True: Lagrangian particles, dx/dt = u (default);
        False: particles fixed at their sites, kernel gradients computed once.
      snapshots: times (s) at which the fields are recorded (rounded to the
        nearest step).
      sensors: positions (m) where the pressure is recorded over time (at the
        nearest particle site), every ``sensor_stride`` steps: numbers along
        axis 0 in 1D, points (one coordinate per axis) in 2D and 3D.
      dtype: ``"float64"`` (default; needs JAX x64 mode) or ``"float32"``.
      pair_path: ``"auto"`` (the lattice fast path: shifted slices of the
        padded fields, any dimension), ``"lattice"`` or ``"general"``
        (gather/scatter over pair arrays, for any particle set).
      walls: what each face of the domain is, one ``(lo, hi)`` pair of
        :data:`WALL_KINDS` per axis (a 1D scene may give one pair); empty:
        every face open.  A ``rigid`` or ``soft`` wall lies at its face, which
        must be a lattice site; the particle there sits on the wall and the
        mirror images of the particles beyond it complete every support
        (docs/physics.md §9).  Walls need the lattice path and a non-periodic axis.
      absorber: the :class:`Absorber` of the ``absorbing`` faces (required
        when one is declared).
      jitter: particles start displaced from their lattice sites by up to
        ``jitter * dx`` along each axis (uniform, seeded by ``jitter_seed``;
        0: on the lattice).  A perturbed arrangement for testing gradient
        corrections; the displacement must keep every pair of the fixed
        support within it (``2 sqrt(d) jitter dx`` below the support's skin).
        Particles on a wall keep their normal coordinate.
      jitter_seed: the seed of the jitter (an integer >= 0).
      kernel_correction: ``"off"`` (default) or ``"cspm"``: every kernel
        gradient corrected by the particle's CSPM matrix (docs/physics.md §10).
    """

    name: str = "custom"
    domain: tuple = ((-10.0, 90.0),)
    periodic: bool = False
    dx: float = 0.04
    h: float = 0.13
    kernel: str = "cubic"
    c0: float = 340.0
    rho0: float = 1.0
    end_time: float = 0.25
    courant: float = 0.04
    dt_scale: str = "h"
    integrator: str = "liu"
    sources: tuple = ()
    source_drive: str = "pu"
    pulse: Pulse | None = None
    radial_pulses: tuple = ()
    mode: StandingMode | None = None
    error_region: tuple | None = None
    error_P: float = 1.0
    viscosity: str = "off"
    alpha: float = 0.0
    beta: float = 0.0
    moving: bool = True
    snapshots: tuple = ()
    sensors: tuple = ()
    sensor_stride: int = 1
    dtype: str = "float64"
    pair_path: str = "auto"
    walls: tuple = ()
    absorber: Absorber | None = None
    jitter: float = 0.0
    jitter_seed: int = 0
    kernel_correction: str = "off"

    # ------------------------------------------------------------------ checks
    def __post_init__(self):
        s = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731
        if not isinstance(self.name, str):
            raise _bad("name", self.name, "expected a string")
        dom = self.domain
        if isinstance(dom, (tuple, list)) and len(dom) == 2 and not isinstance(dom[0], (tuple, list)):
            dom = (dom,)
        if not isinstance(dom, (tuple, list)) or not 1 <= len(dom) <= 3:
            raise _bad("domain", self.domain, "expected [lo, hi] or one [lo, hi] per axis (1 to 3 axes)")
        s("domain", tuple(_interval(f"domain[{a}]", d) for a, d in enumerate(dom)))
        per = self.periodic
        if isinstance(per, (tuple, list)):
            if len(per) != len(self.domain):
                raise _bad("periodic", per, f"expected true/false or one per axis ({len(self.domain)} axes)")
            per = tuple(_bool(f"periodic[{a}]", v) for a, v in enumerate(per))
            per = per[0] if len(set(per)) == 1 else per  # one bool when all axes agree
        else:
            per = _bool("periodic", per)
        s("periodic", per)
        s("moving", _bool("moving", self.moving))
        for k in ("dx", "h", "c0", "rho0", "end_time", "courant", "error_P"):
            s(k, _real(k, getattr(self, k), positive=True))
        for k in ("alpha", "beta"):
            s(k, _real(k, getattr(self, k), nonneg=True))
        s("jitter", _real("jitter", self.jitter, nonneg=True))
        if not self.jitter < 0.5:
            raise _bad("jitter", self.jitter, "must be < 0.5 (a fraction of dx)")
        if isinstance(self.jitter_seed, bool) or not isinstance(self.jitter_seed, int) or self.jitter_seed < 0:
            raise _bad("jitter_seed", self.jitter_seed, "expected an integer >= 0")
        if not isinstance(self.kernel, str) or self.kernel not in KERNELS:
            raise _bad("kernel", self.kernel, f"valid kernels are {sorted(KERNELS)}")
        for k, choices in _CHOICES.items():
            _choice(k, getattr(self, k), choices)
        if self.dx > self.h:
            raise _bad("dx", self.dx, f"must be <= h = {self.h} (a particle needs neighbours within its smoothing length)")
        support = get_kernel(self.kernel).radius(self.h)
        for a, (lo, hi) in enumerate(self.domain):
            if hi - lo < 2 * support + self.dx:
                raise _bad(f"domain[{a}]", (lo, hi), f"must be longer than two kernel supports plus dx ({2 * support + self.dx:g} m)")
            if self.periodic_axes[a]:
                n = (hi - lo) / self.dx
                if abs(n - round(n)) > 1e-6 * max(1.0, n):
                    raise _bad(f"domain[{a}]", (lo, hi), f"a periodic domain's length must be a multiple of dx = {self.dx}")
        n_part = 1.0
        for lo, hi in self.domain:
            n_part *= (hi - lo) / self.dx + 1
        if not n_part <= MAX_PARTICLES:
            raise _bad("dx", self.dx, f"gives about {n_part:.3g} particles; at most {MAX_PARTICLES:.0e} are supported")
        est = self.work_estimate(n_part)
        if est["pair_bytes"] > MAX_PAIR_BYTES:
            raise _bad("dx", self.dx, f"gives about {n_part:.3g} particles and {est['pairs']:.3g} pairs, whose arrays "
                       f"need about {est['pair_bytes'] / 2**30:.3g} GiB; at most {MAX_PAIR_BYTES / 2**30:g} GiB are "
                       f"supported on this machine: use a larger dx or a smaller domain")
        reach = support / self.dx
        if reach > MAX_REACH:
            raise _bad("dx", self.dx, f"h/dx = {self.h / self.dx:.4g} puts {reach:.0f} lattice sites within the "
                       f"{self.kernel} kernel's support ({support:g} m) along an axis; at most {MAX_REACH} are "
                       f"supported (the compiled step grows with them): use dx >= {support / MAX_REACH:.3g} m")
        scale = self.h if self.dt_scale == "h" else self.dx
        dt0 = self.courant * scale / self.c0
        if not (dt0 > 0 and math.isfinite(dt0)) or not self.end_time / dt0 <= MAX_STEPS:
            raise _bad("courant", self.courant,
                       f"the time step C*{self.dt_scale}/c0 = {dt0:.3g} s gives {self.end_time / dt0 if dt0 > 0 else math.inf:.3g} "
                       f"steps to end_time = {self.end_time:g} s; at most {MAX_STEPS:.0e} are supported")
        self._check_walls()
        # sources
        if not isinstance(self.sources, (tuple, list)):
            raise _bad("sources", self.sources, "expected a list of sources")
        srcs = []
        for src in self.sources:
            if isinstance(src, dict):
                src = _from_table(Source, src, "sources")
            if not isinstance(src, Source):
                raise _bad("sources", src, "expected Source objects or tables")
            srcs.append(src)
        s("sources", tuple(srcs))
        lo0, hi0 = self.domain[0]
        if self.sources and self.periodic_axes[0]:
            raise _bad("sources", "...", "sources on a domain periodic along axis 0 are not supported; use a pulse")
        for q, src in enumerate(self.sources):
            if src.lo < lo0 - _TOL or src.hi > hi0 + _TOL:
                raise _bad(f"sources[{q}]", (src.lo, src.hi), f"the strip must lie inside the domain {(lo0, hi0)}")
            if src.hi - src.lo < support:
                raise _bad(f"sources[{q}]", (src.lo, src.hi), f"the strip must be at least one kernel support ({support:g} m) wide")
            front = src.edge + src.direction * self.c0 * self.end_time
            if not lo0 <= front <= hi0:
                raise _bad(
                    "end_time",
                    self.end_time,
                    f"source {q}'s front would be at x = {front:g} m, outside the domain {(lo0, hi0)}; "
                    f"the largest valid end time is {(hi0 - src.edge if src.direction > 0 else src.edge - lo0) / self.c0:g} s",
                )
        if self.pulse is not None:
            p = self.pulse
            if isinstance(p, dict):
                p = _from_table(Pulse, p, "pulse")
                s("pulse", p)
            if not isinstance(p, Pulse):
                raise _bad("pulse", p, "expected a Pulse or a table")
            if not self.periodic_axes[0]:
                raise _bad("pulse", p, "an initial pulse needs periodic = true (its theory wraps around)")
            if not (lo0 <= p.center - p.half_width and p.center + p.half_width <= hi0):
                raise _bad("pulse", p, f"the pulse must lie inside the domain {(lo0, hi0)}")
            if 2 * p.half_width > hi0 - lo0:
                raise _bad("pulse.half_width", p.half_width, "the pulse must be shorter than the domain")
        self._check_radial_and_mode(support)
        if not self.sources and self.pulse is None and not self.radial_pulses and self.mode is None:
            raise _bad("sources", (), "a scene needs at least one source or an initial pulse, radial pulse or mode")
        # error region
        if self.error_region is not None:
            er = _interval("error_region", self.error_region)
            if er[0] < lo0 - _TOL or er[1] > hi0 + _TOL:
                raise _bad("error_region", er, f"must lie inside the domain {(lo0, hi0)}")
            s("error_region", er)
        # snapshots
        if not isinstance(self.snapshots, (tuple, list)):
            raise _bad("snapshots", self.snapshots, "expected a list of times")
        snaps = tuple(_real("snapshots", t, nonneg=True) for t in self.snapshots)
        for t in snaps:
            if t > self.end_time * (1 + 1e-12):
                raise _bad("snapshots", t, f"snapshot times must lie in [0, end_time = {self.end_time}]")
        if list(snaps) != sorted(set(snaps)):
            raise _bad("snapshots", snaps, "snapshot times must be increasing and distinct")
        s("snapshots", snaps)
        if not isinstance(self.sensors, (tuple, list)):
            raise _bad("sensors", self.sensors, "expected a list of positions (m)")
        if self.dim == 1:
            sens = tuple(_real("sensors", x[0] if isinstance(x, (tuple, list)) and len(x) == 1 else x)
                         for x in self.sensors)
            pts = [(x,) for x in sens]
        else:
            sens = pts = tuple(_point(f"sensors[{q}]", x, self.dim) for q, x in enumerate(self.sensors))
        for q, pt in enumerate(pts):
            if not all(lo <= c <= hi for c, (lo, hi) in zip(pt, self.domain)):
                raise _bad(f"sensors[{q}]", pt[0] if self.dim == 1 else pt,
                           f"sensor positions must lie inside the domain {self.domain if self.dim > 1 else (lo0, hi0)}")
        s("sensors", sens)
        if isinstance(self.sensor_stride, bool) or not isinstance(self.sensor_stride, int) or self.sensor_stride < 1:
            raise _bad("sensor_stride", self.sensor_stride, "expected an integer >= 1")

    def _check_walls(self):
        w = self.walls
        if isinstance(w, (tuple, list)) and len(w) == 2 and all(isinstance(v, str) for v in w):
            w = (tuple(w),)
        if not isinstance(w, (tuple, list)) or (w and len(w) != self.dim):
            raise _bad("walls", self.walls, f"expected one [lo, hi] pair of {list(WALL_KINDS)} per axis ({self.dim})")
        faces = []
        for a, pair in enumerate(w):
            if not isinstance(pair, (tuple, list)) or len(pair) != 2:
                raise _bad(f"walls[{a}]", pair, f"expected a [lo, hi] pair of {list(WALL_KINDS)}")
            faces.append(tuple(_choice(f"walls[{a}][{b}]", v, WALL_KINDS) for b, v in enumerate(pair)))
        faces = tuple(faces)
        if all(f == ("open", "open") for f in faces):
            faces = ()
        object.__setattr__(self, "walls", faces)
        ab = self.absorber
        if isinstance(ab, dict):
            ab = _from_table(Absorber, ab, "absorber")
            object.__setattr__(self, "absorber", ab)
        if ab is not None and not isinstance(ab, Absorber):
            raise _bad("absorber", ab, "expected an Absorber or a table")
        kinds = {k for f in faces for k in f}
        if "absorbing" in kinds and ab is None:
            raise _bad("absorber", None, "a face is absorbing: give the layer ([absorber] thickness, strength)")
        if ab is not None and "absorbing" not in kinds:
            raise _bad("absorber", ab, "no face is absorbing: declare one in walls, or drop the absorber")
        if not faces:
            return
        if self.pair_path == "general":
            raise _bad("walls", faces, "walls and absorbing layers need the lattice path (pair_path auto or lattice)")
        for a, (pair, (lo, hi)) in enumerate(zip(faces, self.domain)):
            if self.periodic_axes[a] and pair != ("open", "open"):
                raise _bad(f"walls[{a}]", pair, "a periodic axis has no faces: use open, or periodic = false")
            for b, (kind, x) in enumerate(zip(pair, (lo, hi))):
                if kind == "open":
                    continue
                q = x / self.dx
                if abs(q - round(q)) > 1e-6 * max(1.0, abs(q)):
                    raise _bad(f"domain[{a}][{b}]", x, f"a {kind} face must lie on a lattice site (a multiple of "
                               f"dx = {self.dx}): e.g. {round(q) * self.dx:g}")
            if ab is not None and "absorbing" in pair:
                n_layers = pair.count("absorbing")
                if n_layers * ab.thickness > (hi - lo) - 2 * get_kernel(self.kernel).radius(self.h):
                    raise _bad("absorber.thickness", ab.thickness, f"the layer(s) leave no room in domain[{a}] = {(lo, hi)}")

    @property
    def faces(self) -> tuple:
        """Per axis ``(lo, hi)`` of :data:`WALL_KINDS` (open where ``walls`` is empty)."""
        return self.walls if self.walls else (("open", "open"),) * self.dim

    @property
    def mirrors(self) -> tuple:
        """Per axis ``(s_lo, s_hi)``: the parity of δρ in the mirror images
        across each face (+1 rigid and the wall behind an absorbing layer,
        -1 soft) or 0 (no images: open or periodic)."""
        sign = {"open": 0, "rigid": 1, "soft": -1, "absorbing": 1}
        return tuple(tuple(0 if per else sign[k] for k in pair) for pair, per in zip(self.faces, self.periodic_axes))

    def _check_radial_and_mode(self, support: float):
        if not isinstance(self.radial_pulses, (tuple, list)):
            raise _bad("radial_pulses", self.radial_pulses, "expected a list of radial pulses")
        pulses = []
        for q, rp in enumerate(self.radial_pulses):
            if isinstance(rp, dict):
                rp = _from_table(RadialPulse, rp, "radial_pulses")
            if not isinstance(rp, RadialPulse):
                raise _bad(f"radial_pulses[{q}]", rp, "expected RadialPulse objects or tables")
            if len(rp.center) != self.dim:
                raise _bad(f"radial_pulses[{q}].center", rp.center, f"expected {self.dim} coordinates")
            reach = self.c0 * self.end_time + 4 * rp.sigma + 2 * support
            for a, (c, (lo, hi), (k_lo, k_hi)) in enumerate(zip(rp.center, self.domain, self.faces)):
                if not lo < c < hi:
                    raise _bad(f"radial_pulses[{q}].center", rp.center, f"must lie inside domain[{a}] = {(lo, hi)}")
                open_lo = open_hi = not self.periodic_axes[a]  # periodic: the theory's images wrap around
                open_lo, open_hi = open_lo and k_lo == "open", open_hi and k_hi == "open"
                if (open_lo and c - reach < lo) or (open_hi and c + reach > hi):
                    room = min(c - lo if open_lo else math.inf, hi - c if open_hi else math.inf) - 4 * rp.sigma - 2 * support
                    hold = (round(c - reach - self.dx, 9) if open_lo else lo, round(c + reach + self.dx, 9) if open_hi else hi)
                    longest = room / self.c0
                    raise _bad("end_time", self.end_time,
                               f"radial pulse {q}'s wave (c0 T + 4 sigma + two kernel supports = {reach:g} m from "
                               f"its centre) would reach the edge of domain[{a}] = {(lo, hi)}; a domain[{a}] of "
                               f"{hold} holds this run"
                               + (f", or the largest valid end time here is {longest:.4g} s" if longest > 0.01 * self.end_time
                                  else ""))
            pulses.append(rp)
        object.__setattr__(self, "radial_pulses", tuple(pulses))
        m = self.mode
        if m is not None:
            if isinstance(m, dict):
                m = _from_table(StandingMode, m, "mode")
                object.__setattr__(self, "mode", m)
            if not isinstance(m, StandingMode):
                raise _bad("mode", m, "expected a StandingMode or a table")
            if len(m.numbers) != self.dim:
                raise _bad("mode.numbers", m.numbers, f"expected {self.dim} whole numbers, one per axis")
            if not all(self.periodic_axes):
                raise _bad("mode", m, "a standing mode needs periodic = true on every axis")

    # -------------------------------------------------------------- derived
    def work_estimate(self, n_particles: float | None = None) -> dict:
        """Rough size of the run's pair arrays before any is built:
        ``pairs`` ~ N x the lattice offsets in half the support's ball, and
        ``pair_bytes`` ~ 64 d bytes a pair (separations, gradients, stored
        pair terms and their tangents)."""
        if n_particles is None:
            n_particles = 1.0
            for lo, hi in self.domain:
                n_particles *= (hi - lo) / self.dx + 1
        R = get_kernel(self.kernel).radius(self.h) / self.dx
        d = len(self.domain)
        half = R if d == 1 else (math.pi * R * R / 2 if d == 2 else 2 * math.pi * R**3 / 3)
        pairs = n_particles * max(half, 1.0)
        return dict(n_particles=n_particles, pairs=pairs, pair_bytes=pairs * 64 * d)

    @property
    def periodic_axes(self) -> tuple[bool, ...]:
        """Whether each axis is periodic."""
        p = self.periodic
        return tuple(p) if isinstance(p, tuple) else (p,) * len(self.domain)

    @property
    def dim(self) -> int:
        """Number of space dimensions d."""
        return len(self.domain)

    @property
    def kernel_obj(self):
        return get_kernel(self.kernel)

    @property
    def mass(self) -> float:
        """Particle mass ``m = rho0 * dx^d`` (kg/m^(3-d))."""
        return self.rho0 * self.dx**self.dim

    @property
    def n_steps(self) -> int:
        """Number of time steps, ``round(T / (C * scale / c0))`` (at least 1)."""
        scale = self.h if self.dt_scale == "h" else self.dx
        return max(1, int(round(self.end_time / (self.courant * scale / self.c0))))

    @property
    def dt(self) -> float:
        """Time step Δt = T / n_steps (s)."""
        return self.end_time / self.n_steps

    @property
    def amplitude_scale(self) -> float:
        """The largest amplitude the scene drives (Pa): sum of source amplitudes or the pulse's."""
        a = sum(abs(s.amplitude) for s in self.sources) + sum(abs(r.amplitude) for r in self.radial_pulses)
        for init in (self.pulse, self.mode):
            if init is not None:
                a += abs(init.amplitude)
        return a

    @property
    def runaway_drho(self) -> float:
        """|δρ| above which a run is flagged unstable (kg/m^3)."""
        return RUNAWAY_FACTOR * self.amplitude_scale / self.c0**2

    @property
    def snapshot_steps(self) -> tuple[int, ...]:
        """Step index of each snapshot, ``round(t / dt)``."""
        return tuple(int(round(t / self.dt)) for t in self.snapshots)

    def replace(self, **changes) -> "Scene":
        """A new, validated scene with some fields changed."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["domain"] = [list(a) for a in self.domain]
        if isinstance(self.periodic, tuple):
            d["periodic"] = list(self.periodic)
        return d


def _from_table(cls, table: dict, where: str):
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = set(table) - names
    if unknown:
        raise ValueError(f"{where}: unknown key(s) {sorted(unknown)}; valid keys are {sorted(names)}")
    try:
        return cls(**table)
    except TypeError as e:
        raise ValueError(f"{where}: {e}") from None


# ----------------------------------------------------------------- presets
class PresetAdjusted(UserWarning):
    """A preset dropped some of its own settings that no longer fit what the user changed."""


def _hold_the_wave(base: dict):
    """Grow a radial-pulse preset's open box (never shrink it) so that it
    holds the wave at the settings asked for: each centre ``c0 T + 4σ`` plus
    two kernel supports and one spacing from every edge, as the scene's
    validation requires."""
    dx, h = base["dx"], base["h"]
    try:
        support = get_kernel(base.get("kernel", Scene.kernel)).radius(h)
        reach = max(base.get("c0", Scene.c0) * base["end_time"] + 4 * rp.sigma for rp in base["radial_pulses"])
        need = _box([rp.center for rp in base["radial_pulses"]], reach + 2 * support + dx, dx, len(base["domain"]))
    except (TypeError, ValueError, AttributeError, KeyError):
        return  # a bad value: the scene's own validation names it
    grown = tuple((min(lo, nlo), max(hi, nhi)) for (lo, hi), (nlo, nhi) in zip(base["domain"], need))
    if grown != tuple(tuple(d) for d in base["domain"]):
        warnings.warn(f"domain: the {base['name']} preset's box grows to {grown} to hold the wave "
                      f"(c0 T + 4 sigma + two kernel supports from the centre at h = {h:g} m)", PresetAdjusted,
                      stacklevel=4)
        base["domain"] = grown


def _with_viscosity(base: dict, alpha, beta, overrides: dict) -> Scene:
    """Presets run standard SPH unless alpha or beta is given (then Monaghan,
    the other defaulting to 0)."""
    if alpha is not None or beta is not None:
        base.update(viscosity="monaghan", alpha=0.0 if alpha is None else alpha, beta=0.0 if beta is None else beta)
    unknown = set(overrides) - {f.name for f in dataclasses.fields(Scene)}
    if unknown:
        raise ValueError(f"unknown scene field(s) {sorted(unknown)}")
    base.update(overrides)
    if base.get("radial_pulses") and "domain" not in overrides and not base.get("walls") \
            and not base.get("periodic"):
        _hold_the_wave(base)
    if "snapshots" not in overrides and base.get("snapshots"):
        T = base.get("end_time", Scene.end_time)
        keep = tuple(t for t in base["snapshots"] if t <= T * (1 + 1e-12))
        if len(keep) < len(base["snapshots"]):
            dropped = ", ".join(f"{t:g}" for t in base["snapshots"] if t not in keep)
            warnings.warn(f"snapshots: the {base['name']} preset's snapshots at {dropped} s lie past end_time = {T:g} s "
                          "and are dropped", PresetAdjusted, stacklevel=3)
            base["snapshots"] = keep
    if "error_region" not in overrides and base.get("error_region") is not None and "domain" in overrides:
        dom = overrides["domain"]
        lo0, hi0 = (dom[0] if isinstance(dom[0], (tuple, list)) else dom)
        er = base["error_region"]
        clipped = (max(er[0], lo0), min(er[1], hi0))
        if clipped != tuple(er) and clipped[0] < clipped[1]:
            warnings.warn(f"error_region: the {base['name']} preset's error region {tuple(er)} is clipped to the "
                          f"domain: {clipped}", PresetAdjusted, stacklevel=3)
            base["error_region"] = clipped
    return Scene(**base)


def propagation(alpha=None, beta=None, **overrides) -> Scene:
    """The study's propagation scene (its Table 1): a 50 Pa, 50 rad/s wave
    from the strip [-10, 0] m into [0, 90] m, 0.25 s; error region [0, 90] m, P = 50 Pa."""
    base = dict(
        name="propagation",
        domain=((-10.0, 90.0),),
        dx=0.04,
        h=0.13,
        kernel="cubic",
        c0=340.0,
        rho0=1.0,
        end_time=0.25,
        courant=0.04,
        sources=(Source(-10.0, 0.0, 50.0, 50.0, 1),),
        error_region=(0.0, 90.0),
        error_P=50.0,
        moving=True,
    )
    return _with_viscosity(base, alpha, beta, overrides)


def interference(alpha=None, beta=None, **overrides) -> Scene:
    """The study's interference scene: 30 Pa right-going from [-10, 0] m and
    10 Pa left-going from [70, 80] m, both 100 rad/s, 0.15 s; error region
    [0, 70] m, P = 20 Pa; snapshots at 0, 0.03, ..., 0.15 s."""
    base = dict(
        name="interference",
        domain=((-10.0, 80.0),),
        dx=0.04,
        h=0.13,
        kernel="cubic",
        c0=340.0,
        rho0=1.0,
        end_time=0.15,
        courant=0.04,
        sources=(Source(-10.0, 0.0, 30.0, 100.0, 1), Source(70.0, 80.0, 10.0, 100.0, -1)),
        error_region=(0.0, 70.0),
        error_P=20.0,
        moving=True,
        snapshots=(0.0, 0.03, 0.06, 0.09, 0.12, 0.15),
    )
    return _with_viscosity(base, alpha, beta, overrides)


def pulse(alpha=None, beta=None, **overrides) -> Scene:
    """Periodic verification scene without sources: a 50 Pa pulse of half-width
    2 m at x = 10 m on [0, 20) m, splitting into two halves (``direction=0``);
    0.02 s (each half travels 6.8 m).  Error over the whole domain, P = 50 Pa."""
    base = dict(
        name="pulse",
        domain=((0.0, 20.0),),
        periodic=True,
        dx=0.04,
        h=0.13,
        kernel="cubic",
        end_time=0.02,
        courant=0.04,
        pulse=Pulse(10.0, 2.0, 50.0, 0),
        error_P=50.0,
        moving=True,
    )
    return _with_viscosity(base, alpha, beta, overrides)


def convergence_pulse(**overrides) -> Scene:
    """The convergence scene of the verification (docs/verification.md): a
    right-going 0.5 Pa pulse of half-width 3 m on a periodic [0, 20) m
    domain, 0.02 s, fixed particles, C = 0.1 (smooth enough that the error
    is the scheme's, not the pulse's)."""
    base = dict(domain=(0.0, 20.0), pulse=Pulse(10.0, 3.0, 0.5, 1), error_P=0.5, end_time=0.02, moving=False,
                courant=0.1)
    base.update(overrides)
    return pulse(**base)


def _box(centers, reach, dx, dim):
    """Per axis ``(lo, hi)`` on the lattice that keeps every centre ``reach`` (m) from the edges."""
    out = []
    for a in range(dim):
        lo = min(c[a] for c in centers) - reach
        hi = max(c[a] for c in centers) + reach
        out.append((math.floor(lo / dx + 1e-9) * dx, math.ceil(hi / dx - 1e-9) * dx))
    return tuple(out)


def pulse2d(alpha=None, beta=None, **overrides) -> Scene:
    """A radial Gaussian pulse in 2D (docs/physics.md §8): A = 50 Pa, σ = 1 m,
    at the origin, 3/340 s (the wave travels 3 m); cubic kernel at h = 2 Δx,
    Δx = 0.1 m, fixed particles; error in the disc of radius c0 T + 4σ.  The
    box leaves room for h up to 3 Δx (``jaxsph cost`` varies it)."""
    base = dict(name="pulse2d", domain=_box([(0.0, 0.0)], 3.0 + 4.0 + 1.2 + 0.2, 0.1, 2), dx=0.1, h=0.2,
                kernel="cubic", end_time=3.0 / 340.0, radial_pulses=(RadialPulse((0.0, 0.0), 1.0, 50.0),),
                error_P=50.0, moving=False)
    return _with_viscosity(base, alpha, beta, overrides)


def pulses2d(alpha=None, beta=None, **overrides) -> Scene:
    """Two radial Gaussian pulses that interfere in 2D: 50 Pa at (-2, 0) m and
    20 Pa at (2, 0.5) m, σ = 1 m, 3/340 s; otherwise as :func:`pulse2d`.
    Error over the union of both discs, P = 35 Pa (the mean amplitude)."""
    c1, c2 = (-2.0, 0.0), (2.0, 0.5)
    base = dict(name="pulses2d", domain=_box([c1, c2], 3.0 + 4.0 + 1.2 + 0.2, 0.1, 2), dx=0.1, h=0.2,
                kernel="cubic", end_time=3.0 / 340.0,
                radial_pulses=(RadialPulse(c1, 1.0, 50.0), RadialPulse(c2, 1.0, 20.0)),
                error_P=35.0, moving=False)
    return _with_viscosity(base, alpha, beta, overrides)


def pulse3d(alpha=None, beta=None, **overrides) -> Scene:
    """A radial Gaussian pulse in 3D: A = 50 Pa, σ = 0.3 m, 0.3/340 s (the
    wave travels 0.3 m); cubic kernel at h = 1.5 Δx, Δx = 0.1 m, C = 0.1,
    fixed particles; error in the ball of radius c0 T + 4σ."""
    base = dict(name="pulse3d", domain=_box([(0.0, 0.0, 0.0)], 0.3 + 1.2 + 0.6 + 0.1, 0.1, 3), dx=0.1, h=0.15,
                kernel="cubic", end_time=0.3 / 340.0, courant=0.1,
                radial_pulses=(RadialPulse((0.0, 0.0, 0.0), 0.3, 50.0),), error_P=50.0, moving=False)
    return _with_viscosity(base, alpha, beta, overrides)


def mode2d(alpha=None, beta=None, **overrides) -> Scene:
    """A plane standing mode at an oblique angle: ``(m, n) = (2, 1)`` in a
    periodic 10 m box (k at 26.6° to axis 0, wavelength 4.47 m), A = 1 Pa,
    one period (13.2 ms); cubic kernel at h = 2 Δx, Δx = 0.1 m, fixed particles."""
    k = 2 * math.pi * math.sqrt(5.0) / 10.0
    base = dict(name="mode2d", domain=((0.0, 10.0), (0.0, 10.0)), periodic=True, dx=0.1, h=0.2, kernel="cubic",
                end_time=2 * math.pi / (340.0 * k), mode=StandingMode((2, 1), 1.0), error_P=1.0, moving=False)
    return _with_viscosity(base, alpha, beta, overrides)


def propagation2d(alpha=None, beta=None, **overrides) -> Scene:
    """The propagation scene (50 Pa, 50 rad/s from the strip [-10, 0] m,
    0.25 s, error over [0, 90] m) along axis 0 of a box periodic along axis 1,
    2.2 m wide; Δx = 0.2 m, h = 0.4 m, fixed particles.  Every row is the 1D
    run at the same Δx and h (docs/verification.md)."""
    base = dict(name="propagation2d", domain=((-10.0, 90.0), (0.0, 2.2)), periodic=(False, True), dx=0.2, h=0.4,
                kernel="cubic", end_time=0.25, sources=(Source(-10.0, 0.0, 50.0, 50.0, 1),),
                error_region=(0.0, 90.0), error_P=50.0, moving=False)
    return _with_viscosity(base, alpha, beta, overrides)


def _reflection(kind, alpha, beta, overrides) -> Scene:
    base = dict(name=f"{kind}_end", domain=((0.0, 20.0),), walls=((kind, "open"),), dx=0.05, h=0.1, kernel="cubic",
                end_time=8.0 / 340.0, courant=0.1, radial_pulses=(RadialPulse((5.0,), 0.5, 50.0),), error_P=50.0,
                moving=False)
    return _with_viscosity(base, alpha, beta, overrides)


def rigid_end(alpha=None, beta=None, **overrides) -> Scene:
    """A 1D Gaussian pulse (50 Pa, σ = 0.5 m, at x = 5 m) whose left half is
    reflected by a rigid wall at x = 0 (the image: the same pulse at -5 m),
    8/340 s; the right end is open and far enough; cubic kernel at h = 2 Δx,
    Δx = 0.05 m, C = 0.1, fixed particles; error over [0, 15] m."""
    return _reflection("rigid", alpha, beta, overrides)


def soft_end(alpha=None, beta=None, **overrides) -> Scene:
    """As :func:`rigid_end` with a pressure-release (soft) wall at x = 0:
    the reflected half comes back with its sign flipped."""
    return _reflection("soft", alpha, beta, overrides)


def pipe(alpha=None, beta=None, **overrides) -> Scene:
    """A closed pipe: rigid walls at both ends of [0, 10] m, driven by a 1 Pa
    Gaussian pulse (σ = 0.25 m) at x = 2.3 m (no mode up to n = 20 has a
    node there); 20 round trips (40 L / c0 = 1.18 s); a sensor on the wall
    at x = 0 records the pressure every 2 steps (its spectrum's peaks are the
    resonances n c0 / (2 L), 17 Hz apart); cubic kernel at h = 2 Δx,
    Δx = 0.05 m, the symplectic integrator at C = 0.5 (stable over the long
    run), fixed particles."""
    base = dict(name="pipe", domain=((0.0, 10.0),), walls=(("rigid", "rigid"),), dx=0.05, h=0.1, kernel="cubic",
                end_time=40 * 10.0 / 340.0, integrator="symplectic", courant=0.5,
                radial_pulses=(RadialPulse((2.3,), 0.25, 1.0),), error_P=1.0, moving=False, sensors=(0.0,),
                sensor_stride=2)
    return _with_viscosity(base, alpha, beta, overrides)


def absorber(alpha=None, beta=None, **overrides) -> Scene:
    """A 1D Gaussian pulse (50 Pa, σ = 0.5 m) at the centre of [0, 40] m
    whose halves run into absorbing layers at both ends, each 2.4 m thick
    (one wavelength at the centre of the band the pulse carries, k σ <= 2.63)
    with the profile σ = 10 (c0/D) ξ²; 25.4/340 s, when whatever the layers
    reflect is back outside them.  ``jaxsph run absorber --json`` reports the
    energy left outside the layers over the energy there at the start as
    ``reflected_energy``.  Cubic kernel at h = 2 Δx, Δx = 0.05 m, C = 0.1,
    fixed particles."""
    base = dict(name="absorber", domain=((0.0, 40.0),), walls=(("absorbing", "absorbing"),),
                absorber=Absorber(2.4, 10.0, 2), dx=0.05, h=0.1, kernel="cubic", end_time=25.4 / 340.0, courant=0.1,
                radial_pulses=(RadialPulse((20.0,), 0.5, 50.0),), error_P=50.0, moving=False)
    return _with_viscosity(base, alpha, beta, overrides)


def room2d(alpha=None, beta=None, **overrides) -> Scene:
    """A rectangular room, 5 m x 4 m, rigid on all four walls, with a 2D
    Gaussian pulse (50 Pa, σ = 0.5 m) at (1.5, 2) m; 6/340 s (the wave
    meets each wall at least once; its theory is the sum of the image
    sources); cubic kernel at h = 2 Δx, Δx = 0.05 m, fixed particles."""
    base = dict(name="room2d", domain=((0.0, 5.0), (0.0, 4.0)), walls=(("rigid", "rigid"), ("rigid", "rigid")),
                dx=0.05, h=0.1, kernel="cubic", end_time=6.0 / 340.0,
                radial_pulses=(RadialPulse((1.5, 2.0), 0.5, 50.0),), error_P=50.0, moving=False)
    return _with_viscosity(base, alpha, beta, overrides)


PRESETS = MappingProxyType({"propagation": propagation, "interference": interference, "pulse": pulse,
                            "pulse2d": pulse2d, "pulses2d": pulses2d, "pulse3d": pulse3d, "mode2d": mode2d,
                            "propagation2d": propagation2d, "rigid_end": rigid_end, "soft_end": soft_end,
                            "pipe": pipe, "absorber": absorber, "room2d": room2d})


def scene_from_dict(table: dict) -> Scene:
    """A scene from a TOML-like table.  ``preset = "propagation"`` starts from
    a preset; other keys are Scene fields (``[[sources]]`` and ``[pulse]`` tables)."""
    table = dict(table)
    preset = table.pop("preset", None)
    fields_ = {f.name for f in dataclasses.fields(Scene)}
    unknown = set(table) - fields_
    if unknown:
        raise ValueError(f"unknown key(s) {sorted(unknown)}; valid keys are preset and {sorted(fields_)}")
    for k in ("sources",):
        if k in table:
            if not isinstance(table[k], list):
                raise _bad(k, table[k], "expected an array of tables [[sources]]")
            table[k] = tuple(_from_table(Source, t, k) if isinstance(t, dict) else t for t in table[k])
    if "pulse" in table and isinstance(table["pulse"], dict):
        table["pulse"] = _from_table(Pulse, table["pulse"], "pulse")
    if "radial_pulses" in table:
        if not isinstance(table["radial_pulses"], list):
            raise _bad("radial_pulses", table["radial_pulses"], "expected an array of tables [[radial_pulses]]")
        table["radial_pulses"] = tuple(_from_table(RadialPulse, t, "radial_pulses") if isinstance(t, dict) else t
                                       for t in table["radial_pulses"])
    if "mode" in table and isinstance(table["mode"], dict):
        table["mode"] = _from_table(StandingMode, table["mode"], "mode")
    for k in ("snapshots", "error_region", "sensors"):
        if k in table and isinstance(table[k], list):
            table[k] = tuple(table[k])
    if preset is not None:
        if preset not in PRESETS:
            raise _bad("preset", preset, f"valid presets are {sorted(PRESETS)}")
        return PRESETS[preset](**table)
    try:
        return Scene(**table)
    except TypeError as e:
        raise ValueError(str(e)) from None


def load_scene(path) -> Scene:
    """Load a scene from a TOML file (see :func:`scene_from_dict`).  A missing
    file or malformed TOML raises ``ValueError`` with the file and the reason."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as e:
        raise ValueError(f"scene file {str(path)!r}: {e.strerror}") from None
    try:
        table = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ValueError(f"scene file {str(path)!r}: malformed TOML: {e}") from None
    return scene_from_dict(table)
