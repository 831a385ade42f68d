"""Calibration and verification: a few real runs scale the prediction, the
candidates predicted to reach the target run for real, fastest first, and
the fastest that meets it wins (:func:`advise`); the advice as JSON, a
command and a plot."""
from __future__ import annotations

import dataclasses
import math
import shlex
import statistics
import time
import warnings
from typing import Callable, NamedTuple

import jax
import numpy as np

from .. import scene as S
from .predict import (CostModel, _compile_and_time, _errors, _size, _status, fit_cost_model, predicted_error,
                      prediction_basis)
from .search import METRICS, Candidate, Space, candidates

class Verified(NamedTuple):
    """A candidate run for real: its measured error and time beside the predictions."""

    candidate: Candidate
    rms: float | None  # None: the run went unstable or left its pairs
    eps_pre: float | None
    run_s: float
    predicted_rms: float
    predicted_s: float
    role: str  # "calibration" or "verification"
    status: str = "ok"

    def value(self, metric: str):
        return self.rms if metric == "rms" else self.eps_pre


@dataclasses.dataclass(frozen=True)
class ErrorCalibration:
    """The error prediction's corrections, from real runs: ``scale``
    (measured / predicted RMS, fixed particles, float64: the geometric mean
    over the calibration runs), ``motion`` and ``precision`` (the ratio of a
    moving to a fixed run and of a float32 to a float64 run of the same
    settings)."""

    scale: float
    motion: float = 1.0
    precision: float = 1.0

    def apply(self, cand: Candidate, raw: float) -> float:
        return raw * self.scale * (self.motion if cand.moving else 1.0) * (self.precision if cand.dtype == "float32" else 1.0)


class Advice(NamedTuple):
    """What :func:`advise` found.  ``winner``: the fastest verified candidate
    that meets the target (None if none did); ``runners_up``: the other
    verified ones that meet it, fastest first; ``verified``: every real run
    (calibration ones included); ``best``: the most accurate real run;
    ``prediction_error``: measured / predicted, median and extremes, for the
    error and the time; ``searched``: the number of candidates in the space,
    ``predicted``: how many had their error predicted."""

    scene: S.Scene
    metric: str
    target: float
    winner: Verified | None
    runners_up: tuple
    verified: tuple
    best: Verified | None
    calibration: ErrorCalibration
    cost_model: CostModel
    prediction_error: dict
    predictions: tuple  # (candidate, predicted metric, predicted run s) of every candidate whose error was predicted
    searched: int
    predicted: int
    seconds: float
    repeats: int = 5  # each verified run time is the median of this many calls of its compiled program

    @property
    def met(self) -> bool:
        return self.winner is not None


def run_command(base_name: str, base: S.Scene, cand: Candidate, repeats: int = 5) -> str:
    """The ``jaxsph run`` command line that reproduces ``cand`` on the scene
    (``base_name``: the preset or TOML path the user gave).  It times
    ``repeats`` calls after the first, so the ``run_s`` it reports is the same
    kind of number as the advice's: a median of calls of the compiled program."""
    parts = ["jaxsph", "run", base_name, "--dx", repr(cand.dx), "--h", repr(cand.h), "--kernel", cand.kernel,
             "--integrator", cand.integrator, "--courant", repr(cand.courant), "--moving" if cand.moving else "--fixed"]
    if cand.dtype == "float32":
        parts.append("--float32")
    parts += ["--repeats", str(repeats)]
    if base_name in S.PRESETS and base.end_time != S.PRESETS[base_name]().end_time:
        parts += ["--end-time", repr(base.end_time)]
    return shlex.join(parts)


def _n_error(base, dx):
    """Particles in the error region at spacing ``dx`` (ε_pre = RMS / (P sqrt(n)))."""
    from ..metrics import scene_error_mask

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return int(scene_error_mask(base.replace(dx=dx, h=max(base.h, dx))).sum())


