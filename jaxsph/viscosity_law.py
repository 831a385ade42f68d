"""The law of the viscosity map: α_Π and its expected gain from a scene's settings.

:class:`Law` is a least-squares fit of a map's calibrated α* and of its gain
(:mod:`jaxsph.viscosity_map`), per kind of scene (``driven``: sources feed the
wave through a kink at the strip's edge; ``smooth``: an initial pulse or
mode), in log10(particles per wavelength), h/Δx and log10(C) and the
categorical settings the map varied, with the predicted α clipped at 0: the
clipped form is what is fitted (a calibrated α* = 0 sits on the bound, so the
law need only reach 0 there), and the gain is fitted where the law's α > 0.
Where a kind's map has the points for them (:func:`_terms`), the law also has
the squares of log10 ppw and h/Δx and the nearness of the step to the
symplectic stability limit, ``ν = (C / C_lim)^4`` (with ``ν log10 ppw``): the
map's α* falls from 0.05 to 0.02 as C nears 1.9, where liu's C <= 0.1 keeps
ν under 1e-5.  Each point is weighted by ``1/u``, u its α*'s uncertainty
(where ε_pre rises by 0.1%), so that the fit minimises the ε_pre excess the
law predicts over the map (quadratic about each α*), not the α residual.
A kind whose calibrated α* are all 0 gets the law α = 0.  The package ships
the law fitted on the full map (``scripts/viscosity_map.py``).
"""
from __future__ import annotations

import dataclasses
import functools
import json
import math
from importlib import resources

import numpy as np

from .scene import Scene
from .viscosity_map import AXES, particles_per_wavelength, point_scene, scene_kind

__all__ = ["Law", "fit_law", "clipped_fit_condition", "identified", "shipped_law", "law_alpha", "settings_row",
           "check_law_at", "dimension_factor", "nearness"]

_LOG_FEATURES = ("ppw", "courant")
_CATEGORICAL = ("kernel", "integrator", "moving", "dim")
#: the law's terms beyond its linear ones, in the order they are kept (_terms)
_TERMS = ("ppw^2", "h_ratio^2", "nearness", "nearness*ppw")
#: points per coefficient a kind needs for its extra terms
_POINTS_PER_COEF = 5


@functools.lru_cache(maxsize=256)
def _symplectic_limit(kernel: str, h_ratio: float, dim: int) -> float:
    from .analysis import stability_limit

    return float(stability_limit(kernel, h_ratio, "symplectic", dim=dim)["courant"])


def nearness(row: dict) -> float:
    """``ν = (C / C_lim)^4``: how near a row's Courant number is to the symplectic
    scheme's stability limit at its kernel, h/Δx and dimension
    (:func:`jaxsph.analysis.stability_limit`); dimensionless, 0 at C = 0, 1 at
    the limit."""
    lim = _symplectic_limit(row["kernel"], round(float(row["h_ratio"]), 9), int(row.get("dim", 1)))
    return (float(row["courant"]) / lim) ** 4


def _features(row: dict, spec: dict) -> list[float]:
    """The law's regressors of one row: 1, log10 ppw, h/Δx, log10 C (those the
    fit varied), its extra terms (``spec["terms"]``: (log10 ppw)², (h/Δx)², ν,
    ν log10 ppw), and a 0/1 column per non-reference level of each categorical
    setting the fit varied."""
    out = [1.0]
    for f in spec["numeric"]:
        v = float(row[f])
        out.append(math.log10(v) if f in _LOG_FEATURES else v)
    terms = spec.get("terms", ())
    if terms:
        lp = math.log10(float(row["ppw"]))
        nu = nearness(row) if any(t.startswith("nearness") for t in terms) else 0.0
        values = {"ppw^2": lp * lp, "h_ratio^2": float(row["h_ratio"]) ** 2, "nearness": nu, "nearness*ppw": nu * lp}
        out.extend(values[t] for t in terms)
    for f, levels in spec["categorical"].items():
        out.extend(1.0 if row[f] == lev else 0.0 for lev in levels[1:])
    return out


