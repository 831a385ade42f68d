"""One optimiser over any objective: optax, in scaled coordinates, projected
onto each parameter's lower bound, with one stopping rule.

An :class:`Objective` is what a calibration hands the optimiser: the names
of the free parameters, ``value_and_grad(theta) -> (value, gradient)`` (numpy
in, floats out), each parameter's scale and lower bound.  ε_pre of the
acoustic scenes is one objective (:mod:`jaxsph.calibration`), the shock
norms of the gas another (:mod:`jaxsph.gas.calibrate`); :func:`minimise`
knows neither.
"""
from __future__ import annotations

import math
from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax

__all__ = ["Objective", "Optimum", "minimise", "make_optimizer", "convergence", "CONVERGE_XTOL"]


class Objective(NamedTuple):
    """What is minimised.  names: the free parameters; value_and_grad(theta)
    -> (float, (k,) array) at ``theta`` ((k,) numpy, in the parameters'
    units); scale: (k,) typical sizes (the optimiser's coordinates are
    ``theta / scale``); lower: (k,) lower bounds (projection after each
    update); value_name: the record's key for the value."""

    names: tuple
    value_and_grad: Callable
    scale: np.ndarray
    lower: np.ndarray
    value_name: str = "value"


class Optimum(NamedTuple):
    """Result of :func:`minimise`: the best point seen and its value, the
    history (a dict per iteration), whether the stopping rule was met and why it stopped."""

    theta: np.ndarray
    value: float
    history: list
    converged: bool
    stop: str


#: the stopping rule's tolerance, in the scaled coordinates (α_Π/0.01, β_Π/0.5): α within 1e-4, β within 5e-3
CONVERGE_XTOL = 0.01


def convergence(hist: list, active: tuple, scale: dict, xtol: float = CONVERGE_XTOL,
                lower: dict | None = None) -> tuple[bool, str]:
    """The stopping rule of a calibration, from its last two iterations: along
    each calibrated parameter the secant of the gradient,
    ``c = (g_k - g_{k-1}) / (θ_k - θ_{k-1})``, estimates the curvature, and
    ``|g_k / c|`` the distance from the last iterate to the minimum; the rule
    is met when every such distance is under ``xtol`` times the parameter's
    scale (a parameter on its bound 0 with the gradient pointing out of the
    range counts as there; ``lower``: each parameter's bound, default 0).  A curvature <= 0, or a parameter that did not
    move, is not converged.  Returns ``(converged, what it found)``."""
    if not active:
        return True, "converged: nothing free to move"
    if len(hist) < 2:
        return False, f"not converged: {len(hist)} iteration, the rule needs two"
    r0, r1 = hist[-2], hist[-1]
    dist = {}
    for f in active:
        x0, x1, g0, g1 = r0[f], r1[f], r0["grad"][f], r1["grad"][f]
        if x1 <= (0.0 if lower is None else lower.get(f, 0.0)) and g1 >= 0.0:
            dist[f] = 0.0
        elif x1 == x0 or not (g1 - g0) / (x1 - x0) > 0:
            dist[f] = math.inf
        else:
            dist[f] = abs(g1 / ((g1 - g0) / (x1 - x0)))
    ok = all(dist[f] <= xtol * scale[f] for f in active)
    est = ", ".join(f"{f} {dist[f]:.2g} from its minimum (tolerance {xtol * scale[f]:.2g})" for f in active)
    return ok, (f"converged after {len(hist)} iterations: " if ok else
                f"not converged after {len(hist)} iterations: the last iterate is ") + est


def make_optimizer(name: str, lr: float, iterations: int):
    """The optax optimiser, its learning rate cosine-decayed to 1% over the run.
    Adam's first-moment decay is 0.5 rather than optax's 0.9: on these smooth,
    nearly quadratic landscapes 0.9 overshoots and circles the minimum, which
    the decay then freezes in place (measured: 3e-5 relative excess over the
    brute-force minimum after 30 iterations, against 1e-7 with 0.5).  Its
    epsilon is 1e-30, not 1e-8: ∂ε_pre/∂β_Π is of order 1e-9, and an epsilon
    above it would freeze β_Π where it starts."""
    sched = optax.cosine_decay_schedule(lr, max(1, iterations), alpha=0.01)
    makers = {"adam": lambda s: optax.adam(s, b1=0.5, eps=1e-30), "sgd": optax.sgd, "adabelief": optax.adabelief,
              "rmsprop": optax.rmsprop, "lion": optax.lion}
    if name not in makers:
        raise ValueError(f"optimizer: got {name!r}; valid optimizers are {sorted(makers)}")
    return makers[name](sched)


