"""What each performance device of jaxsph.solver.tuning buys: every program
with all devices on, against the same program with one device off,
interleaved in one process (medians of ``--repeats`` rounds).

    python scripts/tuning_ab.py [--length 0.25] [--repeats 5] [--out tuning_ab] [--quiet]

Scenarios: the propagation preset (a ``--length`` fraction of its end time),
viscous, fixed and moving particles, float64 and float32, the forward run and
the forward-mode value + gradient in α_Π and β_Π; the general pair path on
the same scene; pulse3d fixed and moving (its offsets as the loop) for the
devices that act on it.  A ratio above 1 is the device's gain (time without it / time
with it).  Writes OUT/tuning_ab.md and .json.
"""
from __future__ import annotations

import argparse
import sys

import jax

jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp  # noqa: E402

import jaxsph as js  # noqa: E402
from jaxsph.calibration import gradient_tuning  # noqa: E402
from jaxsph.solver import default_tuning, make_run  # noqa: E402
from timing import compile_fn, machine, medians, paired_ratio, progress_printer, time_interleaved, write_report  # noqa: E402

#: device -> (the value that switches it off, the scenarios it acts on)
DEVICES = {
    "store_rates": (False, ("fixed f64", "fixed f32", "moving f64", "grad fixed", "grad moving", "general f64")),
    "store_pairs_max": (0, ("fixed f64", "fixed f32", "moving f64", "grad fixed", "grad moving")),
    "in_branch": (False, ("fixed f64", "fixed f32", "moving f64", "grad fixed", "grad moving")),
    "tangents_in_branch": (False, ("grad fixed",)),
    "literal_separations": (False, ("fixed f64", "fixed f32", "grad fixed")),
    "pad_multiple": (1, ("fixed f64", "fixed f32", "moving f64", "grad fixed")),
    "unroll": (1, ("fixed f64", "fixed f32")),
    "newton_reciprocal": (False, ("fixed f64", "fixed f32", "moving f64", "grad fixed", "3D fixed f64",
                                  "3D moving f64")),
    "dense_drive_max": (0, ("fixed f64", "fixed f32", "moving f64", "interference f64")),
    "polynomial_gradients": (False, ("moving f64", "grad moving")),
}


def scenarios(length: float):
    base = js.propagation(alpha=0.03, beta=0.5)
    base = base.replace(end_time=base.end_time * length)
    return {
        "fixed f64": (base.replace(moving=False), "run"),
        "fixed f32": (base.replace(moving=False, dtype="float32"), "run"),
        "moving f64": (base, "run"),
        "grad fixed": (base.replace(moving=False), "grad"),
        "grad moving": (base, "grad"),
        "general f64": (base.replace(moving=False, pair_path="general"), "run"),
        "interference f64": (js.interference(alpha=0.03, beta=0.5, moving=False, snapshots=(),
                                             end_time=0.15 * length), "run"),
        # pulse3d (91,125 particles, 61 offsets: the offsets as the loop), 14 steps at --length 0.25
        "3D fixed f64": (js.pulse3d(alpha=0.1, beta=0.5, snapshots=(), end_time=max(0.0024 * length, 5e-5)), "run"),
        "3D moving f64": (js.pulse3d(alpha=0.1, beta=0.5, snapshots=(), moving=True,
                                     end_time=max(0.0024 * length, 5e-5)), "run"),
    }


def program(scene, kind, tuning):
    p = js.default_params(scene)
    if kind == "run":
        return compile_fn(jax.jit(make_run(scene, tuning=tuning)), (p,))[0], (p,)
    loss = js.make_loss(scene, tuning=tuning)
    th = jnp.asarray([p.alpha, p.beta])

    def vg(t):
        return jax.vmap(lambda v: jax.jvp(lambda z: loss(z[0], z[1]), (t,), (v,)))(jnp.eye(2, dtype=t.dtype))

    return compile_fn(jax.jit(vg), (th,))[0], (th,)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--length", type=float, default=0.25, help="fraction of the preset's end time")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--out", default="tuning_ab")
    ap.add_argument("--quiet", action="store_true")
    a = ap.parse_args(argv)
    show = progress_printer(a.quiet)
    rows = []
    for name, (sc, kind) in scenarios(a.length).items():
        on = gradient_tuning(sc, "forward") if kind == "grad" else default_tuning(sc)
        progs = {"all on": program(sc, kind, on)}
        for dev, (off, where) in DEVICES.items():
            if name in where and getattr(on, dev) != off:
                progs[dev] = program(sc, kind, on.replace(**{dev: off}))
        show(f"{name}: {len(progs)} programs compiled")
        times = time_interleaved(progs, a.repeats)[0]
        med = medians(times)
        for dev in progs:
            if dev != "all on":
                rows.append(dict(scenario=name, device=dev, on_s=med["all on"], off_s=med[dev],
                                 gain=paired_ratio(times, dev, "all on")))
        show(f"{name}: all on {med['all on']:.3f} s")
    lines = [f"Machine: {machine()}; propagation preset at {a.length:g} of its end time, viscous; "
             f"medians of {a.repeats} interleaved rounds; the gain is the median of the rounds' ratios.", "",
             "| scenario | device switched off | s with all on | s without it | gain (without / with) |",
             "|---|---|---|---|---|"]
    lines += [f"| {r['scenario']} | {r['device']} | {r['on_s']:.3f} | {r['off_s']:.3f} | {r['gain']:.2f} |" for r in rows]
    print(write_report(a.out, "tuning_ab", lines, rows))


if __name__ == "__main__":
    sys.exit(main())
