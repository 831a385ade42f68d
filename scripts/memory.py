"""Peak memory of real runs against the scene's own estimate
(``Scene.memory_estimate``), in 1D, 2D and 3D.

    python scripts/memory.py [--quick] [--repeats N] [--out memory]

Exits 1 if an estimate is off by more than 1.5x either way (for runs that
peak above 100 MiB: below it the allocator's own spread decides the ratio).
Each case runs in a fresh process (compile and run, float64, fixed particles
as the presets are, progress off).  The process first imports jax and jaxsph
and runs a tiny scene, then hands the heap it freed back to the system
(``malloc_trim``); its resident memory then (``VmRSS``, the live memory of
the imports) is subtracted from the process's peak (``ru_maxrss``) after the
case.  Without the trim the case reuses whatever the tiny run left freed in
the heap, and how much that is depends on what else runs on the machine (the
2D pulse at dx = 0.05 measured 101-155 MiB; with it 178-193 MiB over five
runs, alone and beside a busy core).  With
``--repeats N`` each case runs in N processes and the median is kept.
Writes OUT/memory.md and memory.json.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

NOISE_FLOOR = 100 * 2**20
CHILD = r"""
import ctypes, ctypes.util, gc, json, resource, sys, warnings
import jax
jax.config.update("jax_enable_x64", True)
import jaxsph as js
warnings.simplefilter("ignore")
def rss():
    with open("/proc/self/status") as f:
        return next(int(l.split()[1]) * 1024 for l in f if l.startswith("VmRSS:"))
tiny = js.simulate(js.PRESETS["pulse"](end_time=0.001, moving=False), check=False)
jax.block_until_ready(tiny.final.p)
del tiny
gc.collect()
ctypes.CDLL(ctypes.util.find_library("c")).malloc_trim(0)  # hand freed heap back: "before" is live memory
before = rss()
name, kw = sys.argv[1], json.loads(sys.argv[2])
sc = js.PRESETS[name](**kw)
model = js.make_model(sc)
res = js.simulate(sc, check=False)
jax.block_until_ready(res.final.p)
print(json.dumps(dict(peak=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024, before=before,
                      n=model.lattice.n, pairs=model.pairs.n_pairs, offsets=len(model.pairs.offsets),
                      estimate=sc.memory_estimate()["bytes"])))
"""


def cases(quick: bool):
    one = (0.0005,) if quick else (0.002, 0.001, 0.0005)  # quick: the cases above NOISE_FLOOR
    for dx in one:
        yield "1D propagation", "propagation", dict(dx=dx, h=3.25 * dx, moving=False, end_time=0.0005)
    for dx in ((0.05, 0.035) if quick else (0.1, 0.05, 0.035)):
        yield "2D pulse2d", "pulse2d", dict(dx=dx, h=2 * dx, end_time=0.0005)
    for dx, r in (((0.05, 3),) if quick else ((0.05, 3), (0.035, 3), (0.05, 4))):  # past 48 offsets: the loop
        yield f"2D pulse2d, h = {r} dx", "pulse2d", dict(dx=dx, h=r * dx, end_time=0.0005)
    for dx in ((0.1,) if quick else (0.1, 0.07, 0.055)):
        yield "3D pulse3d, h = 1.5 dx", "pulse3d", dict(dx=dx, h=1.5 * dx, end_time=0.0001)
    if not quick:
        yield "3D pulse3d, h = 1.25 dx", "pulse3d", dict(dx=0.07, h=0.0875, end_time=0.0001)
        yield "3D pulse3d, h = 2 dx", "pulse3d", dict(dx=0.08, h=0.16, end_time=0.0001)
        yield "3D pulse, 65^3, h = 2 dx", "pulse3d", dict(dx=0.08, h=0.16, end_time=0.0001,
                                                          domain=((-2.56, 2.56),) * 3)


def measure(name, kw):
    # a user's run has no persistent compilation cache: writing an entry (as the
    # test suite's cache would) serialises the executable and adds to the peak
    env = {k: v for k, v in os.environ.items() if not k.startswith(("JAX_COMPILATION_CACHE", "JAX_PERSISTENT_CACHE"))}
    out = subprocess.run([sys.executable, "-c", CHILD, name, json.dumps(kw)], capture_output=True, text=True,
                         env=dict(env, JAX_PLATFORMS="cpu"), timeout=1800)
    if out.returncode != 0:
        raise RuntimeError(out.stderr[-2000:])
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", default="memory")
    ap.add_argument("--repeats", type=int, default=1, help="processes per case; the median is kept")
    ap.add_argument("--quiet", action="store_true")
    a = ap.parse_args(argv)
    if a.repeats < 1:
        ap.error(f"--repeats: got {a.repeats}; expected an integer >= 1")
    os.makedirs(a.out, exist_ok=True)
    rows = []
    for label, name, kw in cases(a.quick):
        runs = sorted((measure(name, kw) for _ in range(a.repeats)), key=lambda r: r["peak"] - r["before"])
        m = runs[len(runs) // 2]
        m.update(label=label, kw=kw, measured=m["peak"] - m["before"], all_measured=[r["peak"] - r["before"] for r in runs])
        rows.append(m)
        if not a.quiet:
            print(f"{label} {kw}: {m['n']} particles, {m['pairs']} pairs, measured {m['measured'] / 2**20:.0f} MiB, "
                  f"estimate {m['estimate'] / 2**20:.0f} MiB ({m['estimate'] / max(m['measured'], 1):.2f}x)",
                  flush=True)
    md = ["| case | particles | offsets | pairs | measured peak (MiB) | estimate (MiB) | estimate / measured |",
          "|---|---|---|---|---|---|---|"]
    md += [f"| {r['label']}, dx = {r['kw']['dx']:g} | {r['n']} | {r['offsets']} | {r['pairs']} | "
           f"{r['measured'] / 2**20:.0f} | {r['estimate'] / 2**20:.0f} | {r['estimate'] / max(r['measured'], 1):.2f} |"
           for r in rows]
    base = sorted(r["before"] for r in rows)[len(rows) // 2]
    md.append(f"\nResident before the case (jax, jaxsph, a tiny 1D run; median): {base / 2**20:.0f} MiB, subtracted.")
    from jaxsph.io import atomic_write_text

    atomic_write_text(os.path.join(a.out, "memory.md"), "\n".join(md) + "\n")
    atomic_write_text(os.path.join(a.out, "memory.json"), json.dumps(dict(baseline=base, rows=rows), indent=1))
    print("\n".join(md))
    # below NOISE_FLOOR the allocator's own spread decides the ratio
    off = [r for r in rows if r["measured"] >= NOISE_FLOOR and not 1 / 1.5 <= r["estimate"] / r["measured"] <= 1.5]
    if off:
        which = "; ".join(f"{r['label']}, dx = {r['kw']['dx']:g}: estimate {r['estimate'] / 2**20:.0f} MiB, "
                          f"measured {r['measured'] / 2**20:.0f} MiB (resident before {r['before'] / 2**20:.0f} MiB)" for r in off)
        print(f"{len(off)} estimates off by more than 1.5x ({which})", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
