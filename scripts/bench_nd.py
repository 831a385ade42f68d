"""Speed of the 2D and 3D paths: pair interactions per second.

    python scripts/bench_nd.py --out bench_nd            # ~15 min on the project's 2-core VM
    python scripts/bench_nd.py --quick --out bench_nd    # the smallest sizes, two rounds

Scenes: the standing mode in a periodic box (2D and 3D), viscosity on
(alpha_Pi = 0.1, beta_Pi = 0.5), cubic kernel at h = 2 dx (2D: 24 offsets
a particle, each pair once) and h = 1.5 dx (3D: 61), liu integrator, a fixed
number of steps.  Rows: particle counts 1e4 to 1e6, fixed and moving
particles, float64 and float32; the 1D propagation preset's rate beside them
(the same process); the general pair path against the lattice path on the
same 2D scene (interleaved, per-round ratio); compile time and the compiled
program's temporary memory per particle; a 1000 x 1000 scene's time per step.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import jaxsph as js  # noqa: E402
from jaxsph.solver import compiled, default_params, make_model  # noqa: E402
from timing import compile_fn, machine, medians, paired_ratio, progress_printer, time_interleaved, write_report  # noqa: E402


def mode_scene(dim: int, n_side: int, steps: int, **kw):
    dx = 0.1
    h = 0.2 if dim == 2 else 0.15
    L = n_side * dx
    nums = (1, 1) if dim == 2 else (1, 1, 0)
    sc = js.Scene(name=f"mode{dim}d", domain=((0.0, L),) * dim, periodic=True, dx=dx, h=h,
                  mode=js.StandingMode(nums, 1.0), courant=0.04, end_time=1.0, error_P=1.0, viscosity="monaghan",
                  alpha=0.1, beta=0.5, **kw)
    return sc.replace(end_time=steps * sc.courant * h / sc.c0)


def program(sc):
    p = default_params(sc)
    exe, c = compile_fn(compiled(sc).fn, (p,))
    mem = exe.memory_analysis()
    temp = getattr(mem, "temp_size_in_bytes", None) if mem is not None else None
    return exe, (p,), c, temp


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="bench_nd")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--quiet", action="store_true")
    ap.add_argument("--only-ratio", action="store_true", help="the general / lattice ratio alone")
    a = ap.parse_args(argv)
    show = progress_printer(a.quiet)
    reps = 2 if a.quick else a.repeats
    sizes2 = [100] if a.quick else [100, 316, 1000]
    sizes3 = [22] if a.quick else [22, 46]
    data = []

    # the 1D path, for the rate to compare with
    prop = js.propagation(alpha=0.1, beta=0.5, moving=False)
    prop = prop.replace(end_time=prop.end_time / 4)
    cases = [("1D propagation", prop)]
    for dim, sizes in ((2, sizes2), (3, sizes3)):
        for n in sizes:
            steps = 40 if n ** dim >= 10 ** 6 else (100 if n ** dim >= 10 ** 5 else 400)
            steps = steps if dim == 2 else steps // 4
            for moving in (False, True):
                for dtype in ("float64", "float32"):
                    if a.quick and (moving or dtype == "float32") and dim == 3:
                        continue
                    cases.append((f"{dim}D {n}^{dim}", mode_scene(dim, n, steps, moving=moving, dtype=dtype)))
    if a.only_ratio:
        cases = []
    for label, sc in cases:
        exe, args, c, temp = program(sc)
        times, _ = time_interleaved({"run": (exe, args)}, reps)
        t = medians(times)["run"]
        pairs = make_model(sc).pairs.n_pairs
        n = make_model(sc).lattice.n
        row = dict(case=label, particles=n, moving=sc.moving, dtype=sc.dtype, steps=sc.n_steps, run_s=t,
                   compile_s=c, pair_rate=pairs * sc.n_steps / t, step_ms=1e3 * t / sc.n_steps,
                   temp_bytes_per_particle=None if temp is None else temp / n)
        data.append(row)
        show(f"{label} {'moving' if sc.moving else 'fixed'} {sc.dtype}: {row['pair_rate']:.3g} pairs/s")

    # the general pair path against the lattice path, same 2D scene, interleaved
    sc = mode_scene(2, 100, 100)
    progs = {path: program(sc.replace(pair_path=path)) for path in ("lattice", "general")}
    times, _ = time_interleaved({k: (v[0], v[1]) for k, v in progs.items()}, reps + 2)
    ratio = paired_ratio(times, "general", "lattice")
    show(f"general / lattice on 2D 100^2: {ratio:.2f}")

    lines = [f"Machine: {machine()}. Medians of {reps} runs; compile apart.", "",
             "| case | particles | motion | dtype | steps | run s | ms/step | pair interactions/s | compile s | "
             "temp bytes/particle |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in data:
        tb = "" if r["temp_bytes_per_particle"] is None else f"{r['temp_bytes_per_particle']:.0f}"
        lines.append(f"| {r['case']} | {r['particles']} | {'moving' if r['moving'] else 'fixed'} | {r['dtype']} | "
                     f"{r['steps']} | {r['run_s']:.3f} | {r['step_ms']:.2f} | {r['pair_rate']:.3g} | "
                     f"{r['compile_s']:.2f} | {tb} |")
    lines += ["", f"General pair path / lattice path, 2D 100 x 100, fixed, viscous, float64 (median of per-round "
              f"ratios, interleaved): **{ratio:.2f}x**."]
    md = write_report(a.out, "bench_nd", lines, dict(rows=data, general_over_lattice=ratio, machine=machine()))
    print(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
