"""What progress costs a run: the same run timed quiet and with progress
(the CLI's Progress writing to a buffer), interleaved, medians.

    python scripts/progress_cost.py [--rounds 10] [--quick]

Rows: the advised propagation settings (69 steps), the propagation preset at
end times giving 69 to 16,346 steps, and 2D runs long enough to report.
"reporting" says whether the progress program calls the host at all (a run
expected to end before its first report compiles the quiet program: then
the two columns time the same program, and their ratio is the noise).
"""
from __future__ import annotations

import argparse
import io
import os
import statistics
import sys

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

from jaxsph import scene as S  # noqa: E402
from jaxsph.cli import Progress  # noqa: E402
from jaxsph.solver import default_params  # noqa: E402
from jaxsph.solver.api import _call, compiled  # noqa: E402


def cases(quick: bool):
    adv = dict(dx=0.32, h=0.64, kernel="cubic", integrator="symplectic", courant=1.913, moving=False,
               dtype="float32")
    yield "propagation, advised settings (float32)", S.propagation(**adv)
    base = S.propagation(moving=False, viscosity="monaghan", alpha=0.05, beta=0.5)
    for steps in ((69, 2000, 16346) if quick else (69, 500, 2000, 8000, 16346)):
        yield "propagation, fixed, viscous", base.replace(end_time=base.end_time * steps / base.n_steps)
    p2 = S.PRESETS["propagation2d"](moving=False)
    yield "propagation2d, fixed", p2.replace(end_time=p2.end_time / (4 if quick else 1))
    if not quick:
        yield "pulse2d, fixed", S.PRESETS["pulse2d"](moving=False)


def measure(scene, rounds: int):
    p = default_params(scene)
    cq, cp = compiled(scene), compiled(scene, with_progress=True)
    eq, ep = cq.fn.lower(p).compile(), cp.fn.lower(p).compile()
    tq, tp = [], []
    _call(cq, eq, p, None, scene.n_steps)  # the first calls, apart
    _call(cp, ep, p, None, scene.n_steps)
    for r in range(rounds):
        order = ((cq, eq, tq, False), (cp, ep, tp, True))
        for c, e, ts, loud in (order if r % 2 == 0 else order[::-1]):  # ABBA: neither goes first always
            prog = Progress(False, stream=io.StringIO()) if loud else None
            fn = None if prog is None else (lambda d, n, pr=prog: pr.update(d, n))
            ts.append(_call(c, e, p, fn, scene.n_steps)[1])  # the call's own seconds, as jaxsph run reports
    ratios = sorted(b / a for a, b in zip(tq, tp))
    return statistics.median(tq), statistics.median(tp), statistics.median(ratios), cp.reporter is not None


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=10)
    ap.add_argument("--quick", action="store_true")
    a = ap.parse_args(argv)
    print("| run | steps | reporting | quiet (s) | with progress (s) | ratio (median of rounds) |")
    print("|---|---|---|---|---|---|")
    worst = 0.0
    for label, sc in cases(a.quick):
        q, w, ratio, rep = measure(sc, a.rounds)
        worst = max(worst, ratio)
        print(f"| {label} | {sc.n_steps} | {'yes' if rep else 'no'} | {q:.4g} | {w:.4g} | {ratio:.3f} |", flush=True)
    print(f"\nworst ratio {worst:.3f} ({a.rounds} rounds, each pair in alternating order after both first calls; "
          f"{jax.devices()[0].device_kind})")


if __name__ == "__main__":
    main()