def update(opt, state, theta, value, grad, names, scale, lower, iteration: int, *, weights=None, fixed=None,
           order=None, value_name: str = "value", extra=None):
    """One optimiser step from ``theta`` ((k,) free values) with the objective's
    ``value`` and ``grad`` there: the optax update in scaled coordinates, times
    ``weights``, projected onto ``lower``.  Returns ``(next theta, state, record)``
    (the record as :func:`minimise` describes it)."""
    names = tuple(names)
    sc = np.asarray(scale, np.float64)
    fixed = dict(fixed or {})
    order = tuple(order) if order is not None else names + tuple(fixed)
    g = np.asarray(grad, np.float64)
    z = jnp.asarray(np.asarray(theta, np.float64) / sc)
    upd, state = opt.update(jnp.asarray(g * sc), state, z)
    if weights is not None:
        upd = upd * jnp.asarray(weights, upd.dtype)
    new = np.maximum(np.asarray(optax.apply_updates(z, upd)) * sc, np.asarray(lower, np.float64))

    def point(th):
        vals = {**fixed, **{n: float(t) for n, t in zip(names, th)}}
        return {n: vals[n] for n in order}

    rec = dict(iteration=iteration, **point(theta), **{value_name: float(value)},
               grad={n: float(gi) for n, gi in zip(names, g)}, next=point(new),
               opt_state=[np.asarray(x).tolist() for x in jax.tree.leaves(state)], **(extra or {}))
    return new, state, rec


def minimise(objective: Objective, start, *, optimizer: str = "adam", learning_rate: float = 0.5,
             iterations: int = 30, weights=None, callback: Callable | None = None, xtol: float = CONVERGE_XTOL,
             state=None, first: int = 0, history: list | None = None, fixed: dict | None = None,
             order: tuple | None = None) -> Optimum:
    """Minimise ``objective`` from ``start`` with optax (:func:`make_optimizer`)
    for at most ``iterations``, stopping when :func:`convergence` is met.

    weights: (k,) multipliers of each update (a flat direction's step held
    small), or None.  callback(record): after every iteration (e.g. append it
    to a history file).  state, first, history: resume an earlier run (its
    optimiser state, the next iteration's number and its records).  fixed:
    parameters held (name -> value), recorded beside the free ones; order:
    the order of every parameter in a record (default: free, then fixed).
    Each record: ``iteration``, every parameter's value, ``value_name``,
    ``grad`` (a dict), ``next`` (the point it moves to), ``opt_state``, and
    what the objective returns as a third value (a dict), if anything."""
    names = tuple(objective.names)
    sc = np.asarray(objective.scale, np.float64)
    lo = np.asarray(objective.lower, np.float64)
    opt = make_optimizer(optimizer, learning_rate, iterations)
    theta = np.asarray(start, np.float64).copy()
    if state is None:
        state = opt.init(jnp.asarray(theta / sc))
    hist = list(history or [])
    scale = dict(zip(names, sc))
    best = min(hist, key=lambda r: r[objective.value_name]) if hist else None
    for it in range(first, iterations):
        out = objective.value_and_grad(theta)
        theta_next, state, rec = update(opt, state, theta, out[0], out[1], names, sc, lo, it, weights=weights,
                                        fixed=fixed, order=order, value_name=objective.value_name,
                                        extra=out[2] if len(out) > 2 else None)
        v = rec[objective.value_name]
        hist.append(rec)
        if best is None or v < best[objective.value_name]:
            best = rec
        if callback is not None:
            callback(rec)
        theta = theta_next
        if convergence(hist, names, scale, xtol, lower=dict(zip(names, lo)))[0]:
            break
    ok, why = convergence(hist, names, scale, xtol, lower=dict(zip(names, lo)))
    if best is None:
        return Optimum(theta, math.nan, hist, ok, why)
    return Optimum(np.array([best[n] for n in names]), best[objective.value_name], hist, ok, why)
