"""jaxsph: differentiable SPH for linear acoustics in JAX.

Data flows one way: :class:`Scene` (and its effects) → lattice and pairs →
rates → integrator step → scan → :class:`Result` → metrics.  ``calibrate``,
``sweep``, ``run_study``, ``accuracy_cost`` and ``advise`` stand on the solver; the CLI
stands on them.  The physics is in docs/physics.md.
"""
from .advise import Advice, Space, advise
from .analytic import theory_pressure
from . import analysis, gas, viscosity_law, viscosity_map
from .calibration import (Calibration, RobustCalibration, Target, calibrate, calibrate_robust, calibrate_starts,
                          landscape, load_target, make_loss, value_and_grad)
from .correction import KernelCorrection
from .identify import Identifiability
from .cost import accuracy_cost
from .effects import Effect, Recorder
from .kernels import KERNELS, Kernel, get_kernel
from .metrics import (acoustic_energy, eps_pre, errors, evaluate, l2_relative, linf_over_P, reflected_energy,
                      rms_error)
from .pairs import Lattice, Pairs, make_lattice, make_pairs
from .absorbing import AbsorbingLayer
from .scene import (PRESETS, Absorber, Pulse, RadialPulse, Scene, Source, StandingMode, absorber, interference, load_scene,
                    mode2d, pipe, propagation, propagation2d, pulse, pulse2d, pulse3d, pulses2d, rigid_end, room2d, room3d,
                    scene_from_dict, soft_end)
from .sensors import Sensors
from .solver import (Fields, Params, Result, SimulationError, Tuning, UnstableCourantWarning, default_effects,
                     default_params, default_tuning, effect_names, make_model, make_run, problems, simulate,
                     simulate_timed)
from .sources import SourceStrips
from .study import run_study
from .sweeps import sweep
from .viscosity import MonaghanViscosity

__version__ = "0.1.0"

__all__ = [
    # scenes
    "Scene", "Source", "Pulse", "RadialPulse", "StandingMode", "PRESETS", "propagation", "interference", "pulse",
    "pulse2d", "pulses2d", "pulse3d", "mode2d", "propagation2d", "rigid_end", "soft_end", "pipe", "room2d", "room3d", "absorber",
    "Absorber", "load_scene", "scene_from_dict",
    "Kernel", "KERNELS", "get_kernel", "Lattice", "Pairs", "make_lattice", "make_pairs",
    # effects
    "Effect", "Recorder", "MonaghanViscosity", "KernelCorrection", "AbsorbingLayer", "SourceStrips", "Sensors", "default_effects", "effect_names",
    # solver
    "Params", "Fields", "Result", "SimulationError", "UnstableCourantWarning", "Tuning", "default_tuning",
    "default_params", "make_model", "make_run", "simulate", "simulate_timed", "problems",
    # theory and metrics
    "theory_pressure", "eps_pre", "errors", "evaluate", "rms_error", "l2_relative", "linf_over_P", "acoustic_energy",
    "reflected_energy",
    # on the solver
    "calibrate", "calibrate_starts", "value_and_grad", "make_loss", "landscape", "Calibration", "Identifiability",
    "Target", "load_target", "sweep",
    "run_study", "accuracy_cost", "advise", "Advice", "Space",
    "calibrate_robust", "RobustCalibration", "viscosity_map", "viscosity_law", "analysis", "gas",
]
