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
from __future__ import annotations

import dataclasses
import itertools
import math
import shlex
import statistics
import time
import warnings
from typing import Callable, NamedTuple

import jax
import numpy as np

from . import scene as S
from .analysis import amplification, effective_wavenumber, effective_wavevector, liu_practical_limit, stability_limit
from .analytic import source_distance, theory_pressure
from .cost import time_compiled
from .solver import compiled, default_params

__all__ = ["Candidate", "Space", "Basis", "prediction_basis", "predicted_error", "CostModel", "fit_cost_model",
           "ErrorCalibration", "Verified", "Advice", "advise", "refusal", "candidates", "run_command", "advice_dict",
           "plot_advice", "advised", "METRICS"]

METRICS = ("rms", "eps_pre")


# ------------------------------------------------------------------ candidates
@dataclasses.dataclass(frozen=True)
class Candidate:
    """One point of the search: the settings that change the cost and the error."""

    dx: float
    ratio: float  # h / dx
    kernel: str
    integrator: str
    courant: float
    moving: bool
    dtype: str

    @property
    def h(self) -> float:
        return round(self.ratio * self.dx, 9)

    def scene(self, base: S.Scene) -> S.Scene:
        return base.replace(dx=self.dx, h=self.h, kernel=self.kernel, integrator=self.integrator,
                            courant=self.courant, moving=self.moving, dtype=self.dtype)

    def label(self) -> str:
        return (f"{self.kernel} dx={self.dx:g} h/dx={self.ratio:g} {self.integrator} C={self.courant:.4g} "
                f"{'moving' if self.moving else 'fixed'} {self.dtype}")

    def settings(self) -> dict:
        return dict(dx=self.dx, h=self.h, h_over_dx=self.ratio, kernel=self.kernel, integrator=self.integrator,
                    courant=self.courant, moving=self.moving, dtype=self.dtype)


@dataclasses.dataclass(frozen=True)
class Space:
    """The searched ranges.  ``dx_factors`` multiply the scene's Δx;
    ``courant_fractions`` are fractions of the symplectic scheme's von Neumann
    limit for that kernel and h/Δx; the liu scheme (weakly unstable at every
    C) takes ``liu_courants`` up to the Courant number at which its fastest
    mode could grow by 10% over the run.  ``ratios`` None: 2, 2.5, 3, 3.25,
    3.5, 4 in 1D and 1.5, 2, 3 in 2D and 3D (the offsets grow as (h/Δx)^d)."""

    dx_factors: tuple = (0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0, 12.0, 16.0)
    ratios: tuple | None = None
    kernels: tuple = ("cubic", "quintic", "gaussian")
    integrators: tuple = ("symplectic", "liu")
    courant_fractions: tuple = (0.5, 0.7, 0.8, 0.9, 0.95, 0.97, 0.99)
    liu_courants: tuple = (0.02, 0.04, 0.08)
    motions: tuple = (False, True)
    dtypes: tuple = ("float64", "float32")

    def __post_init__(self):
        def check(name, vals, ok, valid):
            vals = tuple(vals)
            if not vals or not all(ok(v) for v in vals):
                raise ValueError(f"{name}: got {vals!r}; {valid}")
            object.__setattr__(self, name, vals)

        pos = lambda v: isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > 0  # noqa: E731
        check("dx_factors", self.dx_factors, pos, "expected positive numbers")
        if self.ratios is not None:
            check("ratios", self.ratios, lambda v: pos(v) and v >= 1, "expected h/dx values >= 1")
        check("kernels", self.kernels, lambda v: v in ("cubic", "quintic", "gaussian"),
              "valid kernels are cubic, quintic and gaussian")
        check("integrators", self.integrators, lambda v: v in ("symplectic", "liu"),
              "valid integrators are symplectic and liu")
        check("courant_fractions", self.courant_fractions, lambda v: pos(v) and v < 1,
              "expected fractions of the stability limit in (0, 1)")
        check("liu_courants", self.liu_courants, pos, "expected positive Courant numbers")
        check("motions", self.motions, lambda v: isinstance(v, bool), "expected False (fixed) and/or True (moving)")
        check("dtypes", self.dtypes, lambda v: v in ("float64", "float32"), "valid precisions are float64 and float32")


def _ratios(space: Space, dim: int) -> tuple:
    if space.ratios is not None:
        return space.ratios
    return (2.0, 2.5, 3.0, 3.25, 3.5, 4.0) if dim == 1 else (1.5, 2.0, 3.0)


