"""The SPH rates of linearised acoustics (docs/physics.md §1), written once
for both pair backends.

With ``m = ρ0 Δx^d``, ``r_ij = x_i − x_j``, ``u_ij = u_i − u_j``, ``g_ij = ∇_i W_ij``
and the acoustic pressure ``p = c0² δρ``:

    continuity   dδρ_i/dt = Σ_j m u_ij · g_ij
    momentum     du_i/dt  = −Σ_j m (p_i/ρ_i² + p_j/ρ_j² + Π_ij) g_ij,   ρ = ρ0 + δρ

``Π_ij`` is the sum of the pair terms of the effects passed in (Monaghan's
artificial viscosity is one; none: standard SPH); effects with local rates
(an absorbing layer's damping) add theirs to both sums.  Each unordered pair is
visited once: ``g_ji = −g_ij`` and ``u_ji = −u_ij``, so its continuity term goes
to both particles with the same sign and its momentum term with opposite signs.
"""
from __future__ import annotations

from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from ..pairs import Pairs, jitter_displacement
from ..scene import Scene
from .backends import Grid, Stencil, make_backend
from .tuning import Tuning, store
from .types import dtype_of

__all__ = ["Rates", "make_rates"]


class Rates(NamedTuple):
    """The traced pair sums of a scene (see :func:`make_rates`).

    geometry(xi) -> per pair group (r_ij, g_ij, w_ij): separations (m), kernel
      gradients (1/m^(d+1)) and the pair weight (1 for a pair, 0 for a frame
      entry that is not one; None where the gradient is already masked); for
      fixed particles r and g are computed once, constants.
    continuity(geom, u, drho=None, params=None) -> dδρ/dt, (n,) (kg/m³/s)
      (``drho`` and ``params`` feed the effects' local rates, if any).
    acceleration(geom, drho, u, params, keep=None) -> du/dt, (n, d) (m/s²).
    rates(geom, drho, u, params, keep=None) -> both.
    n: entries per stored field (N and spares that stay 0).
    ``keep``: the always-true traced predicate of the storing conditional, or
    None (:mod:`jaxsph.solver.tuning`).
    """

    geometry: Callable
    continuity: Callable
    acceleration: Callable
    rates: Callable
    n: int