def refusal(base: S.Scene) -> str | None:
    """Why :func:`advise` cannot advise on ``base`` (None if it can): its
    prediction is the lattice's dispersion, which knows no absorbing layer,
    jitter or CSPM, and a scene without a wave has no error to minimise."""
    for field, bad, why in (("absorber", base.absorber is not None, "its error is the layer's reflection"),
                            ("jitter", base.jitter > 0, "the dispersion analysis is the lattice's"),
                            ("kernel_correction", base.kernel_correction != "off", "the analysis has no CSPM")):
        if bad:
            return (f"{field}: advise predicts the error of sound on a lattice from its dispersion; {why}: compare "
                    f"settings on this scene by real runs with jaxsph sweep (e.g. --dx A,B --kernel cubic,quintic "
                    f"--courant C1,C2)")
    if base.pulse is None and not base.sources and not base.radial_pulses and base.mode is None:
        return "scene: has no sources, pulses or mode: there is no error to minimise"
    return None


def advise(base: S.Scene, target: float, metric: str = "rms", space: Space = Space(), verify: int = 3,
           max_verify: int = 10, calibration_runs: int = 3, repeats: int = 5,
           progress: Callable[[str], None] | None = None) -> Advice:
    """The least run time at ``metric <= target`` on ``base`` (module docstring).

    metric: ``"rms"`` (Pa) or ``"eps_pre"``.  verify: stop verifying once
    this many real runs meet the target; max_verify: at most this many
    verification runs.  calibration_runs: fixed float64 runs that fit the
    prediction's scale (plus one moving and one float32 run when the space
    holds them).  repeats: timed runs per candidate (median); the candidates
    that meet the target are timed again at the end, interleaved, so that
    the winner is chosen from times taken together."""
    t_start = time.perf_counter()
    if metric not in METRICS:
        raise ValueError(f"metric: got {metric!r}; valid metrics are {list(METRICS)}")
    if not (isinstance(target, (int, float)) and math.isfinite(target) and target > 0):
        raise ValueError(f"target: got {target!r}; expected a positive number")
    why = refusal(base)
    if why:
        raise ValueError(why)
    base = base.replace(snapshots=(), sensors=())
    say = progress or (lambda msg: None)
    cands = candidates(base, space)
    if not cands:
        raise ValueError("space: no candidate in the searched ranges makes a valid scene for this scene")
    say(f"{len(cands)} candidates; fitting the cost model")
    model, _ = fit_cost_model(base, space, repeats=3, progress=say)
    basis = prediction_basis(base)
    sizes = {}

    def size(c):
        key = (c.dx, c.ratio, c.integrator, c.courant)
        if key not in sizes:
            sizes[key] = _size(base, c)
        return sizes[key]

    times = sorted(((model.predict(base, c, *size(c)), c) for c in cands), key=lambda tc: tc[0])
    raw_cache = {}

    def raw(c):
        key = (c.dx, c.ratio, c.kernel, c.integrator, c.courant)
        if key not in raw_cache:
            raw_cache[key] = predicted_error(base, c, basis)
        return raw_cache[key]

    n_err = {}

    def as_metric(c, rms):
        if metric == "rms":
            return rms
        if c.dx not in n_err:
            n_err[c.dx] = _n_error(base, c.dx)
        return rms / (base.error_P * math.sqrt(n_err[c.dx]))

    runs: list[Verified] = []
    exes = {}

    def real(c, role, pred_rms, pred_s):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            sc = c.scene(base)
        exe, p, res, t = _compile_and_time(sc, repeats)
        st = _status(sc, res)
        if st != "ok":
            v = Verified(c, None, None, t, pred_rms, pred_s, role, st)
        else:
            ev = _errors(sc, res)
            v = Verified(c, ev["rms"], ev["eps_pre"], t, pred_rms, pred_s, role)
            exes[c] = (exe, p)
        runs.append(v)
        shown = "n/a" if v.rms is None else f"{v.value(metric):.4g}"
        say(f"{role}: {c.label()}: {metric} {shown} (predicted {as_metric(c, pred_rms):.4g}), {v.run_s * 1e3:.2f} ms")
        return v

    # calibration: the cheapest fixed float64 candidates whose raw prediction is within 2x of the target
    fixed64 = [(t, c) for t, c in times if not c.moving and c.dtype == "float64"] or times
    cal_rows = []
    for t, c in fixed64:
        if len(cal_rows) >= calibration_runs:
            break
        if as_metric(c, raw(c)) <= 2 * target and all(c.dx != r.candidate.dx or c.ratio != r.candidate.ratio
                                                        for r in cal_rows):
            v = real(c, "calibration", raw(c), t)
            if v.rms is not None and v.rms > 0:
                cal_rows.append(v)
    if not cal_rows:  # nothing near the target: calibrate on the cheapest predicted-best instead
        t, c = min(fixed64[: 50], key=lambda tc: raw(tc[1]))
        v = real(c, "calibration", raw(c), t)
        if v.rms is not None:
            cal_rows.append(v)
    scale = float(np.exp(np.mean([np.log(v.rms / v.predicted_rms) for v in cal_rows]))) if cal_rows else 1.0
    motion = precision = 1.0
    ref = cal_rows[0].candidate if cal_rows else None
    if ref is not None and True in space.motions and not ref.moving:
        mv = real(dataclasses.replace(ref, moving=True), "calibration", raw(ref) * scale, model.predict(base, dataclasses.replace(ref, moving=True), *size(ref)))
        if mv.rms is not None:
            motion = mv.rms / cal_rows[0].rms
    if ref is not None and "float32" in space.dtypes:
        c32 = dataclasses.replace(ref, dtype="float32")
        f32 = real(c32, "calibration", raw(ref) * scale, model.predict(base, c32, *size(c32)))
        if f32.rms is not None:
            precision = f32.rms / cal_rows[0].rms
    cal = ErrorCalibration(scale, motion, precision)

    # verification: fastest first among those predicted to meet the target
    done = {r.candidate for r in runs}
    n_ver = 0
    for t, c in times:
        if n_ver >= max_verify or sum(1 for r in runs if r.rms is not None and r.value(metric) <= target) >= verify:
            break
        if c in done:
            continue
        pred = cal.apply(c, raw(c))
        if as_metric(c, pred) <= target:
            real(c, "verification", pred, t)
            done.add(c)
            n_ver += 1

    meet = [r for r in runs if r.rms is not None and r.value(metric) <= target]
    if len(meet) > 1:  # time the finalists again, interleaved, and choose by those medians
        say(f"timing the {len(meet)} that meet the target, interleaved")
        ts = {r.candidate: [] for r in meet}
        for _ in range(repeats):
            for r in meet:
                exe, p = exes[r.candidate]
                t0 = time.perf_counter()
                jax.block_until_ready(exe(p))
                ts[r.candidate].append(time.perf_counter() - t0)
        meet = [r._replace(run_s=statistics.median(ts[r.candidate])) for r in meet]
        runs = [next((m for m in meet if m.candidate == r.candidate), r) for r in runs]
    meet.sort(key=lambda r: r.run_s)
    preds = tuple((c, as_metric(c, cal.apply(c, raw(c))), t) for t, c in times
                  if (c.dx, c.ratio, c.kernel, c.integrator, c.courant) in raw_cache)
    ok = [r for r in runs if r.rms is not None]
    best = min(ok, key=lambda r: r.value(metric)) if ok else None
    ratios_e = [r.rms / r.predicted_rms for r in ok if r.role == "verification"] or \
               [r.rms / (r.predicted_rms * scale) for r in cal_rows]
    ratios_t = [r.run_s / r.predicted_s for r in runs if r.predicted_s > 0]
    pe = dict(error_median=_med(ratios_e), error_min=_min(ratios_e), error_max=_max(ratios_e),
              time_median=_med(ratios_t), time_min=_min(ratios_t), time_max=_max(ratios_t))
    return Advice(base, metric, float(target), meet[0] if meet else None, tuple(meet[1:]), tuple(runs), best, cal,
                  model, pe, preds, len(cands), len(raw_cache), time.perf_counter() - t_start, repeats)


