"""Lanes of a sweep by each strategy, interleaved in one process.

    python scripts/sweep_bench.py [--repeats 3] [--quick] [--out sweep_bench] [--quiet]

Cases (propagation unless named, viscous, a quarter of its end time):
8 α_Π lanes with fixed particles in float64 and float32, with moving
particles, on the 2D propagation preset; 4 Courant lanes C = 0.02..0.08
(lanes of different length).  Every strategy of ``jaxsph.sweep`` runs each
case once to compile, then in turn with the others for ``--repeats`` rounds;
each is quoted as the median over rounds of its time over the sequential
one's in the same round.  Then two child processes: the batched program
against lone lanes on one core (``os.sched_setaffinity``: the cost
``LANE_COST.vmap_one_core`` stands on), and lanes per second on one and on
two forced host devices (sharded vmap).
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

import jax

jax.config.update("jax_enable_x64", True)
import jaxsph as js  # noqa: E402
from timing import machine, paired_ratio, progress_printer, write_report  # noqa: E402
from jaxsph.solver.lanes import batches, host_cores, makespan  # noqa: E402
from jaxsph.sweeps import sweep  # noqa: E402

ALPHAS = [0.01 * k for k in range(1, 9)]
STRATS = ("sequential", "parallel", "vmap")


def cases(quick: bool):
    f = 0.04 if quick else 0.25
    prop = js.propagation(moving=False)
    prop = prop.replace(end_time=prop.end_time * f)
    p2 = js.propagation2d()
    p2 = p2.replace(end_time=p2.end_time * f * (0.5 if quick else 1.0))
    return [
        ("8 alpha lanes, fixed, float64", prop, dict(alpha=ALPHAS, beta=[0.5])),
        ("8 alpha lanes, fixed, float32", prop.replace(dtype="float32"), dict(alpha=ALPHAS, beta=[0.5])),
        ("8 alpha lanes, moving, float64", prop.replace(moving=True), dict(alpha=ALPHAS, beta=[0.5])),
        ("8 alpha lanes, 2D propagation, float64", p2, dict(alpha=ALPHAS, beta=[0.5])),
        ("4 courant lanes 0.02..0.08, fixed, float64", prop.replace(viscosity="monaghan", alpha=0.05, beta=0.5),
         dict(courant=[0.02, 0.04, 0.06, 0.08])),
    ]


def timed(sc, kw, strategy):
    import time

    t0 = time.perf_counter()
    rows = sweep(sc, strategy=strategy, **kw)
    return time.perf_counter() - t0, rows


def bench(label, sc, kw, repeats, say):
    for s in STRATS + ("auto",):  # compile
        _, rows = timed(sc, kw, s)
        if s == "auto":
            auto = rows[0]["strategy"]
        if s == "sequential":
            ref = [r["eps_pre"] for r in rows]
    times = {s: [] for s in STRATS}
    for rep in range(repeats):
        for s in STRATS:
            t, rows = timed(sc, kw, s)
            times[s].append(t)
            worst = max(abs(r["eps_pre"] - e) / abs(e) for r, e in zip(rows, ref))
            assert worst < (1e-4 if sc.dtype == "float32" else 1e-11), (label, s, worst)
        say(f"{label}: round {rep + 1} of {repeats}")
    counts = [r["n_steps"] for r in rows]
    return summary(label, rows[0]["n_particles"], counts, times, auto)


def summary(label, n_particles, counts, times, auto):
    """A case's row: ratios to sequential, masked waste, and the per-lane-step
    costs they imply (what ``LANE_COST`` is the median of)."""
    bs = batches(counts)
    run = sum(len(b) * counts[b[0]] for b in bs)
    med = {s: sorted(v)[len(v) // 2] for s, v in times.items()}
    ratio = {s: paired_ratio(times, s, "sequential") for s in times}
    out = dict(case=label, lanes=len(counts), n_particles=n_particles, steps=max(counts),
               sequential_s=med["sequential"], masked_waste=run / sum(counts) - 1, auto=auto,
               fastest=min(ratio, key=ratio.get), lanes_per_s={s: len(counts) / med[s] for s in times}, **ratio)
    out["cost_vmap"] = ratio["vmap"] * sum(counts) / run
    if "parallel" in ratio:
        out["cost_parallel"] = ratio["parallel"] * sum(counts) / makespan(counts, host_cores())
    return out


def bench_gradients(sc, repeats, say):
    """4 calibration starts' value and gradient (forward mode, α_Π and β_Π) by each strategy."""
    import time

    from jaxsph.calibration import value_and_grad_lanes

    pts = [(0.0, 0.5), (0.1, 0.0), (0.05, 2.0), (0.03, 1.0)]
    sc = sc.replace(viscosity="monaghan")

    def timed_vg(s):
        t0 = time.perf_counter()
        out, used = value_and_grad_lanes(sc, pts, strategy=s)
        return time.perf_counter() - t0, out, used

    _, ref, _ = timed_vg("sequential")
    _, _, auto = timed_vg("auto")
    for s in STRATS[1:]:
        timed_vg(s)
    times = {s: [] for s in STRATS}
    for rep in range(repeats):
        for s in STRATS:
            t, out, _ = timed_vg(s)
            times[s].append(t)
            for (v, g), (v1, g1) in zip(out, ref):
                assert abs(float(v) - float(v1)) <= 1e-12 * abs(float(v1)), (s, v, v1)
        say(f"calibration starts: round {rep + 1} of {repeats}")
    return summary("4 calibration starts: value and gradient (forward, alpha and beta), fixed, float64",
                   js.solver.make_model(sc).lattice.n, [sc.n_steps] * len(pts), times, auto)


