"""The viscosity map: the calibrated α_Π over a grid of settings.

At every point of a :class:`MapGrid` (spacing, h/Δx, kernel, Courant number,
integrator, fixed or moving particles, jitter, source frequency, dimension) the scene is
rebuilt at those settings (a preset adapts its box, as on the command line)
and α_Π is calibrated by gradient with β_Π held:

1. the sensitivities of α_Π and β_Π at (0, β_Π) (:func:`jaxsph.identify.measure`,
   one program of lanes): ε_pre at α_Π = 0 comes from the same runs; with
   ``free_beta``, a point whose β_Π is identifiable (sensitivity at least
   :data:`jaxsph.identify.THRESHOLD`) calibrates α_Π and β_Π together
   (:func:`calibrate_alpha_beta`: the same Newton in two dimensions, the
   Hessian from the exact gradient at three points), the others hold β_Π;
2. **projected Newton** on α_Π: each iteration evaluates the exact ε_pre and
   dε/dα (forward mode) at α and α + δ as two lanes of one program
   (δ = 1e-4, 1% of α's scale), the curvature c is their difference over δ,
   and ``α ← max(0, α - g/c)`` (a step of at most 0.1; where c <= 0, 0.05
   downhill; α at most :data:`ALPHA_MAX`).  It stops when a step is below
   1e-4 or α sits on a bound with the gradient pointing outward; the last iteration's g and c give α*'s uncertainty by
   the rule of :mod:`jaxsph.identify` (the distance over which ε_pre rises
   by 0.1%).

Points that differ only in Courant number share one program (the masked
run: Δt and the step count traced), their runs its lanes; so do points that
differ only in source frequency (``Params.omega_scale`` traced).
A point's row: the settings, particles per wavelength, α*, ε_pre at α* and
at α = 0, the gain ``1 - ε(α*)/ε(0)``, α*'s uncertainty, β's sensitivity.
Points are independent: :func:`viscosity_map` runs them one after another,
or on a Dask cluster (``client``), appending each finished row to a journal
(flushed and fsynced) from which ``resume`` continues.

The law fitted to a map's rows is :mod:`jaxsph.viscosity_law`.
"""
from __future__ import annotations

import dataclasses
import itertools
import json
import math
from pathlib import Path
from typing import Callable

import numpy as np

from . import identify
from .calibration import _append, _read_history
from .gradients import courant_lanes, frequency_bands, value_and_grad_lanes
from .scene import PRESETS, Scene, extrude

__all__ = ["AXES", "MapGrid", "point_scene", "wavelength", "particles_per_wavelength", "scene_kind",
           "calibrate_alpha", "calibrate_alpha_beta", "map_point", "viscosity_map", "MAP_COLUMNS", "map_points",
           "calibrate_alpha_courants", "read_journal", "NEWTON_STEP", "NEWTON_TOL", "ALPHA_MAX", "BETA_MAX"]

#: the settings a map can vary, with the scene field each sets
AXES = ("dx", "h_ratio", "kernel", "courant", "integrator", "moving", "jitter", "omega", "dim")
_NUMERIC = frozenset({"dx", "h_ratio", "courant", "jitter", "omega"})

#: Newton's finite-difference step for the curvature (1% of α's scale) and its stopping step
NEWTON_STEP = 1e-4
NEWTON_TOL = 1e-4
_MAX_STEP, _FALLBACK_STEP, _MAX_ITER = 0.1, 0.05, 12
#: the largest α_Π the Newton search takes (a point whose minimum lies beyond says so in its status)
ALPHA_MAX = 2.0
#: with β_Π free: its range, finite-difference step, stopping step and largest step, each α's
#: scaled by the ratio of the two parameters' ranges in :data:`jaxsph.identify.RANGES` (20)
BETA_MAX = 10.0
_BETA_SCALE = (identify.RANGES["beta"][1] - identify.RANGES["beta"][0]) / (identify.RANGES["alpha"][1]
                                                                          - identify.RANGES["alpha"][0])

