"""The nonlinear 1D program's pair rate beside today's linear moving-particle program, and the
cost of a two-parameter gradient against the forward run.

    python scripts/shock_speed.py [--repeats 5] [--out shock_speed] [--quiet]

Programs (compiled apart, then timed interleaved in one process, medians of the rounds; ratios
are medians of each round's ratio):
- linear: the propagation preset (moving particles, Monaghan viscosity), its pair count
  ``Pairs.n_pairs`` (unique pairs within the support) per step;
- sod: 640 | 80 particles to t = 0.15, continuity and summation density, adaptive h: its window
  holds ``N K`` unique pairs (each evaluated from both sides, and some past the support: what the
  program computes), per step;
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
    pairs = {"linear": lm.pairs.n_pairs * lin.n_steps}
    progs = {"linear": (compile_fn(compiled(lin).fn, (default_params(lin),))[0], (default_params(lin),))}
    compile_s = {}
    for dens in ("continuity", "summation"):
        sc = gas.sod(n_left=640, n_right=80, t_end=0.15, density=dens)
        n_all = sc.n + 2 * sc.n_buffer
        pairs[f"sod_{dens}"] = n_all * sc.n_window * sc.n_steps
        exe, compile_s[f"sod_{dens}"] = compile_fn(jax.jit(gas.make_run(sc)), (gas.default_params(sc),))
        progs[f"sod_{dens}"] = (exe, (gas.default_params(sc),))
    sc = gas.sod(n_left=640, n_right=80, t_end=0.15, density="summation")
    f = _objective_fn(sc, ("alpha", "beta"), TV_WEIGHT)
    th = jnp.asarray([1.0, 2.0])
    progs["J"] = (compile_fn(jax.jit(lambda t: f(t)[0]), (th,))[0], (th,))
    progs["grad_forward"] = (compile_fn(jax.jit(jax.jacfwd(lambda t: f(t)[0])), (th,))[0], (th,))
    progs["grad_reverse"] = (compile_fn(jax.jit(jax.grad(lambda t: f(t)[0])), (th,))[0], (th,))
    say(f"compiled; timing {a.repeats} interleaved rounds")
    times, _ = time_interleaved(progs, a.repeats, progress=lambda r, n: say(f"  round {r}/{n}"))
    med = medians(times)
    rate = {k: pairs[k] / med[k] for k in pairs}
    res = dict(machine=machine(), repeats=a.repeats, median_s=med, pairs_per_s=rate,
               pair_rate_vs_linear={k: paired_ratio(times, "linear", k) * pairs[k] / pairs["linear"]
                                    for k in pairs if k != "linear"},
               grad_vs_forward={k: paired_ratio(times, k, "J") for k in ("grad_forward", "grad_reverse")})
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "shock_speed.json", json.dumps(res, indent=1))
    md = [f"machine: {res['machine']}; medians of {a.repeats} interleaved rounds", "",
          "| program | median s | pairs/s | pair rate / linear's |", "|---|---|---|---|"]
    for k in pairs:
        md.append(f"| {k} | {med[k]:.3f} | {rate[k]:.3g} | {res['pair_rate_vs_linear'].get(k, 1.0):.2f} |")
    md += ["", "| gradient of J in (alpha, beta) | median s | / forward run of J |", "|---|---|---|",
           f"| forward run of J | {med['J']:.3f} | 1 |"]
    for k in ("grad_forward", "grad_reverse"):
        md.append(f"| {k.replace('grad_', '')} mode | {med[k]:.3f} | {res['grad_vs_forward'][k]:.2f} |")
    atomic_write_text(out / "shock_speed.md", "\n".join(md) + "\n")
    print("\n".join(md))


if __name__ == "__main__":
    main()
