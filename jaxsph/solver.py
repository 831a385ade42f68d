"""The SPH time loop: ``make_run(scene) -> run(params) -> Result`` (PHYSICS.md §1, §3).

Data flow: :class:`~jaxsph.scene.Scene` → lattice and :class:`~jaxsph.pairs.Pairs`
(numpy, once) → :func:`make_rates` (pair sums, closures over static arrays) →
:func:`make_step` (one integrator step) → ``lax.scan`` → :class:`Result`.

Every Python ``if`` on the scene runs at trace time: an effect that is off
(viscosity, moving particles, sources, snapshots) leaves no operation in the
compiled program.

State evolved (perturbations only, so float32 keeps its digits):
  ``drho`` (N,) density change δρ (kg/m^3), ``u`` (N, d) velocity (m/s),
  ``xi`` (N, d) displacement from the lattice site (m; moving particles only).

SPH equations, with ``g_ij = grad_i W_ij = F(|r_ij|) r_ij``, ``m = rho0 dx^d``:
  dδρ_i/dt = sum_j m u_ij . g_ij
  du_i/dt  = -sum_j m (p_i/rho_i^2 + p_j/rho_j^2 + Pi_ij) g_ij,   p = c0^2 δρ
  Pi_ij    = (-alpha c0 mu_ij + beta mu_ij^2) / rho_bar_ij  where u_ij . r_ij < 0
  mu_ij    = h u_ij . r_ij / (|r_ij|^2 + (0.1 h)^2)
Each unordered pair is visited once (pair symmetry): its continuity term is
added to both particles, its momentum term with opposite signs.
"""
from __future__ import annotations

import contextlib
import contextvars
import functools
import warnings
from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from .analytic import initial_fields
from .effects import active_effects
from .pairs import Lattice, Pairs, make_lattice, make_pairs
from .scene import RUNAWAY_FACTOR, Scene
from .sources import SourceDrive, make_sources

__all__ = [
    "Params",
    "Fields",
    "Result",
    "Model",
    "make_model",
    "make_rates",
    "make_step",
    "make_run",
    "simulate",
    "default_params",
    "problems",
    "SimulationError",
    "RUNAWAY_FACTOR",
]

NO_BAD_STEP = int(np.iinfo(np.int32).max)

#: Largest stored field length for which the stencil stores its momentum pair
#: terms (see make_rates).
PAIR_STORE_MAX = 4096


class Params(NamedTuple):
    """Traced inputs: changing them never recompiles.

    alpha, beta: Monaghan α_Π, β_Π (ignored when the scene's viscosity is off).
    dt: time step (s) for the scene's static number of steps (normally ``T/n_steps``).
    n_active: for runs built with ``masked=True`` (Courant sweeps): the lane
      runs the scene's (largest) static step count but updates only while
      ``n < n_active``, so it ends at ``n_active * dt`` with the numbers it
      would have alone.
    """

    alpha: jax.Array
    beta: jax.Array
    dt: jax.Array
    n_active: jax.Array | None = None  # masked runs only (sweeps): this lane's number of steps


class Fields(NamedTuple):
    """Fields at a whole-step time.  Shapes: p, drho (..., N); u, x (..., N, d)."""

    p: jax.Array
    drho: jax.Array
    u: jax.Array
    x: jax.Array


class Result(NamedTuple):
    """What a run returns.

    t: end time (s).  final: :class:`Fields` at the end.
    snapshots: :class:`Fields` with a leading axis of the scene's snapshots
      (or None); snapshot_times: their whole-step times (S,).
    peak_drho: largest |δρ| seen at any whole step (kg/m^3).
    first_bad_step: first step at which δρ was non-finite or above
      ``RUNAWAY_FACTOR`` times the amplitude scale / c0^2; ``NO_BAD_STEP``
      (the int32 maximum) if none.
    max_displacement: largest particle displacement seen (m); 0 for fixed particles.
    records: what recording effects kept, by effect name (``records["sensors"]``:
      pressure (Pa), shape (n_records, n_sensors)); record_times: (n_records,) s.
    """

    t: jax.Array
    final: Fields
    snapshots: Fields | None
    snapshot_times: jax.Array | None
    peak_drho: jax.Array
    first_bad_step: jax.Array
    max_displacement: jax.Array
    records: dict | None = None
    record_times: jax.Array | None = None


class SimulationError(RuntimeError):
    """A run went unstable or left the validity of its pairs."""


def _dtype(scene: Scene):
    if scene.dtype == "float64" and not jax.config.jax_enable_x64:
        raise RuntimeError(
            "dtype: the scene asks for float64 but JAX's x64 mode is off; enable it with "
            "jax.config.update('jax_enable_x64', True) before using JAX (or set JAX_ENABLE_X64=1), "
            "or use dtype='float32'"
        )
    return jnp.float64 if scene.dtype == "float64" else jnp.float32


def default_params(scene: Scene) -> Params:
    """The scene's α_Π, β_Π and Δt as traced parameters of its dtype."""
    dt = _dtype(scene)
    return Params(jnp.asarray(scene.alpha, dt), jnp.asarray(scene.beta, dt), jnp.asarray(scene.dt, dt))


