"""Benchmark the presets: compile time, median run time, particle-steps and
pair interactions per second, for fixed/moving particles, viscosity off/on,
float64/float32, and the general pair path against the 1D lattice fast path.

    python scripts/bench.py [--repeats 3] [--out bench] [--quick] [--quiet]

The 3D presets pulse3d (91,125 particles, 61 offsets) and room3d (64,821, 128) run viscous in float64,
fixed and moving.

Writes ``OUT/bench.json`` and ``OUT/bench.md`` (atomically) and prints the table.
"""
from __future__ import annotations

import argparse
import sys
import time

import jax

jax.config.update("jax_enable_x64", True)

import jaxsph as js  # noqa: E402
from jaxsph.cost import time_compiled  # noqa: E402
from jaxsph.solver import compiled, default_params, make_model  # noqa: E402
from jaxsph.sources import make_sources  # noqa: E402
from timing import compile_fn, machine as machine_name, medians, paired_ratio, time_interleaved, write_report  # noqa: E402


def straightforward_stencil(scene):
    """The obvious JAX code of the liu step for a 1D lattice scene with fixed
    particles, as the foundation issue describes its baseline: shifted slices
    of zero-padded fields, both neighbours of every offset summed per particle
    (no pair symmetry), kernel gradients hoisted, a divide per pair for
    1/rho_bar, sources set with ``.at[].set``.  Returns ``run(alpha, beta) ->
    p`` (jitted), to be timed in the same process as jaxsph."""
    import jax.numpy as jnp
    import numpy as np

    dtype = jnp.dtype(scene.dtype)
    m = make_model(scene)
    N, K = m.lattice.n, max(int(o[0]) for o in m.pairs.offsets)
    kern, h, dx, c0, rho0, mass = scene.kernel_obj, scene.h, scene.dx, scene.c0, scene.rho0, scene.mass
    # pair (i, i + s k): r_ij = -s k dx, grad_i W = dW/dr(k dx) sign(r_ij)
    dW = [float(kern.dWdr(k * dx, h, 1)) for k in range(1, K + 1)]
    phi2 = (0.1 * h) ** 2
    strips = [(st.sel, jnp.asarray(st.s, dtype), st.src) for st in make_sources(scene, m.lattice.x0).strips]
    dt = jnp.asarray(scene.dt, dtype)

    def rates(drho, u, alpha, beta):
        P = c0**2 * drho / (rho0 + drho) ** 2
        up, Pp, dp = (jnp.pad(f, (K, K)) for f in (u, P, drho))
        Dr, Du = jnp.zeros_like(drho), jnp.zeros_like(u)
        idx = np.arange(N)
        for k in range(1, K + 1):
            for sgn in (1, -1):
                lo = K + sgn * k
                exists = jnp.asarray(((idx + sgn * k >= 0) & (idx + sgn * k < N)).astype(np.float64), dtype)
                g = -sgn * dW[k - 1] * exists
                r = -sgn * k * dx
                uij = u - up[lo : lo + N]
                mu = jnp.minimum(h * uij * r / (r * r + phi2), 0.0)
                visc = (-alpha * c0 * mu + beta * mu * mu) / (rho0 + 0.5 * (drho + dp[lo : lo + N]))
                Dr = Dr + mass * uij * g
                Du = Du - mass * (P + Pp[lo : lo + N] + visc) * g
        return Dr, Du

    def drive(drho, u, t):
        for sel, s_, src in strips:
            p = src.amplitude * jnp.sin(src.omega * t - (src.omega / c0) * s_)
            drho = drho.at[sel].set(p / c0**2)
            u = u.at[sel].set(src.direction * p / (rho0 * c0))
        return drho, u

    def step(c, n, alpha, beta):
        drho, u, drho_h, u_h = c
        t = n.astype(dtype) * dt
        Dr, Du = rates(drho, u, alpha, beta)
        f = jnp.where(n == 0, 0.5, 1.0).astype(dtype) * dt
        drho_h, u_h = drive(drho_h + f * Dr, u_h + f * Du, t + 0.5 * dt)
        drho, u = drive(drho_h + 0.5 * dt * Dr, u_h + 0.5 * dt * Du, t + dt)
        return (drho, u, drho_h, u_h), None

    @jax.jit
    def run(alpha, beta):
        d0, u0 = drive(jnp.zeros(N, dtype), jnp.zeros(N, dtype), jnp.zeros((), dtype))
        c, _ = jax.lax.scan(lambda c, n: step(c, n, alpha, beta), (d0, u0, d0, u0),
                            jnp.arange(scene.n_steps, dtype=jnp.int32))
        return c0**2 * c[0]

    return run


def time_baseline(scene, repeats):
    """(straightforward s, jaxsph s, speed-up, max |p - p_jaxsph| / max |p|): the
    straightforward stencil and jaxsph's program timed interleaved, the
    speed-up the median of the rounds' ratios."""
    import jax.numpy as jnp
    import numpy as np

    a, b = jnp.asarray(scene.alpha, scene.dtype), jnp.asarray(scene.beta, scene.dtype)
    p = default_params(scene)
    progs = {"straightforward": (compile_fn(straightforward_stencil(scene), (a, b))[0], (a, b)),
             "jaxsph": (compile_fn(compiled(scene).fn, (p,))[0], (p,))}
    times, outs = time_interleaved(progs, max(3, repeats))
    med = medians(times)
    ref = np.asarray(outs["jaxsph"].final.p)
    diff = float(np.max(np.abs(np.asarray(outs["straightforward"]) - ref)) / np.max(np.abs(ref)))
    return med["straightforward"], med["jaxsph"], paired_ratio(times, "straightforward", "jaxsph"), diff