def _liu_limit(base: S.Scene, kernel: str, ratio: float, dx: float, growth: float = 0.1) -> float:
    """Largest liu Courant number whose fastest mode grows by at most ``growth`` over the run at ``dx``."""
    scale = ratio if base.dt_scale == "h" else 1.0
    return liu_practical_limit(kernel, ratio, lambda c: max(1, round(base.end_time * base.c0 / (c * scale * dx))),
                               growth, base.dt_scale, base.dim)


def candidates(base: S.Scene, space: Space = Space()) -> list[Candidate]:
    """Every valid candidate of ``space`` around ``base`` (a candidate whose
    scene the scene's own checks refuse, e.g. a support wider than the box,
    is left out)."""
    out = []
    for f, ratio, kern in itertools.product(space.dx_factors, _ratios(space, base.dim), space.kernels):
        dx = round(f * base.dx, 9)
        courants = []
        for integ in space.integrators:
            if integ == "symplectic":
                lim = stability_limit(kern, ratio, "symplectic", base.dt_scale, base.dim)["courant"]
                courants += [("symplectic", round(q * lim, 6)) for q in space.courant_fractions]
            else:
                lim = _liu_limit(base, kern, ratio, dx)
                courants += [("liu", c) for c in space.liu_courants if c <= lim] or [("liu", round(lim, 6))]
        probe = Candidate(dx, ratio, kern, courants[0][0], courants[0][1], space.motions[0], space.dtypes[0])
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                probe.scene(base)
        except ValueError:
            continue
        for (integ, c), mv, dt in itertools.product(courants, space.motions, space.dtypes):
            out.append(Candidate(dx, ratio, kern, integ, c, mv, dt))
    return out


# ------------------------------------------------------------------ predicted error
class Basis(NamedTuple):
    """What the error prediction of every candidate shares, computed once per
    scene (:func:`prediction_basis`).

    Source scenes: ``x`` (n, d) sample points of the error region, and per
    source its distance ``d`` (n,) from the strip's edge.  Initial-value
    scenes (pulses, modes): the theory's spectrum at T, ``k`` (M,) |k| (rad/m)
    and ``power`` (M,) (Pa², summing to the mean square)."""

    kind: str  # "sources" or "initial"
    x: np.ndarray | None
    distances: tuple
    k: np.ndarray | None
    power: np.ndarray | None
    mean_square: float


def prediction_basis(base: S.Scene, n_points: int = 512, resolution: float | None = None) -> Basis:
    """Precompute what :func:`predicted_error` needs for ``base`` (docs/cost.md,
    "How advise predicts"): for source scenes ``n_points`` points spread over
    the error region along axis 0; for initial-value scenes the theory at T
    sampled every ``resolution`` (default Δx / 4) over the domain, its
    (d-dimensional) power spectrum binned by |k|."""
    T = base.end_time
    if base.sources:
        lo, hi = base.error_region if base.error_region is not None else base.domain[0]
        x = np.linspace(lo, hi, n_points)
        x_nd = x[:, None] if base.dim == 1 else np.stack([x] + [np.full_like(x, a[0]) for a in base.domain[1:]], 1)
        ms = float(np.mean(np.asarray(theory_pressure(base, x_nd, T)) ** 2))
        return Basis("sources", x_nd, tuple(np.asarray(source_distance(s, x)) for s in base.sources), None, None, ms)
    dxs = resolution or base.dx / 4
    axes = [np.arange(lo, hi, dxs) + 0.5 * dxs for lo, hi in base.domain]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
    p = np.asarray(theory_pressure(base, grid.reshape(-1, base.dim), T)).reshape(grid.shape[:-1])
    spec = np.abs(np.fft.fftn(p)) ** 2 / p.size**2  # sums to mean(p^2) (Parseval)
    kk = np.meshgrid(*[2 * np.pi * np.fft.fftfreq(len(a), dxs) for a in axes], indexing="ij")
    kabs = np.sqrt(sum(q * q for q in kk)).ravel()
    edges = np.linspace(0.0, np.pi / dxs * np.sqrt(base.dim), 1025)
    idx = np.clip(np.digitize(kabs, edges) - 1, 0, len(edges) - 2)
    power = np.bincount(idx, weights=spec.ravel(), minlength=len(edges) - 1)
    return Basis("initial", None, (), 0.5 * (edges[1:] + edges[:-1]), power, float(np.mean(p**2)))


