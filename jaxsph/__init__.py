"""jaxsph: differentiable SPH for linear acoustics in JAX.

Data flows one way: :class:`Scene` (and its effects) → lattice and pairs →
rates → integrator step → scan → :class:`Result` → metrics.  ``calibrate``,
``sweep``, ``run_study`` and ``accuracy_cost`` stand on the solver; the CLI
stands on them.  The physics is in docs/physics.md.
"""
from .analytic import theory_pressure
from .calibration import Calibration, Target, calibrate, landscape, load_target, make_loss, value_and_grad
from .cost import accuracy_cost
from .effects import Effect, Recorder
from .kernels import KERNELS, Kernel, get_kernel
from .metrics import acoustic_energy, eps_pre, errors, evaluate, l2_relative, linf_over_P, rms_error
from .pairs import Lattice, Pairs, make_lattice, make_pairs
from .scene import (PRESETS, Pulse, RadialPulse, Scene, Source, StandingMode, interference, load_scene, mode2d,
                    propagation, propagation2d, pulse, pulse2d, pulse3d, pulses2d, scene_from_dict)
from .sensors import Sensors
from .solver import (Fields, Params, Result, SimulationError, Tuning, UnstableCourantWarning, default_effects,
                     default_params, default_tuning, effect_names, make_model, make_run, problems, simulate)
from .sources import SourceStrips
from .study import run_study
from .sweeps import sweep
from .viscosity import MonaghanViscosity

__version__ = "0.1.0"

__all__ = [
    # scenes
    "Scene", "Source", "Pulse", "RadialPulse", "StandingMode", "PRESETS", "propagation", "interference", "pulse",
    "pulse2d", "pulses2d", "pulse3d", "mode2d", "propagation2d", "load_scene", "scene_from_dict",
    "Kernel", "KERNELS", "get_kernel", "Lattice", "Pairs", "make_lattice", "make_pairs",
    # effects
    "Effect", "Recorder", "MonaghanViscosity", "SourceStrips", "Sensors", "default_effects", "effect_names",
    # solver
    "Params", "Fields", "Result", "SimulationError", "UnstableCourantWarning", "Tuning", "default_tuning",
    "default_params", "make_model", "make_run", "simulate", "problems",
    # theory and metrics
    "theory_pressure", "eps_pre", "errors", "evaluate", "rms_error", "l2_relative", "linf_over_P", "acoustic_energy",
    # on the solver
    "calibrate", "value_and_grad", "make_loss", "landscape", "Calibration", "Target", "load_target", "sweep",
    "run_study", "accuracy_cost",
]
