"""Source strips driven inside the time loop (docs/physics.md §4), an effect.

After every update the particles of a strip are set to the travelling plane
wave at the time the quantity lives at: ``delta_rho = p / c0^2`` and (with
``source_drive = "pu"``) ``u_x = direction * p / (rho0 c0)``.  ``s`` is taken
from the particles' lattice sites (their Lagrangian labels), so a moving source
particle keeps its phase.
"""
from __future__ import annotations

from dataclasses import dataclass

import jax.numpy as jnp
import numpy as np

from .analytic import source_distance
from .effects import Effect
from .scene import Scene

__all__ = ["SourceDrive", "SourceStrips", "make_sources"]


@dataclass(frozen=True, eq=False)
class _Strip:
    src: object
    sel: object  # slice (contiguous) or int array
    s: np.ndarray  # (n_strip,) distance from the inner edge (m)
    cos_ks: np.ndarray  # (n_strip,) P_A cos(k s)
    sin_ks: np.ndarray  # (n_strip,) P_A sin(k s)
    ks: np.ndarray  # (n_strip,) k s (rad), for a traced frequency


@dataclass(frozen=True, eq=False)
class SourceDrive:
    """The strips of a scene; ``is_source`` is the (N,) mask of driven particles."""

    strips: tuple
    is_source: np.ndarray
    c0: float
    rho0: float
    drive_u: bool

    @staticmethod
    def _wave(omega, t, cos_ks, sin_ks):
        """``p = P_A sin(omega t - k s)`` (Pa) at time ``t`` (s), as
        ``P_A (sin(omega t) cos(k s) - cos(omega t) sin(k s))`` from the
        per-particle factors tabulated once in float64: two sines per step and
        strip instead of one per particle (XLA:CPU calls a scalar sin)."""
        dtype = jnp.result_type(t)
        wt = omega * t
        return jnp.sin(wt) * jnp.asarray(cos_ks, dtype) - jnp.cos(wt) * jnp.asarray(sin_ks, dtype)

    @staticmethod
    def _scaled(scale, omega, t, amplitude, ks):
        """The same wave at the traced frequency ``scale * omega`` (``k`` scaled
        with it), ``P_A sin(scale (omega t - k s))``, in the same split form
        from the tabulated ``k s`` (rad): the factors ``P_A cos(scale k s)``,
        ``P_A sin(scale k s)`` do not change from step to step, and XLA hoists
        them out of the time loop (a band's lane costs 0.98-1.07x a single
        frequency's run: ``python scripts/band_cost.py``)."""
        dtype = jnp.result_type(t)
        f = scale.astype(dtype)
        a, ks = jnp.asarray(amplitude, dtype), f * jnp.asarray(ks, dtype)
        wt = f * omega * t
        return jnp.sin(wt) * (a * jnp.cos(ks)) - jnp.cos(wt) * (a * jnp.sin(ks))

    def pressure(self, strip: _Strip, t, scale=None):
        """The strip's wave (n_strip,) at time ``t``; ``scale``: the traced
        frequency factor (``Params.omega_scale``) or None."""
        if scale is None:
            return self._wave(strip.src.omega, t, strip.cos_ks, strip.sin_ks)
        return self._scaled(scale, strip.src.omega, t, strip.src.amplitude, strip.ks)

    def _put_all(self, f, vals):
        """Splice each strip's values into ``f``.  Contiguous strips go in with
        one concatenate for all of them, which fuses into the loop that
        produces ``f``; an in-place update-slice there would force a copy of
        the whole field per strip and step."""
        pieces, cur, rest = [], 0, []
        order = sorted(range(len(self.strips)), key=lambda q: self.strips[q].sel.start
                       if isinstance(self.strips[q].sel, slice) else -1)
        for q in order:
            st = self.strips[q]
            if not isinstance(st.sel, slice) or st.sel.start < cur:
                rest.append(q)
                continue
            pieces += [f[cur : st.sel.start], vals[q].astype(f.dtype)]
            cur = st.sel.stop
        if pieces:
            f = jnp.concatenate(pieces + [f[cur:]], axis=0)
        for q in rest:
            f = f.at[self.strips[q].sel].set(vals[q].astype(f.dtype))
        return f

    def dense(self, n: int):
        """(mask, [(strip, C, S, K, A)]) over ``n`` stored entries (numpy): the
        strips' tabulated factors, ``k s`` and amplitude spread over the whole
        field, 0 elsewhere."""
        mask = np.zeros(n, bool)
        mask[: len(self.is_source)] = self.is_source
        tabs = []
        for st in self.strips:
            C, S, K, A = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)
            C[st.sel], S[st.sel], K[st.sel], A[st.sel] = st.cos_ks, st.sin_ks, st.ks, st.src.amplitude
            tabs.append((st, C, S, K, A))
        return mask, tabs

    def drive(self, dense_max: int = 0):
        """``f(drho, u, t, params)``: set ``delta_rho`` (n,) and, with ``"pu"``
        driving, ``u`` (n, d) of every strip to the wave at time ``t`` (at the
        frequencies ``params.omega_scale`` scales, where it is not None);
        either field may be None to leave it out.  Fields may carry spare entries past the N
        particles (``n >= N``).  Up to ``dense_max`` particles the waves are
        evaluated over the whole field from tabulated factors and selected
        onto the strips (one elementwise loop that fuses into the update
        producing the field); above it each strip is spliced in."""
        if len(self.is_source) <= dense_max:
            tables = {}

            def dense_drive(drho, u, t, params=None):
                n = (drho if drho is not None else u).shape[0]
                if n not in tables:
                    tables[n] = self.dense(n)
                mask, tabs = tables[n]
                scale = None if params is None else params.omega_scale
                p = ux = 0.0
                for st, C, S, K, A in tabs:
                    pq = self._wave(st.src.omega, t, C, S) if scale is None else self._scaled(scale, st.src.omega, t, A, K)
                    p, ux = p + pq, ux + st.src.direction * pq
                if drho is not None:
                    drho = jnp.where(mask, p / self.c0**2, drho)
                if u is not None and self.drive_u:
                    val = jnp.pad((ux / (self.rho0 * self.c0))[:, None], ((0, 0), (0, u.shape[1] - 1)))
                    u = jnp.where(mask[:, None], val.astype(u.dtype), u)
                return drho, u

            return dense_drive

        def splice_drive(drho, u, t, params=None):
            scale = None if params is None else params.omega_scale
            ps = [self.pressure(st, t, scale) for st in self.strips]
            if drho is not None:
                drho = self._put_all(drho, [p / self.c0**2 for p in ps])
            if u is not None and self.drive_u:
                vals = []
                for st, p in zip(self.strips, ps):
                    ux = st.src.direction * p / (self.rho0 * self.c0)
                    vals.append(jnp.zeros((len(st.s), u.shape[1]), ux.dtype).at[:, 0].set(ux))
                u = self._put_all(u, vals)
            return drho, u

        return splice_drive