def child_one_core(quick, repeats):
    """The batched program against lone lanes with this process on one core
    (fixed and moving particles, float64)."""
    os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    return [child(quick, repeats, ("sequential", "vmap"), case=k) for k in (0, 2)]


def child_devices(quick, repeats):
    """Every strategy (vmap sharded over this process's devices) on 8 alpha lanes."""
    return child(quick, repeats, STRATS)


def child(quick, repeats, strats, case=0):
    label, sc, kw = cases(quick)[case]
    for s in strats + ("auto",):
        _, rows = timed(sc, kw, s)
    auto = rows[0]["strategy"]
    times = {s: [] for s in strats}
    for _ in range(repeats):
        for s in strats:
            times[s].append(timed(sc, kw, s)[0])
    out = summary(label, rows[0]["n_particles"], [r["n_steps"] for r in rows], times, auto)
    out["devices"] = len(jax.devices())
    return out


def spawn(flag, quick, repeats, devices=None):
    env = dict(os.environ)
    if devices:
        env["XLA_FLAGS"] = (env.get("XLA_FLAGS", "") + f" --xla_force_host_platform_device_count={devices}").strip()
    cmd = [sys.executable, __file__, flag, "--repeats", str(repeats)] + (["--quick"] if quick else [])
    out = subprocess.run(cmd, capture_output=True, text=True, env=env, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", default="sweep_bench")
    ap.add_argument("--quiet", action="store_true")
    ap.add_argument("--child-one-core", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--child-devices", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.child_one_core:
        print(json.dumps(child_one_core(a.quick, a.repeats)))
        return
    if a.child_devices:
        print(json.dumps(child_devices(a.quick, a.repeats)))
        return
    rows = []
    say = progress_printer(a.quiet)
    for label, sc, kw in cases(a.quick):
        rows.append(bench(label, sc, kw, a.repeats, say))
    rows.append(bench_gradients(cases(a.quick)[0][1], a.repeats, say))
    say("one core, then one and two host devices")
    one = spawn("--child-one-core", a.quick, a.repeats)
    dev1 = spawn("--child-devices", a.quick, a.repeats, devices=1)
    dev2 = spawn("--child-devices", a.quick, a.repeats, devices=2)
    lines = [f"{machine()}, {host_cores()} cores; each strategy's time over the sequential one's in the same round, "
             f"median of {a.repeats} rounds.", "",
             "| lanes | particles | steps | sequential s | parallel / seq | vmap / seq | vmap masked steps | fastest "
             "| auto |", "|---|---|---|---|---|---|---|---|---|"]
    lines += [f"| {r['case']} | {r['n_particles']} | {r['steps']} | {r['sequential_s']:.2f} | {r['parallel']:.2f} | "
              f"{r['vmap']:.2f} | {100 * r['masked_waste']:.0f}% | {r['fastest']} | {r['auto']} |" for r in rows]
    med = lambda v: sorted(v)[len(v) // 2]  # noqa: E731
    cost = dict(vmap_one_core=one[0]["cost_vmap"], vmap_cores=med([r["cost_vmap"] for r in rows]),
                vmap_sharded=dev2["cost_vmap"] * min(2, host_cores()),
                parallel=med([r["cost_parallel"] for r in rows]))
    both = {r["case"]: r for r in rows}
    lines += ["", "| lanes | lone lanes, one core s | lone lanes, both cores free s | vmap / seq on one core |",
              "|---|---|---|---|"]
    lines += [f"| {o['case']} | {o['sequential_s']:.2f} | {both[o['case']]['sequential_s']:.2f} | {o['vmap']:.2f} |"
              for o in one]
    lines += ["",
              "| host devices | sequential lanes/s | parallel lanes/s | vmap lanes/s (sharded on 2) | auto |",
              "|---|---|---|---|---|"]
    lines += [f"| {d['devices']} | {d['lanes_per_s']['sequential']:.2f} | {d['lanes_per_s']['parallel']:.2f} | "
              f"{d['lanes_per_s']['vmap']:.2f} | {d['auto']} |" for d in (dev1, dev2)]
    lines += ["", "Per-lane-step costs these imply (jaxsph.solver.lanes.LANE_COST holds their medians): "
              + ", ".join(f"{k} {v:.2f}" for k, v in cost.items()) + "."]
    print(write_report(a.out, "sweep_bench", lines, dict(cases=rows, one_core=one, devices=[dev1, dev2],
                                                           lane_cost=cost)))


if __name__ == "__main__":
    main()
