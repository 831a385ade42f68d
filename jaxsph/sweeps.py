"""Sweeps: many variants of a scene, the lanes of one program.

Lanes of one group share the array shapes (Δx, kernel, integrator fixed) and
differ in traced inputs: Courant number (each lane its own Δt = T/n and its
own step count n, so it ends exactly at T with the numbers it would have
alone), α_Π and β_Π.  They all run through one compiled program with a
traced step count (``make_run(masked=True)``), by the strategy
:mod:`jaxsph.solver.lanes` chooses: one after the other, on a thread per
core, or batched with ``vmap`` (sharded where there are several devices).
Variants that change shapes are separate groups; all rows go into one table.
"""
from __future__ import annotations

import functools
import itertools
from typing import Callable

import jax
import jax.numpy as jnp

from .metrics import errors, scene_error_mask
from .scene import Scene
from .scene.presets import DEFAULT_BETA
from .solver import Params, default_tuning, diagnose, make_model, make_run, static_key, status
from .solver.lanes import STRATEGIES, Program, map_lanes
from .solver.tuning import jit as _jit

__all__ = ["sweep", "group_rows", "lane_programs", "SWEEP_COLUMNS", "ERROR_COLUMNS"]

SWEEP_COLUMNS = ("scene", "kernel", "dx", "h", "integrator", "courant", "alpha", "beta", "viscosity", "n_steps", "dt",
                 "n_particles", "status", "problem", "eps_pre", "rms", "l2_rel", "linf", "run_s", "compile_s", "strategy")
ERROR_COLUMNS = ("eps_pre", "rms", "l2_rel", "linf")


def lane_params(scene: Scene, lanes, dtype) -> tuple[list[Params], list[int]]:
    """One :class:`Params` per ``(courant, alpha, beta)`` lane (its Δt = T/n and
    step count n) and the step counts."""
    out, counts = [], []
    for c, a, b in lanes:
        n = scene.replace(courant=c).n_steps
        out.append(Params(jnp.asarray(a, dtype), jnp.asarray(b, dtype), jnp.asarray(scene.end_time / n, dtype),
                          jnp.asarray(n, jnp.int32)))
        counts.append(n)
    return out, counts


@functools.lru_cache(maxsize=16)
def lane_programs(key: Scene):
    """The compiled one-lane run (traced step count) of a static scene and its
    batched form ``(stacked_params, n_steps)``, both returning only what a row
    reads: the errors against the theory (:func:`jaxsph.metrics.errors`, in the
    program, so that they are computed on the lane's own thread too), the first
    bad step, the largest displacement and whether the pressure is finite
    (cached like :func:`jaxsph.simulate`).  Both are
    :class:`~jaxsph.solver.lanes.Program`: compiled ahead of the first lane,
    so that a lane's time is its run's."""
    run = make_run(key, masked=True)
    mask = scene_error_mask(key)

    def reduced(r):
        e = errors(key, r.final.p, r.final.x, r.t, mask)
        return e, r.first_bad_step, r.max_displacement, jnp.all(jnp.isfinite(r.final.p))

    pipe = default_tuning(key).pipeline
    single = Program(_jit(lambda p: reduced(run(p)), pipeline=pipe))
    batched = Program(_jit(jax.vmap(lambda p, n: reduced(run(p, n)), in_axes=(0, None)), pipeline=pipe))
    return single, batched


