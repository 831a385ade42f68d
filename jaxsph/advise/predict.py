"""Prediction without running: a candidate's error from the fully discrete
dispersion relation (:func:`predicted_error`) and its run time from a cost
model fitted to a few timed short runs (:class:`CostModel`)."""
from __future__ import annotations

import dataclasses
import itertools
import warnings
from typing import NamedTuple

import jax
import numpy as np

from .. import scene as S
from ..analysis import amplification, effective_wavenumber, effective_wavevector, stability_limit
from ..analytic import source_distance, theory_at
from ..cost import time_compiled
from ..scene.fields import offsets_as_loop
from ..solver import compiled, default_params
from .search import Candidate, Space, _liu_limit, _ratios
from ..solver.tuning import jit as _jit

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
        ms = float(np.mean(theory_at(base, x_nd, T) ** 2))
        return Basis("sources", x_nd, tuple(np.asarray(source_distance(s, x)) for s in base.sources), None, None, ms)
    dxs = resolution or base.dx / 4
    axes = [np.arange(lo, hi, dxs) + 0.5 * dxs for lo, hi in base.domain]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
    p = theory_at(base, grid.reshape(-1, base.dim), T).reshape(grid.shape[:-1])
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
    from ..analysis import lattice_offsets

    return len(lattice_offsets(cand.kernel, cand.ratio, dim)) // 2


def _looped(cand: Candidate, dim: int) -> bool:
    """Whether the candidate's program sums its offsets as the loop (2D past
    48 offsets, 3D always: :func:`~jaxsph.scene.fields.offsets_as_loop`; in
    blocks with fixed 3D particles, :func:`~jaxsph.solver.tuning.default_tuning`)
    rather than unrolled: a pair costs differently on the two paths."""
    return offsets_as_loop(dim, _offsets(cand, dim))


def _compile_and_time(scene, repeats: int):
    """(executable, params, result, median run s) of one scene, compile apart (:func:`~jaxsph.cost.time_compiled`)."""
    p = default_params(scene)
    _, t, exe, res = time_compiled(compiled(scene).fn, (p,), repeats)
    return exe, p, res, t


def _status(scene, res) -> str:
    """The run's status from its monitors, in numpy (no op-by-op compiles per shape)."""
    from ..solver import status

    return status(scene, int(res.first_bad_step), float(res.max_displacement),
                  bool(np.isfinite(np.asarray(res.final.p)).all()))


def _errors(scene, res) -> dict:
    """ε_pre and RMS of a result against the theory, in one compiled program
    (evaluating op by op would compile every operation anew at each size)."""
    from ..metrics import errors, scene_error_mask

    mask = scene_error_mask(scene)
    f = _jit(lambda p, x, t: errors(scene, p, x, t, mask))
    e = f(res.final.p, res.final.x, res.t)
    return {k: float(e[k]) for k in ("rms", "eps_pre")}


@dataclasses.dataclass(frozen=True)
class CostModel:
    """Run time of a candidate: ``t = c0 + steps N (a + b K f_kernel) f_integrator``
    per (moving, dtype), with N particles and K pair offsets per particle, and
    ``b`` the cost of a pair on the path the candidate's program takes (its
    offsets unrolled, or the loop: :func:`_looped`), each measured;
    ``coef[(moving, dtype)] = (c0, a, b_unrolled, b_loop)``;
    ``kernel_factor[kernel]`` (moving particles evaluate the kernel every
    step; fixed ones store the pair terms) and
    ``integrator_factor[integrator]`` relative to the cubic kernel and the
    symplectic scheme."""

    coef: dict
    kernel_factor: dict
    integrator_factor: dict

    def predict(self, base: S.Scene, cand: Candidate, n: int, steps: int) -> float:
        c0, a, b_unrolled, b_loop = self.coef[(cand.moving, cand.dtype)]
        b = b_loop if _looped(cand, base.dim) else b_unrolled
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
    A pair's cost is fitted per path (unrolled offsets, the loop) from the
    runs on it (where the largest h/Δx takes the loop, a fifth run at the
    largest h/Δx still unrolled); a path none of the runs takes gets the
    other's.  Returns the model and the timed rows."""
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

    unrolled = [r for r in ratios if not _looped(cand_at(facs[0], r), base.dim)]
    if _looped(cand_at(facs[0], ratios[-1]), base.dim) and len(unrolled) > 1:
        picks.append((facs[0], unrolled[-1]))  # two reaches unrolled: a particle's cost apart from a pair's
    for mv, dt in itertools.product(space.motions, space.dtypes):
        X, y = [], []
        for f, r in picks:
            cand = cand_at(f, r, moving=mv, dtype=dt)
            try:
                n, steps, t = timed(cand)
            except ValueError:
                continue
            pairs = steps * n * _offsets(cand, base.dim)
            X.append([1.0, steps * n] + ([0.0, pairs] if _looped(cand, base.dim) else [pairs, 0.0]))
            y.append(t)
        X = np.asarray(X)
        taken = X[:, 2:].any(axis=0)  # the paths some run took
        sol = np.zeros(4)
        sol[np.r_[True, True, taken]] = _nonneg_lstsq(X[:, np.r_[True, True, taken]], np.asarray(y))
        sol[2:][~taken] = sol[2:][taken][0]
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
            c0, a, b_unrolled, b_loop = coef[(True, dt0)]
            b = b_loop if _looped(cand, base.dim) else b_unrolled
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
