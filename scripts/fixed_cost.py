"""What a small run costs besides its steps, and where a moving step's time goes.

    python scripts/fixed_cost.py [--repeats 300] [--out fixed_cost] [--quick] [--quiet]

1. **The call's fixed cost**: the advised propagation settings (313 particles,
   fixed, float32 and float64) run for 1, 2, 8, 35 and 69 steps, interleaved
   with an empty program (one addition on 313 numbers): the intercept of run
   time against steps, beside the floor that any call of a compiled program
   pays on this machine.
2. **One step per loop iteration below a thousand particles**: unroll 1
   against 2 for fixed particles at 313 to 2501 particles (the rule in
   ``jaxsph.solver.tuning.default_tuning``).
3. **The moving step**: fixed against moving particles at the preset's size
   (2501 particles, symplectic, inviscid), and the kernel-gradient evaluation
   alone, piecewise (``jnp.where`` per piece) against the exact polynomial of
   the displacement that a fixed lattice offset allows (the cubic's dW/dr is
   a quadratic on each piece, so three constants per offset give it exactly
   while no pair crosses a knot); the moving step with the solver's
   ``polynomial_gradients`` device on (the default) and off.

Medians over ``--repeats`` interleaved rounds; ratios are medians of each
round's ratio.  Writes OUT/fixed_cost.md and .json.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import warnings
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import jaxsph as js  # noqa: E402
from jaxsph.solver import compiled, default_params, default_tuning  # noqa: E402
from timing import compile_fn, machine, medians, paired_ratio, progress_printer, time_interleaved, write_report  # noqa: E402

ADVISED = dict(dx=0.32, h=0.64, kernel="cubic", integrator="symplectic", moving=False)


def _steps_scene(n, dtype):
    base = js.propagation(snapshots=(), dtype=dtype, courant=1.912643, **ADVISED)
    return base.replace(courant=base.end_time * base.c0 / (n * base.h)) if n != base.n_steps else base


def _program(scene, tuning=None):
    p = default_params(scene)
    fn = compiled(scene, tuning=tuning).fn
    return compile_fn(fn, (p,))[0], (p,)


def fixed_cost(repeats, quick, say):
    steps = (1, 8, 69) if quick else (1, 2, 8, 35, 69)
    progs = {}
    for dt in ("float64", "float32"):
        for n in steps:
            sc = _steps_scene(n, dt)
            assert sc.n_steps == n, (n, sc.n_steps)
            progs[(dt, n)] = _program(sc)
    x = jnp.zeros(313)
    progs["empty"] = (compile_fn(jax.jit(lambda a: a + 1.0), (x,))[0], (x,))
    times, _ = time_interleaved(progs, repeats, progress=None)
    med = medians(times)
    rows = []
    for dt in ("float64", "float32"):
        t = np.array([med[(dt, n)] for n in steps])
        slope, icpt = np.polyfit(np.array(steps, float), t, 1)
        rows.append(dict(dtype=dt, per_step_us=slope * 1e6, intercept_us=icpt * 1e6, empty_us=med["empty"] * 1e6,
                         at_69_us=med[(dt, 69)] * 1e6, steps={n: med[(dt, n)] * 1e6 for n in steps}))
    return rows


def unroll_rule(repeats, quick, say):
    out = []
    for dx in ((0.32, 0.08) if quick else (0.32, 0.16, 0.08, 0.04)):
        sc = js.propagation(snapshots=(), dx=dx, h=2 * dx, kernel="cubic", integrator="symplectic", courant=1.9,
                            moving=False)
        tun = default_tuning(sc)
        progs = {u: _program(sc, tun.replace(unroll=u)) for u in (1, 2)}
        times, _ = time_interleaved(progs, max(20, repeats // 10), progress=None)
        n = js.make_model(sc).lattice.n
        out.append(dict(n_particles=n, n_steps=sc.n_steps, unroll1_s=statistics.median(times[1]),
                        unroll2_s=statistics.median(times[2]), gain_of_2=paired_ratio(times, 1, 2),
                        default=tun.unroll))
    return out


def _taylor(kern, r0, h, order):
    """Coefficients c_k of dW/dr(r0 + s) = Σ c_k s^k on r0's piece (jax derivatives of the active branch)."""
    f = lambda r: kern.dWdr(r, h, 1)  # noqa: E731
    cs, g = [], f
    for k in range(order + 1):
        cs.append(float(g(jnp.asarray(r0))) / float(np.prod(np.arange(1, k + 1))))
        g = jax.grad(g)
    return cs