MAP_COLUMNS = ("scene", "kind", "dim", *(a for a in AXES if a != "dim"), "ppw", "n_particles", "n_steps", "beta", "alpha_star", "eps_star", "eps_zero",
               "gain", "alpha_uncertainty", "alpha_sensitivity", "beta_sensitivity", "beta_identifiable",
               "beta_free", "beta_uncertainty", "iterations", "converged", "stop", "status")


@dataclasses.dataclass(frozen=True)
class MapGrid:
    """The settings of a map: for each axis of :data:`AXES` it names, the
    values it takes (the others keep the scene's).  ``points()`` is their
    product, in a fixed order."""

    axes: tuple  # ((name, (values...)), ...)

    @classmethod
    def of(cls, **axes) -> "MapGrid":
        out = []
        for name, vals in axes.items():
            if vals is None:
                continue
            if name not in AXES:
                raise ValueError(f"grid: unknown axis {name!r}; valid axes are {', '.join(AXES)}")
            vals = tuple(vals) if isinstance(vals, (list, tuple)) else (vals,)
            if not vals:
                raise ValueError(f"grid: axis {name!r} has no values")
            if name in _NUMERIC:
                for v in vals:
                    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0 \
                            or (v == 0 and name != "jitter"):
                        raise ValueError(f"grid: {name} = {v!r}; expected a finite number > 0"
                                         + (" (>= 0 for jitter)" if name == "jitter" else ""))
                vals = tuple(float(v) for v in vals)
            if name == "moving" and not all(isinstance(v, bool) for v in vals):
                raise ValueError(f"grid: moving = {vals!r}; expected true and/or false")
            if name == "dim":
                if not all(not isinstance(v, bool) and v in (1, 2, 3) for v in vals):
                    raise ValueError(f"grid: dim = {vals!r}; expected 1, 2 and/or 3")
                vals = tuple(int(v) for v in vals)
            out.append((name, vals))
        return cls(tuple(out))

    def points(self) -> list[dict]:
        names = [n for n, _ in self.axes]
        return [dict(zip(names, combo)) for combo in itertools.product(*(v for _, v in self.axes))]

    def to_dict(self) -> dict:
        return {n: list(v) for n, v in self.axes}


def _base(base) -> tuple[str | None, dict, Scene]:
    """``(preset name or None, the preset's overrides, the base scene)`` of a
    preset name, ``(name, overrides)`` or a :class:`Scene`."""
    if isinstance(base, Scene):
        return None, {}, base
    name, over = (base, {}) if isinstance(base, str) else (base[0], dict(base[1]))
    if name not in PRESETS:
        raise ValueError(f"scene: got {name!r}; valid presets are {sorted(PRESETS)}")
    return name, over, PRESETS[name](**{"snapshots": (), **over})  # a map records no snapshots


def point_scene(base, setting: dict, beta: float) -> Scene:
    """The scene at one point of a map: ``base`` (a preset name, ``(name,
    overrides)`` or a Scene) with the point's settings, Monaghan viscosity at
    α_Π = 0 and the given β_Π.  ``h_ratio`` sets h = h_ratio Δx (at the
    point's Δx); ``omega`` sets the first source's angular frequency (rad/s),
    the others scaled with it; ``dim`` extends a 1D plane-wave scene to 2D or
    3D (:func:`jaxsph.scene.extrude`: the same wave and theory, the kernel's
    sums over a d-dimensional lattice)."""
    name, over, ref = _base(base)
    kw = {k: setting[k] for k in ("dx", "kernel", "courant", "integrator", "moving", "jitter") if k in setting}
    dx = kw.get("dx", ref.dx)
    if "h_ratio" in setting:
        kw["h"] = setting["h_ratio"] * dx
    elif "dx" in setting:
        kw["h"] = ref.h / ref.dx * dx  # keep the scene's h/Δx
    if "omega" in setting:
        if not ref.sources:
            raise ValueError(f"grid: omega varies a source's frequency, and the scene {ref.name!r} has no sources")
        f = setting["omega"] / ref.sources[0].omega
        kw["sources"] = tuple(dataclasses.replace(s, omega=s.omega * f) for s in ref.sources)
    kw.update(snapshots=(), sensors=())  # a map records neither (its preset would re-add its snapshots)
    if name is not None:
        sc = PRESETS[name](alpha=0.0, beta=beta, **{**over, **kw})
    else:
        sc = ref.replace(viscosity="monaghan", alpha=0.0, beta=beta, **kw)
    return extrude(sc, setting["dim"]) if "dim" in setting else sc