def _effective(base: S.Scene, cand: Candidate, kd: np.ndarray, direction) -> np.ndarray:
    """|k_e| Δx of the candidate's lattice for k Δx ``kd`` along ``direction``."""
    if base.dim == 1:
        return effective_wavenumber(cand.kernel, cand.ratio, kd)
    return np.linalg.norm(effective_wavevector(cand.kernel, cand.ratio, kd[:, None] * direction), axis=-1)


def _step_phase(base: S.Scene, cand: Candidate, ke_dx: np.ndarray):
    """(amplification G per step, c0 Δt / Δx) at θ = c0 |k_e| Δt."""
    scale = cand.ratio if base.dt_scale == "h" else 1.0
    G, _ = amplification(cand.integrator, ke_dx * cand.courant * scale)
    return G, cand.courant * scale


def _source_error(base: S.Scene, cand: Candidate, basis: Basis) -> float:
    """RMS error (Pa) of the waves the source strips drive, by frequency.

    Each strip's edge signal ``s(t) = A sin(ω0 t)`` from t = 0 (its switch-on
    is the front's kink) is a Fourier series over a window longer than the run;
    in the theory the component ω travels as ``exp(i ω (t − d/c0))``; on the
    candidate's lattice it travels with the wavenumber ``k_num(ω)`` that solves
    the fully discrete dispersion relation ``ω_num(k) = ω`` (the step's
    phase ``arg G(θ)/Δt``, θ = c0 |k_e(k)| Δt), and components above the
    lattice's largest ``ω_num`` do not propagate at all.  The prediction is
    the RMS over the error region of the difference, the components above
    that largest frequency counted by their power alone (Parseval)."""
    T, c = base.end_time, base.c0
    kd = np.linspace(1e-6, np.pi, 2048)
    ke = _effective(base, cand, kd, np.eye(base.dim)[0])
    G, cdt = _step_phase(base, cand, ke)
    wdt = np.abs(np.angle(G))
    top = int(np.argmax(wdt))  # ω_num rises to its largest value, then folds back
    k_of, w_of = kd[: top + 1] / cand.dx, wdt[: top + 1] / (cdt * cand.dx / c)
    wmax = w_of[-1]
    L = float(np.ptp(basis.x[:, 0])) or 1.0
    err = np.zeros(len(basis.x))
    lost = 0.0
    for src, d in zip(base.sources, basis.distances):
        # the series' signal runs on past T to a zero of the sine, so that its end (at d < 0, inside the strip)
        # is a kink like the onset and not a jump; the period leaves the signal zero for every d in the region
        t_end = np.pi / src.omega * np.ceil((1.25 * T) * src.omega / np.pi)
        Tw = t_end + max(float(d.max()) / c - T, 0.0) + 0.5 * T
        m_num = int(np.floor(wmax * Tw / (2 * np.pi)))
        m_all = max(m_num, int(np.ceil(40 * np.pi * c / cand.dx * Tw / (2 * np.pi))))
        w = 2 * np.pi * np.arange(m_all + 1) / Tw
        coef = _sine_onset_coefficients(src.amplitude, src.omega, t_end, w, Tw)
        wl, cl = w[: m_num + 1], coef[: m_num + 1]
        ph_th = np.exp(1j * wl[None, :] * (T - d[:, None] / c))
        kn = np.interp(wl, w_of, k_of)
        ph_num = np.exp(1j * (wl[None, :] * T - kn[None, :] * d[:, None]))
        err += np.real((ph_num - ph_th) @ cl)
        # components the lattice cannot carry are missing: their energy, c0 Tw sum |c_m|^2 / 2 (Parseval), sits
        # at the two kinks (same slope jump), of which the onset lies in the region when the front does
        front_inside = float(d.min()) <= c * T <= float(d.max())
        lost += 0.5 * front_inside * float(np.sum(np.abs(coef[m_num + 1:]) ** 2) / 2) * c * Tw / L
    return float(np.sqrt(np.mean(err**2) + lost))


def _sine_onset_coefficients(A, w0, T, w, Tw):
    """Fourier-series coefficients (real series ``Re Σ c_m e^{i ω_m t}``) of
    ``A sin(ω0 t)`` on [0, T] (here T is where the signal ends), zero elsewhere in the period Tw."""
    def integral(a):  # ∫_0^T e^{i a t} dt
        small = np.abs(a) < 1e-12
        return np.where(small, T, (np.exp(1j * a * T) - 1) / (1j * np.where(small, 1.0, a)))

    s_hat = A / (2j) * (integral(w0 - w) - integral(-w0 - w)) / Tw
    return np.where(w == 0, 1.0, 2.0) * s_hat


