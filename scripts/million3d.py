"""A million particles in 3D on this machine: a 100^3 radial pulse at
h = 2 dx (cubic, 128 lattice offsets, the loop in the program), a few steps.

    python scripts/million3d.py [--side 100] [--steps 4] [--repeats 1] [--out million3d]

Runs in a fresh process (float64, fixed particles, progress off): compile
time, the time per step (median of ``--repeats`` calls after the first), the
peak resident memory (``ru_maxrss``, the whole process) against the scene's
own estimate, and the error against the theory at the end.  Writes
OUT/million3d.md and .json.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

CHILD = r"""
import json, resource, sys, warnings
import jax
jax.config.update("jax_enable_x64", True)
import jaxsph as js
warnings.simplefilter("ignore")
side, steps, repeats = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3])
dx = 0.05
half = side * dx / 2
sc = js.pulse3d(dx=dx, h=2 * dx, domain=((-half, half - dx),) * 3, end_time=steps * 0.1 * 2 * dx / 340.0)  # C = 0.1
model = js.make_model(sc)
res, t = js.simulate_timed(sc, repeats=repeats)
print(json.dumps(dict(particles=model.lattice.n, offsets=len(model.pairs.offsets), pairs=model.pairs.n_pairs,
                      steps=sc.n_steps, compile_s=t.compile_s, step_s=t.run_s / sc.n_steps,
                      first_step_s=t.first_run_s / sc.n_steps, peak=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024,
                      estimate=sc.memory_estimate()["bytes"], rms=js.evaluate(sc, res)["rms"])))
"""


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--side", type=int, default=100, help="particles along each axis (at least 70: the box holds the pulse)")
    ap.add_argument("--steps", type=int, default=4)
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--out", default="million3d")
    ap.add_argument("--quiet", action="store_true")
    a = ap.parse_args(argv)
    os.makedirs(a.out, exist_ok=True)
    env = {k: v for k, v in os.environ.items() if not k.startswith(("JAX_COMPILATION_CACHE", "JAX_PERSISTENT_CACHE"))}
    out = subprocess.run([sys.executable, "-c", CHILD, str(a.side), str(a.steps), str(a.repeats)],
                         capture_output=True, text=True, env=dict(env, JAX_PLATFORMS="cpu"), timeout=3600)
    if out.returncode != 0:
        print(out.stderr[-3000:], file=sys.stderr)
        return 1
    r = json.loads(out.stdout.strip().splitlines()[-1])
    md = ["| particles | offsets | pairs | steps | compile (s) | s a step | first call, s a step | peak RSS (GiB) | "
          "estimate (GiB) | RMS error (Pa) |",
          "|---|---|---|---|---|---|---|---|---|---|",
          f"| {r['particles']} | {r['offsets']} | {r['pairs']} | {r['steps']} | {r['compile_s']:.2f} | {r['step_s']:.2f} | "
          f"{r['first_step_s']:.2f} | {r['peak'] / 2**30:.2f} | {r['estimate'] / 2**30:.2f} | {r['rms']:.3e} |"]
    from jaxsph.io import atomic_write_text

    atomic_write_text(os.path.join(a.out, "million3d.md"), "\n".join(md) + "\n")
    atomic_write_text(os.path.join(a.out, "million3d.json"), json.dumps(r, indent=1))
    print("\n".join(md))
    return 0


if __name__ == "__main__":
    sys.exit(main())
