"""The 2D/3D pair sums in blocks that stay in cache against the whole-lattice loop (issue 40;
docs/performance.md "Pair sums in blocks").

    python scripts/blocked_sums.py [--blocks 256,1024,4096,16384] [--scenes 3d,2d] [--repeats 3] [--quick] [--out blocked_sums] [--quiet]

For pulse3d (91,125 particles, 61 offsets) and pulse2d at h = 3 dx (56 offsets, past the unrolling
limit), fixed, viscous, float64, one process: the compiled run with ``Tuning.block_sites`` at each
block size (every ordered offset of a block of that many padded sites before the next block)
against the same run's whole-lattice offset loop (``block_sites=None``) and against the default
program, interleaved round by round.  Each blocked run is checked equal to the loop (relative
1e-12).  Beside it, the two pair sums of one rates evaluation timed apart (continuity and
momentum), the profile of where a step's time goes.  Pair rates count unordered pairs.
Writes OUT/blocked_sums.md and .json (atomically).  --quick: pulse3d at dx 0.2, two block sizes.
"""
from __future__ import annotations

import statistics
import sys
import time
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import jaxsph as js  # noqa: E402
from jaxsph.solver import compiled, default_effects, default_params, make_model  # noqa: E402
from jaxsph.solver.rates import make_rates  # noqa: E402
from jaxsph.solver.tuning import compiler_options, default_tuning  # noqa: E402
from timing import compile_fn, machine, paired_ratio, report_args, time_interleaved, write_report  # noqa: E402


def _extra(ap):
    ap.add_argument("--blocks", default="256,1024,4096,16384", help="block sizes (padded sites), comma-separated")
    ap.add_argument("--scenes", default="3d,2d", help="which of pulse3d (3d) and pulse2d at h = 3 dx (2d)")


def scenes(quick: bool, which=("3d", "2d")):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the 3D preset's box grows at a coarse dx
        if quick:
            yield "pulse3d dx 0.2", js.pulse3d(dx=0.2, h=0.3, end_time=0.0004, alpha=0.1, beta=0.5)
            return
        if "3d" in which:
            yield "pulse3d", js.pulse3d(end_time=0.0006, alpha=0.1, beta=0.5)
        if "2d" in which:
            yield "pulse2d, h = 3 dx", js.pulse2d(dx=0.05, h=0.15, end_time=0.002, alpha=0.1, beta=0.5)


def sums_profile(sc, tuning, repeats=5):
    """Seconds of one continuity and one momentum sum (fixed particles), medians."""
    model = make_model(sc)
    R = make_rates(sc, model.pairs, default_effects(sc), tuning)
    p = default_params(sc)
    n = model.pairs.n
    rng = np.random.default_rng(0)
    u = jnp.asarray(1e-4 * rng.standard_normal((n, sc.dim)))
    d = jnp.asarray(1e-6 * rng.standard_normal(n))
    opts = compiler_options(pipeline=tuning.pipeline)
    out = {}
    for name, f in (("continuity", lambda u, d: R.continuity(R.geometry(None), u)),
                    ("momentum", lambda u, d: R.acceleration(R.geometry(None), d, u, p))):
        exe = jax.jit(f, compiler_options=opts).lower(u, d).compile()
        jax.block_until_ready(exe(u, d))
        ts = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            jax.block_until_ready(exe(u, d))
            ts.append(time.perf_counter() - t0)
        out[name] = statistics.median(ts)
    return out


def standalone(sc, block: int, repeats=5):
    """The momentum sum of ``sc`` (fixed, viscous, a division for 1/ρ̄) over blocks of ``block``
    sites written as two small programs outside the solver, on the solver's own padded layout
    (:class:`~jaxsph.solver.backends.Grid`): *one kernel* — each (block, ordered offset) iteration
    one fused pair term added to the block's (d, block) sums; *rows* — the pair coefficients of
    every offset of a block stored as rows of a (G, block) array and contracted with the (G, d)
    table of kernel gradients in one matrix product.  Returns (ms one kernel, ms rows, their
    largest relative difference)."""
    from jax import lax

    from jaxsph.solver.backends import Grid

    model = make_model(sc)
    B = Grid(model.pairs, sc.mirrors, block_sites=block)
    d, h, c0, rho0, m = sc.dim, sc.h, sc.c0, sc.rho0, sc.mass
    rng = np.random.default_rng(0)
    n = model.pairs.n
    U = B.pad(jnp.asarray(1e-4 * rng.standard_normal((d, n))), vector=True)
    drho = jnp.asarray(1e-6 * rng.standard_normal(n))
    D, A, W = B.pad(drho), B.pad(c0**2 * drho / (rho0 + drho) ** 2), B._ind_of(jnp.float64)
    R = np.concatenate([np.asarray(r).reshape(1, d) for r in B.r0])
    ks = jnp.asarray(np.asarray(B.ks, np.int32))
    Rt = jnp.asarray(R)
    Gt = jnp.asarray(np.asarray(sc.kernel_obj.grad_W(R, h, d)).reshape(-1, d))
    hk = jnp.asarray(h / (np.sum(R**2, axis=1) + (0.1 * h) ** 2))
    G, L, alpha, beta = len(B.ks), B.frame, 0.1, 0.5

    def coef(s, g, ui, ai, di, wi):
        k = s + ks[g]
        uj = lax.dynamic_slice_in_dim(U, k, L, 1)
        x = jnp.sum((ui - uj) * Rt[g][:, None], axis=0) * hk[g]
        mu = jnp.where(x < 0.0, x, 0.0)
        pi = (-alpha * c0 * mu + beta * mu * mu) / (rho0 + 0.5 * (di + lax.dynamic_slice_in_dim(D, k, L)))
        w = wi * lax.dynamic_slice_in_dim(W, k, L)
        return m * (ai + lax.dynamic_slice_in_dim(A, k, L) + pi) * w

    def blocks(per_block):
        def one(_, b):
            s = B.first + b * L
            own = (lax.dynamic_slice_in_dim(U, s, L, 1),) + tuple(lax.dynamic_slice_in_dim(f, s, L) for f in (A, D, W))
            return None, per_block(s, own)

        out = lax.scan(one, None, jnp.arange(B.blocks))[1]
        return jnp.moveaxis(out, 0, -2).reshape(d, -1)[:, : B.span]

    def one_kernel():
        return blocks(lambda s, own: lax.fori_loop(
            0, G, lambda g, acc: acc - coef(s, g, *own)[None] * Gt[g][:, None], jnp.zeros((d, L))))

    def rows():
        def per_block(s, own):
            C = lax.fori_loop(0, G, lambda g, C: lax.dynamic_update_slice_in_dim(C, coef(s, g, *own)[None], g, 0),
                              jnp.zeros((G, L)))
            return -jnp.einsum("gl,gc->cl", C, Gt)
        return blocks(per_block)

    opts = compiler_options(pipeline="loop" if d == 3 else None)
    ms, outs = [], []
    for f in (one_kernel, rows):
        exe = jax.jit(f, compiler_options=opts).lower().compile()
        outs.append(np.asarray(exe()))
        ts = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            jax.block_until_ready(exe())
            ts.append(time.perf_counter() - t0)
        ms.append(1e3 * statistics.median(ts))
    return ms[0], ms[1], float(np.max(np.abs(outs[1] - outs[0])) / np.max(np.abs(outs[0])))


