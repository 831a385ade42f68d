"""The cheapest settings for an accuracy a user wants: :func:`advise`.

A user asks "an RMS error of at most X on this scene: what do I set, and what
will it cost?".  The search runs over Δx, h/Δx, kernel, integrator, Courant
number, fixed or moving particles and precision jointly, in three stages:

1. **Predict every candidate** without running it.  Its error from the
   dispersion analysis (:func:`predicted_error`): the theory's field at the end
   time, cut into windows, each window's spectrum passed through the
   candidate's fully discrete transfer (phase-speed error at each wavenumber,
   the time-stepping error, over the time that part of the wave has
   travelled); its run time from a cost model (:class:`CostModel`) fitted to
   a few timed short runs.
2. **Calibrate** the error prediction by a few real runs: one multiplier for
   the scene, and the ratios of moving to fixed particles and of float32 to
   float64 (:func:`calibrate_prediction`).
3. **Verify** the candidates predicted to reach X, fastest first, by real
   runs (median of ``repeats``), until ``verify`` of them meet X or
   ``max_verify`` have run: the winner is the fastest *verified* candidate
   that meets X (:class:`Advice`).

Stands on the solver; knows no command line.
"""
from .predict import Basis, CostModel, fit_cost_model, predicted_error, prediction_basis
from .search import METRICS, Candidate, Space, candidates
from .verify import (Advice, ErrorCalibration, Verified, advice_dict, advise, advised, plot_advice, refusal,
                     run_command)

__all__ = ["Candidate", "Space", "Basis", "prediction_basis", "predicted_error", "CostModel", "fit_cost_model",
           "ErrorCalibration", "Verified", "Advice", "advise", "refusal", "candidates", "run_command", "advice_dict",
           "plot_advice", "advised", "METRICS"]