def wavelength(scene: Scene) -> float:
    """The wave's length scale (m): ``2π c0/ω`` of the first source; for an
    initial Gaussian ``2π σ`` (the wavelength at which its spectrum has
    fallen to e^-1/2); for a compact pulse of half-width w, the same with
    the Gaussian of equal curvature, σ = w/√12; for a standing mode, its own."""
    if scene.sources:
        return 2 * math.pi * scene.c0 / scene.sources[0].omega
    if scene.radial_pulses:
        return 2 * math.pi * min(rp.sigma for rp in scene.radial_pulses)
    if scene.pulse is not None:
        return 2 * math.pi * scene.pulse.half_width / math.sqrt(12.0)
    if scene.mode is not None:
        L = [hi - lo for lo, hi in scene.domain]
        k = 2 * math.pi * math.sqrt(sum((m / l) ** 2 for m, l in zip(scene.mode.numbers, L)))
        return 2 * math.pi / k
    raise ValueError(f"scene {scene.name!r} has no source, pulse or mode: no wavelength")


def particles_per_wavelength(scene: Scene) -> float:
    """:func:`wavelength` over Δx."""
    return wavelength(scene) / scene.dx


def scene_kind(scene: Scene) -> str:
    """``"driven"`` (sources) or ``"smooth"`` (an initial pulse or mode): the law's two families."""
    return "driven" if scene.sources else "smooth"


def _uncertainty(g: float, c: float, eps: float) -> float | None:
    """α*'s uncertainty from the gradient and curvature (:mod:`jaxsph.identify`'s rule)."""
    rise = identify.TOLERANCE * eps
    if c > 0:
        d = (-abs(g) + math.sqrt(g * g + 2 * c * rise)) / c
    else:
        d = rise / abs(g) if g != 0 else float("inf")
    return float(d) if math.isfinite(d) else None


