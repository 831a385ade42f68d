"""The presets: the study's two scenes, the pulse, the 2D and 3D scenes and
the boundary scenes, each a function ``preset(alpha=None, beta=None,
**overrides) -> Scene`` that adapts its own settings to what was changed."""
from __future__ import annotations

import dataclasses
import math
import warnings
from types import MappingProxyType

from ..kernels import get_kernel
from .core import Scene
from .fields import Absorber, Pulse, RadialPulse, Source, StandingMode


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
        reach = max(rp.reach(base.get("c0", Scene.c0), base["end_time"], support) for rp in base["radial_pulses"])
        need = _box([rp.center for rp in base["radial_pulses"]], reach + dx, dx, len(base["domain"]))
    except (TypeError, ValueError, AttributeError, KeyError):
        return  # a bad value: the scene's own validation names it
    grown = tuple((min(lo, nlo), max(hi, nhi)) for (lo, hi), (nlo, nhi) in zip(base["domain"], need))
    if grown != tuple(tuple(d) for d in base["domain"]):
        warnings.warn(f"domain: the {base['name']} preset's box grows to {grown} to hold the wave "
                      f"(c0 T + 4 sigma + two kernel supports from the centre at h = {h:g} m)", PresetAdjusted,
                      stacklevel=4)
        base["domain"] = grown


#: β_Π where the Monaghan viscosity is turned on without one (the study's 0.5), in the presets and
#: in every subcommand (``jaxsph.cli.common`` reads it)
DEFAULT_BETA = 0.5


def _with_viscosity(base: dict, alpha, beta, overrides: dict) -> Scene:
    """Presets run standard SPH unless alpha or beta is given (then Monaghan,
    α_Π defaulting to 0 and β_Π to :data:`DEFAULT_BETA`, the study's 0.5: the
    one default of the library and every subcommand)."""
    if alpha is not None or beta is not None:
        base.update(viscosity="monaghan", alpha=0.0 if alpha is None else alpha,
                    beta=DEFAULT_BETA if beta is None else beta)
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


def room3d(alpha=None, beta=None, **overrides) -> Scene:
    """A shoebox room, 5 m x 4 m x 3 m, rigid on all six walls, with a 3D
    Gaussian pulse (50 Pa, σ = 0.8 m, wide enough that Δx = 0.2-0.1 m resolves
    it) at (1.5, 2, 1.2) m; 5/340 s (the wave meets every wall: the farthest
    is 3.5 m away; its theory is the sum of the image sources); cubic kernel
    at h = 2 Δx, Δx = 0.1 m (a wall lies on a lattice site: Δx = 1/k m),
    C = 0.1, fixed particles."""
    base = dict(name="room3d", domain=((0.0, 5.0), (0.0, 4.0), (0.0, 3.0)), walls=(("rigid", "rigid"),) * 3,
                dx=0.1, h=0.2, kernel="cubic", end_time=5.0 / 340.0, courant=0.1,
                radial_pulses=(RadialPulse((1.5, 2.0, 1.2), 0.8, 50.0),), error_P=50.0, moving=False)
    return _with_viscosity(base, alpha, beta, overrides)


PRESETS = MappingProxyType({"propagation": propagation, "interference": interference, "pulse": pulse,
                            "pulse2d": pulse2d, "pulses2d": pulses2d, "pulse3d": pulse3d, "mode2d": mode2d,
                            "propagation2d": propagation2d, "rigid_end": rigid_end, "soft_end": soft_end,
                            "pipe": pipe, "absorber": absorber, "room2d": room2d,
                            "room3d": room3d})
