"""The compressible gas: shocks where β_Π matters (docs/physics.md §12).

A :class:`GasScene` (its equation of state, what its step computes, its exact
solution) → particles → rates over pairs that follow the particles → step →
scan → :class:`GasResult` → :func:`errors`.  1D; the one function a 2D/3D
cell list replaces is :func:`jaxsph.gas.neighbours.neighbours`.  The
steepening sine (a periodic box, docs/physics.md §13) is
:mod:`jaxsph.gas.steepening`.
"""
from .eos import EOS_KINDS, IdealGas, Isentropic, Linear, make_eos
from .metrics import errors, exact_at, total_variation
from .neighbours import Neighbours, neighbours, window_check
from .rates import GasParams, make_rates
from .scene import GAS_PRESETS, GasScene, Switch, check, density_range, exact, noh, signal_speed, sod, strong_tube
from .particles import Particles, particles
from .solver import BAD_WHAT, GasResult, default_params, make_run, raise_if_bad, simulate
from .steepening import SteepeningScene, WaveResult, make_wave_run, simulate_wave, steepening, wave_errors

__all__ = ["GasScene", "Switch", "GAS_PRESETS", "sod", "noh", "strong_tube", "check", "exact", "signal_speed",
           "density_range", "Linear", "Isentropic", "IdealGas", "EOS_KINDS", "make_eos", "GasParams", "make_rates",
           "Neighbours", "neighbours", "window_check", "GasResult", "Particles", "particles", "default_params",
           "make_run", "simulate", "raise_if_bad", "BAD_WHAT", "errors", "exact_at", "total_variation",
           "SteepeningScene", "steepening", "simulate_wave", "make_wave_run", "wave_errors", "WaveResult"]
