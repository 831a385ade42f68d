"""A lower bound on what reorganising the tangent pair loop can save.

    python scripts/gradient_bound.py [--repeats 5] [--frac 1] [--out gradient_bound] [--quiet]

Times, interleaved in one process (propagation, fixed particles, viscous,
float64): the forward run + ε_pre as ``jaxsph run`` compiles it, and ε_pre's
value + gradient in forward mode (α_Π alone; α_Π and β_Π), first with the real
Monaghan term, then with a *bound* term: the same primal, but a tangent that
reads no primal value (a fixed linear combination of the input tangents).  Its
gradients are wrong on purpose; its cost is what the gradient program costs if
every tangent pair term were as cheap as a tangent can be, so a ratio above
the target here means no reorganisation of that loop reaches the target.
Writes OUT/gradient_bound.md and .json (atomically).
"""
from __future__ import annotations

import argparse
import statistics
import sys
from types import SimpleNamespace

import jax

jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp  # noqa: E402

import jaxsph as js  # noqa: E402
from jaxsph.calibrate import _vg, make_loss  # noqa: E402
from jaxsph.cost import time_interleaved  # noqa: E402
from jaxsph.effects import register, registered  # noqa: E402
from jaxsph.io import write_report  # noqa: E402
from jaxsph.solver import static_key  # noqa: E402
from jaxsph.viscosity import MonaghanViscosity  # noqa: E402


class BoundViscosity(MonaghanViscosity):
    """Monaghan's term with a tangent that needs no primal value (cost bound only)."""

    def pair_momentum(self, scene, dtype):
        real = super().pair_momentum(scene, dtype)

        @jax.custom_jvp
        def term(vr, r2, d_i, d_j, alpha, beta):
            return real(vr, r2, d_i, d_j, SimpleNamespace(alpha=alpha, beta=beta))

        @term.defjvp
        def _jvp(primals, tangents):
            dvr, _, dd_i, dd_j, da, db = tangents
            return term(*primals), 1e-3 * (dvr + dd_i + dd_j) + 1e-3 * (da + db)

        return lambda vr, r2, d_i, d_j, params: term(vr, r2, d_i, d_j, params.alpha, params.beta)


def _programs(scene):
    key = static_key(scene)
    th = jnp.asarray([0.03, 0.5])
    loss = make_loss(key, unroll=None)
    return {"forward run + eps_pre": (jax.jit(lambda t: loss(t[0], t[1])), (th,)),
            "value + grad, alpha": (_vg.__wrapped__(key, ("alpha",), "forward", None, None), (th[:1], th)),
            "value + grad, alpha and beta": (_vg.__wrapped__(key, ("alpha", "beta"), "forward", None, None), (th, th))}


def _progress(done, total):
    print(f"  round {done}/{total}", file=sys.stderr, flush=True)


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--frac", type=float, default=1.0, help="run end time / FRAC")
    ap.add_argument("--out", default="gradient_bound")
    ap.add_argument("--quiet", action="store_true")
    a = ap.parse_args(argv)
    sc = js.propagation(alpha=0.03, beta=0.5, moving=False, snapshots=())
    sc = sc.replace(end_time=sc.end_time / a.frac)
    real = registered()["viscosity"]
    exes = {}
    try:
        for variant, effect in (("real", real), ("bound", BoundViscosity())):
            register(effect)
            for what, (fn, args) in _programs(sc).items():
                if variant == "bound" and what.startswith("forward"):
                    continue  # the same primal program
                exes[(variant, what)] = (fn.lower(*args).compile(), args)
    finally:
        register(real)
    times, outs = time_interleaved(exes, a.repeats, None if a.quiet else _progress)
    grads = {k: [float(g) for g in jnp.ravel(o[1])] for k, o in outs.items() if isinstance(o, tuple)}
    base = statistics.median(times[("real", "forward run + eps_pre")])
    rows, lines = [], ["| tangent pair term | what | run s (median) | × forward | gradient |", "|---|---|---|---|---|"]
    for (variant, what), ts in times.items():
        t = statistics.median(ts)
        g = grads.get((variant, what))
        rows.append(dict(variant=variant, case=what, run_s=t, ratio=t / base, runs=ts, grad=g))
        gs = "" if g is None else ", ".join(f"{x:.4e}" for x in g)
        lines.append(f"| {variant} | {what} | {t:.3f} | {t / base:.2f} | {gs} |")
    print(write_report(a.out, "gradient_bound", lines, rows))


if __name__ == "__main__":
    main()