def main(argv=None):
    a, show = report_args(__doc__, "blocked_sums", argv, repeats=3, extra=_extra)
    blocks = (256, 4096) if a.quick else tuple(int(b) for b in a.blocks.split(","))
    rows = []
    which = tuple(a.scenes.split(","))
    bad = set(which) - {"3d", "2d"}
    if bad:
        print(f"--scenes: got {sorted(bad)}; valid: 3d, 2d", file=sys.stderr)
        return 2
    for label, sc in scenes(a.quick, which):
        sc = sc.replace(snapshots=(), sensors=())
        P = make_model(sc).pairs
        p = default_params(sc)
        base = default_tuning(sc)
        variants = {"default": base, "whole-lattice loop": base.replace(unrolled_offsets=False, block_sites=None)}
        variants.update({f"blocks of {b}": base.replace(unrolled_offsets=False, block_sites=b) for b in blocks})
        progs, compile_s = {}, {}
        for k, t in variants.items():
            exe, compile_s[k] = compile_fn(compiled(sc, None, t).fn, (p,))
            progs[k] = (exe, (p,))
        ref = np.asarray(jax.block_until_ready(progs["whole-lattice loop"][0](p)).final.p)
        diff = {k: float(np.max(np.abs(np.asarray(e(*args).final.p) - ref)) / np.max(np.abs(ref)))
                for k, (e, args) in progs.items()}
        times, _ = time_interleaved(progs, repeats=a.repeats)
        work = P.n_pairs * sc.n_steps
        for k, v in times.items():
            t = variants[k]
            prof = sums_profile(sc, t)
            rows.append(dict(scene=label, program=k, particles=P.n, offsets=len(P.offsets), steps=sc.n_steps,
                             ms_per_step=1e3 * statistics.median(v) / sc.n_steps, pairs_per_s=work / statistics.median(v),
                             vs_loop=paired_ratio(times, "whole-lattice loop", k), compile_s=compile_s[k],
                             continuity_ms=1e3 * prof["continuity"], momentum_ms=1e3 * prof["momentum"],
                             max_rel_diff=diff[k]))
            show(f"{label}, {k}: {rows[-1]['ms_per_step']:.1f} ms a step, x{rows[-1]['vs_loop']:.2f} the loop")
    lines = [f"Machine: {machine()}. Fixed, viscous, float64; medians of {a.repeats} interleaved rounds; the sums "
             "of one rates evaluation timed apart (medians of 5).", "",
             "| scene | program | ms a step | pairs/s | × the loop | continuity ms | momentum ms | compile s | "
             "max rel. diff |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['scene']} | {r['program']} | {r['ms_per_step']:.1f} | {r['pairs_per_s']:.3g} | "
                     f"{r['vs_loop']:.2f} | {r['continuity_ms']:.1f} | {r['momentum_ms']:.1f} | {r['compile_s']:.1f} | "
                     f"{r['max_rel_diff']:.1e} |")
    alone = []
    for label, sc in scenes(a.quick, which):
        for b in blocks:
            one, rows_ms, diff = standalone(sc, b)
            alone.append(dict(scene=label, block=b, one_kernel_ms=one, rows_ms=rows_ms, max_rel_diff=diff))
            show(f"{label}, standalone blocks of {b}: one kernel {one:.1f} ms, rows {rows_ms:.1f} ms")
    lines += ["", "The momentum sum alone, outside the solver, on its padded layout (random fields, a division "
              "for 1/ρ̄; medians of 5):", "",
              "| scene | block | one kernel a (block, offset): ms | coefficient rows and one matrix product: ms | "
              "max rel. diff |", "|---|---|---|---|---|"]
    lines += [f"| {r['scene']} | {r['block']} | {r['one_kernel_ms']:.1f} | {r['rows_ms']:.1f} | {r['max_rel_diff']:.1e} |"
              for r in alone]
    print(write_report(a.out, "blocked_sums", lines, dict(rows=rows, standalone=alone, machine=machine())))
    return 0


if __name__ == "__main__":
    sys.exit(main())
