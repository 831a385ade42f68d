"""One report of the benchmarks on whatever device JAX finds (a GPU when one
is present, else the CPU), in a few minutes:

    python scripts/gpu_check.py [--budget 280] [--out gpu_check]

Parts, each the named script in a child process at its quick settings, in
order, each given what is left of ``--budget`` seconds (a part that runs out
is reported as such and the next starts):

1. the README's benchmark rows (``bench.py --quick``);
2. the 2D/3D pair rates (``bench_nd.py --quick``);
3. the tuning devices' A/B (``tuning_ab.py``, a short run);
4. the lanes, vmap against threads (``sweep_bench.py --quick``);
5. compile time against the offsets (``compile_offsets.py --quick``).

Writes OUT/gpu_check.md: the device, then each part's table as its script
wrote it, and its wall time.  Exit 1 when a part failed (its script exited
non-zero); a part the budget cut short is said so in the report.
"""
from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent

PARTS = (
    ("README benchmark rows", "bench.py", ["--quick", "--repeats", "3"], "bench.md"),
    ("2D/3D pair rates", "bench_nd.py", ["--quick", "--repeats", "2"], "bench_nd.md"),
    ("tuning devices A/B", "tuning_ab.py", ["--length", "0.05", "--repeats", "3"], "tuning_ab.md"),
    ("lanes: vmap against threads", "sweep_bench.py", ["--quick", "--repeats", "2"], "sweep_bench.md"),
    ("compile time against offsets", "compile_offsets.py", ["--quick", "--repeats", "2", "--max-unrolled", "70"],
     "compile_offsets.md"),
)


def device_line() -> str:
    out = subprocess.run([sys.executable, "-c", "import jax; d = jax.devices(); "
                          "print(jax.default_backend(), len(d), d[0].device_kind, jax.__version__)"],
                         capture_output=True, text=True, timeout=300)
    if out.returncode != 0:
        return f"(jax did not start: {out.stderr.strip()[-300:]})"
    backend, n, kind, version = out.stdout.split(maxsplit=3)
    return f"{n} x {kind} ({backend}), jax {version.strip()}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--budget", type=float, default=280.0, help="seconds for all parts together")
    ap.add_argument("--out", default="gpu_check")
    ap.add_argument("--only", type=int, nargs="*", help="run these parts only (1-5)")
    ap.add_argument("--quiet", action="store_true")
    a = ap.parse_args(argv)
    out = Path(a.out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    md = ["# jaxsph on this device", "", f"Device: {device_line()}", ""]
    failed = False
    for k, (title, script, args, table) in enumerate(PARTS, 1):
        if a.only and k not in a.only:
            continue
        left = a.budget - (time.perf_counter() - t_start)
        md += [f"## {k}. {title}", ""]
        if left < 10:
            md += [f"Not run: the budget of {a.budget:g} s was spent.", ""]
            continue
        part_dir = out / script.removesuffix(".py")
        t0 = time.perf_counter()
        try:
            r = subprocess.run([sys.executable, str(HERE / script), *args, "--quiet", "--out", str(part_dir)],
                               capture_output=True, text=True, timeout=left, cwd=out)
            took = time.perf_counter() - t0
            path = part_dir / table
            if r.returncode == 0 and path.exists():
                md += [path.read_text().strip(), "", f"(`python scripts/{script} {' '.join(args)}`: {took:.0f} s)", ""]
            else:
                failed = True
                md += [f"`{script}` exited {r.returncode} after {took:.0f} s:", "", "```",
                       (r.stderr or r.stdout).strip()[-1500:], "```", ""]
        except subprocess.TimeoutExpired:
            md += [f"Did not finish in the {left:.0f} s left of the budget.", ""]
        if not a.quiet:
            print(f"{k}. {title}: {time.perf_counter() - t0:.0f} s", flush=True)
    md.append(f"Total: {time.perf_counter() - t_start:.0f} s.")
    sys.path.insert(0, str(HERE.parent))
    from jaxsph.io import atomic_write_text

    atomic_write_text(str(out / "gpu_check.md"), "\n".join(md) + "\n")
    if not a.quiet:
        print("\n".join(md))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