def _initial_error(base: S.Scene, cand: Candidate, basis: Basis) -> float:
    """RMS error (Pa) of an initial field after T: each |k| of the theory's
    spectrum advanced by the candidate's step, ``H = G^n e^{−i c0 |k| T}``
    (n = T/Δt), ``|H − 1|²`` weighting its power; |k| Δx > π counts as lost.
    In 2D and 3D |k_e| is the mean of the axis and the diagonal directions."""
    kd = basis.k * cand.dx
    ok = (kd <= np.pi) & (kd > 0)
    kdc = np.clip(kd, 1e-9, np.pi)
    dirs = [np.eye(base.dim)[0]] + ([np.ones(base.dim) / np.sqrt(base.dim)] if base.dim > 1 else [])
    out = 0.0
    for direction in dirs:
        G, cdt = _step_phase(base, cand, _effective(base, cand, kdc, direction))
        n = base.end_time * base.c0 / (cdt * cand.dx)
        H = np.exp(n * np.log(G.astype(complex)) - 1j * basis.k * base.c0 * base.end_time)
        out = out + np.where(ok, np.minimum(np.abs(H - 1) ** 2, 4.0), np.where(kd > 0, 1.0, 0.0))
    return float(np.sqrt(np.sum(basis.power * out / len(dirs))))


def predicted_error(base: S.Scene, cand: Candidate, basis: Basis) -> float:
    """The RMS error (Pa) the dispersion analysis predicts for ``cand`` on
    ``base``, before calibration: the driven waves' (:func:`_source_error`)
    or the initial field's (:func:`_initial_error`).  Fixed-particle linear
    acoustics: motion and precision enter through the calibration."""
    return _source_error(base, cand, basis) if basis.kind == "sources" else _initial_error(base, cand, basis)


# ------------------------------------------------------------------ predicted cost
def _offsets(cand: Candidate, dim: int) -> int:
    """Pair offsets per particle on one side (the pair count is N times this)."""
    from .analysis import lattice_offsets

    return len(lattice_offsets(cand.kernel, cand.ratio, dim)) // 2


def _compile_and_time(scene, repeats: int):
    """(executable, params, result, median run s) of one scene, compile apart (:func:`~jaxsph.cost.time_compiled`)."""
    p = default_params(scene)
    _, t, exe, res = time_compiled(compiled(scene).fn, (p,), repeats)
    return exe, p, res, t


def _status(scene, res) -> str:
    """The run's status from its monitors, in numpy (no op-by-op compiles per shape)."""
    from .solver import status

    return status(scene, int(res.first_bad_step), float(res.max_displacement),
                  bool(np.isfinite(np.asarray(res.final.p)).all()))


def _errors(scene, res) -> dict:
    """ε_pre and RMS of a result against the theory, in one compiled program
    (evaluating op by op would compile every operation anew at each size)."""
    from .metrics import errors, scene_error_mask

    mask = scene_error_mask(scene)
    f = jax.jit(lambda p, x, t: errors(scene, p, x, t, mask))
    e = f(res.final.p, res.final.x, res.t)
    return {k: float(e[k]) for k in ("rms", "eps_pre")}


@dataclasses.dataclass(frozen=True)
class CostModel:
    """Run time of a candidate: ``t = c0 + steps N (a + b K f_kernel) f_integrator``
    per (moving, dtype), with N particles and K pair offsets per particle;
    ``coef[(moving, dtype)] = (c0, a, b)``; ``kernel_factor[kernel]`` (moving
    particles evaluate the kernel every step; fixed ones store the pair terms)
    and ``integrator_factor[integrator]`` relative to the cubic kernel and the
    symplectic scheme."""

    coef: dict
    kernel_factor: dict
    integrator_factor: dict

    def predict(self, base: S.Scene, cand: Candidate, n: int, steps: int) -> float:
        c0, a, b = self.coef[(cand.moving, cand.dtype)]
        kf = self.kernel_factor.get(cand.kernel, 1.0) if cand.moving else 1.0
        return c0 + steps * n * (a + b * _offsets(cand, base.dim) * kf) * self.integrator_factor.get(cand.integrator, 1.0)


def _size(base, cand):
    """(particles, steps) of a candidate's scene, without building its pairs."""
    sc = cand.scene(base)
    n = 1
    for (lo, hi), per in zip(sc.domain, sc.periodic_axes):
        n *= int(np.floor((hi - lo) / sc.dx + 1e-9)) + (0 if per else 1)
    return n, sc.n_steps


