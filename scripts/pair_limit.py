"""The arithmetic of a pair, and what a plain compiled loop of it reaches here.

    python scripts/pair_limit.py [--out pair_limit] [--repeats 3] [--quick] [--quiet]

For fixed particles with the Monaghan viscosity (float64) every pair of a
step does, per unordered pair (i, j) with the constant separation r and
kernel gradient g of its lattice offset (d components each):

    u_ij = u_i - u_j                               d subtractions
    continuity  c = m u_ij . g  -> both particles  d multiply-adds, 2 adds
    v = u_ij . r,  mu = min(0, v h / (r^2 + phi^2))  d multiply-adds, 1 multiply, 1 select
    Pi = (-alpha c0 mu + beta mu^2) / rho_bar        4 flops, 1 divide (rho_bar from both dRho)
    s = A_i + A_j + Pi,  A = p / rho^2 per particle   2 adds
    momentum  m s g  -> i (minus), j (plus)          d multiplies, 2d adds

that is 2d + 4 loads of particle data, 2d + 2 sums updated, and about 7d + 12
flops and a divide.  The limit is that loop written in C (gcc -O3 -march=native,
loaded with ctypes), over the same scene's own pair lists (per offset, so r,
g and h/(r^2 + phi^2) are constants of the inner loop), one rates evaluation
and a symplectic Euler update a step.  jaxsph's rate is the same scene's
compiled run (fixed, viscous, float64, liu: one rates evaluation a step),
measured in the same process, interleaved with the C loop, round by round.
Pair interactions per second count each unordered pair once a step.
Writes OUT/pair_limit.md and pair_limit.json.  Needs a C compiler (``cc``).
"""
from __future__ import annotations

import ctypes
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

import jaxsph as js  # noqa: E402
from jaxsph.solver import compiled, default_params, make_model  # noqa: E402
from bench_nd import mode_scene  # noqa: E402
from timing import compile_fn, machine, paired_ratio, report_args, time_interleaved, write_report  # noqa: E402