def _newton(vg, n_lanes: int, start, max_iter: int) -> list[dict]:
    """Projected Newton on α (``start = (α0,)``) or on α and β together
    (``start = (α0, β0)``), for ``n_lanes`` lanes at once (module docstring).
    ``vg(points, lanes)`` returns per lane asked ``(ε, g, shifted)``: ε and
    its exact gradient g (k,) at the point, and the gradients at the point
    moved by δ along each parameter; the Hessian is their difference over δ
    (symmetrised).  A parameter on a bound of the box [0, ALPHA_MAX] (x
    [0, BETA_MAX]) whose gradient points outward is fixed for the step,
    Newton runs on the rest (where its Hessian is not positive definite, a
    fixed step downhill); each component's step is capped.  β's step, cap
    and tolerance are α's times the ratio of their ranges (20).  A lane
    leaves the iteration when no component moves by its tolerance, or on a
    bound with the gradient pointing out: ``converged`` True and ``stop``
    saying which; a lane still moving after ``max_iter`` is ``converged``
    False."""
    k = len(start)
    scale = np.array([1.0, _BETA_SCALE][:k])
    d, cap, fall, tol = (v * scale for v in (NEWTON_STEP, _MAX_STEP, _FALLBACK_STEP, NEWTON_TOL))
    hi = np.array([ALPHA_MAX, BETA_MAX][:k])
    x = [np.clip(np.asarray(start, np.float64), 0.0, hi) for _ in range(n_lanes)]
    hist: list[list] = [[] for _ in range(n_lanes)]
    stop = [f"not converged: {max_iter} iterations, the last still moving by its tolerance" for _ in range(n_lanes)]
    done = [False] * n_lanes
    active = list(range(n_lanes))
    for _ in range(max_iter):
        if not active:
            break
        still = []
        for i, (v0, g0, shifted) in zip(active, vg([tuple(x[i]) for i in active], active)):
            H = np.column_stack([(gs - g0) / d[q] for q, gs in enumerate(shifted)])
            H = 0.5 * (H + H.T)
            hist[i].append(dict(zip(("alpha", "beta"), map(float, x[i])), eps_pre=v0, grad=g0.tolist(),
                                hessian=H.tolist()))
            free = [q for q in range(k) if not ((x[i][q] <= 0.0 and g0[q] >= 0) or (x[i][q] >= hi[q] and g0[q] <= 0))]
            if not free:
                done[i], stop[i] = True, "converged: on a bound of the box, the gradient pointing out of it"
                continue  # on a bound, uphill into the interior
            Hf, gf = H[np.ix_(free, free)], g0[free]
            step = np.zeros(k)
            step[free] = -np.linalg.solve(Hf, gf) if np.all(np.linalg.eigvalsh(Hf) > 0) else -np.sign(gf) * fall[free]
            new = np.clip(x[i] + np.clip(step, -cap, cap), 0.0, hi)
            if np.all(np.abs(new - x[i]) < tol):
                done[i], stop[i] = True, f"converged: the Newton step moves each parameter by under its tolerance " \
                                         f"(alpha {tol[0]:g})"
                continue
            x[i] = new
            still.append(i)
        active = still
    out = []
    for h, ok, why in zip(hist, done, stop):
        best = min(h, key=lambda r: r["eps_pre"])
        g, H, e = best["grad"], best["hessian"], best["eps_pre"]
        r = dict(alpha=best["alpha"], eps=e, grad=g[0], curvature=H[0][0], uncertainty=_uncertainty(g[0], H[0][0], e),
                 iterations=len(h), history=h, converged=ok, stop=why)
        if k == 2:
            r.update(beta=best["beta"], beta_uncertainty=_uncertainty(g[1], H[1][1], e))
        out.append(r)
    return out


def _unpack(groups):
    """``(ε, g, [g at each shifted point])`` from groups of ``(value, gradient)`` pairs, the unshifted first."""
    return [(float(grp[0][0]), np.asarray(grp[0][1], np.float64), [np.asarray(g, np.float64) for _, g in grp[1:]])
            for grp in groups]


def _shifts(k: int):
    """The point and its shifts by δ along each of the k parameters (α; α and β)."""
    d = [NEWTON_STEP, NEWTON_STEP * _BETA_SCALE][:k]
    return [tuple(0.0 for _ in range(k))] + [tuple(d[q] if p == q else 0.0 for p in range(k)) for q in range(k)]


def _calibrate(scene: Scene, start, courants, strategy: str, max_iter: int, omegas=None) -> list[dict]:
    """:func:`_newton` on the scene (one lane), on the scene at each Courant
    number, or at each factor ``omegas`` on its sources' frequencies (lanes of
    one program); ``start`` (α0,) holds β at the scene's."""
    k, b = len(start), scene.beta
    free = ("alpha", "beta")[:k]
    sh = _shifts(k)

    def full(pt, s):
        return (pt[0] + s[0], pt[1] + s[1]) if k == 2 else (pt[0] + s[0], b)

    if omegas is not None:
        ws = [float(w) for w in omegas]

        def runs(pts, idx):
            return value_and_grad_lanes(scene, pts, free=free, strategy=strategy, omegas=[ws[i] for i in idx])[0]
        n_lanes = len(ws)
    elif courants is not None:
        cs = [float(c) for c in courants]

        def runs(pts, idx):
            return courant_lanes(scene, [(cs[i], *p) for i, p in zip(idx, pts)], free=free, strategy=strategy)
        n_lanes = len(cs)
    else:
        def runs(pts, _idx):
            return value_and_grad_lanes(scene, pts, free=free, strategy=strategy)[0]
        n_lanes = 1

    def vg(points, lanes):
        flat = runs([full(pt, s) for pt in points for s in sh], [i for i in lanes for _ in sh])
        return _unpack([flat[len(sh) * q: len(sh) * (q + 1)] for q in range(len(points))])
    return _newton(vg, n_lanes, start, max_iter)