# ---------------------------------------------------------------- pair backends
def materialize(tree, keep):
    """``tree`` (arrays), computed once into buffers.

    XLA:CPU fuses a producer into every consumer, recomputing it once per
    consumer (the rates feed two updates) and once per shifted read (a pair
    term is read by both its particles).  A fusion cannot cross a
    conditional, so passing the arrays through one stores them.  ``keep`` is
    a traced boolean that is always true (the step index ``n >= 0``; a
    constant would let XLA remove the conditional); ``None`` passes ``tree``
    through as it is.  Under ``vmap`` with a batched ``keep`` the conditional
    becomes a select, still exact.
    """
    if keep is None:
        return tree
    return _kept(keep, lambda a: a, tree)


def _kept(keep, f, operand):
    """``f(operand)`` in the true branch of a conditional on ``keep`` (always
    true, traced); zeros of its shape in the other, which never runs."""
    return lax.cond(keep, f, lambda a: jax.tree.map(jnp.zeros_like, jax.eval_shape(f, a)), operand)


def store_in_branch(scene: Scene) -> bool:
    """Whether stored arrays are computed inside the storing conditional
    (:func:`stored_call`) rather than passed through it (:func:`materialize`):
    on the lattice path.  Measured (propagation, viscous, interleaved in one
    process, medians of 3, pass-through -> in branch): fixed float64 0.483 ->
    0.425 s, float32 0.231 -> 0.205 s; moving float64 1.108 -> 1.015 s,
    float32 0.867 -> 0.707 s.  The general pair path got slower (2.40 ->
    2.51 s) and keeps passing arrays through."""
    return uses_stencil(scene)


_FORWARD_ONLY = contextvars.ContextVar("jaxsph_forward_only", default=False)


@contextlib.contextmanager
def forward_mode_only():
    """Trace-time hint: what is traced inside is differentiated in forward
    mode only (``jvp``, ``jacfwd``), so :func:`stored_call` may compute the
    tangents inside its conditional as well (fixed particles: forward-mode
    value + gradient -9%).  Under reverse mode that conditional would be split
    and every residual stored (measured 2x slower), so reverse-mode code does
    not use it; the numbers are the same either way."""
    token = _FORWARD_ONLY.set(True)
    try:
        yield
    finally:
        _FORWARD_ONLY.reset(token)


def store(scene: Scene, fn, keep, args):
    """``fn(*args)`` computed once into buffers: by :func:`stored_call` where
    :func:`store_in_branch` says so (tangents inside its conditional for fixed
    particles, under :func:`forward_mode_only`), else :func:`materialize`."""
    if store_in_branch(scene):
        return stored_call(fn, keep, args, tangents_inside=not scene.moving)
    return materialize(fn(*args), keep)


def stored_call(fn, keep, args, tangents_inside: bool = False):
    """``fn(*args)`` (a pytree of arrays) computed once into buffers, like
    :func:`materialize`, but inside the conditional's branch: its loops write
    the branch's outputs in place, where passing finished arrays through the
    conditional copies each of them.  Differentiated, the primal is computed
    the same way and the tangents are passed through a conditional (computing
    them inside one made reverse mode 2x slower), or, with
    ``tangents_inside`` under :func:`forward_mode_only`, computed inside one
    too.  Leaves of ``args`` that are not traced (fixed geometry) are closed
    over, not passed: as operands they would be given zero tangents, which
    the tangents-inside branch computes with (forward-mode value + gradient,
    propagation fixed, 1/4 length: 0.37 s closed over, 0.53 s passed)."""
    leaves, tree = jax.tree.flatten(args)
    traced = [isinstance(x, jax.core.Tracer) for x in leaves]
    user_fn = fn

    def fn(*dyn):  # the traced leaves only
        it = iter(dyn)
        return user_fn(*jax.tree.unflatten(tree, [next(it) if t else x for x, t in zip(leaves, traced)]))

    args = tuple(x for x, t in zip(leaves, traced) if t)

    def primal(keep, args):
        return _kept(keep, lambda a: fn(*a), args)

    call = jax.custom_jvp(primal)

    @call.defjvp
    def _jvp(primals, tangents):
        keep, args = primals
        if tangents_inside and _FORWARD_ONLY.get():
            def tangent(at):
                return jax.jvp(lambda a: fn(*a), (at[0],), (at[1],))[1]

            return primal(keep, args), _kept(keep, tangent, (args, tangents[1]))
        _, dout = jax.jvp(lambda a: fn(*a), (args,), (tangents[1],))
        return primal(keep, args), materialize(dout, keep)

    return call(keep, args)