C_SOURCE = r"""
#include <stdint.h>
/* n particles, d components, K offsets; pairs of offset k: I[start[k]..start[k+1]), J likewise.
   R, G: (K, d) separation and kernel gradient; HK: (K,) h / (r^2 + phi^2).
   drho (n), u (n*d): advanced `steps` steps in place (symplectic Euler). */
void run(int n, int d, int K, const int32_t *start, const int32_t *I, const int32_t *J,
         const double *R, const double *G, const double *HK,
         double *drho, double *u, double *ddrho, double *acc, double *A,
         double m, double c0, double rho0, double alpha, double beta, double dt, int steps)
{
    for (int s = 0; s < steps; ++s) {
        for (int i = 0; i < n; ++i) {
            double rho = rho0 + drho[i];
            A[i] = c0 * c0 * drho[i] / (rho * rho);
            ddrho[i] = 0.0;
        }
        for (int i = 0; i < n * d; ++i) acc[i] = 0.0;
        for (int k = 0; k < K; ++k) {
            const double *r = R + k * d, *g = G + k * d;
            const double hk = HK[k];
            if (d == 1) {
                const double r0 = r[0], g0 = g[0];
                for (int p = start[k]; p < start[k + 1]; ++p) {
                    int i = I[p], j = J[p];
                    double du = u[i] - u[j];
                    double c = m * du * g0;
                    ddrho[i] += c; ddrho[j] += c;
                    double x = du * r0 * hk, mu = x < 0.0 ? x : 0.0;
                    double pi = (-alpha * c0 * mu + beta * mu * mu) * 2.0 / (2.0 * rho0 + drho[i] + drho[j]);
                    double f = m * (A[i] + A[j] + pi) * g0;
                    acc[i] -= f; acc[j] += f;
                }
            } else if (d == 2) {
                const double r0 = r[0], r1 = r[1], g0 = g[0], g1 = g[1];
                for (int p = start[k]; p < start[k + 1]; ++p) {
                    int i = I[p], j = J[p];
                    double du0 = u[2 * i] - u[2 * j], du1 = u[2 * i + 1] - u[2 * j + 1];
                    double c = m * (du0 * g0 + du1 * g1);
                    ddrho[i] += c; ddrho[j] += c;
                    double x = (du0 * r0 + du1 * r1) * hk, mu = x < 0.0 ? x : 0.0;
                    double pi = (-alpha * c0 * mu + beta * mu * mu) * 2.0 / (2.0 * rho0 + drho[i] + drho[j]);
                    double f = m * (A[i] + A[j] + pi);
                    acc[2 * i] -= f * g0; acc[2 * i + 1] -= f * g1;
                    acc[2 * j] += f * g0; acc[2 * j + 1] += f * g1;
                }
            } else {
                const double r0 = r[0], r1 = r[1], r2 = r[2], g0 = g[0], g1 = g[1], g2 = g[2];
                for (int p = start[k]; p < start[k + 1]; ++p) {
                    int i = I[p], j = J[p];
                    double du0 = u[3 * i] - u[3 * j], du1 = u[3 * i + 1] - u[3 * j + 1], du2 = u[3 * i + 2] - u[3 * j + 2];
                    double c = m * (du0 * g0 + du1 * g1 + du2 * g2);
                    ddrho[i] += c; ddrho[j] += c;
                    double x = (du0 * r0 + du1 * r1 + du2 * r2) * hk, mu = x < 0.0 ? x : 0.0;
                    double pi = (-alpha * c0 * mu + beta * mu * mu) * 2.0 / (2.0 * rho0 + drho[i] + drho[j]);
                    double f = m * (A[i] + A[j] + pi);
                    acc[3 * i] -= f * g0; acc[3 * i + 1] -= f * g1; acc[3 * i + 2] -= f * g2;
                    acc[3 * j] += f * g0; acc[3 * j + 1] += f * g1; acc[3 * j + 2] += f * g2;
                }
            }
        }
        for (int i = 0; i < n * d; ++i) u[i] += dt * acc[i];
        for (int i = 0; i < n; ++i) drho[i] += dt * ddrho[i];
    }
}
"""


