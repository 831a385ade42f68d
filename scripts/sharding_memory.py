"""Memory and time of one sharded scene against one device (docs/performance.md, "Across devices").

    python scripts/sharding_memory.py [--devices 4]

Forces that many host devices, compiles a 3D pulse of 705k particles (h = 2 dx, 10 steps) on 1,
2, ... devices in both sharded forms (the halo exchange, ``Tuning.halo_exchange``, and the
compiler-partitioned one) and prints XLA's memory analysis of each program (temporaries and
outputs, per device) and the time of one call after its compile.  On a CPU
the host devices share the cores, so the time says nothing of a GPU's.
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

    from jaxsph.solver.tuning import default_tuning

    sc = js.pulse3d(dx=0.05, h=0.1, end_time=0.1 / 340, alpha=0.1, beta=0.5, domain=((-2.2, 2.15),) + ((-2.2, 2.2),) * 2)
    p = js.default_params(sc)
    m = js.make_model(sc)
    print(f"{m.lattice.n} particles ({' x '.join(map(str, m.lattice.shape))}), {len(m.pairs.offsets)} offsets, "
          f"{sc.n_steps} steps")
    print("| devices | form | compile s | run s | temporaries MiB a device | outputs MiB a device |\n|---|---|---|---|---|---|")
    tu = default_tuning(sc)
    d = 1
    while d <= a.devices:
        forms = [("one device", tu)] if d == 1 else [("halo exchange", tu), ("compiler-partitioned", tu.replace(halo_exchange=False))]
        for label, t in forms:
            c = compiled(sc, tuning=t, devices=d)
            t0 = time.perf_counter()
            exe = c.fn.lower(p).compile()
            ct = time.perf_counter() - t0
            t0 = time.perf_counter()
            jax.block_until_ready(exe(p))
            rt = time.perf_counter() - t0
            ma = exe.memory_analysis()
            print(f"| {d} | {label} | {ct:.2f} | {rt:.2f} | {ma.temp_size_in_bytes / 2**20:.0f} | "
                  f"{ma.output_size_in_bytes / 2**20:.0f} |", flush=True)
        d *= 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
