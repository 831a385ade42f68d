"""The static description of a simulation: :class:`Scene` (docs/physics.md §1-§5).

In rooms: :mod:`.fields` (sources, pulses, modes, absorbers and the checks of
one field), :mod:`.core` (the Scene type and its validation), :mod:`.presets`
and :mod:`.loading` (TOML files and tables).  Units are SI throughout:
metres, seconds, kg/m^3, Pa, rad/s.
"""
from .core import Scene, extrude
from .fields import RUNAWAY_FACTOR, WALL_KINDS, Absorber, Pulse, RadialPulse, Source, StandingMode
from .loading import load_scene, scene_from_dict
from .presets import (PRESETS, PresetAdjusted, absorber, convergence_pulse, interference, mode2d, pipe, propagation,
                      propagation2d, pulse, pulse2d, pulse3d, pulses2d, rigid_end, room2d, room3d, soft_end)

__all__ = [
    "Source",
    "Pulse",
    "RadialPulse",
    "StandingMode",
    "Absorber",
    "WALL_KINDS",
    "Scene",
    "extrude",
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
    "room3d",
    "load_scene",
    "scene_from_dict",
    "PRESETS",
    "RUNAWAY_FACTOR",
    "PresetAdjusted",
]