STENCIL_SOURCE = r"""
#include <stdint.h>
/* The same arithmetic in jaxsph's own layout (jaxsph.solver.backends.Grid in blocks): every field
   padded and flattened (Ltot sites; src[q] the particle at site q or -1), every ORDERED offset a
   constant flat shift k, each particle's sums over its own row of the frame [first, first + span),
   in blocks of `block` sites, every offset of a block before the next; the inner loop runs over
   contiguous sites (vectorised by the compiler).  pos[i]: the frame index of particle i. */
void stencil(int n, int d, int G, int Ltot, int first, int span, int block,
             const int32_t *restrict ks, const double *restrict R, const double *restrict Gr,
             const double *restrict HK, const int32_t *restrict src, const int32_t *restrict pos,
             double *restrict drho, double *restrict u, double *restrict F, double *restrict sc,
             double *restrict sa, double m, double c0, double rho0, double alpha, double beta,
             double dt, int steps)
{
    double *restrict W = F, *restrict A = F + Ltot, *restrict D = F + 2 * Ltot, *restrict U = F + 3 * Ltot;
    for (int s = 0; s < steps; ++s) {
        for (int q = 0; q < Ltot; ++q) {
            int i = src[q];
            double dr = i >= 0 ? drho[i] : 0.0, rho = rho0 + dr;
            W[q] = i >= 0 ? 1.0 : 0.0;
            D[q] = dr;
            A[q] = c0 * c0 * dr / (rho * rho);
            for (int c = 0; c < d; ++c) U[c * Ltot + q] = i >= 0 ? u[i * d + c] : 0.0;
        }
        for (int p = 0; p < span; ++p) sc[p] = 0.0;
        for (int p = 0; p < d * span; ++p) sa[p] = 0.0;
        for (int b0 = 0; b0 < span; b0 += block) {
            int b1 = b0 + block < span ? b0 + block : span;
            for (int g = 0; g < G; ++g) {
                const int k = ks[g];
                const double hk = HK[g];
                const double *r = R + g * d, *gr = Gr + g * d;
                if (d == 2) {
                    const double r0 = r[0], r1 = r[1], g0 = gr[0], g1 = gr[1];
                    const double *U0 = U, *U1 = U + Ltot;
                    for (int p = b0; p < b1; ++p) {
                        int q = first + p, j = q + k;
                        double w = W[q] * W[j];
                        double du0 = U0[q] - U0[j], du1 = U1[q] - U1[j];
                        sc[p] += m * (du0 * g0 + du1 * g1) * w;
                        double x = (du0 * r0 + du1 * r1) * hk, mu = x < 0.0 ? x : 0.0;
                        double pi = (-alpha * c0 * mu + beta * mu * mu) * 2.0 / (2.0 * rho0 + D[q] + D[j]);
                        double f = m * (A[q] + A[j] + pi) * w;
                        sa[p] -= f * g0; sa[span + p] -= f * g1;
                    }
                } else {
                    const double r0 = r[0], r1 = r[1], r2 = r[2], g0 = gr[0], g1 = gr[1], g2 = gr[2];
                    const double *U0 = U, *U1 = U + Ltot, *U2 = U + 2 * Ltot;
                    for (int p = b0; p < b1; ++p) {
                        int q = first + p, j = q + k;
                        double w = W[q] * W[j];
                        double du0 = U0[q] - U0[j], du1 = U1[q] - U1[j], du2 = U2[q] - U2[j];
                        sc[p] += m * (du0 * g0 + du1 * g1 + du2 * g2) * w;
                        double x = (du0 * r0 + du1 * r1 + du2 * r2) * hk, mu = x < 0.0 ? x : 0.0;
                        double pi = (-alpha * c0 * mu + beta * mu * mu) * 2.0 / (2.0 * rho0 + D[q] + D[j]);
                        double f = m * (A[q] + A[j] + pi) * w;
                        sa[p] -= f * g0; sa[span + p] -= f * g1; sa[2 * span + p] -= f * g2;
                    }
                }
            }
        }
        for (int i = 0; i < n; ++i) {
            drho[i] += dt * sc[pos[i]];
            for (int c = 0; c < d; ++c) u[i * d + c] += dt * sa[c * span + pos[i]];
        }
    }
}
"""


def build(tmp: str):
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        raise SystemExit("pair_limit.py needs a C compiler (cc or gcc) on PATH")
    src, lib = os.path.join(tmp, "pairs.c"), os.path.join(tmp, "pairs.so")
    Path(src).write_text(C_SOURCE + STENCIL_SOURCE)
    flags = ["-O3", "-march=native", "-fPIC", "-shared"]
    subprocess.run([cc, *flags, src, "-o", lib], check=True)
    so = ctypes.CDLL(lib)
    P, I = ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_int32)
    so.run.argtypes = [ctypes.c_int] * 3 + [I, I, I, P, P, P, P, P, P, P, P] + [ctypes.c_double] * 6 + [ctypes.c_int]
    so.run.restype = None
    so.stencil.argtypes = ([ctypes.c_int] * 7 + [I, P, P, P, I, I] + [P] * 5 + [ctypes.c_double] * 6
                           + [ctypes.c_int])
    so.stencil.restype = None
    return so, " ".join([os.path.basename(cc), *flags[:2]])