def _terms(rs: list[dict], numeric: list, n_linear: int) -> list[str]:
    """The extra terms a kind's points support: a square where its setting
    takes at least three values, ν where C does and comes within 0.8 of the
    symplectic limit; kept in :data:`_TERMS`' order while the points number at
    least :data:`_POINTS_PER_COEF` per coefficient."""
    want = []
    for t, f in (("ppw^2", "ppw"), ("h_ratio^2", "h_ratio")):
        if f in numeric and len({round(r[f], 9) for r in rs}) >= 3:
            want.append(t)
    if "courant" in numeric and len({round(r["courant"], 9) for r in rs}) >= 3 \
            and max(nearness(r) for r in rs) >= 0.8 ** 4:
        want += ["nearness", "nearness*ppw"]
    keep = []
    for t in want:
        if len(rs) >= _POINTS_PER_COEF * (n_linear + len(keep) + 1):
            keep.append(t)
    return keep


def _weights(rs: list[dict]) -> np.ndarray:
    """1/u per point, u its α*'s uncertainty (the median where a point has none)."""
    u = np.array([r.get("alpha_uncertainty") or np.nan for r in rs], float)
    med = np.nanmedian(u) if np.isfinite(u).any() else 1.0
    return 1.0 / np.where(np.isfinite(u) & (u > 0), u, med)


@dataclasses.dataclass(frozen=True)
class Law:
    """α*(settings) and the expected gain, per scene kind (module docstring).
    ``fits[kind] = dict(spec, alpha_coef, gain_coef, alpha_rms, gain_rms, n)``."""

    fits: dict
    unfitted: dict = dataclasses.field(default_factory=dict)  # kind -> why the map gave it no law

    def _fit(self, kind: str) -> dict:
        if kind not in self.fits:
            why = f" ({self.unfitted[kind]})" if kind in self.unfitted else ""
            raise ValueError(f"law: it was fitted on {sorted(self.fits)} scenes, not on {kind!r} ones{why}")
        return self.fits[kind]

    def beta(self, kind: str) -> float:
        """The β_Π the law's map held for ``kind`` (the law's α goes with it)."""
        return float(self._fit(kind).get("beta", 0.5))

    def _outside(self, row: dict):
        """Where ``row`` lies outside the fit: ``(spec, moved, held, unseen)``,
        ``moved`` the numeric settings beyond their fitted range ``(f, lo, hi)``,
        ``held`` the settings the fit held at another value ``(f, value)``,
        ``unseen`` the categorical ones at a level it never saw ``(f, levels)``."""
        fit = self._fit(row["kind"])
        spec = fit.get("spec") or fit.get("domain") or {}
        moved = [(f, lo, hi) for f, (lo, hi) in spec.get("ranges", {}).items()
                 if not lo * (1 - 1e-9) <= row[f] <= hi * (1 + 1e-9)]
        held = [(f, v) for f, v in spec.get("held", {}).items() if row[f] != v]
        unseen = [(f, levels) for f, levels in spec.get("categorical", {}).items() if row[f] not in levels]
        return spec, moved, held, unseen

    @staticmethod
    def _scaled(f, row, spec) -> str:
        return f"; alpha scaled by the damping ratio {dimension_factor(row, spec):.3g}" if f == "dim" else ""

    def clipped(self, row: dict) -> tuple[dict, list[str]]:
        """``row`` with each numeric setting outside the fitted range moved to
        the nearest fitted value (the law is a fit, not a trend to follow past
        its points), and notes on what was moved (and on a dimension the fit
        held, whose α is scaled instead: :func:`dimension_factor`);
        ``ValueError`` for any other setting at a level the map never ran."""
        spec, moved, held, unseen = self._outside(row)
        refused = [f"{f} = {row[f]} (the map ran {', '.join(map(str, levels))})" for f, levels in unseen]
        refused += [f"{f} = {row[f]} (the map ran {v} only)" for f, v in held if f != "dim"]
        if refused:
            raise ValueError(f"law: {'; '.join(refused)}: the map has no point at this setting, and the law would "
                             "extrapolate; --extrapolate (extrapolate=True) to use it anyway, or map the setting")
        out = dict(row)
        notes = []
        for f, lo, hi in moved:
            out[f] = min(max(float(row[f]), lo), hi)
            notes.append(f"{f} = {row[f]:.4g} outside the fitted {lo:.4g}-{hi:.4g}: the law is read at {out[f]:.4g}")
        notes += [f"{f} = {row[f]} (fitted at {v} only){self._scaled(f, row, spec)}" for f, v in held]
        return out, notes

    def predict(self, row: dict, extrapolate: bool = True) -> tuple[float, float]:
        """``(α, expected gain)`` at a row's settings (``kind``, ``ppw``, ``h_ratio``, ``courant``, ...);
        without ``extrapolate``, read at the nearest fitted setting (:meth:`clipped`)."""
        fit = self._fit(row["kind"])
        if fit["alpha_coef"] is None:
            return 0.0, 0.0
        if not extrapolate:
            row = self.clipped(row)[0]
        x = np.asarray(_features(row, fit["spec"]))
        a = max(0.0, float(x @ np.asarray(fit["alpha_coef"])))
        g = float(x @ np.asarray(fit["gain_coef"])) if a > 0 else 0.0
        return a * dimension_factor(row, fit["spec"]), g

    def extrapolation(self, row: dict) -> list[str]:
        """Where ``row`` lies outside what the law was fitted on: a numeric
        setting beyond its range, a categorical one at a level the fit never
        saw (a dimension the fit held: with the factor its α was scaled by)."""
        spec, moved, held, unseen = self._outside(row)
        return ([f"{f} = {row[f]:.4g} outside the fitted {lo:.4g}-{hi:.4g}" for f, lo, hi in moved]
                + [f"{f} = {row[f]} (fitted at {v} only){self._scaled(f, row, spec)}" for f, v in held]
                + [f"{f} = {row[f]} (fitted on {', '.join(map(str, levels))})" for f, levels in unseen])

    def to_dict(self) -> dict:
        return {"fits": self.fits, **({"unfitted": self.unfitted} if self.unfitted else {})}

    @classmethod
    def from_dict(cls, d: dict) -> "Law":
        return cls(dict(d["fits"]), dict(d.get("unfitted", {})))


