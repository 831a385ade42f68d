"""Sweeps: many variants of a scene in one compiled program with ``vmap``.

Lanes of one group share the array shapes (Δx, kernel, integrator fixed) and
differ in traced inputs: Courant number (each lane its own Δt = T/n, running
the longest lane's step count and updating only while its own steps last, so
it ends exactly at T with the numbers it would have alone), α_Π and β_Π.
Variants that change shapes run as separate compiled groups; all rows go
into one table.  With several devices the lane axis is sharded over them.
"""
from __future__ import annotations

import functools
import itertools
import time
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from .metrics import errors, scene_error_mask
from .scene import Scene
from .solver import Params, diagnose, make_model, make_run, simulate, static_key, status

__all__ = ["sweep", "SWEEP_COLUMNS", "ERROR_COLUMNS"]

SWEEP_COLUMNS = ("scene", "kernel", "dx", "h", "integrator", "courant", "alpha", "beta", "viscosity", "n_steps", "dt",
                 "n_particles", "status", "problem", "eps_pre", "rms", "l2_rel", "linf", "run_s", "strategy")
ERROR_COLUMNS = ("eps_pre", "rms", "l2_rel", "linf")


def _lane_params(scene: Scene, lanes, dtype):
    n = np.array([scene.replace(courant=c).n_steps for c, _, _ in lanes])
    dt = scene.end_time / n
    a = np.array([x for _, x, _ in lanes])
    b = np.array([x for _, _, x in lanes])
    return Params(jnp.asarray(a, dtype), jnp.asarray(b, dtype), jnp.asarray(dt, dtype), jnp.asarray(n, jnp.int32)), n


def _shard(params: Params):
    """The lanes padded to a multiple of the device count (padded lanes run no
    step: ``n_active = 0``) and sharded over the devices; on one device as given.
    Returns ``(params, n_lanes)``: the caller drops lanes past ``n_lanes``."""
    devs = jax.devices()
    B = params.alpha.shape[0]
    if len(devs) < 2:
        return params, B
    pad = (-B) % len(devs)
    if pad:
        params = Params(*(jnp.concatenate([x, jnp.repeat(x[-1:], pad)]) for x in params[:3]),
                        jnp.concatenate([params.n_active, jnp.zeros(pad, params.n_active.dtype)]))
    sh = NamedSharding(Mesh(np.array(devs), ("lanes",)), PartitionSpec("lanes"))
    return jax.tree.map(lambda x: jax.device_put(x, sh), params), B


@functools.lru_cache(maxsize=16)
def _vmapped(key: Scene):
    """The compiled batched run of a static scene (cached like :func:`jaxsph.simulate`)."""
    return jax.jit(jax.vmap(make_run(key, masked=True)))