def sweep(scene: Scene, *, courant=None, alpha=None, beta=None, dx=None, kernel=None, integrator=None,
          strategy: str = "auto", progress: Callable[[int, int], None] | None = None, client=None) -> list[dict]:
    """ε_pre (and RMS, L2, L∞, run time) for every combination of the given values.

    courant, alpha, beta: traced, the lanes of one program per group.  dx,
    kernel, integrator: one group each.  ``strategy``: ``"sequential"``,
    ``"parallel"`` (a thread per core), ``"vmap"`` (batched, lanes of
    different lengths grouped so that masked steps stay within 25% of the
    useful ones) or ``"auto"``: the one :func:`jaxsph.solver.lanes.estimate`
    predicts fastest for these step counts, cores and devices.
    ``progress(done, total)`` is called after each lane or batch (on a
    cluster, after each task).  A value not given keeps the scene's; giving
    alpha or beta turns Monaghan on (β_Π, not given, then the scene's if its
    viscosity was on, else :data:`jaxsph.scene.presets.DEFAULT_BETA`).  Every variant is validated before
    anything is compiled.

    client: a ``dask.distributed.Client``: each group's lanes are cut into
    one task per worker (at most one per lane), each task the group's
    program on its worker (``strategy`` there); a task whose worker dies is
    rerun by the scheduler on another, so no finished row is lost, and the
    rows come back in the usual order, each the local sweep's numbers.

    Each row carries ``status``: ``"ok"``, ``"unstable"`` or ``"left pairs"``
    (:func:`jaxsph.solver.status`) and, when not ok, ``problem`` (what went
    wrong, at which step) and no error numbers (None): a blown-up lane is
    never reported as a result.  ``run_s``: the lane's own run, the
    compiled call's time (on its thread; in a batch, the batch's time shared
    by its lanes); ``compile_s``: its group's compilation, measured apart
    (0 where the program was compiled before); ``strategy``: the one used.
    """
    if strategy not in STRATEGIES:
        raise ValueError(f"strategy: got {strategy!r}; valid strategies are {', '.join(map(repr, STRATEGIES))}")
    C = tuple(courant) if courant is not None else (scene.courant,)
    A = tuple(alpha) if alpha is not None else (scene.alpha,)
    Bt = tuple(beta) if beta is not None else (scene.beta if scene.viscosity == "monaghan" else DEFAULT_BETA,)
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
    scenes = [_group_scene(scene, d, k, i) for d, k, i in groups]
    if client is not None:
        return _on_cluster(client, scenes, lanes, strategy, progress)
    rows = []
    for gi, g in enumerate(scenes):
        base = gi * len(lanes)
        rows += group_rows(g, lanes, strategy,
                           progress=(lambda dn, _n, base=base: progress(base + dn, total)) if progress else None)
    return rows


def _group_scene(scene: Scene, d, k, i) -> Scene:
    """One group's scene: its spacing, kernel and integrator; a sweep records no snapshots or sensors."""
    g = scene.replace(dx=d, kernel=k, integrator=i)
    return g.replace(snapshots=(), sensors=()) if g.snapshots or g.sensors else g


def group_rows(g: Scene, lanes, strategy: str = "auto", progress: Callable[[int, int], None] | None = None) -> list:
    """The rows of one group's ``(courant, alpha, beta)`` lanes: the lanes of one
    compiled program (:func:`lane_programs`), run by ``strategy``."""
    dtype = jnp.float64 if g.dtype == "float64" else jnp.float32
    n_part = make_model(g).lattice.n
    params, counts = lane_params(g, lanes, dtype)
    single, batched = lane_programs(static_key(g))
    res, used, secs, comp = map_lanes(single, batched, params, counts, strategy=strategy, progress=progress)
    rows = []
    for (c, a, b), n, (e, bad, md, finite), el in zip(lanes, counts, res, secs):
        sc = g.replace(courant=c, alpha=a, beta=b)
        diag = (int(bad), float(md), bool(finite))
        rows.append(_row(sc, c, a, b, n, float(sc.end_time / n), n_part, e, el, used, diag) | {"compile_s": comp})
    return rows


def _remote_rows(g: Scene, lanes, strategy: str) -> list:
    """:func:`group_rows` in a cluster's worker process: a fresh process, so
    float64 (JAX's x64 mode) is switched on first, as the command line does."""
    jax.config.update("jax_enable_x64", True)
    return group_rows(g, lanes, strategy)


def _on_cluster(client, scenes, lanes, strategy, progress) -> list:
    """Each group's lanes as tasks on ``client``'s workers (:func:`sweep`)."""
    from distributed import as_completed

    workers = max(1, len(client.scheduler_info().get("workers", {})))
    per = -(-len(lanes) // min(workers, len(lanes)))  # lanes per task
    chunks = [(gi, j) for gi in range(len(scenes)) for j in range(0, len(lanes), per)]
    futs = {client.submit(_remote_rows, scenes[gi], lanes[j:j + per], strategy, pure=False): (gi, j)
            for gi, j in chunks}
    got: dict = {}
    total, done = len(scenes) * len(lanes), 0
    for fut in as_completed(list(futs)):
        got[futs[fut]] = fut.result()
        done += len(got[futs[fut]])
        if progress is not None:
            progress(done, total)
    return [row for key in chunks for row in got[key]]


def _row(sc, c, a, b, n, dt, n_part, e, el, strategy, diag):
    """One row; a lane that is not ``ok`` carries its status and problem and no error numbers."""
    st = status(sc, *diag)
    ok = st == "ok"
    return dict(scene=sc.name, kernel=sc.kernel, dx=sc.dx, h=sc.h, integrator=sc.integrator, courant=c, alpha=a,
                beta=b, viscosity=sc.viscosity, n_steps=n, dt=dt, n_particles=n_part, status=st,
                problem="" if ok else "; ".join(diagnose(sc, *diag)),
                **{k: (float(e[k]) if ok else None) for k in ERROR_COLUMNS}, run_s=el, strategy=strategy)