class CLoop:
    """The scene's pairs, constants and fields laid out for the C loop."""

    def __init__(self, so, sc, steps):
        model = make_model(sc)
        P, kern = model.pairs, sc.kernel_obj
        d, h = sc.dim, sc.h
        self.so, self.n, self.d, self.K, self.steps = so, model.lattice.n, d, len(P.offsets), steps
        self.start = np.cumsum([0] + [len(a) for a in P.i]).astype(np.int32)
        self.I = np.concatenate(P.i).astype(np.int32)
        self.J = np.concatenate(P.j).astype(np.int32)
        self.R = np.ascontiguousarray(P.r0, np.float64).reshape(self.K, d)
        self.G = np.asarray(kern.grad_W(self.R, h, d), np.float64).reshape(self.K, d)
        self.HK = h / (np.sum(self.R**2, axis=1) + (0.1 * h) ** 2)
        rng = np.random.default_rng(0)
        self.drho0 = 1e-6 * rng.standard_normal(self.n)
        self.u0 = 1e-4 * rng.standard_normal(self.n * d)
        self.work = [np.zeros(k) for k in (self.n, self.n * d, self.n)]
        self.consts = (sc.mass, sc.c0, sc.rho0, 0.1, 0.5, sc.dt)
        self.n_pairs = P.n_pairs

    def __call__(self):
        drho, u = self.drho0.copy(), self.u0.copy()
        ptr = lambda a, t=ctypes.c_double: a.ctypes.data_as(ctypes.POINTER(t))  # noqa: E731
        i32 = ctypes.c_int32
        self.so.run(self.n, self.d, self.K, ptr(self.start, i32), ptr(self.I, i32), ptr(self.J, i32),
                    ptr(self.R), ptr(self.G), ptr(self.HK), ptr(drho), ptr(u), *(ptr(w) for w in self.work),
                    *self.consts, self.steps)
        return drho


class CStencil:
    """The scene's fields in jaxsph's padded flat layout (:class:`~jaxsph.solver.backends.Grid`
    cut in blocks of ``block`` sites, every ordered offset) for the vectorised C stencil."""

    def __init__(self, so, sc, steps, block: int):
        from jaxsph.solver.backends import Grid

        model = make_model(sc)
        P, kern = model.pairs, sc.kernel_obj
        d, h = sc.dim, sc.h
        B = Grid(P, sc.mirrors, block_sites=block)
        self.so, self.n, self.d, self.steps, self.block = so, model.lattice.n, d, steps, B.frame
        self.G, self.first, self.span = len(B.ks), B.first, B.span
        self.Ltot = B.Ltot + B.extra
        site = np.asarray(B.pad(jax.numpy.asarray(np.arange(1.0, self.n + 1))))  # particle index + 1, 0 elsewhere
        self.src = (np.rint(site) - 1).astype(np.int32)
        idx = np.unravel_index(np.arange(self.n), B.shape)  # each particle's own site, not its periodic images
        self.pos = (sum((i + w) * S for i, w, S in zip(idx, B.w, B.S)) - self.first).astype(np.int32)
        self.ks = np.asarray(B.ks, np.int32)
        self.R = np.ascontiguousarray(np.concatenate([np.asarray(r).reshape(1, d) for r in B.r0]), np.float64)
        self.Gr = np.asarray(kern.grad_W(self.R, h, d), np.float64).reshape(self.G, d)
        self.HK = h / (np.sum(self.R**2, axis=1) + (0.1 * h) ** 2)
        rng = np.random.default_rng(0)
        self.drho0 = 1e-6 * rng.standard_normal(self.n)
        self.u0 = 1e-4 * rng.standard_normal(self.n * d)
        self.work = [np.zeros((3 + d) * self.Ltot), np.zeros(self.span), np.zeros(d * self.span)]
        self.consts = (sc.mass, sc.c0, sc.rho0, 0.1, 0.5, sc.dt)

    def __call__(self):
        drho, u = self.drho0.copy(), self.u0.copy()
        ptr = lambda a, t=ctypes.c_double: a.ctypes.data_as(ctypes.POINTER(t))  # noqa: E731
        i32 = ctypes.c_int32
        self.so.stencil(self.n, self.d, self.G, self.Ltot, self.first, self.span, self.block, ptr(self.ks, i32),
                        ptr(self.R), ptr(self.Gr), ptr(self.HK), ptr(self.src, i32), ptr(self.pos, i32), ptr(drho),
                        ptr(u), *(ptr(w) for w in self.work), *self.consts, self.steps)
        return drho, u