def _med(v):
    return float(statistics.median(v)) if v else None


def _min(v):
    return float(min(v)) if v else None


def _max(v):
    return float(max(v)) if v else None


def advised(preset: str, target_rms: float, quick: bool = False, repeats: int = 3, progress=None):
    """:func:`jaxsph.advise.advise` on the cost report's scene (the preset, its
    end time / 10 with ``quick``) at ``target_rms``: the settings the cost
    plot marks.  ``quick`` searches a reduced space (cubic, symplectic, four
    spacings, h/dx 2 and 3, two Courant fractions, float64)."""
    base = S.PRESETS[preset](snapshots=())
    if quick:
        base = base.replace(end_time=base.end_time / 10)
        space = Space(dx_factors=(1.0, 2.0, 4.0, 8.0), ratios=(2.0, 3.0), kernels=("cubic",),
                      integrators=("symplectic",), courant_fractions=(0.9, 0.97), dtypes=("float64",))
    else:
        space = Space()
    return advise(base, target_rms, "rms", space, repeats=repeats, progress=progress)


# ------------------------------------------------------------------ reporting
def _run_dict(adv: Advice, r: Verified, scene_name: str | None = None) -> dict:
    c = r.candidate
    pred = r.predicted_rms if adv.metric == "rms" else r.predicted_rms / (
        adv.scene.error_P * math.sqrt(_n_error(adv.scene, c.dx)))
    n, steps = _size(adv.scene, c)
    out = dict(**c.settings(), n_particles=n, n_steps=steps, rms=r.rms, eps_pre=r.eps_pre, run_s=r.run_s,
               predicted=pred, predicted_s=r.predicted_s, role=r.role, status=r.status)
    if scene_name is not None:
        out["command"] = run_command(scene_name, adv.scene, c, adv.repeats)
    return out


