"""The SPH solver, in rooms (each concern one module):

- :mod:`.types`: Params (traced), Fields, Result, SimulationError.
- :mod:`.model`: lattice and pairs, numpy, once per scene.
- :mod:`.backends`: the pair backends (1D lattice stencil, general pair list), one interface.
- :mod:`.rates`: the SPH equations (continuity, momentum), written once.
- :mod:`.integrators`: liu and symplectic, each ``init`` / ``step`` / ``observe``.
- :mod:`.schedule`: the plan of step ranges and the scan executor.
- :mod:`.tuning`: every XLA:CPU performance device, behind one value.
- :mod:`.api`: make_run, simulate, the compile cache, problems.
- :mod:`.lanes`: many runs of one program (sequential, a thread per core, vmap) and the rule choosing.
"""
from .api import (Timing, UnstableCourantWarning, compiled, default_effects, diagnose, effect_names, make_run,
                  problems, simulate, simulate_timed, static_key, status)
from .integrators import make_integrator
from .model import Model, make_model
from .rates import Rates, make_rates
from .tuning import Tuning, default_tuning
from .types import NO_BAD_STEP, Fields, Params, Result, SimulationError, default_params, dtype_of

__all__ = ["Params", "Fields", "Result", "SimulationError", "NO_BAD_STEP", "dtype_of", "default_params", "Model",
           "make_model", "Rates", "make_rates", "make_integrator", "Tuning", "default_tuning", "default_effects",
           "effect_names", "make_run", "compiled", "simulate", "simulate_timed", "problems", "static_key", "Timing",
           "UnstableCourantWarning", "diagnose", "status"]
