"""The :class:`Scene` type and its validation (docs/physics.md §1-§5, §8, §9).

A ``Scene`` is a frozen, hashable dataclass: everything that fixes the shape
and the structure of the compiled program lives here (domain, spacing, kernel,
integrator, the effects that are on, sources, snapshot times, dtype).  It is
validated when it is made: a bad field raises ``ValueError`` naming the field,
the value given and what would be valid, before anything is compiled.

The traced parameters (alpha_Pi, beta_Pi and the time step for a given number
of steps) have their defaults here but are passed to the solver as
:class:`jaxsph.solver.Params`, so changing them never recompiles.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from ..kernels import KERNELS, get_kernel
from .fields import (_CHOICES, _TOL, MAX_PARTICLES, MAX_REACH, MAX_RUN_BYTES, MAX_STEPS,
                     MEMORY_MODEL, MEMORY_MODEL_LOOP, RUNAWAY_FACTOR, WALL_KINDS,
                     Absorber, Pulse, RadialPulse, Source, StandingMode, _bad, _bool, _choice, _interval, _point,
                     offsets_as_loop,
                     _real)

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
        est = self.memory_estimate(n_part)
        if est["bytes"] > MAX_RUN_BYTES:
            raise _bad("dx", self.dx, f"gives about {n_part:.3g} particles and {est['pairs']:.3g} pairs, whose run "
                       f"needs about {est['bytes'] / 2**30:.3g} GiB at its peak (an estimate within 1.5x of measured "
                       f"runs); at most {MAX_RUN_BYTES / 2**30:g} GiB are supported: use a larger dx, a smaller h/dx "
                       f"or a smaller domain")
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
            reach = rp.reach(self.c0, self.end_time, support)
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
        """Rough size of the run before anything is built: ``offsets`` K, the
        lattice offsets in half the support's ball (R, πR²/2, 2πR³/3 with R =
        support/Δx), and ``pairs`` ~ N K."""
        if n_particles is None:
            n_particles = 1.0
            for lo, hi in self.domain:
                n_particles *= (hi - lo) / self.dx + 1
        R = get_kernel(self.kernel).radius(self.h) / self.dx
        d = len(self.domain)
        half = R if d == 1 else (math.pi * R * R / 2 if d == 2 else 2 * math.pi * R**3 / 3)
        K = max(half, 1.0)
        return dict(n_particles=n_particles, offsets=K, pairs=n_particles * K)

    def memory_estimate(self, n_particles: float | None = None) -> dict:
        """Peak memory of the run (compile and run), before anything is built:
        ``bytes = fixed + per_offset_squared K² + per_pair * pairs`` with the
        dimension's :data:`~jaxsph.scene.fields.MEMORY_MODEL`, measured against
        real runs (``scripts/memory.py``, docs/performance.md, "Memory"); a 2D/3D
        scene whose offsets run as a loop (:func:`~jaxsph.scene.fields.offsets_as_loop`)
        with :data:`~jaxsph.scene.fields.MEMORY_MODEL_LOOP`'s."""
        w = self.work_estimate(n_particles)
        d, K = len(self.domain), w["offsets"]
        looped = d in MEMORY_MODEL_LOOP and offsets_as_loop(d, K)
        fixed, per_pair, per_k2 = (MEMORY_MODEL_LOOP if looped else MEMORY_MODEL)[d]
        return dict(w, bytes=fixed + per_k2 * K**2 + per_pair * w["pairs"])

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

    def static_key(self) -> "Scene":
        """The scene with α_Π and β_Π zeroed: the part of it a compiled program
        (a run, its evaluation, its theory) is keyed on; the two are traced."""
        return dataclasses.replace(self, alpha=0.0, beta=0.0)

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


def extrude(scene: Scene, dim: int) -> Scene:
    """``scene``, a plane-wave scene along axis 0, in ``dim`` dimensions: the
    same sources, pulse or mode, walls and error region on axis 0, and new
    axes 1 .. dim-1 periodic, each the narrowest strip the lattice allows
    (2K + 1 sites for a kernel reaching K sites: no pair counted twice).  The wave and its theory
    are the scene's own (nothing varies along the new axes); what changes is
    the kernel's sums, over a d-dimensional lattice of neighbours.  ``dim``
    equal to the scene's: the scene.  A radial pulse (radial in its own
    dimension) or a scene already in 2D/3D has no such extension."""
    if isinstance(dim, bool) or not isinstance(dim, int) or dim not in (1, 2, 3):
        raise _bad("dim", dim, "valid dimensions are 1, 2 and 3")
    if dim == scene.dim:
        return scene
    if scene.dim != 1:
        raise _bad("dim", dim, f"scene {scene.name!r} is {scene.dim}D: only a 1D scene extends to another dimension")
    if scene.radial_pulses:
        raise _bad("dim", dim, f"scene {scene.name!r} has a radial pulse (radial in 1D, not a plane wave in {dim}D)")
    if scene.sensors:
        raise _bad("dim", dim, "a scene with sensors (points on axis 0) does not extend; drop its sensors")
    reach = math.floor(get_kernel(scene.kernel).radius(scene.h) / scene.dx * (1 + 1e-12)) + 1  # as the pairs count it
    n = 2 * reach + 1  # sites along a new axis: no pair met twice around it
    extra = dim - 1
    per = scene.periodic_axes + (True,) * extra
    changes = dict(domain=tuple(scene.domain) + ((0.0, n * scene.dx),) * extra,
                   periodic=per if not all(per) else True)
    if scene.walls:
        changes["walls"] = tuple(scene.walls) + (("open", "open"),) * extra
    if scene.mode is not None:
        changes["mode"] = dataclasses.replace(scene.mode, numbers=tuple(scene.mode.numbers) + (0,) * extra)
    return scene.replace(**changes)