def advice_dict(adv: Advice, scene_name: str) -> dict:
    """The advice as one JSON-ready object; ``command`` is the ``jaxsph run``
    line that reproduces the winner (or, if none met the target, the best)."""
    top = adv.winner or adv.best
    return dict(
        scene=scene_name, metric=adv.metric, target=adv.target, met=adv.met,
        winner=None if adv.winner is None else _run_dict(adv, adv.winner, scene_name),
        command=None if top is None else run_command(scene_name, adv.scene, top.candidate, adv.repeats),
        runners_up=[_run_dict(adv, r, scene_name) for r in adv.runners_up],
        best=None if adv.best is None else _run_dict(adv, adv.best, scene_name),
        verified=[_run_dict(adv, r) for r in adv.verified],
        calibration=dataclasses.asdict(adv.calibration),
        prediction_error=adv.prediction_error,
        cost_model=dict(coefficients={f"{'moving' if m else 'fixed'} {d}": dict(zip(
                            ("call_s", "particle_step_s", "pair_unrolled_s", "pair_loop_s"), v))
                            for (m, d), v in adv.cost_model.coef.items()},
                        kernel_factor=adv.cost_model.kernel_factor, integrator_factor=adv.cost_model.integrator_factor),
        searched=adv.searched, predicted=adv.predicted, seconds=adv.seconds,
    )


def plot_advice(adv: Advice, path) -> None:
    """Predicted error against predicted run time of every predicted candidate,
    the real runs at their measured values, the target and the winner."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..io import atomic_savefig

    fig, ax = plt.subplots(figsize=(8, 5.5))
    if adv.predictions:
        ax.loglog([t for _, _, t in adv.predictions], [e for _, e, _ in adv.predictions], ".", color="0.7", ms=3,
                  label=f"predicted ({len(adv.predictions)} of {adv.searched} candidates)")
    for role, mk, col in (("calibration", "s", "C0"), ("verification", "o", "C1")):
        rs = [r for r in adv.verified if r.role == role and r.rms is not None]
        if rs:
            ax.loglog([r.run_s for r in rs], [r.value(adv.metric) for r in rs], mk, color=col, ms=6,
                      label=f"{role} runs (measured)")
    ax.axhline(adv.target, color="k", lw=0.8, ls="--", label=f"target {adv.metric} = {adv.target:g}")
    if adv.winner is not None:
        w = adv.winner
        ax.loglog([w.run_s], [w.value(adv.metric)], "*", color="C3", ms=16, label=f"advised: {w.candidate.label()}")
    ax.set_xlabel("run time (s)")
    ax.set_ylabel(f"{adv.metric}" + (" (Pa)" if adv.metric == "rms" else ""))
    ax.set_title(f"jaxsph advise {adv.scene.name}")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=110)
    plt.close(fig)
