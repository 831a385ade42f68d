"""The parts of a scene and their checks: sources, pulses, standing modes,
absorbing layers, the kinds of wall, the limits, and the helpers that
validate one field and name it when it is wrong (docs/physics.md §4, §9).
Units are SI: metres, seconds, Pa, rad/s."""
from __future__ import annotations

import math
from types import MappingProxyType
from dataclasses import dataclass
from typing import Any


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
#: with them), and the most memory a run may need at its peak (two thirds of
#: the 24 GiB machine the project is built on).
MAX_REACH = 64
MAX_RUN_BYTES = 16 * 2**30
#: the solver unrolls at most this many lattice offsets in 2D (``jaxsph.solver.tuning``: beyond,
#: one loop in the program, whose memory is :data:`MEMORY_MODEL_LOOP`'s; 3D loops at every reach)
MAX_UNROLLED_OFFSETS = 48


def offsets_as_loop(dim: int, n_offsets: float) -> bool:
    """Whether a lattice program of ``dim`` dimensions sums its ``n_offsets``
    pair offsets as one loop in the program rather than unrolled (the rule
    :func:`~jaxsph.solver.tuning.default_tuning` applies, and the memory and
    cost models follow): 1D never; 2D past :data:`MAX_UNROLLED_OFFSETS`;
    3D always, where the loop (fixed particles in blocks) ran 1.0-1.23x
    faster a step than unrolled at 16-40 offsets, 1.7x moving, and 2x at 61
    (python scripts/compile_offsets.py; docs/performance.md)."""
    return dim == 3 or (dim == 2 and n_offsets > MAX_UNROLLED_OFFSETS)


#: The peak memory of a run (compile and run) with unrolled offsets (1D, 2D) by dimension, as
#: ``(fixed, per_pair, per_offset_squared)``: ``fixed + per_offset_squared K² +
#: per_pair * pairs``, K the lattice offsets of the program, fitted to the peak
#: resident memory of real runs (scripts/memory.py; within 1.5x of each,
#: docs/performance.md "Memory").  The K² term is the compilation's.
MEMORY_MODEL = MappingProxyType({1: (47 * 2**20, 105.0, 0.0), 2: (103 * 2**20, 25.0, 0.0)})
#: (fixed bytes, bytes per pair, bytes per offset²) of 2D/3D programs whose offsets are a loop (the
#: momentum sum in blocks for fixed 3D particles: the same peaks to the MiB): 3D fitted to six
#: fresh-process peaks, 91k-1M particles at 61 and 128 offsets, within 7% (scripts/memory.py,
#: scripts/million3d.py); 2D to three, 114k-231k particles at h = 3 and 4 dx (57 and 101 offsets;
#: scripts/memory.py); 3D programs loop at every reach (:func:`offsets_as_loop`)
MEMORY_MODEL_LOOP = MappingProxyType({2: (85 * 2**20, 10.0, 0.0099 * 2**20),
                                      3: (181 * 2**20, 7.7, 0.0185 * 2**20)})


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

    def reach(self, c0: float, end_time: float, support: float) -> float:
        """How far from the centre the run needs open room (m): the front at
        ``c0 T`` plus the Gaussian's ``4 sigma`` tail plus two kernel supports
        (the particles whose sums reach the last one the wave moves)."""
        return c0 * end_time + 4 * self.sigma + 2 * support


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
