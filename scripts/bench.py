"""Benchmark the presets: compile time, median run time, particle-steps and
pair interactions per second, for fixed/moving particles, viscosity off/on,
float64/float32, and the general pair path against the 1D lattice fast path.

    python scripts/bench.py [--repeats 3] [--out bench] [--quick] [--quiet]

Writes ``OUT/bench.json`` and ``OUT/bench.md`` (atomically) and prints the table.
"""
from __future__ import annotations

import argparse
import json
import platform
import sys
import time

import jax

jax.config.update("jax_enable_x64", True)

import jaxsph as js  # noqa: E402
from jaxsph.cost import time_compiled  # noqa: E402
from jaxsph.io import atomic_write_text  # noqa: E402
from jaxsph.solver import _compiled, default_params, make_model, static_key  # noqa: E402


def time_scene(scene, repeats):
    compile_s, med, _, _ = time_compiled(_compiled(static_key(scene), False), (default_params(scene),), repeats)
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
    machine = f"{platform.processor() or platform.machine()}, {jax.device_count()} {jax.default_backend()} device(s), " \
              f"jax {jax.__version__}"
    lines = [f"Machine: {machine}; median of {a.repeats} runs.", "",
             "| scene | particles | viscosity | dtype | pairs | compile s | run s | particle-steps/s | pair interactions/s |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['scene']} | {'moving' if r['moving'] else 'fixed'} | {r['viscosity']} | {r['dtype']} | "
                     f"{r['pair_path']} | {r['compile_s']:.2f} | {r['run_s']:.3f} | {r['particle_steps_per_s']:.3g} | "
                     f"{r['pair_interactions_per_s']:.3g} |")
    base = next(r for r in rows if r["scene"] == "propagation" and not r["moving"] and r["viscosity"] == "monaghan"
                and r["dtype"] == "float64" and r["pair_path"] == "auto")
    gen = rows[-1]
    lines += ["", f"General pair path / lattice fast path (propagation, fixed, viscous, float64): "
                  f"{gen['run_s'] / base['run_s']:.2f}x the run time"]
    md = "\n".join(lines) + "\n"
    atomic_write_text(f"{a.out}/bench.md", md)
    atomic_write_text(f"{a.out}/bench.json", json.dumps(dict(machine=machine, rows=rows), indent=1))
    print(md)


if __name__ == "__main__":
    main()
