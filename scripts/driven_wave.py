"""The propagation scene driven loud (docs/steepening.md, "Driven"): the tables its choices rest on.

    python scripts/driven_wave.py [--out driven_wave] [--quick] [--quiet]

1. the drive, the time step and the viscosity at 5 kPa (Mach 0.043, the linear EOS, Δx = 0.04
   m): the ``riemann`` drive at h/Δx 1.0, 1.3, 2.0, and at Courant 0.15 and 0.25 (also at 500 Pa); the
   study's ``pu`` drive without viscosity (also at Courant 0.05) and with α_Π 0.5, 1 (h = 2Δx);
2. convergence with Δx (0.16 .. 0.02 m, h = Δx): RMS(u − u_exact)/u0, fitted orders;
3. amplitude (0.5, 5, 15 kPa) and the equation of state: how far the linear wave and Fubini's
   series in retarded time are from the exact solution, and how far SPH is.
--quick: the first row only, at Δx = 0.1 m.  Writes OUT/driven_wave.md and .json (atomically).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

from jaxsph import SimulationError  # noqa: E402
from jaxsph.gas.driven import driven, driven_errors, simulate_driven  # noqa: E402
from jaxsph.io import atomic_write_text  # noqa: E402

DRIVES = (dict(eta=1.0), dict(eta=1.3), dict(eta=2.0), dict(eta=1.0, courant=0.15), dict(eta=1.0, courant=0.25),
          dict(eta=1.0, amplitude=500.0, courant=0.15), dict(eta=1.0, amplitude=500.0, courant=0.25),
          dict(eta=1.0, amplitude=500.0), dict(source_drive="pu", eta=1.0), dict(source_drive="pu", eta=2.0, courant=0.05),
          dict(source_drive="pu", eta=2.0, alpha=0.5), dict(source_drive="pu", eta=2.0, alpha=1.0))
SPACINGS = (0.16, 0.08, 0.04, 0.02)
LOUDNESS = (dict(amplitude=500.0), dict(amplitude=5000.0), dict(amplitude=15000.0),
            dict(amplitude=5000.0, eos="isentropic"))


def _row(**kw):
    sc = driven(**kw)
    row = dict(kw, u0=sc.u0, mach=sc.u0 / sc.c0, x_bar=sc.x_bar)
    try:
        e = driven_errors(sc, simulate_driven(sc))
    except SimulationError as err:
        return dict(row, unstable=str(err).split(": ", 1)[1])
    b = e["sensors"][-1] if e["sensors"] else None
    return dict(row, **{k: e[k] for k in ("rms_u", "rms_u_behind", "rms_p", "rms_linear", "rms_fubini", "x_max")},
                sensor=b and b["x"], b2=b and b["harmonics"][1], b2_exact=b and b["harmonics_exact"][1],
                b2_fubini=b and b["harmonics_fubini"][1])


def _setting(r):
    return ", ".join(f"{k} {r[k]:g}" if isinstance(r[k], float) else f"{k} {r[k]}"
                     for k in ("source_drive", "eos", "amplitude", "dx", "eta", "courant", "alpha") if k in r) or "default"


def _fmt(r):
    if "unstable" in r:
        return f"| {_setting(r)} | unstable: {r['unstable']} | | | | |"
    b2 = "" if r["sensor"] is None else (f"{r['b2']:.4f} ({r['b2_exact']:.4f}; Fubini {r['b2_fubini']:.4f}) "
                                          f"at {r['sensor']:g} m")
    return (f"| {_setting(r)} | {r['rms_u']:.3e} | {r['rms_u_behind']:.3e} | {r['rms_linear']:.3e} | "
            f"{r['rms_fubini']:.3e} | {b2} |")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="driven_wave")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--quiet", action="store_true")
    a = ap.parse_args(argv)
    say = (lambda *m: None) if a.quiet else (lambda *m: print(*m, file=sys.stderr, flush=True))
    tables = {}
    drives = DRIVES[:1] if a.quick else DRIVES
    tables["drive"] = [_row(**d, dx=0.1 if a.quick else 0.04) for d in drives]
    say("drives done")
    if not a.quick:
        tables["convergence"] = [_row(dx=dx) for dx in SPACINGS]
        say("convergence done")
        tables["loudness"] = [_row(**d) for d in LOUDNESS]
    head = ["| setting | RMS(u - u_exact)/u0 | half a wavelength behind the front | the linear wave's | "
            "Fubini's (retarded time) | abs B2 SPH (exact; Fubini) |", "|---|---|---|---|---|---|"]
    md = []
    for name, rows in tables.items():
        md += [f"### {name}", "", *head, *map(_fmt, rows), ""]
    conv = [r for r in tables.get("convergence", []) if "unstable" not in r]
    if len(conv) >= 2:
        for key in ("rms_u", "rms_u_behind"):
            order = np.polyfit(np.log([r["dx"] for r in conv]), np.log([r[key] for r in conv]), 1)[0]
            md.append(f"convergence order in dx of {key} (fit over {len(conv)} spacings): {order:.2f}")
            tables["order_" + key] = float(order)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "driven_wave.json", json.dumps(tables, indent=1))
    atomic_write_text(out / "driven_wave.md", "\n".join(md) + "\n")
    print("\n".join(md))


if __name__ == "__main__":
    main()
