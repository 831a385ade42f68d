"""The steepening sine's forms, smoothing lengths and viscosities against the exact solution
(docs/steepening.md): the tables its choices rest on.

    python scripts/steepening_forms.py [--out steepening_forms] [--quick] [--quiet]

1. form x equation of state: RMS(u - u_exact)/u0 at sigma = 0.1, 0.5, 0.9 (400 particles a
   wavelength, u0 = 10 m/s, cubic, h = dx);
2. the consistent form in air, by kernel and h/dx, at sigma 0.5 and 0.9;
3. convergence before the shock: 200, 400, 800 particles at sigma 0.5 and 0.9, fitted order;
4. after the shock, sigma = 3: Monaghan alpha, beta against the weak-shock solution: L1(u)/u0,
   the peak, the first three harmonics' relative errors.
--quick runs the first table's first row only; --quiet drops the progress on stderr.  Writes OUT/steepening_forms.md and .json
(atomically).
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
from jaxsph.gas.steepening import simulate_wave, steepening, wave_errors  # noqa: E402
from jaxsph.io import atomic_write_text  # noqa: E402


def _err(**kw):
    sc = steepening(**kw)
    try:
        return wave_errors(sc, simulate_wave(sc))
    except SimulationError as e:
        return {"unstable": str(e)}


def _f(e, k="rms_u"):
    return "unstable" if "unstable" in e else f"{e[k]:.2e}"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="steepening_forms")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--quiet", action="store_true", help="no progress on stderr")
    a = ap.parse_args(argv)
    md, data = [], {}
    md += ["| form | eos | sigma 0.1 | 0.5 | 0.9 |", "|---|---|---|---|---|"]
    rows = [("consistent", "isentropic")] if a.quick else [(f, e) for f in ("consistent", "symmetric")
                                                           for e in ("isentropic", "linear")]
    data["forms"] = []
    for form, eos in rows:
        es = [_err(form=form, eos=eos, sigma_end=s) for s in (0.1, 0.5, 0.9)]
        data["forms"].append(dict(form=form, eos=eos, errors=es))
        md.append(f"| {form} | {eos} | " + " | ".join(_f(e) for e in es) + " |")
        if not a.quiet:
            print(md[-1], file=sys.stderr, flush=True)
    if not a.quick:
        md += ["", "| kernel | h/dx | sigma 0.5 | 0.9 |", "|---|---|---|---|"]
        data["smoothing"] = []
        for kern, eta in (("cubic", 1.0), ("cubic", 1.3), ("cubic", 1.6), ("cubic", 2.0), ("quintic", 1.0),
                          ("quintic", 1.3)):
            es = [_err(kernel=kern, eta=eta, sigma_end=s) for s in (0.5, 0.9)]
            data["smoothing"].append(dict(kernel=kern, eta=eta, errors=es))
            md.append(f"| {kern} | {eta} | " + " | ".join(_f(e) for e in es) + " |")
        md += ["", "| particles a wavelength | sigma 0.5 | 0.9 |", "|---|---|---|"]
        conv = {0.5: [], 0.9: []}
        for n in (200, 400, 800):
            es = [_err(particles=n, sigma_end=s) for s in (0.5, 0.9)]
            for s, e in zip((0.5, 0.9), es):
                conv[s].append(e["rms_u"])
            md.append(f"| {n} | " + " | ".join(_f(e) for e in es) + " |")
        order = {s: float(-np.polyfit(np.log([200, 400, 800]), np.log(v), 1)[0]) for s, v in conv.items()}
        data["convergence"] = dict(errors=conv, order=order)
        md.append(f"| order | {order[0.5]:.2f} | {order[0.9]:.2f} |")
        md += ["", "| alpha | beta | L1(u)/u0 | peak / exact | B1 | B2 | B3 |", "|---|---|---|---|---|---|---|"]
        data["shock"] = []
        for al, be in ((0.0, 0.0), (0.1, 0.0), (0.2, 0.0), (0.3, 0.0), (0.5, 0.0), (0.2, 1.0), (0.5, 1.0),
                       (1.0, 2.0)):
            e = _err(sigma_end=3.0, alpha=al, beta=be)
            data["shock"].append(dict(alpha=al, beta=be, errors=e))
            if "unstable" in e:
                md.append(f"| {al} | {be} | unstable | | | | |")
                continue
            rel = np.array(e["harmonics"][:3]) / np.array(e["harmonics_exact"][:3]) - 1
            md.append(f"| {al} | {be} | {e['l1_u']:.2e} | {e['peak']:.3f} / {e['peak_exact']:.3f} | "
                      + " | ".join(f"{r:+.1%}" for r in rel) + " |")
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "steepening_forms.json", json.dumps(data, indent=1))
    atomic_write_text(out / "steepening_forms.md", "\n".join(md) + "\n")
    print("\n".join(md))


if __name__ == "__main__":
    main()
