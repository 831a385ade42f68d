"""What freeing β_Π buys where the map finds it identifiable.

    python scripts/free_beta.py [--out free_beta] [--limit N] [--quiet]

Reruns every point of the shipped map (jaxsph/data/viscosity_map.json) whose
β_Π passed the identifiability threshold, with α_Π and β_Π calibrated
together (``viscosity_map(..., free_beta=True)``), and sets each beside the
shipped row (β_Π held at 0.5).  ``--limit N``: the first N such points only.
Writes OUT/free_beta.md and free_beta.csv (atomically); progress on stderr.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from importlib import resources
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

from jaxsph.io import atomic_write_csv, atomic_write_text  # noqa: E402
from jaxsph.viscosity_map import AXES, map_point  # noqa: E402

COLUMNS = ("scene", "dx", "h_ratio", "kernel", "courant", "integrator", "moving", "ppw", "beta_sensitivity",
           "alpha_held", "gain_held", "alpha_free", "beta_free", "beta_uncertainty", "gain_free", "gain_difference")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="free_beta")
    ap.add_argument("--limit", type=int, default=None)
    ap.add_argument("--quiet", action="store_true")
    a = ap.parse_args(argv)
    shipped = json.loads(resources.files("jaxsph").joinpath("data/viscosity_map.json").read_text())["rows"]
    todo = [r for r in shipped if r["status"] == "ok" and r["beta_identifiable"]][: a.limit]
    out, rows, t0 = Path(a.out), [], time.perf_counter()
    out.mkdir(parents=True, exist_ok=True)
    for k, r in enumerate(todo):
        setting = {ax: r[ax] for ax in AXES if r.get(ax) is not None}
        f = map_point(r["scene"], setting, beta=r["beta"], free_beta=True)
        rows.append(dict(scene=r["scene"], **{ax: r[ax] for ax in ("dx", "h_ratio", "kernel", "courant", "integrator",
                                                                    "moving")},
                         ppw=r["ppw"], beta_sensitivity=r["beta_sensitivity"], alpha_held=r["alpha_star"],
                         gain_held=r["gain"], alpha_free=f["alpha_star"], beta_free=f["beta"],
                         beta_uncertainty=f["beta_uncertainty"], gain_free=f["gain"],
                         gain_difference=f["gain"] - r["gain"]))
        if not a.quiet:
            el = time.perf_counter() - t0
            print(f"  {k + 1}/{len(todo)} points, {el:.0f} s, {el / (k + 1) * (len(todo) - k - 1):.0f} s left",
                  file=sys.stderr, flush=True)
    md = ["| scene | Δx | h/Δx | kernel | C | integrator | moving | ppw | S_β | α* (β = 0.5) | gain | α* | β* | "
          "β* ± | gain | gain − gain held |", "|" + "---|" * 16]
    for r in rows:
        u = r["beta_uncertainty"]
        md.append(f"| {r['scene']} | {r['dx']:g} | {r['h_ratio']:.3g} | {r['kernel']} | {r['courant']:g} | "
                  f"{r['integrator']} | {r['moving']} | {r['ppw']:.0f} | {100 * r['beta_sensitivity']:.3f}% | "
                  f"{r['alpha_held']:.4f} | {100 * r['gain_held']:.2f}% | {r['alpha_free']:.4f} | "
                  f"{r['beta_free']:.3g} | {u if u is None else format(u, '.3g')} | {100 * r['gain_free']:.2f}% | "
                  f"{100 * r['gain_difference']:+.3f} |")
    if rows:
        d = [r["gain_difference"] for r in rows]
        md.append(f"\n{len(rows)} points: freeing beta changes the gain by {100 * min(d):+.3f} to "
                  f"{100 * max(d):+.3f} points; beta* from {min(r['beta_free'] for r in rows):.3g} "
                  f"to {max(r['beta_free'] for r in rows):.3g}.")
    atomic_write_csv(str(out / "free_beta.csv"), rows, COLUMNS)
    atomic_write_text(str(out / "free_beta.md"), "\n".join(md) + "\n")
    print("\n".join(md))
    return 0


if __name__ == "__main__":
    sys.exit(main())
