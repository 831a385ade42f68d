"""Memory and time of one sharded scene against one device (docs/performance.md, "Across devices").

    python scripts/sharding_memory.py [--devices 4]

Forces that many host devices, compiles a 3D pulse of 705k particles (h = 2 dx, 10 steps) on 1,
2, ... devices and prints XLA's memory analysis of each program (temporaries, per device) and the
time of one call.  On a CPU the host devices share the cores, so the time says nothing of a GPU's.
"""
from __future__ import annotations

import argparse
import os
import sys
import time


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--devices", type=int, default=4)
    a = ap.parse_args(argv)
    os.environ["XLA_FLAGS"] = f"--xla_force_host_platform_device_count={a.devices}"
    import jax

    jax.config.update("jax_enable_x64", True)
    import jaxsph as js
    from jaxsph.solver.api import compiled

    sc = js.pulse3d(dx=0.05, h=0.1, end_time=0.1 / 340, alpha=0.1, beta=0.5)
    p = js.default_params(sc)
    print(f"{js.make_model(sc).lattice.n} particles, {sc.n_steps} steps")
    print("| devices | compile s | run s | temporaries MiB |\n|---|---|---|---|")
    d = 1
    while d <= a.devices:
        c = compiled(sc, devices=d)
        t = time.perf_counter()
        exe = c.fn.lower(p).compile()
        ct = time.perf_counter() - t
        t = time.perf_counter()
        jax.block_until_ready(exe(p))
        rt = time.perf_counter() - t
        print(f"| {d} | {ct:.2f} | {rt:.2f} | {exe.memory_analysis().temp_size_in_bytes / 2**20:.0f} |", flush=True)
        d *= 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