def make_rates(scene: Scene, pairs: Pairs, effects=(), tuning: Tuning = Tuning(), slabs: int | None = None) -> Rates:
    """Pair sums of the SPH equations for ``scene`` over ``pairs``, with the
    momentum pair terms of ``effects`` added to the pressure term.
    ``slabs``: the sums of one device's slab of axis 0, to run inside
    ``shard_map`` (:class:`~.backends.SlabGrid`; :mod:`.sharding`)."""
    dtype = dtype_of(scene)
    kern = scene.kernel_obj
    dim, h, m, c0, rho0 = scene.dim, scene.h, scene.mass, scene.c0, scene.rho0
    # the offsets as a loop inside the program (compile time independent of the kernel's reach), or
    # unrolled in Python (a tuning device: :attr:`Tuning.unrolled_offsets`); a 2D/3D loop in blocks of
    # the lattice that stay in cache (:attr:`Tuning.block_sites`)
    blocked = dim > 1 and not tuning.unrolled_offsets and tuning.block_sites is not None
    B = make_backend(scene, pairs, tuning.pad_multiple, slabs, tuning.block_sites if blocked else None)
    stencil = isinstance(B, Stencil)
    lattice = stencil or isinstance(B, Grid)
    looped = lattice and not tuning.unrolled_offsets
    valid = B.valid or [None] * len(B.groups)  # pairs past a free end: gradient masked to 0

    if looped:
        R = np.stack([np.asarray(B.r0[g], np.float64) for g in B.groups])  # (G, 1) in 1D, (G, d, 1)
        R_t = jnp.asarray(R, dtype)
        V_t = jnp.asarray(np.stack(B.valid), dtype) if stencil and B.valid is not None else None  # (G, L)
        G_t = jnp.asarray(np.stack([np.asarray(B.grad(kern, R[g], h, dim)) for g in B.groups]), dtype)

        def at_table(geo, grp):
            """(r, g, w) of offset ``grp`` (traced): fixed from the tables, displaced from ``geo``."""
            k = B.group_of(grp) if not stencil else grp
            if geo is None:
                r, g = R_t[k], G_t[k]
            else:
                with jax.named_scope("kernel_evaluation"):
                    xi_i, xi_j = B.pick(grp, geo)
                    r = R_t[k] + (xi_i - xi_j)
                    g = B.grad(kern, r, h, dim)
            if stencil:
                return r, (g if V_t is None else g * V_t[k]), None
            return r, g, B.weight(None if B.valid is None else grp, dtype)

        if scene.moving:
            def geometry(xi):
                return B.pad(B.components(xi), vector=True)
        elif scene.jitter:
            jit0 = jitter_displacement(scene)
            fixed_xi = B.pad(B.components(jnp.asarray(np.concatenate([jit0, np.zeros((B.n - len(jit0), dim))]),
                                                      dtype)), vector=True)

            def geometry(xi):
                return fixed_xi
        else:
            def geometry(xi):
                return None
    elif scene.moving or scene.jitter:
        if stencil:
            valid = [None if v is None else jnp.asarray(v, dtype) for v in valid]

        # 1D lattice: a pair's gradient as the polynomial of its displacement difference, where exact
        polys = [tuning.gradient_polynomial(kern, float(B.r0[g][0]), h, pairs.skin) if stencil and scene.moving
                 else None for g in B.groups]

        def displaced(xi):
            """Per group (r, g, w) of particles displaced by ξ (n, d) from their sites."""
            xi = B.pad(B.components(xi), vector=True)
            out = []
            for g in B.groups:
                xi_i, xi_j = B.pick(g, xi)
                s = xi_i - xi_j
                r = jnp.asarray(B.r0[g], dtype) + s
                if stencil:
                    if polys[g] is not None:
                        grad = polys[g][-1]
                        for c in polys[g][-2::-1]:  # Horner
                            grad = c + s * grad
                    else:
                        grad = B.grad(kern, r, h, dim)
                    out.append((r, B.masked(grad, valid[g], dtype), None))
                else:
                    out.append((r, B.grad(kern, r, h, dim), B.weight(valid[g], dtype)))
            return out

        if scene.moving:
            geometry = jax.named_scope("kernel_evaluation")(displaced)
        else:  # fixed particles off their sites: every pair's geometry computed once
            jit0 = jitter_displacement(scene)
            fixed_geom = displaced(jnp.asarray(np.concatenate([jit0, np.zeros((B.n - len(jit0), dim))]), dtype))

            def geometry(xi):
                return fixed_geom
    else:
        fixed = []
        for g in B.groups:
            r = np.asarray(B.r0[g], np.float64)
            grad = np.asarray(B.grad(kern, r, h, dim))
            if stencil:  # a 1D frame's mask is folded in once
                grad = np.asarray(B.masked(grad, valid[g], np.float64))
            if tuning.literal_separations and lattice:
                r_c = float(r[0]) if stencil else tuple(float(c) for c in r.ravel())
            else:
                r_c = jnp.asarray(r, dtype)
            fixed.append((r_c, jnp.asarray(grad, dtype)))

        def geometry(xi):
            if stencil:
                return [(r, g, None) for r, g in fixed]
            return [(r, g, B.weight(v, dtype)) for (r, g), v in zip(fixed, valid)]

    def at(geo, grp):
        """(r, g, w) of offset ``grp``: from the tables in a loop, else from the per-group list."""
        return at_table(geo, grp) if looped else geo[grp]

    def pairsum(body, init):
        """``body(grp, acc)`` folded over the pair groups in order from ``init``:
        unrolled in Python, or one loop in the program over the offsets' tables."""
        if not looped:
            acc = init
            for grp in B.groups:
                acc = body(grp, acc)
            return acc
        if blocked:
            return B.fold(body, init)
        return lax.fori_loop(0, len(B.groups), body, init)

    def zero(vector=False):
        """The start of a particle sum: 0 unrolled, zeros of the sums' shape in a loop."""
        return B.sum_zeros(vector, dtype) if looped else 0.0

    pair_terms_of_effects = [(e.name, e.pair_momentum(scene, dtype, tuning)) for e in effects
                             if getattr(e, "pair_momentum", None) is not None]
    local = [(e.name, e.local_rates(scene, B.n, dtype)) for e in effects
             if getattr(e, "local_rates", None) is not None]

    def local_rates(drho, u, params):
        """The sum of the effects' local (per particle) rates, or (0, 0)."""
        a = b = 0.0
        for name, f in local:
            with jax.named_scope(name):
                da, db = f(drho, u, params)
            a, b = a + da, b + db
        return a, b

    corrected = any(getattr(e, "gradient_correction", False) for e in effects)
    V = m / rho0  # particle volume Δx^d
    real = np.arange(B.n) < B.n_real

    @jax.named_scope("kernel_correction")
    def correction(geom):
        """CSPM (docs/physics.md §10): ``L_i = M_i^{-1}``,
        ``M_i = −Σ_j V r_ij ⊗ ∇_i W_ij`` over every neighbour (V = m/ρ0,
        m³ in 3D; M dimensionless, (n,) in 1D, (n, d, d) else; the identity
        where the support is complete on a lattice at a kernel whose first
        moment is exact).  Each pair's term is the same for both particles."""
        def body(grp, M):
            r, g, w = at(geom, grp)
            out = [list(row) for row in M]
            for a in range(dim):
                for b in range(dim):
                    t = jnp.broadcast_to(-V * B.comp(r, a) * B.comp(g, b), (B.frame,))  # fixed: one value per offset
                    t = t if w is None else t * w
                    out[a][b] = M[a][b] + B.to_first(grp, t) + B.to_second(grp, t)
            return out

        M = pairsum(body, [[zero() for _ in range(dim)] for _ in range(dim)])
        M = [[B.mask_out(M[a][b], dtype) for b in range(dim)] for a in range(dim)]
        spare = jnp.asarray(~real, dtype)  # spares have no pairs: M = 1 there
        if dim == 1:
            return 1.0 / (M[0][0] + spare)
        Mt = jnp.stack([jnp.stack(row, axis=-1) for row in M], axis=-2) + spare[:, None, None] * jnp.eye(dim, dtype=dtype)
        return jnp.linalg.inv(Mt)

    if corrected and not scene.moving:
        fixed_correction = correction(geometry(None))

    def correction_of(geom, corr):
        if corr is not None:
            return corr
        return fixed_correction if not scene.moving else correction(geom)

    # store each pair's momentum term once for both particles where it is dear (unrolled offsets only)
    store_pairs = (lattice and not looped and (bool(pair_terms_of_effects) or scene.moving)
                   and B.n <= tuning.store_pairs_max)

    def continuity(geom, u, drho=None, params=None, corr=None):
        upad = B.pad(B.components(u), vector=True)
        if corrected and dim > 1:  # Σ_j m u_ij · (L_i g_ij) = Σ_ab L_i^ab Σ_j m (u_ij)_a (g_ij)_b
            L = correction_of(geom, corr)

            def body(grp, T):
                r, g, w = at(geom, grp)
                u_i, u_j = B.pick(grp, upad)
                out = [list(row) for row in T]
                for a in range(dim):
                    for b in range(dim):
                        c = m * B.comp(u_i - u_j, a) * B.comp(g, b)
                        c = c if w is None else c * w
                        out[a][b] = T[a][b] + B.to_first(grp, c) + B.to_second(grp, c)
                return out

            T = pairsum(body, [[zero() for _ in range(dim)] for _ in range(dim)])
            out = 0.0
            with jax.named_scope("kernel_correction"):
                for a in range(dim):
                    for b in range(dim):
                        out = out + L[:, a, b] * B.mask_out(T[a][b], dtype)
        else:
            def body(grp, acc):
                r, g, w = at(geom, grp)
                u_i, u_j = B.pick(grp, upad)
                c = m * B.dot(u_i - u_j, g)
                if w is not None:
                    c = c * w
                return acc + B.to_first(grp, c) + B.to_second(grp, c)

            out = B.mask_out(pairsum(body, zero()), dtype)
            if corrected:
                with jax.named_scope("kernel_correction"):
                    out = correction_of(geom, corr) * out
        return out + local_rates(drho, None, params)[0] if local else out

    def momentum_coefficient(geom, grp, upad, Ppad, dpad, params):
        """Of group ``grp``: ``(m (p_i/ρ_i² + p_j/ρ_j² + Π_ij) w_ij, g_ij)``, the
        pair's scalar momentum coefficient (m/s², times m, per 1/m of gradient)
        and its kernel gradient."""
        r, g, w = at(geom, grp)
        u_i, u_j = B.pick(grp, upad)
        P_i, P_j = B.pick(grp, Ppad)
        coef = P_i + P_j
        for name, term in pair_terms_of_effects:
            with jax.named_scope(name):
                d_i, d_j = B.pick(grp, dpad)
                coef = coef + term(B.dot(u_i - u_j, r), B.r2(r), d_i, d_j, params)
        return (m * coef if w is None else (m * coef) * w), g

    def momentum_pair_term(geom, grp, upad, Ppad, dpad, params):
        """Of group ``grp``: m (p_i/ρ_i² + p_j/ρ_j² + Π_ij) g_ij."""
        return B.times(*momentum_coefficient(geom, grp, upad, Ppad, dpad, params))

    def momentum_pair_terms(geom, upad, Ppad, dpad, params):
        """Per group (unrolled offsets): :func:`momentum_pair_term`."""
        return [momentum_pair_term(geom, grp, upad, Ppad, dpad, params) for grp in B.groups]

    def corrected_acceleration(geom, drho, u, params, corr):
        """CSPM momentum: ``du_i/dt = L_i [−(V/ρ_i) Σ_j (p_j − p_i) g_ij − Σ_j m Π_ij g_ij]``:
        the pressure gradient in its difference form (the corrected gradient
        of a constant is 0 on any arrangement; the symmetric form's is not)."""
        upad = B.pad(B.components(u), vector=True)
        dpad = B.pad(drho)
        ppad = c0**2 * dpad

        def body(grp, acc):
            S, visc = acc
            r, g, w = at(geom, grp)
            p_i, p_j = B.pick(grp, ppad)
            t = V * (p_j - p_i)
            t = B.times(t if w is None else t * w, g)
            S = S + B.to_first(grp, t) + B.to_second(grp, t)
            if pair_terms_of_effects:
                u_i, u_j = B.pick(grp, upad)
                d_i, d_j = B.pick(grp, dpad)
                coef = 0.0
                for name, term in pair_terms_of_effects:
                    with jax.named_scope(name):
                        coef = coef + term(B.dot(u_i - u_j, r), B.r2(r), d_i, d_j, params)
                a = B.times(m * coef if w is None else (m * coef) * w, g)
                visc = visc + B.to_second(grp, a) - B.to_first(grp, a)
            return S, visc

        S, visc = pairsum(body, (zero(True), zero(True) if pair_terms_of_effects else 0.0))
        press = B.vector(B.mask_out(S, dtype)) / (rho0 + drho)[:, None]
        out = -press + (B.vector(B.mask_out(visc, dtype)) if pair_terms_of_effects else 0.0)
        with jax.named_scope("kernel_correction"):
            L = correction_of(geom, corr)
            return L[:, None] * out if dim == 1 else jnp.einsum("nab,nb->na", L, out)

    def acceleration(geom, drho, u, params, keep=None, corr=None):
        if corrected:
            out = corrected_acceleration(geom, drho, u, params, corr)
            return out + local_rates(None, u, params)[1] if local else out
        upad = B.pad(B.components(u), vector=True)
        if any(any(m) for m in scene.mirrors):  # an image's p/ρ² is its own δρ's
            dpad = B.pad(drho)
            Ppad = c0**2 * dpad / (rho0 + dpad) ** 2
        else:
            Ppad = B.pad(c0**2 * drho / (rho0 + drho) ** 2)  # p / ρ²
            dpad = B.pad(drho) if pair_terms_of_effects else None
        args = (geom, upad, Ppad, dpad, params)
        if blocked and geom is None:
            # fixed particles on their sites, in blocks: each offset's gradient is a constant, so a
            # block's coefficients of every offset, stored as rows, meet the gradients in one product
            def row(grp):
                return momentum_coefficient(geom, grp, upad, Ppad, dpad, params)[0]

            out = -B.vector(B.mask_out(B.fold_rows(row, G_t[:, :, 0]), dtype))
            return out + local_rates(None, u, params)[1] if local else out
        if store_pairs and keep is not None:
            A = store(tuning, momentum_pair_terms, keep, args, fixed=not scene.moving)

            def body(grp, acc):
                return acc + B.to_second(grp, A[grp]) - B.to_first(grp, A[grp])
        else:
            def body(grp, acc):
                a = momentum_pair_term(geom, grp, upad, Ppad, dpad, params)
                return acc + B.to_second(grp, a) - B.to_first(grp, a)
        out = B.vector(B.mask_out(pairsum(body, zero(True)), dtype))
        return out + local_rates(None, u, params)[1] if local else out

    if blocked and not scene.moving and not scene.jitter and not corrected:
        # fixed particles on their sites: continuity over the whole lattice, which is faster than in
        # blocks (pulse3d 26 ms against 50 ms a sum: python scripts/blocked_sums.py); its fields are
        # padded by the same rules, so the sums are the same
        drho_rate = make_rates(scene, pairs, effects, tuning.replace(block_sites=None), slabs).continuity
    else:
        drho_rate = continuity

    def rates(geom, drho, u, params, keep=None):
        corr = correction(geom) if corrected and scene.moving else None  # once for both sums
        return drho_rate(geom, u, drho, params, corr), acceleration(geom, drho, u, params, keep, corr)

    return Rates(geometry, drho_rate, acceleration, rates, B.n)
