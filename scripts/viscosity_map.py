"""The viscosity map of the study's two scenes (and the smooth controls), the
law fitted on it, and the law tested on settings it was not fitted on.

    python scripts/viscosity_map.py [--out viscosity_map] [--ship] [--quick | --refit] [--quiet]

Writes OUT/map.csv, OUT/map.png, OUT/law.json, OUT/heldout.csv and
OUT/viscosity_map.md (atomically).  ``--ship`` also writes the law and the
rows it was fitted on into the package (jaxsph/data/law.json,
jaxsph/data/viscosity_map.json), which ``--alpha law`` reads.  ``--quick``:
two points per scene and one held-out point (the docs' test).  ``--refit``:
no map run; the law refitted on the shipped rows and its held-out points
rerun at the law's α (after a change to the fit, about a minute).
Journals (OUT/<scene>.jsonl) let an interrupted run continue where it stopped.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

from jaxsph.io import atomic_write_csv, atomic_write_text  # noqa: E402
from jaxsph.plotting import plot_map  # noqa: E402
from jaxsph.viscosity_law import check_law_at, fit_law  # noqa: E402
from jaxsph.viscosity_map import MAP_COLUMNS, MapGrid, viscosity_map  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
BETA = 0.5

# (scene, grid[, scene overrides]) blocks of the fit; each block is a product grid.  They span what users
# run: the presets' resolution (propagation at dx 0.04 m is 1,068 particles per wavelength; dx 0.038 m
# gives 1,124), h/dx 1.5-3.25 (advise picks 2), Courant numbers up to each integrator's limit (liu's
# practical 0.08-0.1, symplectic's 1.93), fixed and moving particles
DRIVEN = [
    dict(dx=(0.12, 0.16, 0.24, 0.32), h_ratio=(2.5, 3.25), kernel=("cubic", "quintic")),
    dict(dx=(0.16, 0.32), h_ratio=(3.25,), courant=(0.02, 0.1)),
    dict(dx=(0.16, 0.32), h_ratio=(3.25,), integrator=("symplectic",)),
    dict(dx=(0.16, 0.32), h_ratio=(3.25,), moving=(False,)),
    dict(dx=(0.16, 0.32), h_ratio=(1.5, 2.0)),
    dict(dx=(0.16, 0.32), h_ratio=(2.0,), integrator=("symplectic",), courant=(0.5, 1.0, 1.9)),
    dict(dx=(0.06,), h_ratio=(2.0,), moving=(False,)),
]
FINE = {"propagation": dict(dx=(0.038, 0.06, 0.08), h_ratio=(2.0, 3.25)),
        "interference": dict(dx=(0.04, 0.08), h_ratio=(2.0, 3.25))}
FIT = [(s, g) for s in ("propagation", "interference") for g in DRIVEN + [FINE[s]]] + [
    ("pulse", dict(dx=(0.04, 0.08, 0.16), h_ratio=(2.5, 3.25))),
    ("pulse2d", dict(dx=(0.1, 0.2), h_ratio=(2.0,))),
]
# held out: inside the fit, and at its edges: the presets as shipped (the README's `run propagation
# --alpha law`), advise's pick (symplectic at C 1.91, h/dx 2), h/dx 1.75, float32
HELD_OUT = [
    ("propagation", dict(dx=(0.14, 0.2), h_ratio=(2.9,), courant=(0.06,))),
    ("interference", dict(dx=(0.14, 0.2), h_ratio=(2.9,), kernel=("quintic",))),
    ("pulse", dict(dx=(0.1,), h_ratio=(2.9,))),
    ("propagation", dict(dx=(0.04,), h_ratio=(3.25,))),
    ("interference", dict(dx=(0.04,), h_ratio=(3.25,))),
    ("propagation", dict(dx=(0.1, 0.24), h_ratio=(2.0,), integrator=("symplectic",), courant=(1.91,))),
    ("interference", dict(dx=(0.12,), h_ratio=(1.75,))),
    ("propagation", dict(dx=(0.16,), h_ratio=(3.25,)), {"dtype": "float32"}),
]
QUICK_FIT = [(s, dict(dx=(0.16, 0.24), h_ratio=(3.25,))) for s in ("propagation", "interference")] + [
    ("pulse", dict(dx=(0.08, 0.16), h_ratio=(3.25,)))]
QUICK_HELD_OUT = [("propagation", dict(dx=(0.2,), h_ratio=(3.25,)))]
QUICK_END = {"propagation": 0.1, "interference": 0.08, "pulse": 0.01}


def _base(name, over, quick):
    """A block's base scene: the preset, with its overrides (and the quick end time)."""
    over = {**over, **({"end_time": QUICK_END[name]} if quick else {})}
    return (name, over) if over else name


