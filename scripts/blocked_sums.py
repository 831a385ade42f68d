"""Where a 3D pair sum's time goes: the whole lattice per offset against slabs of axis 0 that stay
in cache (issue 40's first measurement; docs/performance.md).

    python scripts/blocked_sums.py [--n 45] [--radius 3.1] [--rows 1,3,5,9] [--quick] [--out blocked_sums] [--quiet]

The same arithmetic two ways, float64, on an n³ lattice of particles with a vector field u and
the neighbours inside ``radius`` spacings (3.1: 122 neighbours, 61 unordered offsets, pulse3d's),
the continuity sum ``Σ_j (u_i − u_j) · g_ij`` with a constant gradient per offset:

- *whole*: today's layout (``jaxsph.solver.backends.Grid``): the padded lattice flattened, one
  pass over the whole of it per unordered offset (two shifted slices of every component), the
  pair's term added to both particles (two accumulator passes of the whole lattice);
- *blocked*: the lattice cut into slabs of ``rows`` planes of axis 0 with their halo (a window of
  the padded field), every ordered offset of a slab before the next (each pair computed twice,
  once for each particle, so nothing is written outside the slab), one loop over slabs and one
  over offsets: the program's size does not depend on n or on the reach.

Both are checked equal (to round-off) and timed interleaved, medians of rounds.  Pair rates count
unordered pairs.  Writes OUT/blocked_sums.md and .json (atomically).  --quick: n 15, rows 1, 3.
"""
from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from jax import lax  # noqa: E402

from jaxsph.io import atomic_write_text  # noqa: E402


def lattice_sums(n: int, radius: float):
    """``(whole, make_blocked, u, pairs)``: the two programs over an n³ lattice (free faces)."""
    K = int(np.floor(radius))
    o = np.array([(a, b, c) for a in range(-K, K + 1) for b in range(-K, K + 1) for c in range(-K, K + 1)
                  if 0 < a * a + b * b + c * c < radius * radius])
    half = o[[tuple(v) > (0, 0, 0) for v in o]]
    w = [K + 2, K, K]
    Q = [n + 2 * p for p in w]
    S = [Q[1] * Q[2], Q[2], 1]
    Ltot, first, span = int(np.prod(Q)), int(np.dot(w, S)), n * S[0]

    def grads(offs):
        q = np.linalg.norm(offs, axis=1) / 1.5
        return jnp.asarray((np.where(q < 2, -(2 - q) ** 2, 0.0)[:, None] * offs).T)   # (3, G)

    kh, kf = (jnp.asarray([int(np.dot(v, S)) for v in offs], jnp.int32) for offs in (half, o))
    gh, gf = grads(half), grads(o)
    L = Ltot - int(np.max(np.asarray(kh)))
    kmax = int(np.max(np.abs(np.asarray(kf))))

    def pad(u):
        return jnp.pad(u, ((0, 0), (w[0], w[0]), (w[1], w[1]), (w[2], w[2]))).reshape(3, Ltot)

    @jax.jit
    def whole(u):
        up = pad(u)

        def body(g, acc):
            k = kh[g]
            t = jnp.sum((up[:, :L] - lax.dynamic_slice_in_dim(up, k, L, axis=1)) * gh[:, g][:, None], axis=0)
            return acc + t[first:first + span] + lax.dynamic_slice_in_dim(t, first - k, span)

        acc = lax.fori_loop(0, half.shape[0], body, jnp.zeros(span))
        return acc.reshape(n, Q[1], Q[2])[:, :n, :n]

    def make_blocked(rows: int):
        if n % rows:
            raise ValueError(f"rows: {rows} does not divide n = {n}")
        Lb = rows * S[0]

        @jax.jit
        def blocked(u):
            up = pad(u)

            def slab(_, b):
                win = lax.dynamic_slice_in_dim(up, first + b * Lb - kmax, Lb + 2 * kmax, axis=1)
                c = win[:, kmax:kmax + Lb]

                def body(g, acc):
                    nb = lax.dynamic_slice_in_dim(win, kmax + kf[g], Lb, axis=1)
                    return acc + jnp.sum((c - nb) * gf[:, g][:, None], axis=0)

                return None, lax.fori_loop(0, o.shape[0], body, jnp.zeros(Lb))

            _, out = lax.scan(slab, None, jnp.arange(n // rows))
            return out.reshape(n, Q[1], Q[2])[:, :n, :n]

        return blocked

    u = jnp.asarray(np.random.default_rng(0).standard_normal((3, n, n, n)))
    return whole, make_blocked, u, n**3 * half.shape[0], half.shape[0], 8 * 3 * Ltot


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=45)
    ap.add_argument("--radius", type=float, default=3.1)
    ap.add_argument("--rows", default="1,3,5,9")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", default="blocked_sums")
    ap.add_argument("--quiet", action="store_true")
    a = ap.parse_args(argv)
    n, rows = (15, (1, 3)) if a.quick else (a.n, tuple(int(r) for r in a.rows.split(",")))
    whole, make_blocked, u, pairs, n_half, field_bytes = lattice_sums(n, a.radius)
    progs = {"whole lattice, unordered offsets": whole}
    progs.update({f"slabs of {r} plane(s), ordered offsets": make_blocked(r) for r in rows})
    ref = np.asarray(whole(u))
    scale = float(np.max(np.abs(ref)))
    diff = {k: float(np.max(np.abs(np.asarray(f(u)) - ref))) / scale for k, f in progs.items()}
    times = {k: [] for k in progs}
    for _ in range(max(1, a.rounds)):
        for k, f in progs.items():                        # interleaved, round by round
            jax.block_until_ready(f(u))
            ts = []
            for _ in range(3):
                t0 = time.perf_counter()
                jax.block_until_ready(f(u))
                ts.append(time.perf_counter() - t0)
            times[k].append(min(ts))
        if not a.quiet:
            print("round done", file=sys.stderr, flush=True)
    base = statistics.median(times["whole lattice, unordered offsets"])
    rows_out = [dict(layout=k, ms=1e3 * statistics.median(v), pairs_per_s=pairs / statistics.median(v),
                     speedup=base / statistics.median(v), max_rel_diff=diff[k]) for k, v in times.items()]
    md = [f"n = {n} ({n**3} particles), radius {a.radius:g} spacings ({n_half} unordered offsets); the padded "
          f"vector field is {field_bytes / 1e6:.1f} MB (float64); medians of {a.rounds} rounds", "",
          "| layout | ms per sum | pairs/s | speed-up | max relative difference |", "|---|---|---|---|---|"]
    md += [f"| {r['layout']} | {r['ms']:.1f} | {r['pairs_per_s']:.3e} | {r['speedup']:.2f}x | {r['max_rel_diff']:.1e} |"
           for r in rows_out]
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "blocked_sums.json", json.dumps(rows_out, indent=1))
    atomic_write_text(out / "blocked_sums.md", "\n".join(md) + "\n")
    print("\n".join(md))


if __name__ == "__main__":
    main()
