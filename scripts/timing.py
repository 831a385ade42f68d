"""The benchmarks' one shared helper: compile apart, time interleaved, report.

Every number a benchmark prints is a median over rounds in which the programs
being compared run in turn, so that a change in the machine's speed (±30%
within an hour on the project's VM) falls on all of them alike.
"""
from __future__ import annotations

import json
import platform
import statistics
import time
from pathlib import Path

import jax

from jaxsph.io import atomic_write_text

__all__ = ["compile_fn", "time_interleaved", "medians", "paired_ratio", "machine", "write_report", "progress_printer"]


def compile_fn(fn, args):
    """``(executable, compile seconds)`` of the jitted ``fn`` for ``args``."""
    t0 = time.perf_counter()
    exe = fn.lower(*args).compile()
    return exe, time.perf_counter() - t0


def time_interleaved(executables: dict, repeats: int = 5, progress=None):
    """Run compiled programs in turn for ``repeats`` rounds.  ``executables``:
    key -> (compiled, args).  Returns (key -> list of run seconds, key -> last
    output); ``progress(round, repeats)`` after each round."""
    times = {k: [] for k in executables}
    outputs = {}
    for rep in range(repeats):
        for k, (exe, args) in executables.items():
            t0 = time.perf_counter()
            outputs[k] = jax.block_until_ready(exe(*args))
            times[k].append(time.perf_counter() - t0)
        if progress is not None:
            progress(rep + 1, repeats)
    return times, outputs


def medians(times: dict) -> dict:
    return {k: statistics.median(v) for k, v in times.items()}


def paired_ratio(times: dict, a, b) -> float:
    """The median over rounds of ``time[a] / time[b]`` within each round: robust
    to the machine changing speed between rounds (on the project's VM it
    switches between two speeds a factor 2 apart)."""
    return statistics.median(x / y for x, y in zip(times[a], times[b]))


def machine() -> str:
    return (f"{platform.processor() or platform.machine()}, {jax.device_count()} {jax.default_backend()} device(s), "
            f"jax {jax.__version__}")


def write_report(out_dir, stem: str, lines, data) -> str:
    """``OUT/stem.md`` (the markdown ``lines``) and ``OUT/stem.json`` (``data``),
    each written atomically.  Returns the markdown."""
    md = "\n".join(lines) + "\n"
    atomic_write_text(Path(out_dir) / f"{stem}.md", md)
    atomic_write_text(Path(out_dir) / f"{stem}.json", json.dumps(data, indent=1))
    return md


def progress_printer(quiet: bool):
    """``show(label)``: one line on stderr with the time since the start, or None when quiet."""
    import sys

    if quiet:
        return lambda label: None
    t0 = time.perf_counter()
    return lambda label: print(f"  {label} ({time.perf_counter() - t0:.0f} s)", file=sys.stderr, flush=True)


def report_args(doc: str, default_out: str, argv=None, repeats: int | None = None, extra=None):
    """The report scripts' common command line (``--out DIR``, ``--quick``,
    ``--quiet``, and ``--repeats N`` when ``repeats`` gives its default;
    ``extra(parser)`` adds a script's own options): returns ``(args, show)``
    with ``args.out`` created and ``show`` from :func:`progress_printer`."""
    import argparse

    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("--out", default=default_out)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--quiet", action="store_true")
    if repeats is not None:
        ap.add_argument("--repeats", type=int, default=repeats, help="interleaved rounds timed")
    if extra is not None:
        extra(ap)
    a = ap.parse_args(argv)
    if repeats is not None and a.repeats < 1:
        ap.error(f"--repeats: got {a.repeats}; expected an integer >= 1")
    Path(a.out).mkdir(parents=True, exist_ok=True)
    return a, progress_printer(a.quiet)