def time_scene(scene, repeats):
    compile_s, med, _, _ = time_compiled(compiled(scene).fn, (default_params(scene),), repeats)
    m = make_model(scene)
    return dict(compile_s=compile_s, run_s=med, n_particles=m.lattice.n, n_steps=scene.n_steps,
                particle_steps_per_s=m.lattice.n * scene.n_steps / med,
                pair_interactions_per_s=m.pairs.n_pairs * scene.n_steps / med)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", default="bench")
    ap.add_argument("--quick", action="store_true", help="shortened scenes (end time / 10)")
    ap.add_argument("--quiet", action="store_true")
    a = ap.parse_args(argv)
    cases = []
    for preset in ("propagation", "interference"):
        for moving in (False, True):
            for visc in (False, True):
                for dtype in ("float64", "float32"):
                    cases.append((preset, moving, visc, dtype, "auto"))
    cases.append(("propagation", False, True, "float64", "general"))
    for preset in ("pulse3d", "room3d"):  # 3D: the offsets as the loop, fixed particles' sums in blocks
        for moving in (False, True):
            cases.append((preset, moving, True, "float64", "auto"))
    rows = []
    t_start = time.perf_counter()
    for k, (preset, moving, visc, dtype, path) in enumerate(cases):
        kw = dict(moving=moving, dtype=dtype, pair_path=path)
        if visc:
            kw.update(alpha=0.05, beta=0.5)
        sc = js.PRESETS[preset](**kw)
        if a.quick:
            sc = sc.replace(end_time=sc.end_time / 10, snapshots=())
        r = time_scene(sc, a.repeats)
        r.update(scene=preset, moving=moving, viscosity="monaghan" if visc else "off", dtype=dtype, pair_path=path)
        rows.append(r)
        if not a.quiet:
            el = time.perf_counter() - t_start
            print(f"[{k + 1}/{len(cases)}] {preset} {'moving' if moving else 'fixed'} visc={'on' if visc else 'off'} "
                  f"{dtype} {path}: compile {r['compile_s']:.2f} s, run {r['run_s']:.3f} s "
                  f"({el / (k + 1) * (len(cases) - k - 1):.0f} s left)", file=sys.stderr, flush=True)
    machine = machine_name()
    lines = [f"Machine: {machine}; median of {a.repeats} runs (absolute seconds follow the machine's speed "
             "of the moment; the ratios below are interleaved).", "",
             "| scene | particles | steps | motion | viscosity | dtype | pairs | compile s | run s | particle-steps/s | "
             "pair interactions/s |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['scene']} | {r['n_particles']} | {r['n_steps']} | {'moving' if r['moving'] else 'fixed'} | "
                     f"{r['viscosity']} | {r['dtype']} | "
                     f"{r['pair_path']} | {r['compile_s']:.2f} | {r['run_s']:.3f} | {r['particle_steps_per_s']:.3g} | "
                     f"{r['pair_interactions_per_s']:.3g} |")
    lat = js.propagation(alpha=0.05, beta=0.5, moving=False)
    if a.quick:
        lat = lat.replace(end_time=lat.end_time / 10, snapshots=())
    gen_sc = lat.replace(pair_path="general")
    pl, pg = default_params(lat), default_params(gen_sc)
    gt, _ = time_interleaved({"lattice": (compile_fn(compiled(lat).fn, (pl,))[0], (pl,)),
                              "general": (compile_fn(compiled(gen_sc).fn, (pg,))[0], (pg,))}, max(3, a.repeats))
    gen_ratio = paired_ratio(gt, "general", "lattice")
    lines += ["", f"General pair path / lattice fast path (propagation, fixed, viscous, float64, interleaved): "
                  f"{gen_ratio:.2f}x the run time", "",
              "Against the straightforward stencil (scripts/bench.py: straightforward_stencil), interleaved in one "
              "process (the speed-up is the median of the rounds' ratios), propagation, fixed, viscous:", "",
              "| dtype | straightforward s | jaxsph s | speed-up | max rel. difference of p |", "|---|---|---|---|---|"]
    baseline = []
    for dtype in ("float64", "float32"):
        sc = js.propagation(alpha=0.05, beta=0.5, moving=False, dtype=dtype)
        if a.quick:
            sc = sc.replace(end_time=sc.end_time / 10, snapshots=())
        t_b, t_j, speedup, diff = time_baseline(sc, a.repeats)
        baseline.append(dict(dtype=dtype, straightforward_s=t_b, jaxsph_s=t_j, speedup=speedup, max_rel_diff=diff))
        lines.append(f"| {dtype} | {t_b:.3f} | {t_j:.3f} | {speedup:.2f}x | {diff:.1e} |")
    print(write_report(a.out, "bench", lines, dict(machine=machine, rows=rows, baseline=baseline, general_over_lattice=gen_ratio)))


if __name__ == "__main__":
    main()