def make_sources(scene: Scene, x0: np.ndarray) -> SourceDrive:
    """Find each strip's particles (sites inside it or on its edge) in ``x0`` (N, d)."""
    x = x0[:, 0]
    eps = 1e-9 * max(1.0, float(np.max(np.abs(x))))
    is_source = np.zeros(len(x), bool)
    strips = []
    for src in scene.sources:
        idx = np.nonzero((x >= src.lo - eps) & (x <= src.hi + eps))[0]
        is_source[idx] = True
        if len(idx) and np.all(np.diff(idx) == 1) and scene.dim == 1:
            sel = slice(int(idx[0]), int(idx[-1]) + 1)
        else:
            sel = idx
        s = np.asarray(source_distance(src, x[idx]), np.float64)
        ks = (src.omega / scene.c0) * s
        strips.append(_Strip(src, sel, s, src.amplitude * np.cos(ks), src.amplitude * np.sin(ks), ks))
    return SourceDrive(tuple(strips), is_source, scene.c0, scene.rho0, scene.source_drive == "pu")


@dataclass(frozen=True)
class SourceStrips(Effect):
    """The effect that drives the scene's source strips after every update."""

    name = "sources"

    def drive(self, scene, lattice, tuning):
        return make_sources(scene, lattice.x0).drive(tuning.dense_drive_max)