def calibrate_alpha(scene: Scene, *, start: float = 0.0, strategy: str = "auto", max_iter: int = _MAX_ITER) -> dict:
    """α_Π minimising ε_pre with β_Π held at the scene's, by projected Newton
    on the exact gradient (module docstring).  Returns ``dict(alpha, eps,
    grad, curvature, uncertainty, iterations, history)``."""
    return _calibrate(scene, (start,), None, strategy, max_iter)[0]


def calibrate_alpha_courants(scene: Scene, courants, *, start: float = 0.0, strategy: str = "auto",
                             max_iter: int = _MAX_ITER) -> list[dict]:
    """:func:`calibrate_alpha` of the scene at each Courant number, every
    iteration's runs the lanes of one program (:func:`jaxsph.gradients.courant_lanes`)."""
    return _calibrate(scene, (start,), courants, strategy, max_iter)


def calibrate_alpha_beta(scene: Scene, *, start=None, strategy: str = "auto", max_iter: int = _MAX_ITER,
                         courants=None) -> list[dict]:
    """α_Π and β_Π together minimising ε_pre (:func:`_newton` in two
    dimensions, the Hessian from the exact gradient at three points), from
    ``start`` (default ``(0, scene.beta)``); per Courant number of
    ``courants`` (the lanes of one program) or for the scene alone.
    Returns per lane ``dict(alpha, beta, eps, grad, curvature, uncertainty,
    beta_uncertainty, iterations, history)``."""
    return _calibrate(scene, (0.0, scene.beta) if start is None else tuple(start), courants, strategy, max_iter)


def _row_head(sc: Scene, beta: float) -> dict:
    from .solver import make_model

    row = {k: None for k in MAP_COLUMNS}
    row.update(scene=sc.name, kind=scene_kind(sc), dim=sc.dim, dx=sc.dx, h_ratio=sc.h / sc.dx, kernel=sc.kernel,
               courant=sc.courant, integrator=sc.integrator, moving=sc.moving, jitter=sc.jitter,
               omega=sc.sources[0].omega if sc.sources else None, ppw=particles_per_wavelength(sc),
               n_particles=int(make_model(sc).lattice.n), n_steps=sc.n_steps, beta=beta)
    return row


def _row_result(row: dict, sens: dict, e0: float, cal: dict) -> dict:
    # at alpha* = 0 (and beta held) the calibration's run and the sensitivity's run at alpha = 0 are
    # one setting from two programs, equal to rounding (1e-16): the row gives that one value
    freed = "beta" in cal
    eps = float(e0) if cal["alpha"] == 0.0 and (not freed or cal["beta"] == row["beta"]) else cal["eps"]
    # beta* on a bound of its range is a result (the row's beta says it); alpha* on ALPHA_MAX is not
    row.update(alpha_star=cal["alpha"], eps_star=eps, eps_zero=float(e0), gain=1.0 - eps / float(e0),
               alpha_uncertainty=cal["uncertainty"], alpha_sensitivity=_finite(sens["alpha"]),
               beta_sensitivity=_finite(sens["beta"]), beta_identifiable=bool(sens["beta"] >= identify.THRESHOLD),
               beta_free=freed, beta_uncertainty=cal.get("beta_uncertainty"), iterations=cal["iterations"],
               converged=cal["converged"], stop=cal["stop"],
               status="ok" if cal["alpha"] < ALPHA_MAX else f"alpha at the search's bound {ALPHA_MAX:g}")
    if freed:
        row["beta"] = cal["beta"]  # the calibrated beta*; eps_zero stays the run at (0, the map's beta)
    return row