def dimension_factor(row: dict, spec: dict) -> float:
    """The factor a law fitted at one dimension (``spec["held"]["dim"]``)
    scales its α by at the row's dimension: the ratio of the viscous damping
    rates of a plane wave at the row's kΔx = 2π/ppw on the two lattices
    (:func:`jaxsph.analysis.viscous_damping_rate`, which is independent of h
    at a given h/Δx), so that the α delivers the damping the fit found best.
    1 where the fit varied the dimension or the row's is the fit's."""
    held = spec.get("held", {}) if spec else {}
    if "dim" not in held or row.get("dim", held["dim"]) == held["dim"]:
        return 1.0
    from .analysis import viscous_damping_rate

    k_dx = 2 * math.pi / float(row["ppw"])
    rate = [float(viscous_damping_rate(row["kernel"], row["h_ratio"], k_dx, alpha=1.0, c0=1.0, h=1.0, dim=d)[0])
            for d in (held["dim"], row["dim"])]
    return rate[0] / rate[1]


def settings_row(scene: Scene) -> dict:
    """A scene's settings as the law reads them."""
    return dict(kind=scene_kind(scene), ppw=particles_per_wavelength(scene), h_ratio=scene.h / scene.dx,
                courant=scene.courant, kernel=scene.kernel, integrator=scene.integrator, moving=scene.moving,
                dim=scene.dim)


def _held_beta(rows) -> float:
    """The β_Π the map held (a row whose β was calibrated carries its β* instead)."""
    return next((r["beta"] for r in rows if not r.get("beta_free")), rows[0]["beta"])


_RCOND = 1e-10  # singular values below this fraction of the largest: a direction the active rows leave free


def identified(rows: list[dict], law: "Law", kind: str) -> bool:
    """Whether the active rows of a kind's α fit determine every coefficient."""
    Xw, on = _active(rows, law, kind)
    return bool(np.linalg.matrix_rank(Xw[on]) == Xw.shape[1])