def sweep(scene: Scene, *, courant=None, alpha=None, beta=None, dx=None, kernel=None, integrator=None,
          strategy: str = "auto", progress: Callable[[int, int], None] | None = None) -> list[dict]:
    """ε_pre (and RMS, L2, L∞, run time) for every combination of the given values.

    courant, alpha, beta: traced, swept together in one vmapped program per
    group.  dx, kernel, integrator: one group each.  ``strategy``: ``"vmap"``
    (all lanes of a group in one program), ``"sequential"`` (one run after the
    other) or ``"auto"``: sequential on one device, vmap sharded over the lanes
    where there are several.  On this project's 2-core CPU vmap loses
    (``scripts/sweep_bench.py``: 3.5x slower over 4 Courant numbers, 1.9x over
    4 alphas): a Courant lane runs the longest lane's step count, and the
    batched (lanes, N) stencil fuses worse than N-long loops run one by one.
    ``progress(done, total)`` is called after each group (or run).  A value
    not given keeps the scene's; giving alpha or beta turns Monaghan on.
    Every variant is validated before anything is compiled.

    Each row carries ``status``: ``"ok"``, ``"unstable"`` or ``"left pairs"``
    (:func:`jaxsph.solver.status`) and, when not ok, ``problem`` (what went
    wrong, at which step) and no error numbers (None): a blown-up lane is
    never reported as a result.
    """
    if strategy not in ("auto", "vmap", "sequential"):
        raise ValueError(f"strategy: got {strategy!r}; valid strategies are 'auto', 'vmap' and 'sequential'")
    C = tuple(courant) if courant is not None else (scene.courant,)
    A = tuple(alpha) if alpha is not None else (scene.alpha,)
    Bt = tuple(beta) if beta is not None else (scene.beta,)
    if alpha is not None or beta is not None:
        scene = scene.replace(viscosity="monaghan")
    groups = list(itertools.product(dx if dx is not None else (scene.dx,),
                                    kernel if kernel is not None else (scene.kernel,),
                                    integrator if integrator is not None else (scene.integrator,)))
    # validate every variant, every lane, before anything is compiled
    for d, k, i in groups:
        for c, a, b in itertools.product(C, A, Bt):
            scene.replace(dx=d, kernel=k, integrator=i, courant=c, alpha=a, beta=b)
    lanes = list(itertools.product(C, A, Bt))
    total = len(groups) * len(lanes)
    rows, done = [], 0
    for d, k, i in groups:
        g = scene.replace(dx=d, kernel=k, integrator=i)
        longest = g.replace(courant=min(C))
        dtype = jnp.float64 if g.dtype == "float64" else jnp.float32
        mask = scene_error_mask(g)
        n_part = make_model(g).lattice.n
        if strategy == "sequential" or (strategy == "auto" and (len(lanes) == 1 or len(jax.devices()) < 2)):
            for c, a, b in lanes:
                sc = g.replace(courant=c, alpha=a, beta=b)
                t0 = time.perf_counter()
                r = simulate(sc, check=False)
                el = time.perf_counter() - t0
                fin = bool(jnp.all(jnp.isfinite(r.final.p)))
                diag = (int(r.first_bad_step), float(r.max_displacement), fin)
                e = errors(sc, r.final.p, r.final.x, r.t, mask)
                rows.append(_row(sc, c, a, b, sc.n_steps, sc.dt, n_part, e, el, "sequential", diag))
                done += 1
                if progress:
                    progress(done, total)
            continue
        if longest.snapshots or longest.sensors:
            longest = longest.replace(snapshots=(), sensors=())
        params, n = _lane_params(longest, lanes, dtype)
        fn = _vmapped(static_key(longest))
        t0 = time.perf_counter()
        sharded, n_lanes = _shard(params)
        res = jax.block_until_ready(fn(sharded))
        el = time.perf_counter() - t0
        res = jax.tree.map(lambda x: np.asarray(x)[:n_lanes], res)  # padded lanes dropped
        P, X, T = res.final.p, res.final.x, res.t
        for q, (c, a, b) in enumerate(lanes):
            sc = g.replace(courant=c, alpha=a, beta=b)
            diag = (int(res.first_bad_step[q]), float(res.max_displacement[q]), bool(np.all(np.isfinite(P[q]))))
            e = errors(sc, jnp.asarray(P[q]), jnp.asarray(X[q]), float(T[q]), mask)
            rows.append(_row(sc, c, a, b, int(n[q]), float(sc.end_time / n[q]), n_part, e, el / len(lanes), "vmap",
                             diag))
        done += len(lanes)
        if progress:
            progress(done, total)
    return rows


def _row(sc, c, a, b, n, dt, n_part, e, el, strategy, diag):
    """One row; a lane that is not ``ok`` carries its status and problem and no error numbers."""
    st = status(sc, *diag)
    ok = st == "ok"
    return dict(scene=sc.name, kernel=sc.kernel, dx=sc.dx, h=sc.h, integrator=sc.integrator, courant=c, alpha=a,
                beta=b, viscosity=sc.viscosity, n_steps=n, dt=dt, n_particles=n_part, status=st,
                problem="" if ok else "; ".join(diagnose(sc, *diag)),
                **{k: (float(e[k]) if ok else None) for k in ERROR_COLUMNS}, run_s=el, strategy=strategy)