def cases(quick: bool):
    prop = js.propagation(alpha=0.1, beta=0.5, moving=False)
    yield "1D propagation", prop.replace(end_time=prop.end_time / (20 if quick else 4))
    yield "2D mode, periodic, 100²", mode_scene(2, 100, 100 if quick else 400)
    yield "2D pulse2d, open faces", js.pulse2d(dx=0.05, h=0.1, end_time=0.0005 if quick else 0.002, alpha=0.1, beta=0.5)
    yield "3D pulse3d, open faces", js.pulse3d(end_time=0.0002 if quick else 0.0006, alpha=0.1, beta=0.5)


def _extra(ap):
    ap.add_argument("--block", type=int, default=1024, help="sites a block of the C stencil (default 1024)")


def main(argv=None):
    a, show = report_args(__doc__, "pair_limit", argv, repeats=3, extra=_extra)
    reps = a.repeats
    tmp = tempfile.mkdtemp(prefix="pair-limit-")
    try:
        so, cc = build(tmp)
        rows = []
        for label, sc in cases(a.quick):
            sc = sc.replace(snapshots=(), sensors=()) if sc.snapshots or sc.sensors else sc
            model = make_model(sc)
            p = default_params(sc)
            exe, _ = compile_fn(compiled(sc).fn, (p,))
            loop = CLoop(so, sc, sc.n_steps)
            progs = {"jaxsph": (exe, (p,)), "C": (loop, ())}
            jax.block_until_ready(exe(p))  # the first call of each apart
            d_loop = loop()
            same = None
            if sc.dim > 1:  # 1D: jaxsph's own layout is the stencil of every offset unrolled; the loop is its limit
                sten = CStencil(so, sc, sc.n_steps, a.block)
                same = float(np.max(np.abs(sten()[0] - d_loop)) / np.max(np.abs(d_loop)))
                progs["stencil"] = (sten, ())
            times, _ = time_interleaved(progs, repeats=reps)
            tj, tc, ts = times["jaxsph"], times["C"], times.get("stencil")
            work = loop.n_pairs * sc.n_steps
            ratio = paired_ratio(times, "C", "jaxsph")
            rows.append(dict(case=label, dim=sc.dim, particles=model.lattice.n, offsets=loop.K, pairs=loop.n_pairs,
                             steps=sc.n_steps, jax_rate=work / statistics.median(tj),
                             c_rate=work / statistics.median(tc), jax_over_c=ratio,
                             stencil_rate=work / statistics.median(ts) if ts else None,
                             jax_over_stencil=paired_ratio(times, "stencil", "jaxsph") if ts else None,
                             stencil_vs_loop=same))
            show(f"{label}: jaxsph {rows[-1]['jax_rate']:.3g} pairs/s, C loop {rows[-1]['c_rate']:.3g} pairs/s"
                 + (f", C stencil {rows[-1]['stencil_rate']:.3g} (equal to the loop to {same:.1e})" if ts else "")
                 + f"; jaxsph / C loop {ratio:.2f}")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    one = rows[0]["jax_rate"]
    lines = [f"Machine: {machine()}; C: {cc}. Medians of {reps} interleaved rounds; float64, fixed, viscous; "
             f"C stencil in blocks of {a.block} sites.", "",
             "| case | particles | offsets | pairs | steps | jaxsph pairs/s | / 1D jaxsph | C loop pairs/s | "
             "jaxsph / C loop | C stencil pairs/s | jaxsph / C stencil |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['case']} | {r['particles']} | {r['offsets']} | {r['pairs']} | {r['steps']} | "
                     f"{r['jax_rate']:.3g} | {r['jax_rate'] / one:.2f} | {r['c_rate']:.3g} | {r['jax_over_c']:.2f} | "
                     + (f"{r['stencil_rate']:.3g} | {r['jax_over_stencil']:.2f} |" if r["stencil_rate"] else "– | – |"))
    print(write_report(a.out, "pair_limit", lines, dict(rows=rows, machine=machine(), compiler=cc)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
