"""Every backend-specific performance device of the solver, in one place.

The physics (``rates``, ``integrators``) is written as the equations read;
it asks this module for the few places where XLA:CPU needs help, through one
explicit value, :class:`Tuning`, that ``make_run`` receives.  Each device
changes the compiled program, never the numbers beyond round-off (the tests
run every preset with :meth:`Tuning.plain` and compare), and each says what
it buys and where; ``scripts/tuning_ab.py`` measures each one against the
same program without it (docs/performance.md has today's table).

The one mechanism several devices share is the **storing conditional**.
XLA:CPU fuses a producer into every consumer and recomputes it once per
consumer (the rates feed two updates; a pair term is read by both its
particles).  A fusion cannot cross a conditional, so computing arrays inside
the branch of a ``lax.cond`` whose predicate is always true but traced (the
step index ``n >= 0``) stores them once.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from types import MappingProxyType

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

try:
    from jax.extend.core import jaxpr_as_fun
except ImportError:  # jax before jax.extend.core named it
    from jax.core import jaxpr_as_fun

from ..scene.fields import MAX_UNROLLED_OFFSETS, offsets_as_loop

__all__ = ["Tuning", "default_tuning", "store", "UNROLL_MIN_PARTICLES", "UNROLL_MAX_OFFSETS", "BLOCK_SITES",
           "MEASURED_PLATFORMS",
           "PIPELINES", "PIPELINE", "compiler_options", "jit"]

#: fixed 1D lattice runs with fewer particles take one step per loop iteration (measured, default_tuning)
UNROLL_MIN_PARTICLES = 1000

#: 2D lattice scenes with more offsets in the support run them as a loop in the program: unrolled,
#: compile exceeds about 6 s (fixed) / 10 s (moving) from 61-68 offsets (python scripts/compile_offsets.py);
#: 3D runs them as the loop at every reach (scene.fields.offsets_as_loop, which the memory estimate and
#: advise's cost model follow)
UNROLL_MAX_OFFSETS = MAX_UNROLLED_OFFSETS


#: padded sites a block of the 3D pair sums where they run in blocks (fixed particles, the offsets as
#: the loop): pulse3d x2.4 a step against the whole-lattice loop; pulse2d at h = 3 dx 0.86-1.08x, so 2D
#: keeps the whole-lattice loop (python scripts/blocked_sums.py; docs/performance.md)
BLOCK_SITES = 2048


#: the XLA compiler options of each pipeline a platform can compile jaxsph's programs with
PIPELINES = MappingProxyType({"cpu": MappingProxyType({"default": MappingProxyType({}),
                                                       "loop": MappingProxyType({"xla_cpu_use_fusion_emitters": False})})})

#: the pipeline jaxsph's programs compile with, per platform, where their Tuning names none other
#: (python scripts/pipelines.py measures both on the benchmark rows, docs/performance.md "Which
#: pipeline": the loop emitters compile in 0.6-0.9 of the time but run 1D/2D programs 5-15% slower,
#: so they are the default only for 3D runs, Tuning.pipeline); JAXSPH_XLA_PIPELINE=<name> overrides
PIPELINE = MappingProxyType({"cpu": "default"})


def compiler_options(platform: str | None = None, pipeline: str | None = None) -> dict:
    """The XLA compiler options of a pipeline on ``platform`` (default: JAX's default backend): the
    one ``JAXSPH_XLA_PIPELINE`` names, else ``pipeline`` (a program's :attr:`Tuning.pipeline`),
    else :data:`PIPELINE`'s; ``{}`` on a platform with one pipeline."""
    import os

    platform = platform or jax.default_backend()
    options = PIPELINES.get(platform)
    if options is None:
        return {}
    name = os.environ.get("JAXSPH_XLA_PIPELINE") or pipeline or PIPELINE[platform]
    if name not in options:
        raise ValueError(f"JAXSPH_XLA_PIPELINE: got {name!r}; valid pipelines on {platform} are {sorted(options)}")
    return dict(options[name])


def jit(fn, pipeline: str | None = None, **kw):
    """``jax.jit(fn)`` compiled with :func:`compiler_options`: every run, gradient and lane program
    of jaxsph's is made here (the small helper programs of the physics layer, a theory's or a
    kernel's evaluation, below the solver, keep XLA's defaults).
    JAX takes compiler options only on a top-level jit: where the program is called on traced values
    (inside a user's ``jax.jit``, ``grad`` or ``vmap``) it is the plain ``jax.jit``, compiled with
    whatever compiles the outer program."""
    opts = compiler_options(pipeline=pipeline)
    plain = jax.jit(fn, **kw)
    return _Optioned(plain, jax.jit(fn, compiler_options=opts, **kw)) if opts else plain


class _Optioned:
    """A jitted program with compiler options at the top level, plain where traced (:func:`jit`)."""

    def __init__(self, plain, top):
        self._plain, self._top = plain, top

    def _pick(self, args, kwargs):
        traced = any(isinstance(x, jax.core.Tracer) for x in jax.tree.leaves((args, kwargs)))
        return self._plain if traced else self._top

    def __call__(self, *args, **kwargs):
        return self._pick(args, kwargs)(*args, **kwargs)

    def lower(self, *args, **kwargs):
        return self._pick(args, kwargs).lower(*args, **kwargs)

    def __getattr__(self, name):  # trace, eval_shape, _cache_size, ...: the top-level program's
        return getattr(self._top, name)


@dataclass(frozen=True)
class Tuning:
    """The performance devices in force (frozen, hashable: part of the compile key).

    store_rates: liu's rates through a storing conditional, computed once for
      its two updates (lattice path, fixed and moving).
    store_pairs_max: store each momentum pair term once for both its particles
      where the term is dear (viscosity on or moving particles) and the stored
      fields are at most this long (beyond it they leave the caches); 0: never.
    in_branch: compute stored arrays inside the conditional's branch instead of
      passing finished arrays through it (each passed array is copied).
    tangents_in_branch: under forward-mode differentiation only (calibrate's
      ``jvp``), compute the tangents inside the conditional too (fixed
      particles).  Wrong for reverse mode's speed, never for its numbers.
    literal_separations: a fixed lattice offset's separation as a Python float,
      so XLA folds what depends on it (``h / (r² + φ²)``).
    pad_multiple: stencil fields padded to a multiple of this many entries,
      so XLA:CPU's two-thread split of a loop stays vectorised; 1: no padding.
    unroll: time steps per iteration of the compiled loop.
    newton_reciprocal: 1/ρ̄ in the viscosity by Newton passes from 1/ρ0
      instead of a division per pair.
    dense_drive_max: up to this many particles, sources are driven by one
      whole-field select from tabulated factors (fuses into the update);
      above it, by splicing the strips in.
    polynomial_gradients: moving particles on the 1D lattice evaluate a pair's
      kernel gradient as the polynomial of its displacement difference that
      its spline piece is (three constants for the cubic), where no knot lies
      within the pair skin of its lattice separation; exact while the pairs
      are valid (:meth:`gradient_polynomial`).
    unrolled_offsets: the lattice offsets unrolled in Python, one block of the
      program each (XLA fuses them into one pass over the fields: x2.0-2.3 per
      step at 14-68 offsets in 2D/3D, x5-6 in 1D), instead of one loop over a
      table of offsets inside the program; unrolled, compile time grows with
      the offsets' count (6 s at 61 offsets in 3D, 333 s at 257, where the
      loop compiles in 0.9 s and also runs 3.4x faster).  The storing of pair
      terms and the polynomial gradients act on unrolled offsets only.
    halo_exchange: a run sharded over devices (2D/3D lattice) sums each
      device's own slab under ``shard_map``, its halos sent by ``ppermute``
      (:func:`~.sharding.halo_rates`; the offsets then as the loop), instead
      of leaving the padded fields' slices to the compiler (GSPMD), which
      gathers them: memory per device falls as 1/N (on in :meth:`plain` too).
    pipeline: the XLA pipeline the run compiles with (:data:`PIPELINES`; None:
      the platform's :data:`PIPELINE`); "loop" (XLA:CPU's loop emitters) for 3D
      runs: 0.30-0.50 of the run time per step (room3d, pulse3d, a 22³ mode)
      and 0.5-0.8 of the compile time (python scripts/pipelines.py).
    block_sites: a 2D/3D lattice's offset loop runs in blocks of this many
      padded sites, every ordered offset of a block before the next, so a
      block's fields stay in cache (:meth:`~.backends.Grid._cut`); with fixed
      particles on their sites the momentum coefficients of a block's offsets
      are stored as rows and meet the gradients in one matrix product
      (:meth:`~.backends.Grid.fold_rows`): pulse3d x2.4 a step (on by
      default in 3D, :data:`BLOCK_SITES`; in 2D 0.86-1.08x, off); None: each
      offset over the whole lattice.
    """

    store_rates: bool = True
    store_pairs_max: int = 4096
    in_branch: bool = True
    tangents_in_branch: bool = False
    literal_separations: bool = True
    pad_multiple: int = 16
    unroll: int = 1
    newton_reciprocal: bool = True
    dense_drive_max: int = 200_000
    polynomial_gradients: bool = True
    unrolled_offsets: bool = True
    halo_exchange: bool = True
    pipeline: str | None = None
    block_sites: int | None = None

    def replace(self, **changes) -> "Tuning":
        return dataclasses.replace(self, **changes)

    @classmethod
    def plain(cls) -> "Tuning":
        """No device at all: the program as the equations are written (a
        sharded run keeps its halo exchange, which decides what each device
        holds, not the arithmetic: on any platform memory per device falls
        as 1/N only with it)."""
        return cls(store_rates=False, store_pairs_max=0, in_branch=False, tangents_in_branch=False,
                   literal_separations=False, pad_multiple=1, unroll=1, newton_reciprocal=False,
                   dense_drive_max=0, polynomial_gradients=False, unrolled_offsets=False)

    # ------------------------------------------------------------ helpers
    def gradient_polynomial(self, kernel, r0: float, h: float, reach: float):
        """Coefficients ``(c_0, ..., c_p)`` with ``∇W(r0 + s) = Σ c_k s^k`` (1D,
        ``∇W(r) = dW/dr(|r|) sign(r)``) for every ``|s| < reach``, or None where
        that is not exact: the device off, a kernel that is not piecewise
        polynomial, or a knot (or ``r = 0``) within ``reach`` of ``r0``.  On one
        piece ``∇W`` is a polynomial of degree ``p``, so ``p + 1`` samples in
        float64 determine it (to round-off)."""
        p = kernel.piece_degree
        if not self.polynomial_gradients or p is None:
            return None
        if abs(r0) <= reach or min(abs(abs(r0) - q * h) for q in kernel.knots) < reach:
            return None
        u = np.cos(np.pi * (np.arange(p + 1) + 0.5) / (p + 1))  # Chebyshev nodes in (-1, 1)
        r = r0 + reach * u
        g = np.asarray(kernel.dWdr(np.abs(r), h, 1), np.float64) * np.sign(r)
        c = np.polynomial.polynomial.polyfit(u, g, p) / reach ** np.arange(p + 1)
        return tuple(float(v) for v in c)

    def reciprocal(self, x0: float, e_max: float, dtype):
        """``f(x) = 1/x`` for ``x`` within relative ``e_max`` of ``x0``: Newton's
        ``y <- y (2 - x y)`` from ``1/x0``, each pass squaring the relative
        error, as many passes as reach round-off (a division where
        ``e_max >= 0.5`` or the device is off).  Its tangent is ``-y² dx``
        from the converged ``y``, not the derivative of every pass."""
        eps = float(jnp.finfo(dtype).eps) / 4
        if not self.newton_reciprocal or e_max >= 0.5:
            return lambda x: 1.0 / x
        n = 0
        while e_max ** (2**n) > eps:
            n += 1

        @jax.custom_jvp
        def inv(x):
            y = 1.0 / x0
            for _ in range(n):
                y = y * (2.0 - x * y)
            return y

        @inv.defjvp
        def _inv_jvp(primals, tangents):
            y = inv(primals[0])
            return y, -(y * y) * tangents[0]

        return inv


#: platforms whose devices were measured (XLA:CPU); on any other, ``Tuning.plain()``
MEASURED_PLATFORMS = ("cpu",)


def default_tuning(scene, platform: str | None = None) -> Tuning:
    """The devices that pay on ``scene``'s path (measured: docs/performance.md)
    on ``platform`` (default: JAX's default backend).

    Every device was measured on XLA:CPU; on another platform (a GPU) the
    program is :meth:`Tuning.plain`, the equations as written with the offsets
    as a loop, until a measurement there says otherwise
    (``scripts/gpu_check.py``).

    1D lattice path: everything, two steps per loop iteration with fixed
    particles from :data:`UNROLL_MIN_PARTICLES` of them, the offsets unrolled
    (at most MAX_REACH = 64 in 1D).  2D/3D lattice path: everything, the pair terms stored at
    every size, one step per iteration, in 2D the offsets unrolled up to
    :data:`UNROLL_MAX_OFFSETS` of them and a loop in the program beyond, in 3D
    a loop at every reach (:func:`~jaxsph.scene.fields.offsets_as_loop`).  General pair path: no storing conditional (its gathers and
    scatters already write their arrays: storing the rates there measured
    0.96-1.01x) and no padding; Newton's reciprocal (but in 3D, where it loses)
    and the dense source drive act on both paths.
    """
    from .backends import uses_stencil

    if (platform or jax.default_backend()) not in MEASURED_PLATFORMS:
        return Tuning.plain()
    if uses_stencil(scene) and scene.dim > 1:
        # 2D/3D lattice: storing the pair terms pays at every size measured (x2.1-2.2 at 1e4-1e5
        # particles, fixed and moving); two steps per iteration do not (0.98-1.07x); in 2D past
        # UNROLL_MAX_OFFSETS the offsets are a loop (compile time independent of the reach), in 3D at
        # every reach: pulse3d at h = 1.1 / 1.25 dx (16 / 40 offsets) ran 1.00x / 1.23x faster a step as
        # the loop (fixed, in blocks) and 1.70x / 1.71x moving, interleaved
        from .model import make_model

        few = not offsets_as_loop(scene.dim, len(make_model(scene).pairs.offsets))
        # 3D compiles with XLA:CPU's loop emitters: x2.5-3.3 per step on pulse3d and room3d, x2 on a
        # 22^3 mode (1D and 2D runs 5-15% slower with them: python scripts/pipelines.py)
        # Newton's reciprocal loses in 3D (the loop emitters): without it pulse3d runs 0.98x (fixed) and
        # 0.89x (moving) the time a step (python scripts/tuning_ab.py, the 3D rows)
        # 3D, fixed particles on their sites with the offsets as the loop: the momentum sum in blocks, the
        # coefficients of a block as rows meeting the gradients in one product, x2.4 a step on pulse3d; in 2D
        # (pulse2d at h = 3 dx) 0.86-1.08x, so the whole-lattice loop (python scripts/blocked_sums.py)
        rows = (scene.dim == 3 and not few and not scene.moving and not scene.jitter
                and scene.kernel_correction == "off")
        return Tuning(unroll=1, store_pairs_max=2**62, unrolled_offsets=few,
                      pipeline="loop" if scene.dim == 3 else None, newton_reciprocal=scene.dim < 3,
                      block_sites=BLOCK_SITES if rows else None)
    if uses_stencil(scene):
        # two steps per iteration pay with fixed particles from about a thousand of them (x1.44 viscous at
        # 2501); below, the doubled body costs more than the iteration it saves (one step per iteration
        # x1.09 at 625 particles and x1.11-1.20 at 313, inviscid; python scripts/fixed_cost.py)
        small = scene.work_estimate()["n_particles"] < UNROLL_MIN_PARTICLES
        return Tuning(unroll=1 if scene.moving or small else 2)
    return Tuning(store_rates=False, store_pairs_max=0, in_branch=False, pad_multiple=1)


# ---------------------------------------------------------------- storing
def _kept(keep, f, operand):
    """``f(operand)`` in the true branch of a conditional on ``keep`` (always
    true, traced); zeros of its shape in the other, which never runs.  ``f``
    is traced once, to a jaxpr that gives both the branch and the zeros'
    shapes (tracing it again for its shapes doubled the trace of a rates
    evaluation)."""
    closed, shapes = jax.make_jaxpr(f, return_shape=True)(operand)
    tree = jax.tree.structure(shapes)

    def branch(a):
        return jax.tree.unflatten(tree, jaxpr_as_fun(closed)(*jax.tree.leaves(a)))

    return lax.cond(keep, branch, lambda a: jax.tree.map(lambda s: jnp.zeros(s.shape, s.dtype), shapes), operand)


def _through(tree, keep):
    """Finished arrays passed through a storing conditional."""
    return _kept(keep, lambda a: a, tree)


def _in_branch(fn, keep, args, tangents_inside: bool):
    """``fn(*args)`` computed inside the storing conditional's branch.
    Differentiated, the primal is computed the same way and the tangents are
    passed through a conditional, or with ``tangents_inside`` computed inside
    one too.  Leaves of ``args`` that are not traced (fixed geometry) are
    closed over: as operands they would get zero tangents that are computed with."""
    leaves, tree = jax.tree.flatten(args)
    traced = [isinstance(x, jax.core.Tracer) for x in leaves]

    def call_fn(*dyn):
        it = iter(dyn)
        return fn(*jax.tree.unflatten(tree, [next(it) if t else x for x, t in zip(leaves, traced)]))

    dyn_args = tuple(x for x, t in zip(leaves, traced) if t)

    def primal(keep, a):
        return _kept(keep, lambda b: call_fn(*b), a)

    call = jax.custom_jvp(primal)

    @call.defjvp
    def _jvp(primals, tangents):
        keep, a = primals
        if tangents_inside:
            def tangent(at):
                return jax.jvp(lambda b: call_fn(*b), (at[0],), (at[1],))[1]

            return primal(keep, a), _kept(keep, tangent, (a, tangents[1]))
        _, dout = jax.jvp(lambda b: call_fn(*b), (a,), (tangents[1],))
        return primal(keep, a), _through(dout, keep)

    return call(keep, dyn_args)


def store(tuning: Tuning, fn, keep, args, *, fixed: bool):
    """``fn(*args)`` (a pytree of arrays) computed once into buffers.

    ``keep`` is the traced always-true predicate, or None to compute
    ``fn(*args)`` as it is.  ``fixed``: the particles are fixed (the only
    case where ``tangents_in_branch`` pays)."""
    if keep is None:
        return fn(*args)
    if tuning.in_branch:
        return _in_branch(fn, keep, args, tangents_inside=tuning.tangents_in_branch and fixed)
    return _through(fn(*args), keep)