def fit_cost_model(base: S.Scene, space: Space, repeats: int = 3, progress=None) -> tuple[CostModel, list]:
    """Time a few short runs and fit :class:`CostModel` to them: per (moving,
    dtype) four programs (the smallest and a middle Δx at the least and the
    largest h/Δx, the largest Δx), cubic, symplectic at half its limit; then
    one quintic and one Gaussian run with moving particles and one liu run.
    Returns the model and the timed rows."""
    facs = sorted(space.dx_factors)
    ratios = sorted(_ratios(space, base.dim))
    picks = [(facs[0], ratios[0]), (facs[0], ratios[-1]), (facs[len(facs) // 2], ratios[0]), (facs[-1], ratios[0])]
    rows, coef = [], {}

    def timed(cand):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            sc = cand.scene(base).replace(snapshots=(), sensors=())
        n, steps = _size(base, cand)
        t = _compile_and_time(sc, repeats)[3]
        rows.append(dict(**cand.settings(), n_particles=n, n_steps=steps, offsets=_offsets(cand, base.dim), run_s=t))
        if progress:
            progress(f"cost model: {cand.label()} {t * 1e3:.2f} ms")
        return n, steps, t

    def cand_at(f, r, kernel="cubic", integ="symplectic", moving=False, dtype="float64"):
        lim = stability_limit(kernel, r, "symplectic", base.dt_scale, base.dim)["courant"]
        c = 0.5 * lim if integ == "symplectic" else min(0.04, _liu_limit(base, kernel, r, round(f * base.dx, 9)))
        return Candidate(round(f * base.dx, 9), r, kernel, integ, round(c, 6), moving, dtype)

    for mv, dt in itertools.product(space.motions, space.dtypes):
        X, y = [], []
        for f, r in picks:
            cand = cand_at(f, r, moving=mv, dtype=dt)
            try:
                n, steps, t = timed(cand)
            except ValueError:
                continue
            X.append([1.0, steps * n, steps * n * _offsets(cand, base.dim)])
            y.append(t)
        sol = _nonneg_lstsq(np.asarray(X), np.asarray(y))
        coef[(mv, dt)] = tuple(float(v) for v in sol)
    model = CostModel(coef, {"cubic": 1.0}, {"symplectic": 1.0})
    ref = (facs[len(facs) // 2], ratios[0])
    mv0, dt0 = space.motions[-1], space.dtypes[0]
    for kern in space.kernels:
        if kern != "cubic" and True in space.motions:
            cand = cand_at(*ref, kernel=kern, moving=True, dtype=dt0)
            try:
                n, steps, t = timed(cand)
            except ValueError:
                continue
            c0, a, b = coef[(True, dt0)]
            K = _offsets(cand, base.dim)
            model.kernel_factor[kern] = max(0.5, (t - c0 - steps * n * a) / max(steps * n * b * K, 1e-30))
    if "liu" in space.integrators:
        cand = cand_at(*ref, integ="liu", moving=mv0, dtype=dt0)
        try:
            n, steps, t = timed(cand)
        except ValueError:
            return model, rows
        sym = model.predict(base, dataclasses.replace(cand, integrator="symplectic"), n, steps)
        c0 = coef[(mv0, dt0)][0]
        model.integrator_factor["liu"] = max(0.5, (t - c0) / max(sym - c0, 1e-30))
    return model, rows


def _nonneg_lstsq(X, y):
    """Least squares with every coefficient >= 0 (a few active-set passes), in relative terms."""
    w = 1.0 / np.maximum(y, 1e-9)  # relative errors: small and large runs count alike
    A, b = X * w[:, None], y * w
    free = np.ones(X.shape[1], bool)
    for _ in range(X.shape[1]):
        sol = np.zeros(X.shape[1])
        sol[free] = np.linalg.lstsq(A[:, free], b, rcond=None)[0]
        if (sol >= 0).all():
            return sol
        free &= sol > 0
    return np.maximum(sol, 0)


# ------------------------------------------------------------------ calibration, verification, the search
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
    from .metrics import scene_error_mask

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
        cost_model=dict(coefficients={f"{'moving' if m else 'fixed'} {d}": v for (m, d), v in adv.cost_model.coef.items()},
                        kernel_factor=adv.cost_model.kernel_factor, integrator_factor=adv.cost_model.integrator_factor),
        searched=adv.searched, predicted=adv.predicted, seconds=adv.seconds,
    )


def plot_advice(adv: Advice, path) -> None:
    """Predicted error against predicted run time of every predicted candidate,
    the real runs at their measured values, the target and the winner."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .io import atomic_savefig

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
