"""jaxsph: differentiable SPH for linear acoustics in JAX."""
from .kernels import KERNELS, Kernel, get_kernel
from .scene import PRESETS, Pulse, Scene, Source, interference, load_scene, propagation, pulse, scene_from_dict
from .pairs import Lattice, Pairs, make_lattice, make_pairs
from .solver import (Fields, Params, Result, SimulationError, default_params, make_model, make_rates, make_run,
                     make_step, problems, simulate)
from .analytic import theory_pressure
from .metrics import acoustic_energy, eps_pre, errors, l2_relative, linf_over_P, rms_error

__version__ = "0.1.0"