def _clipped_fit(X, y, w=None):
    """The coefficients ``c`` that minimise ``sum(w^2 (max(0, X c) - y)^2)``: the
    law's own clipped form fitted, not the line.  A calibrated α* of 0 is an
    optimum on the bound α >= 0 (the unconstrained one lies at or below it),
    so it asks the law for ``X c <= 0`` there, not for ``X c = 0``; a plain
    line through such points bends away from the ones where α* > 0.

    The objective is piecewise quadratic: on the rows where ``X c > 0`` (the
    active set A) it is the weighted linear least squares of ``X_A c = y_A``,
    elsewhere a constant.  Scipy's trust-region least squares, from the
    line's fit, finds the active set; the coefficients are then the exact
    least squares on it (SVD), re-solved until the set is self-consistent
    (``X c > 0`` on A, ``<= 0`` off it).  So the result is exact to round-off
    (``cond(X_A)`` times the machine epsilon), not to an iteration's
    tolerance, and a refit on another machine agrees to that.  Where the
    active rows do not determine every coefficient (a setting constant on
    them), the law's values on them are still exact; its component along
    the direction they leave free is the iterate's and is not identified."""
    from scipy.optimize import least_squares

    w = np.ones(len(y)) if w is None else np.asarray(w, float)
    Xw, yw = X * w[:, None], y * w
    c0 = np.linalg.lstsq(Xw, yw, rcond=None)[0]
    if np.all(y > 0):
        return c0
    res = least_squares(lambda c: (np.maximum(0.0, X @ c) - y) * w, c0, method="trf", xtol=1e-15, ftol=1e-15,
                        gtol=1e-15)
    c = res.x
    for _ in range(len(y)):
        on = X @ c > 0
        if not on.any():
            break
        # the exact least squares on the active rows, reached from the iterate: where the rows leave a direction
        # free, the iterate's component along it is kept (the minimum-norm correction adds none)
        c_new = c + np.linalg.lstsq(Xw[on], yw[on] - Xw[on] @ c, rcond=_RCOND)[0]
        if np.array_equal(X @ c_new > 0, on):
            c = c_new
            break
        c = c_new
    lin, clip = (np.maximum(0.0, X @ c0) - y) * w, (np.maximum(0.0, X @ c) - y) * w
    return c if clip @ clip <= lin @ lin else c0


def clipped_fit_condition(rows: list[dict], law: "Law", kind: str) -> float:
    """The condition number of the (weighted) rows a kind's clipped α fit
    solved exactly (those where the law's α > 0): the refit's round-off is
    this times the machine epsilon, relative to the coefficients
    (:func:`_clipped_fit`), over the directions they determine."""
    Xw, on = _active(rows, law, kind)
    sv = np.linalg.svd(Xw[on], compute_uv=False)
    kept = sv[sv > _RCOND * sv[0]]
    return float(kept[0] / kept[-1])


def _active(rows, law, kind):
    fit = law.fits[kind]
    rs = [r for r in rows if r["status"] == "ok" and r["kind"] == kind]
    X = np.array([_features(r, fit["spec"]) for r in rs])
    w = _weights(rs) if fit["spec"].get("weighted") else np.ones(len(rs))
    return X * w[:, None], X @ np.asarray(fit["alpha_coef"]) > 0