def map_points(base, settings, beta: float = 0.5, strategy: str = "auto", free_beta: bool = False) -> list[dict]:
    """The rows of points that share a program: one point, or points that
    differ only in Courant number or only in source frequency (traced,
    ``Params.omega_scale``), whose runs (sensitivities, every Newton
    iteration) are lanes of one program.  ``free_beta``: where β_Π's
    sensitivity reaches :data:`jaxsph.identify.THRESHOLD`, α_Π and β_Π are
    calibrated together (:func:`calibrate_alpha_beta`, from (0, β)); elsewhere
    β_Π is held.  A pure function of its arguments, so that it can run on a
    cluster's worker."""
    from .solver import SimulationError

    settings = list(settings)
    scenes = [point_scene(base, s, beta) for s in settings]
    rows = [_row_head(sc, beta) for sc in scenes]
    try:
        cs = ws = None
        if len(scenes) == 1:
            (sens,), (e0,) = identify.measure(scenes[0], [(0.0, beta)], ("alpha", "beta"), strategy=strategy)
            sens, e0 = [sens], [e0]
        elif all(sc.replace(courant=scenes[0].courant) == scenes[0] for sc in scenes):
            cs = [sc.courant for sc in scenes]
            sens, e0 = identify.measure(scenes[0], [(0.0, beta)] * len(cs), ("alpha", "beta"), strategy=strategy,
                                        courants=cs)
        else:
            if len({_key({k: v for k, v in st.items() if k != "omega"}) for st in settings}) > 1:
                raise ValueError("map_points: the points differ in more than the Courant number or the source "
                                 "frequency")
            bands = frequency_bands(scenes)
            if len(bands) > 1:  # the frequency changed more than the sources (a box, a region): apart
                got = {i: r for _, m in bands
                       for (i, _), r in zip(m, map_points(base, [settings[i] for i, _ in m], beta, strategy, free_beta))}
                return [got[i] for i in range(len(settings))]
            ws = [f for _, f in bands[0][1]]
            sens, e0 = identify.measure(scenes[0], [(0.0, beta)] * len(ws), ("alpha", "beta"), strategy=strategy,
                                        omegas=ws)
        both = [free_beta and s["beta"] >= identify.THRESHOLD for s in sens]
        cals: list = [None] * len(scenes)
        for joint in (False, True):
            idx = [i for i, j in enumerate(both) if j == joint]
            if not idx:
                continue
            got = _calibrate(scenes[0], (0.0, beta) if joint else (0.0,), None if cs is None else [cs[i] for i in idx],
                             strategy, _MAX_ITER, None if ws is None else [ws[i] for i in idx])
            for i, c in zip(idx, got):
                cals[i] = c
    except SimulationError as e:
        for r in rows:
            r.update(status=f"unstable: {e}")
        return rows
    return [_row_result(r, s, e, c) for r, s, e, c in zip(rows, sens, e0, cals)]


def map_point(base, setting: dict, beta: float = 0.5, strategy: str = "auto", free_beta: bool = False) -> dict:
    """One row of the map (module docstring; :data:`MAP_COLUMNS`)."""
    return map_points(base, [setting], beta, strategy, free_beta)[0]


def _remote_points(base, settings, beta: float, strategy: str, free_beta: bool = False) -> list[dict]:
    """:func:`map_points` in a cluster's worker process: a fresh process, so
    float64 (JAX's x64 mode) is switched on first, as the command line does."""
    import jax

    jax.config.update("jax_enable_x64", True)
    return map_points(base, settings, beta, strategy, free_beta)


def _finite(v):
    return float(v) if math.isfinite(v) else None


def _key(setting: dict) -> str:
    return json.dumps({k: setting[k] for k in sorted(setting)}, sort_keys=True)


