"""The nonlinear 1D program's pair rate beside today's linear moving-particle program, and the
cost of a two-parameter gradient against the forward run.

    python scripts/shock_speed.py [--repeats 5] [--out shock_speed] [--quiet]

Programs (compiled apart, then timed interleaved in one process, medians of the rounds; ratios
are medians of each round's ratio):
- linear: the propagation preset (moving particles, Monaghan viscosity), its pair count
  ``Pairs.n_pairs`` (unique pairs within the support) per step;
- sod: 640 | 80 particles to t = 0.15, continuity and summation density, adaptive h, with the
  pairs in near and far rows (the default) and in the whole window (``near = window``, the
  program before the rows were split): the pairs counted are those inside a support
  (:func:`jaxsph.gas.neighbours.pairs_inside`, unique, the mean of the first and last states'),
  not the slots the program evaluates for them (also reported);
- sod_big: the same tube with 10x the particles (6400 | 800, summation) to t = 0.015: the
  pair rate at the linear program's size (its pairs per step are within 1.1x of linear's);
- the gradient of J = L1(rho) + w TV_excess(u) in (alpha, beta) by forward mode (two tangents)
  and by reverse mode (the step rematerialised), against the forward run of J.
Writes OUT/shock_speed.md and .json (atomically).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402

import jaxsph as js  # noqa: E402
from jaxsph import gas  # noqa: E402
from jaxsph.gas.calibrate import TV_WEIGHT, _objective_fn  # noqa: E402
from jaxsph.gas.neighbours import n_slots, pairs_inside  # noqa: E402
from jaxsph.io import atomic_write_text  # noqa: E402
from jaxsph.solver import compiled, default_params, make_model  # noqa: E402
from timing import compile_fn, machine, medians, paired_ratio, time_interleaved  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--out", default="shock_speed")
    ap.add_argument("--quiet", action="store_true")
    a = ap.parse_args(argv)
    say = (lambda m: None) if a.quiet else (lambda m: print(m, file=sys.stderr, flush=True))

    lin = js.propagation()
    lm = make_model(lin)
    pairs = {"linear": lm.pairs.n_pairs}
    slots = {"linear": lm.pairs.n_pairs}
    steps = {"linear": lin.n_steps}
    progs = {"linear": (compile_fn(compiled(lin).fn, (default_params(lin),))[0], (default_params(lin),))}
    scenes = {}
    for dens in ("continuity", "summation"):
        sc = gas.sod(n_left=640, n_right=80, t_end=0.15, density=dens)
        scenes[f"sod_{dens}"] = sc
        scenes[f"sod_{dens}_whole_window"] = sc.replace(near=sc.n_window)
    scenes["sod_big"] = gas.sod(n_left=6400, n_right=800, t_end=0.015, density="summation")
    for k, sc in scenes.items():
        run = jax.jit(gas.make_run(sc))
        exe = compile_fn(run, (gas.default_params(sc),))[0]
        res = gas.raise_if_bad(sc, exe(gas.default_params(sc)))
        pt = gas.particles(sc)
        R = sc.kernel_obj.support
        pairs[k] = 0.5 * (pairs_inside(pt.x, pt.h, R) + pairs_inside(res.x, res.h, R))
        slots[k] = n_slots(pt.x.size, sc.n_window, sc.n_near, sc.n_far_capacity)
        steps[k] = sc.n_steps
        progs[k] = (exe, (gas.default_params(sc),))
    sc = scenes["sod_summation"]
    f = _objective_fn(sc, ("alpha", "beta"), TV_WEIGHT)
    th = jnp.asarray([1.0, 2.0])
    progs["J"] = (compile_fn(jax.jit(lambda t: f(t)[0]), (th,))[0], (th,))
    progs["grad_forward"] = (compile_fn(jax.jit(jax.jacfwd(lambda t: f(t)[0])), (th,))[0], (th,))
    progs["grad_reverse"] = (compile_fn(jax.jit(jax.grad(lambda t: f(t)[0])), (th,))[0], (th,))
    say(f"compiled; timing {a.repeats} interleaved rounds")
    times, _ = time_interleaved(progs, a.repeats, progress=lambda r, n: say(f"  round {r}/{n}"))
    med = medians(times)
    work = {k: pairs[k] * steps[k] for k in pairs}
    rate = {k: work[k] / med[k] for k in pairs}
    res = dict(machine=machine(), repeats=a.repeats, median_s=med, pairs_per_step=pairs, slots_per_step=slots,
               steps=steps, pairs_per_s=rate,
               pair_rate_vs_linear={k: paired_ratio(times, "linear", k) * work[k] / work["linear"]
                                    for k in pairs if k != "linear"},
               split_vs_whole_window={d: paired_ratio(times, f"sod_{d}_whole_window", f"sod_{d}")
                                      for d in ("continuity", "summation")},
               grad_vs_forward={k: paired_ratio(times, k, "J") for k in ("grad_forward", "grad_reverse")})
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "shock_speed.json", json.dumps(res, indent=1))
    md = [f"machine: {res['machine']}; medians of {a.repeats} interleaved rounds", "",
          "| program | particles' pairs a step | slots a step | median s | pairs/s | pair rate / linear's |",
          "|---|---|---|---|---|---|"]
    for k in pairs:
        md.append(f"| {k} | {pairs[k]:.0f} | {slots[k]} | {med[k]:.3f} | {rate[k]:.3g} | "
                  f"{res['pair_rate_vs_linear'].get(k, 1.0):.3f} |")
    md += ["", "near and far rows against the whole window (time ratio, whole / split): "
           + ", ".join(f"{d} {v:.2f}x" for d, v in res["split_vs_whole_window"].items()), "",
           "| gradient of J in (alpha, beta) | median s | / forward run of J |", "|---|---|---|",
           f"| forward run of J | {med['J']:.3f} | 1 |"]
    for k in ("grad_forward", "grad_reverse"):
        md.append(f"| {k.replace('grad_', '')} mode | {med[k]:.3f} | {res['grad_vs_forward'][k]:.2f} |")
    atomic_write_text(out / "shock_speed.md", "\n".join(md) + "\n")
    print("\n".join(md))


if __name__ == "__main__":
    main()