def _run(blocks, out, quick, quiet, tag):
    rows, t0 = [], time.perf_counter()
    for k, (name, axes, *over) in enumerate(blocks):
        over = over[0] if over else {}
        base = _base(name, over, quick)
        grid = MapGrid.of(**axes)
        rs = viscosity_map(base, grid, beta=BETA, journal=out / f"{tag}-{k}-{name}.jsonl", resume=True)
        for r in rs:
            r["dtype"] = over.get("dtype", "float64")
        rows += rs
        if not quiet:
            print(f"{tag} block {k + 1}/{len(blocks)} ({name}, {len(rs)} points) done, "
                  f"{time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="viscosity_map")
    ap.add_argument("--ship", action="store_true", help="write the law and its rows into jaxsph/data")
    ap.add_argument("--refit", action="store_true",
                    help="refit the law on the shipped rows and recheck its held-out points (no map run)")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--quiet", action="store_true")
    a = ap.parse_args(argv)
    if a.ship and a.quick:
        ap.error("--ship writes the package's law, fitted on the full map; a --quick map of a few points would "
                 "replace it: drop --quick (or --ship)")
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    if a.refit:
        if a.quick:
            ap.error("--refit reads the shipped rows; it takes no --quick")
        shipped = json.loads((ROOT / "jaxsph" / "data" / "viscosity_map.json").read_text())
        rows = shipped["rows"]
        held_rows = [{k: v for k, v in r.items() if k not in ("alpha_law", "eps_law", "excess")}
                     for r in shipped["held_out"]]
    else:
        rows = _run(QUICK_FIT if a.quick else FIT, out, a.quick, a.quiet, "fit")
        held_rows = _run(QUICK_HELD_OUT if a.quick else HELD_OUT, out, a.quick, a.quiet, "heldout")
    law = fit_law(rows)
    by_name = {}
    for r in held_rows:
        if r["status"] != "ok":
            continue
        base = _base(r["scene"], {"dtype": r["dtype"]} if r.get("dtype", "float64") != "float64" else {}, a.quick)
        r.update(check_law_at(base, r, law))
        by_name.setdefault(r["scene"], []).append(r)
    secs = time.perf_counter() - t0
    atomic_write_csv(out / "map.csv", rows, MAP_COLUMNS)
    atomic_write_text(out / "law.json", json.dumps(law.to_dict(), indent=1))
    atomic_write_csv(out / "heldout.csv", held_rows, MAP_COLUMNS + ("alpha_law", "eps_law", "excess"))
    plot_map(rows, out / "map.png", law=law, title="calibrated alpha_Pi (beta_Pi = 0.5 held) and what it buys")
    md = ["| scene | kernel | dx (m) | h/dx | C | integrator | particles | ppw | alpha* | +- | eps(0) | eps(alpha*) "
          "| gain | S_beta |", "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if r["status"] != "ok":
            md.append(f"| {r['scene']} | {r['kernel']} | {r['dx']:g} | {r['h_ratio']:g} | {r['courant']:g} | "
                      f"{r['integrator']} | {'moving' if r['moving'] else 'fixed'} | {r['ppw']:.4g} | {r['status']} "
                      "| | | | | |")
            continue
        u = r["alpha_uncertainty"]
        md.append(f"| {r['scene']} | {r['kernel']} | {r['dx']:g} | {r['h_ratio']:g} | {r['courant']:g} | "
                  f"{r['integrator']} | {'moving' if r['moving'] else 'fixed'} | {r['ppw']:.4g} | "
                  f"{r['alpha_star']:.4f} | {u if u is not None else float('nan'):.4f} | {r['eps_zero']:.4e} | "
                  f"{r['eps_star']:.4e} | {100 * r['gain']:.2f}% | {100 * (r['beta_sensitivity'] or float('nan')):.2g}% |")
    md += ["", "The law, per kind of scene:", ""]
    for kind, f in law.fits.items():
        if f["alpha_coef"] is None:
            md.append(f"- {kind}: alpha_Pi = 0 ({f['note']}; {f['n']} points)")
        else:
            md.append(f"- {kind}: {f['n']} points, features {f['spec']['numeric']} + {list(f['spec']['categorical'])}"
                      f", alpha residual RMS {f['alpha_rms']:.4f}, gain residual RMS {100 * f['gain_rms']:.2f}%")
    md += [f"- {kind}: no law ({why})" for kind, why in law.unfitted.items()]
    md += ["", "Held out (not in the fit): eps_pre at the law's alpha against eps_pre at the calibrated alpha*:", "",
           "| scene | kernel | dx (m) | h/dx | C | alpha* | law's alpha | eps(alpha*) | eps(law) | excess |",
           "|---|---|---|---|---|---|---|---|---|---|"]
    for r in held_rows:
        if r["status"] == "ok":
            md.append(f"| {r['scene']} | {r['kernel']} | {r['dx']:g} | {r['h_ratio']:g} | {r['courant']:g} | "
                      f"{r['alpha_star']:.4f} | {r['alpha_law']:.4f} | {r['eps_star']:.4e} | {r['eps_law']:.4e} | "
                      f"{100 * r['excess']:.3f}% |")
    md += ["", f"{len(rows)} fitted and {len(held_rows)} held-out points "
               f"(`python scripts/viscosity_map.py{' --quick' if a.quick else ' --refit' if a.refit else ''}`; this call {secs:.0f} s, "
               + ("the shipped rows refitted, the held-out points rerun at the law's alpha)." if a.refit else
                  "points already in the journals read, not rerun).")]
    atomic_write_text(out / "viscosity_map.md", "\n".join(md) + "\n")
    if a.ship:
        atomic_write_text(ROOT / "jaxsph" / "data" / "law.json", json.dumps(law.to_dict(), indent=1) + "\n")
        atomic_write_text(ROOT / "jaxsph" / "data" / "viscosity_map.json",
                          json.dumps(dict(beta=BETA, fit=FIT, rows=rows, held_out=held_rows), indent=0) + "\n")
    worst = max((r["excess"] for r in held_rows if r["status"] == "ok"), default=0.0)
    if not a.quiet:
        print(f"worst held-out excess {100 * worst:.3f}%; written {out}/viscosity_map.md", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
