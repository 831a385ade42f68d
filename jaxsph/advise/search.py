"""The search space of :func:`~jaxsph.advise.advise`: a :class:`Candidate`
(Δx, h/Δx, kernel, integrator, Courant number, motion, precision), the
:class:`Space` a user narrows, and every candidate of it on a scene."""
from __future__ import annotations

import dataclasses
import itertools
import math
import warnings


from .. import scene as S
from ..analysis import liu_practical_limit, stability_limit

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