class _Stencil:
    """1D lattice fast path.  The pairs of offset k are ``(i, i + k)``.  Each
    per-particle field is padded once by K sites (zeros, or wrapped on a
    periodic lattice); on the frame ``a = 0 .. N + K - 1`` the pair
    ``(a - K, a - K + k)`` reads ``f~[a]`` and ``f~[a + k]``, so all pair
    arrays of all offsets are shifted slices, shape (K, N + K), computed in
    one fused loop with no gather or scatter.  A pair's term goes to its first
    particle from frame ``a = i + K`` and to its second from ``a = i + K - k``.
    Pairs that do not exist (past a free end) have their kernel gradient
    masked to 0, a constant folded into the gradient of fixed pairs.

    The fields are stored with ``n`` = N rounded up to a multiple of
    ``STORE_MULTIPLE`` entries; the ``n - N`` spare entries past the last
    particle have no pairs and stay 0.  XLA:CPU splits each loop over the
    particles between its threads and vectorises a thread's share only where
    the split is even: on the propagation preset (N = 2501) the momentum loop
    ran 2.7x faster over 2504 entries than over 2501."""

    STORE_MULTIPLE = 16

    def __init__(self, pairs: Pairs):
        self.ks = [int(o[0]) for o in pairs.offsets]
        self.K = max(self.ks)
        self.n_real = N = pairs.n
        self.n = -(-N // self.STORE_MULTIPLE) * self.STORE_MULTIPLE
        self.L = self.n + self.K
        self.periodic = pairs.periodic
        a = np.arange(self.L)[None, :] - self.K
        k = np.array(self.ks)[:, None]
        self.valid = None if self.periodic else list(((a >= 0) & (a + k < N)).astype(np.float64))
        # periodic: frames past the last particle read spare entries; their sums
        # land on the spare entries only, which this mask keeps at 0
        self.out_mask = (np.arange(self.n) < N).astype(np.float64) if self.periodic and self.n > N else None
        self.r0 = [np.asarray(r[:1], np.float64) for r in pairs.r0]  # per offset: -k dx
        self.groups = tuple(range(len(self.ks)))

    def pad(self, f):
        K, N = self.K, self.n_real
        if self.periodic:
            return jnp.concatenate([f[N - K : N], f[:N], f[:K], f[N:]])
        return jnp.pad(f, (K, K))

    def pick(self, g, fpad):
        """(first, second) values of the pairs of group (offset) g, shape (L,)."""
        k = self.ks[g]
        return fpad[: self.L], fpad[k : k + self.L]

    def to_first(self, g, q):
        return q[self.K : self.K + self.n]

    def to_second(self, g, q):
        k = self.ks[g]
        return q[self.K - k : self.K - k + self.n]


class _PairList:
    """General pair path: one flat list of pairs, gathers and scatter-adds.
    Works in any dimension."""

    def __init__(self, pairs: Pairs):
        i, j, r0 = pairs.flat()
        self.i, self.j = jnp.asarray(i), jnp.asarray(j)
        self.r0 = [r0]
        self.valid = None
        self.out_mask = None
        self.n = self.n_real = pairs.n

    def pad(self, f):
        return f

    groups = (0,)

    def pick(self, g, f):
        return f[self.i], f[self.j]

    def to_first(self, g, q):
        return jnp.zeros((self.n,) + q.shape[1:], q.dtype).at[self.i].add(q)

    def to_second(self, g, q):
        return jnp.zeros((self.n,) + q.shape[1:], q.dtype).at[self.j].add(q)


class Model(NamedTuple):
    """Static pieces of a scene's program (numpy, built once outside jit)."""

    scene: Scene
    lattice: Lattice
    pairs: Pairs
    sources: SourceDrive


@functools.lru_cache(maxsize=64)
def make_model(scene: Scene) -> Model:
    """Lattice, pairs and source strips of ``scene`` (cached per scene)."""
    lat = make_lattice(scene)
    return Model(scene, lat, make_pairs(scene, lat), make_sources(scene, lat.x0))


def uses_stencil(scene: Scene) -> bool:
    """Whether the 1D lattice fast path runs this scene."""
    return scene.pair_path == "lattice" or (scene.pair_path == "auto" and scene.dim == 1)


class Rates(NamedTuple):
    """The traced pair-sum functions of a scene (see :func:`make_rates`)."""

    geometry: Callable
    rates: Callable
    continuity: Callable
    acceleration: Callable
    backend: object


def make_rates(scene: Scene, pairs: Pairs) -> Rates:
    """Pair sums of the SPH equations for ``scene``.

    Returns :class:`Rates`, traced functions:
      geometry(xi) -> per pair group, (r, g): pair separations r_ij and kernel
        gradients g_ij (stencil: one group per lattice offset, arrays (N + K,),
        or (1,) for fixed pairs; pair list: one group, (P, d)); for fixed
        particles computed once here and embedded as constants.
      rates(geom, drho, u, params) -> (dδρ/dt (n,), du/dt (n, d)), on fields
        of ``n = backend.n`` entries: N, or for the stencil N padded with
        entries that stay 0 (see :class:`_Stencil`).
      continuity(geom, u) -> dδρ/dt;  acceleration(geom, drho, u, params) -> du/dt.
    """
    dtype = _dtype(scene)
    kern = scene.kernel_obj
    dim, h, m, c0, rho0 = scene.dim, scene.h, scene.mass, scene.c0, scene.rho0
    stencil = uses_stencil(scene)
    if stencil and dim != 1:
        raise ValueError(f"pair_path: got 'lattice' for a {dim}D scene; the lattice fast path is 1D only, use 'general'")
    B = _Stencil(pairs) if stencil else _PairList(pairs)
    # Stencil: fields are (N,) (1D, component axis dropped); pair arrays (K, L).
    # Pair list: fields are (N, d); pair arrays (P, d).
    dot = (lambda a, b: a * b) if stencil else (lambda a, b: jnp.sum(a * b, axis=-1))  # noqa: E731
    norm2 = (lambda r: r * r) if stencil else (lambda r: jnp.sum(r * r, axis=-1, keepdims=True))  # noqa: E731
    col = (lambda a: a) if stencil else (lambda a: a[:, None])  # noqa: E731

    def _grad(r, valid):
        if stencil:  # 1D: grad W = dW/dr sign(r), no division
            g = kern.dWdr(jnp.abs(r), h, 1) * jnp.sign(r)
        else:
            g = kern.F(jnp.sqrt(norm2(r)), h, dim) * r
        return g if valid is None else g * valid

    def _valid(g):
        return None if B.valid is None else B.valid[g]

    if scene.moving:
        valid_c = [None if B.valid is None else jnp.asarray(v, dtype) for v in (B.valid or [None] * len(B.groups))]

        @jax.named_scope("kernel_evaluation")
        def geometry(xi):
            xi = B.pad(xi[:, 0] if stencil else xi)
            out = []
            for g in B.groups:
                xi_i, xi_j = B.pick(g, xi)
                r = jnp.asarray(B.r0[g], dtype) + (xi_i - xi_j)
                out.append((r, _grad(r, valid_c[g])))
            return out

    else:
        fixed = []
        for g in B.groups:
            r_np = np.asarray(B.r0[g], np.float64)
            g_np = np.asarray(_grad(r_np, _valid(g)))
            # a lattice offset's separation is one number: a Python float, so that
            # XLA sees a literal and folds what depends on it (h / (r^2 + phi^2))
            r_c = float(r_np[0]) if stencil else jnp.asarray(r_np, dtype)
            fixed.append((r_c, jnp.asarray(g_np, dtype)))

        def geometry(xi):
            return fixed

    # extra momentum pair terms of the active effects (Monaghan viscosity)
    extra_terms = []
    for eff in active_effects(scene):
        if eff.pair_momentum is not None:
            extra_terms.append((eff.name, eff.pair_momentum(scene, dtype)))

    def _r2(r):
        return r * r if stencil else jnp.sum(r * r, axis=-1)

    def _fields(u):
        return u[:, 0] if stencil else u

    def _vector(du):
        return du[:, None] if stencil else du

    out_mask = None if B.out_mask is None else jnp.asarray(B.out_mask, dtype)
    # Store the momentum pair terms (rather than let both particles recompute
    # them) where a term is dear and the arrays stay in cache.  Measured
    # (interleaved, float64): propagation viscous 0.137 -> 0.122 s, moving
    # 0.427 -> 0.284 s, but inviscid fixed 0.083 -> 0.102 s, and viscous
    # pulse scenes of 5k and 100k particles 0.018 -> 0.021 s, 0.265 -> 0.449 s.
    store_pairs = stencil and (bool(extra_terms) or scene.moving) and B.n <= PAIR_STORE_MAX

    def _accumulate(geom, drho, u, params, want_rho, want_u, keep=None):
        upad = B.pad(_fields(u))
        if want_u:
            Ppad = B.pad(c0**2 * drho / (rho0 + drho) ** 2)  # p / rho^2
            dpad = B.pad(drho) if extra_terms else None
        out_rho = out_u = 0.0
        if want_rho:
            for grp, (r, g) in zip(B.groups, geom):
                u_i, u_j = B.pick(grp, upad)
                c = m * dot(u_i - u_j, g)
                out_rho = out_rho + B.to_first(grp, c) + B.to_second(grp, c)
        if want_u:
            def momentum_terms(geom, upad, Ppad, dpad, params):
                terms = []
                for grp, (r, g) in zip(B.groups, geom):
                    u_i, u_j = B.pick(grp, upad)
                    P_i, P_j = B.pick(grp, Ppad)
                    coef = P_i + P_j
                    for name, term in extra_terms:
                        with jax.named_scope(name):
                            d_i, d_j = B.pick(grp, dpad)
                            coef = coef + term(dot(u_i - u_j, r), _r2(r), d_i, d_j, params)
                    terms.append(m * col(coef) * g)
                return terms

            args = (geom, upad, Ppad, dpad, params)
            if store_pairs and keep is not None:  # each pair's momentum term once, read by both particles
                pair_terms = store(scene, momentum_terms, keep, args)
            else:
                pair_terms = momentum_terms(*args)
            for grp, A in zip(B.groups, pair_terms):
                out_u = out_u + B.to_second(grp, A) - B.to_first(grp, A)
        if out_mask is not None:
            out_rho, out_u = out_rho * out_mask, out_u * out_mask
        return out_rho, (_vector(out_u) if want_u else None)

    def rates(geom, drho, u, params, keep=None):
        # two separate pair loops: measured 4 us/step against 14 us/step for one
        # loop sharing u_ij, which XLA splits into many materialised pieces
        d_rho = _accumulate(geom, drho, u, params, True, False)[0]
        d_rho, drho, u = lax.optimization_barrier((d_rho, drho, u))
        return d_rho, _accumulate(geom, drho, u, params, False, True, keep)[1]

    def continuity(geom, u):
        return _accumulate(geom, None, u, None, True, False)[0]

    def acceleration(geom, drho, u, params, keep=None):
        return _accumulate(geom, drho, u, params, False, True, keep)[1]

    return Rates(geometry, rates, continuity, acceleration, B)


# ---------------------------------------------------------------- integrators
class _Carry(NamedTuple):
    drho: jax.Array  # whole step (liu: predicted δρ^n; symplectic: δρ^n)
    u: jax.Array | None  # liu: predicted u^n; symplectic: None
    drho_h: jax.Array | None  # liu: δρ^{n-1/2}
    u_h: jax.Array  # u^{n-1/2} (at n = 0: u^0)
    xi: jax.Array | None  # displacement at step n (moving only)
    peak: jax.Array  # (N,) running max |δρ|
    bad: jax.Array  # (N,) int32 first bad step per particle, -1 if none
    maxdisp: jax.Array | None  # (N,) running max |ξ| (moving only)


def make_step(scene: Scene, model: Model | None = None):
    """One time step of the scene's integrator: ``step(carry, n, params) -> carry``.

    ``liu``: from the predicted whole-step state φ^n and the half-step φ^{n-1/2},
      Dφ^n = rates(φ^n, x^n); φ^{n+1/2} = φ^{n-1/2} + Δt Dφ^n (Δt/2 at n = 0, where
      φ^{-1/2} = φ^0); x^{n+1} = x^n + Δt u^{n+1/2}; φ^{n+1} = φ^{n+1/2} + Δt/2 Dφ^n.
    ``symplectic``: u^{n+1/2} = u^{n-1/2} + Δt a(x^n, δρ^n, u^{n-1/2}) (Δt/2 at n = 0);
      x^{n+1} = x^n + Δt u^{n+1/2}; δρ^{n+1} = δρ^n + Δt Dρ(x^{n+1/2}, u^{n+1/2}).
    Sources are set after every update, at the time each quantity lives at.
    Returns ``(init(params), step, observe(carry, n, params) -> Fields)``.
    """
    model = make_model(scene) if model is None else model
    dtype = _dtype(scene)
    R = make_rates(scene, model.pairs)
    drivers = [(e.name, e.drive(scene, model)) for e in active_effects(scene) if e.drive is not None]
    moving = scene.moving
    limit = scene.runaway_drho
    x0 = jnp.asarray(model.lattice.x0, dtype)
    n_part, dim = model.lattice.x0.shape
    n_store = R.backend.n  # stored entries: the N particles, then spares that stay 0

    def real(a):
        """The particles' entries of a stored field."""
        return a if n_store == n_part else a[:n_part]

    def stored(a):
        return a if n_store == n_part else jnp.concatenate([a, jnp.zeros((n_store - n_part,) + a.shape[1:], a.dtype)])

    def drive(drho, u, t):
        for name, d in drivers:
            with jax.named_scope(name):
                drho, u = d(drho, u, t)
        return drho, u

    def drive_rho(drho, t):
        return drive(drho, None, t)[0]

    def drive_u(u, t):
        return drive(None, u, t)[1]

    def monitor(c: _Carry, drho, xi, n):
        # Elementwise running maxima and first-bad-step per particle: they fuse
        # into the update loop; a per-step reduction would cost a kernel launch.
        a = jnp.abs(drho)
        peak = jnp.maximum(c.peak, a)
        bad = jnp.where((c.bad < 0) & ~(a <= limit), n, c.bad)
        maxdisp = jnp.maximum(c.maxdisp, jnp.max(jnp.abs(xi), axis=-1)) if moving else None
        return peak, bad, maxdisp

    def _move(xi, dt, u_h):
        if not moving:
            return None
        with jax.named_scope("position_update"):
            return xi + dt * u_h

    def init(params):
        p0, ux0 = initial_fields(scene, x0[:, 0])
        u = stored(jnp.zeros((n_part, dim), dtype).at[:, 0].set(ux0))
        drho, u = drive(stored(p0 / scene.c0**2), u, 0.0 * params.dt)
        xi = jnp.zeros((n_store, dim), dtype) if moving else None
        md = jnp.zeros((n_store,), dtype) if moving else None
        bad = jnp.full((n_store,), -1, jnp.int32)
        if scene.integrator == "liu":
            return _Carry(drho, u, drho, u, xi, jnp.abs(drho), bad, md)
        return _Carry(drho, None, None, u, xi, jnp.abs(drho), bad, md)

    def step_liu(c: _Carry, n, params):
        dt = params.dt
        t = n.astype(dtype) * dt
        geom = R.geometry(c.xi)
        # the rates feed the half-step and the whole-step update: stored once
        keep = n >= 0  # always true, but traced: see materialize
        Drho, Du = store(scene, R.rates, keep, (geom, c.drho, c.u, params, keep))
        f = jnp.where(n == 0, 0.5, 1.0).astype(dtype) * dt
        t_half = t + 0.5 * dt
        drho_h, u_h = drive(c.drho_h + f * Drho, c.u_h + f * Du, t_half)
        xi = _move(c.xi, dt, u_h)
        drho, u = drive(drho_h + 0.5 * dt * Drho, u_h + 0.5 * dt * Du, t + dt)
        peak, bad, md = monitor(c, drho, xi, n + 1)
        return _Carry(drho, u, drho_h, u_h, xi, peak, bad, md)

    def step_symplectic(c: _Carry, n, params):
        dt = params.dt
        t = n.astype(dtype) * dt
        a = R.acceleration(R.geometry(c.xi), c.drho, c.u_h, params, n >= 0)
        f = jnp.where(n == 0, 0.5, 1.0).astype(dtype) * dt
        u_h = drive_u(c.u_h + f * a, t + 0.5 * dt)
        if moving:
            xi = _move(c.xi, dt, u_h)
            geom_mid = R.geometry(0.5 * (c.xi + xi))
        else:
            xi, geom_mid = None, R.geometry(None)
        drho = drive_rho(c.drho + dt * R.continuity(geom_mid, u_h), t + dt)
        peak, bad, md = monitor(c, drho, xi, n + 1)
        return _Carry(drho, None, None, u_h, xi, peak, bad, md)

    def observe(c: _Carry, n: int, params) -> Fields:
        """Whole-step fields at step ``n`` (static)."""
        t = jnp.asarray(n, dtype) * params.dt
        if scene.integrator == "liu":
            u = c.u
        elif n == 0:
            u = c.u_h
        else:
            a = R.acceleration(R.geometry(c.xi), c.drho, c.u_h, params)
            u = drive_u(c.u_h + 0.5 * params.dt * a, t)
        drho = real(c.drho)
        return Fields(scene.c0**2 * drho, drho, real(u), positions(c))

    def positions(c: _Carry):
        """Particle positions (N, d) (m)."""
        return x0 + real(c.xi) if moving else x0

    init.positions = positions
    init.real = real
    step = step_liu if scene.integrator == "liu" else step_symplectic
    return init, step, observe


# ---------------------------------------------------------------- the run
def _segments(scene: Scene):
    """Snapshot steps and the step ranges between them."""
    N = scene.n_steps
    return [min(max(s, 0), N) for s in scene.snapshot_steps], N


def _recorders(scene: Scene, model: Model):
    recs = [(e.name, e.recorder(scene, model)) for e in active_effects(scene) if e.recorder is not None]
    strides = {r.stride for _, r in recs}
    if len(strides) > 1:
        raise ValueError(f"recorders: effects {[n for n, _ in recs]} ask for different strides {sorted(strides)}")
    return recs, (strides.pop() if strides else None)


def default_unroll(scene: Scene) -> int:
    """Time steps per iteration of the compiled loop for an undifferentiated
    run: 2 on the lattice path with fixed particles, where the loop
    iteration's fixed cost shared by two steps pays; else 1.  Measured (full
    presets, interleaved in one process, best of 2, unroll 2 / unroll 1):
    fixed particles 0.89-0.98 (propagation viscous float64 0.419 -> 0.392 s);
    moving particles 0.93-1.19 (inviscid float64 1.16 and 1.19); the general
    pair path 1.46."""
    return 2 if uses_stencil(scene) and not scene.moving else 1


def make_run(scene: Scene, progress: Callable[[int, int], None] | None = None, chunk: int | None = None,
             unroll: int | None = None, remat_block: int | None = None, masked: bool = False):
    """The whole run as a pure function ``run(params) -> Result`` (jit, jvp, vmap-able).

    The loop is ``lax.scan`` over static step ranges, split at the snapshot
    steps.  Recording effects (sensors) add an outer scan over blocks of
    ``stride`` steps whose only output is what they record.  With
    ``progress``, the steps are scanned in chunks of ``chunk`` steps (default
    ~2% of the run) and ``progress(steps_done, n_steps)`` is called from the
    host after each chunk through ``jax.debug.callback``, with unbatched
    arguments, so vmap and jvp do not repeat it.

    ``remat_block``: for reverse-mode gradients, scan the steps in blocks of
    this many under ``jax.checkpoint``: the backward pass keeps one carry per
    block and recomputes the block's steps, so memory grows with
    ``n_steps / remat_block + remat_block`` states instead of ``n_steps``.

    ``unroll``: time steps per iteration of the compiled loop; default
    :func:`default_unroll`.  Differentiated programs are faster with 1 (with
    2, forward-mode gradients with moving particles +13%, reverse mode +16%),
    so the calibration's loss uses 1.
    """
    model = make_model(scene)
    init, step, observe = make_step(scene, model)
    snap_steps, N = _segments(scene)
    n_unroll = default_unroll(scene) if unroll is None else unroll
    if masked and (scene.snapshots or scene.sensors):
        raise ValueError("snapshots/sensors: a masked (Courant-sweep) run records neither; their step "
                         "indices differ per lane; sweep without them or over alpha and beta only")
    recs, stride = _recorders(scene, model)
    if progress is not None and chunk is None:
        chunk = max(1, N // 50)
    c0sq = scene.c0**2

    def _report(done, _after):
        progress(int(done), N)

    def steps(carry, start, length, params):
        """``length`` steps from step ``start`` (static int or traced)."""
        if length <= 0:
            return carry

        def body(c, n):
            new = step(c, n, params)
            if masked:  # a lane whose own steps are done keeps its state
                live = n < params.n_active
                new = jax.tree.map(lambda a, b: jnp.where(live, a, b), new, c)
            return new, None

        def flat(c, s0, m):
            ns = s0 + jnp.arange(m, dtype=jnp.int32)
            c, _ = lax.scan(body, c, ns, unroll=n_unroll)
            return c

        if remat_block is None or length <= remat_block:
            return flat(carry, start, length)
        q, r = divmod(length, remat_block)
        blk = jax.checkpoint(lambda c, k: (flat(c, start + k * remat_block, remat_block), None))
        carry, _ = lax.scan(blk, carry, jnp.arange(q, dtype=jnp.int32))
        return flat(carry, start + q * remat_block, r) if r else carry

    def record(carry):
        x = init.positions(carry)
        drho = init.real(carry.drho)
        return {name: r.record(c0sq * drho, drho, x) for name, r in recs}

    def blocks(carry, start, q, L, params, rec):
        """``q`` blocks of ``L`` steps from ``start``; with ``rec`` each block first
        records its starting state (stacked, shape (q, ...)).  Progress is
        reported after every group of blocks covering ~``chunk`` steps."""
        if q <= 0:
            return carry, None

        def block(c, k):
            s0 = start + k * L
            y = record(c) if rec else None
            return steps(c, s0, L, params), y

        # blocks shorter than the unroll (a sensor read every step) unroll here
        ub = n_unroll if L < n_unroll else 1
        if progress is None:
            return lax.scan(block, carry, jnp.arange(q, dtype=jnp.int32), unroll=ub)
        m = max(1, chunk // L)
        groups, rest = divmod(q, m)
        ys = []
        if groups:
            def group(c, g):
                c, y = lax.scan(block, c, g * m + jnp.arange(m, dtype=jnp.int32), unroll=ub)
                # the carry's first value rides along so the callback waits for the group
                jax.debug.callback(_report, start + (g + 1) * m * L, c.drho[0])
                return c, y

            carry, y = lax.scan(group, carry, jnp.arange(groups, dtype=jnp.int32))
            ys.append(None if y is None else jax.tree.map(lambda a: a.reshape((groups * m,) + a.shape[2:]), y))
        if rest:
            carry, y = lax.scan(block, carry, groups * m + jnp.arange(rest, dtype=jnp.int32), unroll=ub)
            jax.debug.callback(_report, start + q * L, carry.drho[0])
            ys.append(y)
        if not rec:
            return carry, None
        return carry, jax.tree.map(lambda *a: jnp.concatenate(a), *ys)

    def segment(carry, a, b, params):
        """Steps a .. b-1 (static ints); returns the carry and the records taken."""
        out = []
        if stride is None:
            if progress is None:
                return steps(carry, a, b - a, params), out
            q, r = divmod(b - a, chunk)
            carry, _ = blocks(carry, a, q, chunk, params, False)
            carry, _ = blocks(carry, a + q * chunk, 1 if r else 0, r, params, False)
            return carry, out
        first = -(-a // stride) * stride  # first record step >= a
        carry = steps(carry, a, min(first, b) - a, params)
        if first < b:
            q, r = divmod(b - first, stride)
            carry, y = blocks(carry, first, q, stride, params, True)
            out.append(y)
            if r:
                carry, y = blocks(carry, first + q * stride, 1, r, params, True)
                out.append(y)
        return carry, out

    def run(params: Params) -> Result:
        carry = init(params)
        cur = 0
        snaps, records = [], []
        for s in snap_steps:
            carry, y = segment(carry, cur, s, params)
            records += y
            cur = s
            snaps.append(observe(carry, s, params))
        carry, y = segment(carry, cur, N, params)
        records += y
        if stride is not None and N % stride == 0:
            records.append(jax.tree.map(lambda a: a[None], record(carry)))
        final = observe(carry, N, params)
        dt = params.dt
        if snaps:
            snapshots = jax.tree.map(lambda *a: jnp.stack(a), *snaps)
            times = jnp.stack([jnp.asarray(s, dt.dtype) * dt for s in snap_steps])
        else:
            snapshots = times = None
        if recs:
            rec_out = jax.tree.map(lambda *a: jnp.concatenate(a), *records)
            rec_times = jnp.arange(0, N + 1, stride, dtype=jnp.int32).astype(dt.dtype) * dt
        else:
            rec_out = rec_times = None
        zero = jnp.zeros((), dt.dtype)
        return Result(
            t=(params.n_active if masked else N) * dt,
            final=final,
            snapshots=snapshots,
            snapshot_times=times,
            peak_drho=jnp.max(carry.peak),
            first_bad_step=jnp.min(jnp.where(carry.bad < 0, NO_BAD_STEP, carry.bad)),
            max_displacement=jnp.max(carry.maxdisp) if scene.moving else zero,
            records=rec_out,
            record_times=rec_times,
        )

    return run


def static_key(scene: Scene) -> Scene:
    """The scene with its traced defaults (α_Π, β_Π) zeroed: the compile-cache key."""
    return scene.replace(alpha=0.0, beta=0.0)


class _Sink:
    """The progress function of the run in flight.  A module-level slot, not a
    thread-local: XLA calls host callbacks from its own threads."""

    progress = None


_local = _Sink()


def _trampoline(done, total):
    sink = _local.progress
    if sink is not None:
        sink(done, total)


@functools.lru_cache(maxsize=32)
def _compiled(key: Scene, with_progress: bool):
    return jax.jit(make_run(key, progress=_trampoline if with_progress else None))


def simulate(scene: Scene, params: Params | None = None, *, alpha=None, beta=None, dt=None,
             progress: Callable[[int, int], None] | None = None, check: bool = True) -> Result:
    """Run ``scene`` (jit-compiled once per static scene, cached).

    ``alpha``, ``beta``, ``dt`` override the scene's defaults (or pass a whole
    :class:`Params`); none of them recompiles.  ``progress(done, total)`` is
    called from the host during the run.  With ``check`` (default) a run that
    went unstable or left the validity of its pairs raises
    :class:`SimulationError` naming the step and the quantity.
    """
    p = default_params(scene) if params is None else params
    dtype = _dtype(scene)
    p = Params(*(jnp.asarray(v if o is None else o, dtype) for v, o in zip(p[:3], (alpha, beta, dt))))
    _warn_courant(scene)
    fn = _compiled(static_key(scene), progress is not None)
    _local.progress = progress
    try:
        res = jax.block_until_ready(fn(p))
    finally:
        _local.progress = None
    if check:
        msgs = problems(scene, res)
        if msgs:
            raise SimulationError("; ".join(msgs))
    return res


def problems(scene: Scene, result: Result) -> list[str]:
    """Plain-language reasons why ``result`` should not be trusted (empty if none)."""
    out = []
    bad = int(result.first_bad_step)
    if bad != NO_BAD_STEP:
        from .analysis import courant_warning

        limit = RUNAWAY_FACTOR * scene.amplitude_scale
        why = courant_warning(scene)
        cause = (f"likely cause: {why.split(': ', 1)[1]}" if why else
                 f"likely cause: not the Courant number ({scene.courant:g} is inside the analysed limit); "
                 f"the amplitude, a source driven with p alone, or too little viscosity for this scene")
        out.append(
            f"the run went unstable at step {bad} of {scene.n_steps} (t = {bad * scene.dt:.4g} s): the pressure "
            f"became non-finite or exceeded {limit:g} Pa ({RUNAWAY_FACTOR:g}x the driven amplitude); {cause}"
        )
    elif not bool(jnp.all(jnp.isfinite(result.final.p))):
        out.append("the final pressure has non-finite values")
    if scene.moving:
        skin = make_model(scene).pairs.skin
        md = float(result.max_displacement)
        if not 2 * md < skin:
            out.append(
                f"moving particles left the validity of their fixed pairs: max displacement {md:g} m, "
                f"but it must stay below half the pair skin ({skin / 2:g} m); use fixed particles or a smaller amplitude"
            )
    return out


class Timing(NamedTuple):
    compile_s: float
    run_s: float


def _warn_courant(scene: Scene):
    from .analysis import courant_warning

    msg = courant_warning(scene)
    if msg:
        warnings.warn(msg, UnstableCourantWarning, stacklevel=3)


class UnstableCourantWarning(UserWarning):
    """The scene's Courant number is above its integrator's analysed limit."""


def simulate_timed(scene: Scene, params: Params | None = None, *, progress=None, check: bool = True):
    """Like :func:`simulate`, but compiles explicitly and times compile and run
    apart.  Returns ``(Result, Timing)``."""
    import time

    p = default_params(scene) if params is None else params
    _warn_courant(scene)
    fn = _compiled(static_key(scene), progress is not None)
    t0 = time.perf_counter()
    exe = fn.lower(p).compile()
    t1 = time.perf_counter()
    _local.progress = progress
    try:
        res = jax.block_until_ready(exe(p))
    finally:
        _local.progress = None
    t2 = time.perf_counter()
    if check:
        msgs = problems(scene, res)
        if msgs:
            raise SimulationError("; ".join(msgs))
    return res, Timing(t1 - t0, t2 - t1)