def fit_law(rows: list[dict]) -> Law:
    """The least-squares law of the ``ok`` rows, per kind (module docstring;
    α by :func:`_clipped_fit`):
    a numeric setting enters where the rows take more than one value of it,
    a categorical one (kernel, integrator, moving) where they take more than
    one level.  ``alpha_rms``/``gain_rms``: the fit's residuals.

    A kind gets a law only where its points over-determine it: more points
    than coefficients (so that the residual measures something), and at
    least two where every α* is 0; otherwise it is listed in
    ``Law.unfitted`` with the reason, and :class:`ValueError` if no kind has
    a law."""
    fits, unfitted = {}, {}
    ok = [r for r in rows if r["status"] == "ok"]
    for kind in sorted({r["kind"] for r in ok}):
        rs = [r for r in ok if r["kind"] == kind]
        ys = np.array([r["alpha_star"] for r in rs])
        if len(rs) < 2:
            unfitted[kind] = f"{len(rs)} point: a law needs at least two, more than its coefficients"
            continue
        if np.all(ys == 0):
            fits[kind] = dict(spec=None, alpha_coef=None, gain_coef=None, alpha_rms=0.0, gain_rms=0.0, n=len(rs),
                              note="every calibrated alpha is 0: viscosity only adds error", beta=_held_beta(rs),
                              domain=dict(ranges={f: [min(r[f] for r in rs), max(r[f] for r in rs)]
                                                  for f in ("ppw", "h_ratio", "courant")}))
            continue
        numeric = [f for f in ("ppw", "h_ratio", "courant") if len({round(r[f], 9) for r in rs}) > 1]
        categorical = {f: sorted({r[f] for r in rs}, key=str) for f in _CATEGORICAL
                       if len({r[f] for r in rs}) > 1}
        held = {f: rs[0][f] for f in _CATEGORICAL if f not in categorical}
        ranges = {f: [min(r[f] for r in rs), max(r[f] for r in rs)] for f in ("ppw", "h_ratio", "courant")}
        spec = dict(numeric=numeric, categorical=categorical, held=held, ranges=ranges, weighted=True)
        X = np.array([_features(r, spec) for r in rs])
        if X.shape[1] >= len(rs):
            unfitted[kind] = (f"{len(rs)} points for {X.shape[1]} coefficients (settings varied: "
                              f"{', '.join(numeric + list(categorical)) or 'none'}): map more settings")
            continue
        spec["terms"] = _terms(rs, numeric, X.shape[1])
        X = np.array([_features(r, spec) for r in rs])
        w = _weights(rs)
        ca = _clipped_fit(X, ys, w)
        on = X @ ca > 0  # where the law's alpha is 0, so is its gain
        gs = np.array([r["gain"] for r in rs])
        sel = on if on.sum() >= X.shape[1] else np.ones_like(on)  # too few such points: fit the gain on all
        cg = np.linalg.lstsq(X[sel], gs[sel], rcond=None)[0]
        ra = np.maximum(0.0, X @ ca) - ys
        rg = np.where(on, X @ cg, 0.0) - gs
        excess = 1e-3 * (ra * w) ** 2  # the eps_pre excess the quadratic about each alpha* predicts
        fits[kind] = dict(spec=spec, beta=_held_beta(rs), alpha_coef=ca.tolist(), gain_coef=cg.tolist(),
                          alpha_rms=float(np.sqrt(np.mean(ra**2))), gain_rms=float(np.sqrt(np.mean(rg**2))),
                          excess_median=float(np.median(excess)), excess_max=float(np.max(excess)), n=len(rs))
    if not fits:
        raise ValueError("law: no kind of scene has the points for one: " +
                         "; ".join(f"{k}: {v}" for k, v in unfitted.items()))
    return Law(fits, unfitted)


def shipped_law() -> Law:
    """The law the package ships (fitted on the full map by ``scripts/viscosity_map.py``)."""
    text = resources.files("jaxsph").joinpath("data/law.json").read_text()
    return Law.from_dict(json.loads(text))


def law_alpha(scene: Scene, law: Law | None = None, extrapolate: bool = False) -> tuple[float, float, list[str]]:
    """``(α_Π, expected gain, notes)`` the law gives for ``scene``'s settings.
    Outside the fit the law is read at the nearest fitted setting (a numeric
    setting clipped to its fitted range; ``notes`` says which), and a
    setting at a level the map never ran is refused (``ValueError``); with
    ``extrapolate`` the fitted form is evaluated where it stands and
    ``notes`` lists where that lies outside the fit."""
    law = shipped_law() if law is None else law
    row = settings_row(scene)
    if extrapolate:
        return (*law.predict(row), law.extrapolation(row))
    clipped, notes = law.clipped(row)
    return (*law.predict(clipped), notes)


def check_law_at(base, row: dict, law: Law, strategy: str = "auto") -> dict:
    """A held-out test of ``law`` at a map row (one the law was not fitted
    on): ε_pre at the law's α against ε_pre at the calibrated α*.  Returns
    ``dict(alpha_law, eps_law, excess)``, ``excess = ε(α_law)/ε(α*) - 1``."""
    from .gradients import loss_lanes

    setting = {k: row[k] for k in AXES if row.get(k) is not None}
    b = law.beta(row["kind"])  # the law's alpha goes with the beta its map held
    sc = point_scene(base, setting, b)
    a, _ = law.predict(row, extrapolate=False)  # what --alpha law gives: read at the nearest fitted setting
    e = loss_lanes(sc, [(a, b)], strategy="sequential")[0]
    return dict(alpha_law=a, eps_law=e, excess=e / row["eps_star"] - 1.0)