def _journal_header(base, grid: MapGrid, beta: float, free_beta: bool = False) -> dict:
    name, over, ref = _base(base)
    head = dict(scene=name if name is not None else ref.to_dict(), overrides=over, grid=grid.to_dict(), beta=beta)
    if free_beta:  # a held-beta map's header is as it was (its journals resume)
        head["free_beta"] = True
    return head


def read_journal(path) -> tuple[dict | None, list[dict]]:
    """The header and the finished rows of a map's journal (the format of a
    calibration's history: a torn last line, from an interruption, is dropped
    and truncated away)."""
    return _read_history(Path(path))


def _shared_programs(settings) -> dict:
    """The settings grouped into the points that share a program: those that
    differ only in Courant number, then, of the points left alone, those that
    differ only in source frequency."""
    def by(items, axis):
        out: dict[str, list] = {}
        for s in items:
            out.setdefault(axis + ":" + _key({k: v for k, v in s.items() if k != axis}), []).append(s)
        return out

    groups = by(settings, "courant")
    alone = [g[0] for g in groups.values() if len(g) == 1]
    out = {k: g for k, g in groups.items() if len(g) > 1}
    out.update(by(alone, "omega"))
    return out


def viscosity_map(base, grid: MapGrid, *, beta: float = 0.5, journal=None, resume: bool = False,
                  client=None, strategy: str = "auto", free_beta: bool = False,
                  progress: Callable[[int, int], None] | None = None) -> list[dict]:
    """The map's rows, one per point of ``grid`` (in the grid's order).

    base: a preset name, ``(name, overrides)`` or a Scene.  Every point's
    scene is built (and so validated) before anything is computed.
    journal: a JSON-lines file each finished row is appended to (flushed,
    fsynced); ``resume`` keeps the rows already there (the header must match)
    and computes only the rest.  client: a ``dask.distributed.Client``: the
    points run as its tasks (a task whose worker dies is run again by the
    scheduler on another; each row is journalled as it arrives).
    free_beta: calibrate β_Π with α_Π where the point can identify it
    (:func:`map_points`).  ``progress(done, total)`` after each point."""
    points = grid.points()
    for s in points:  # validate every point before anything is compiled
        point_scene(base, s, beta)
    header = _journal_header(base, grid, beta, free_beta)
    done: dict[str, dict] = {}
    path = Path(journal) if journal is not None else None
    if path is not None and resume:
        old, rows = read_journal(path)
        if old is not None and json.loads(json.dumps(header)) != old:
            diff = sorted(k for k in header if json.loads(json.dumps(header[k])) != old.get(k))
            raise ValueError(f"resume: {str(path)!r} was written by a different map (differs in {diff})")
        done = {r["key"]: r["row"] for r in rows}
    fh = None
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        fresh = not (resume and path.exists())
        fh = open(path, "w" if fresh else "a")
        if fresh:
            _append(fh, {"header": header})
    todo = [s for s in points if _key(s) not in done]
    total, n_done = len(points), len(points) - len(todo)
    if progress is not None:
        progress(n_done, total)
    def finished(s, row):
        nonlocal n_done
        done[_key(s)] = row
        if fh is not None:
            _append(fh, {"key": _key(s), "row": row})
        n_done += 1
        if progress is not None:
            progress(n_done, total)

    groups = _shared_programs(todo)
    try:
        if client is None:
            for g in groups.values():
                rows = ([map_point(base, g[0], beta, strategy, free_beta)] if len(g) == 1
                        else map_points(base, g, beta, strategy, free_beta))
                for s, row in zip(g, rows):
                    finished(s, row)
        else:
            from distributed import as_completed

            futs = {client.submit(_remote_points, base, g, beta, strategy, free_beta, pure=False): g
                    for g in groups.values()}
            for fut in as_completed(list(futs)):
                for s, row in zip(futs[fut], fut.result()):
                    finished(s, row)
    finally:
        if fh is not None:
            fh.close()
    return [done[_key(s)] for s in points]