def moving_step(repeats, quick, say):
    base = js.propagation(snapshots=(), kernel="cubic", integrator="symplectic", courant=1.73)
    piecewise_tuning = default_tuning(base).replace(polynomial_gradients=False)
    progs = {"fixed": _program(base.replace(moving=False)), "moving": _program(base),
             "moving, piecewise": _program(base, piecewise_tuning)}
    times, _ = time_interleaved(progs, max(10, repeats // 30), progress=None)
    n_steps = base.n_steps
    step = {k: statistics.median(v) / n_steps for k, v in times.items()}
    # the kernel gradients alone: N particles, K offsets, displacements of the run's size
    kern = js.get_kernel("cubic")
    dx, h = base.dx, base.h
    N, K = js.make_model(base).lattice.n, int(np.floor(kern.support * h / dx))
    amp = 50.0 / (base.rho0 * base.c0) / 50.0  # the wave's displacement amplitude u / ω (m)
    xi = jnp.asarray(amp * np.sin(np.linspace(0, 12, N + K)))
    coefs = [_taylor(kern, l * dx, h, 2) for l in range(1, K + 1)]

    def piecewise(xi):
        return sum(kern.dWdr(l * dx + (xi[:N] - xi[l:l + N]), h, 1) for l in range(1, K + 1))

    def polynomial(xi):
        out = 0.0
        for l, (a, b, c) in zip(range(1, K + 1), coefs):
            s = xi[:N] - xi[l:l + N]
            out = out + (a + s * (b + s * c))
        return out

    fns = {"piecewise": jax.jit(piecewise), "polynomial": jax.jit(polynomial)}
    progs2 = {k: (compile_fn(f, (xi,))[0], (xi,)) for k, f in fns.items()}
    t2, outs = time_interleaved(progs2, repeats, progress=None)
    diff = float(jnp.max(jnp.abs(outs["piecewise"] - outs["polynomial"])) / jnp.max(jnp.abs(outs["piecewise"])))
    knots = [abs(l * dx - q * h) for l in range(1, K + 1) for q in (1, 2)]
    return dict(n_particles=N, offsets=K, n_steps=n_steps, fixed_step_us=step["fixed"] * 1e6,
                moving_step_us=step["moving"] * 1e6, moving_over_fixed=paired_ratio(times, "moving", "fixed"),
                moving_piecewise_step_us=step["moving, piecewise"] * 1e6,
                piecewise_over_fixed=paired_ratio(times, "moving, piecewise", "fixed"),
                piecewise_us=statistics.median(t2["piecewise"]) * 1e6,
                polynomial_us=statistics.median(t2["polynomial"]) * 1e6,
                piecewise_over_polynomial=paired_ratio(t2, "piecewise", "polynomial"), max_relative_difference=diff,
                displacement_amplitude=amp, nearest_knot=min(knots))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=300)
    ap.add_argument("--out", default="fixed_cost")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--quiet", action="store_true")
    a = ap.parse_args(argv)
    say = progress_printer(a.quiet)
    warnings.simplefilter("ignore")
    say("the call's fixed cost")
    fc = fixed_cost(a.repeats, a.quick, say)
    say("steps per loop iteration")
    ur = unroll_rule(a.repeats, a.quick, say)
    say("the moving step")
    mv = moving_step(a.repeats, a.quick, say)
    md = [f"Machine: {machine()}; medians of interleaved rounds.", "",
          "### The call's fixed cost (advised propagation settings: 313 particles, fixed)", "",
          "| precision | per step (us) | intercept (us) | empty program (us) | 69 steps (us) |", "|---|---|---|---|---|"]
    md += [f"| {r['dtype']} | {r['per_step_us']:.2f} | {r['intercept_us']:.0f} | {r['empty_us']:.0f} | "
           f"{r['at_69_us']:.0f} |" for r in fc]
    md += ["", "### Steps per loop iteration (fixed particles, float64)", "",
           "| particles | steps | unroll 1 (s) | unroll 2 (s) | gain of 2 (time 1 / time 2) | default |",
           "|---|---|---|---|---|---|"]
    md += [f"| {r['n_particles']} | {r['n_steps']} | {r['unroll1_s']:.3e} | {r['unroll2_s']:.3e} | "
           f"{r['gain_of_2']:.3f} | {r['default']} |" for r in ur]
    md += ["", "### The moving step (propagation, 2501 particles, symplectic C = 1.73, inviscid)", "",
           "| fixed step (us) | moving step, piecewise gradients (us) | / fixed | moving step, polynomial "
           "gradients (the default, us) | / fixed | kernel gradients alone, piecewise (us) | "
           "as a polynomial of the displacement (us) | piecewise / polynomial | largest relative difference |",
           "|---|---|---|---|---|---|---|---|---|",
           f"| {mv['fixed_step_us']:.1f} | {mv['moving_piecewise_step_us']:.1f} | {mv['piecewise_over_fixed']:.2f} | "
           f"{mv['moving_step_us']:.1f} | {mv['moving_over_fixed']:.2f} | "
           f"{mv['piecewise_us']:.1f} | {mv['polynomial_us']:.1f} | {mv['piecewise_over_polynomial']:.2f} | "
           f"{mv['max_relative_difference']:.1e} |"]
    Path(a.out).mkdir(parents=True, exist_ok=True)
    write_report(a.out, "fixed_cost", md, dict(fixed_cost=fc, unroll=ur, moving=mv))
    print("\n".join(md))
    return 0


if __name__ == "__main__":
    sys.exit(main())
