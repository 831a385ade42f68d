"""The 2D/3D verification tables and the anisotropy figure (docs/verification.md, docs/stability.md).

    python scripts/dimensions.py --out dimensions          # ~8 min on the project's 2-core VM
    python scripts/dimensions.py --quick --out dimensions  # a quarter of each preset (fixed only), fewer modes, one 2D limit

Writes OUT/dimensions.md (and .json): every 2D/3D preset against its theory;
the standing modes' phase-speed error measured from the run against the
d-dimensional analysis at several angles and resolutions; the symplectic
stability limits analysed in 1D, 2D and 3D beside the 2D limits measured by
bisection; and OUT/anisotropy.png, the phase-speed error against the angle of
k for each kernel at the study's h/dx and at an integer one, the runs' points on it.
"""
from __future__ import annotations

import sys
import time
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import jaxsph as js  # noqa: E402
from jaxsph.analysis import anisotropy, discrete_phase_error, stability_limit  # noqa: E402
from jaxsph.cost import measured_stability_limit  # noqa: E402
from jaxsph.io import atomic_savefig  # noqa: E402
from jaxsph.metrics import evaluate, mode_phase_speed_error  # noqa: E402
from jaxsph.solver import make_model, simulate_timed  # noqa: E402
from timing import machine, report_args, write_report  # noqa: E402

PRESETS_ND = ("pulse2d", "pulses2d", "pulse3d", "mode2d", "propagation2d")


def presets_table(quick, show):
    rows = []
    for name in PRESETS_ND:
        sc = js.PRESETS[name]()
        if quick:
            sc = js.PRESETS[name](end_time=sc.end_time / 4)
        res, tm = simulate_timed(sc)
        e = evaluate(sc, res)
        rows.append(dict(preset=name, particles=make_model(sc).lattice.n, pairs=make_model(sc).pairs.n_pairs,
                         steps=sc.n_steps, rms_over_P=e["rms"] / sc.error_P, eps_pre=e["eps_pre"], l2_rel=e["l2_rel"],
                         linf=e["linf"], compile_s=tm.compile_s, run_s=tm.run_s))
        show(f"{name}: RMS/P {rows[-1]['rms_over_P']:.3e}")
        if not sc.moving and not quick:
            rm = js.simulate(sc.replace(moving=True))
            em = evaluate(sc, rm)
            rows[-1]["moving_rms_over_P"] = em["rms"] / sc.error_P
            rows[-1]["fixed_vs_moving"] = float(np.sqrt(np.mean((np.asarray(rm.final.p) - np.asarray(res.final.p)) ** 2))) / sc.error_P
    return rows


def modes_table(quick, show):
    rows = []
    for kernel, hdx in (("cubic", 2.0),) if quick else (("cubic", 2.0), ("cubic", 3.25), ("quintic", 1.0)):
        for nums in ((1, 0), (2, 1)) if quick else ((1, 0), (2, 1), (1, 1)):
            for dx in (0.2,) if quick else (0.2, 0.1):
                L = 4.0
                k = 2 * np.pi * np.array(nums) / L
                T = 2 * np.pi / (340.0 * np.linalg.norm(k))
                sc = js.mode2d(domain=((0.0, L), (0.0, L)), dx=dx, h=round(hdx * dx, 9), kernel=kernel,
                               mode=js.StandingMode(nums, 1.0), end_time=T, snapshots=tuple(np.linspace(0, T, 21)))
                m = mode_phase_speed_error(sc, js.simulate(sc))
                an = float(discrete_phase_error(kernel, hdx, "liu", sc.dt * sc.c0 / sc.h, k * dx)[0])
                rows.append(dict(kernel=kernel, h_over_dx=hdx, numbers=list(nums),
                                 angle_deg=float(np.degrees(np.arctan2(nums[1], nums[0]))), k_dx=float(np.linalg.norm(k) * dx),
                                 measured=m, analysed=an))
                show(f"mode {nums} {kernel} h/dx={hdx} dx={dx}: {m:.4e} vs {an:.4e}")
    return rows


def limits_table(quick, show):
    rows = []
    for kernel, hdx in (("cubic", 2.0),) if quick else (("cubic", 3.25), ("cubic", 2.0), ("quintic", 1.0), ("gaussian", 1.0)):
        row = dict(kernel=kernel, h_over_dx=hdx)
        for d in (1, 2, 3):
            row[f"analysed_{d}d"] = stability_limit(kernel, hdx, "symplectic", dim=d)["courant"]
        n = 20 if hdx <= 2 else 30
        sc = js.mode2d(domain=((0.0, n * 0.2), (0.0, n * 0.2)), dx=0.2, h=round(hdx * 0.2, 9), kernel=kernel)
        row["lattice"] = f"{n} x {n}"
        row["analysed_lattice"] = stability_limit(kernel, hdx, "symplectic", dim=2, shape=(n, n))["courant"]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            row["measured_2d"] = measured_stability_limit(kernel, "symplectic", False,
                                                          run_length=400 * 2.0 * sc.h / 340, scene=sc,
                                                          lo=0.8 * row["analysed_lattice"],
                                                          hi=1.2 * row["analysed_lattice"],
                                                          iterations=5 if quick else 8)
        rows.append(row)
        show(f"limit {kernel} h/dx={hdx}: measured {row['measured_2d']:.4f} analysed {row['analysed_lattice']:.4f}")
    return rows


def limit_3d(quick, show):
    """The 3D symplectic limit measured by bisection (cubic at h = 1.5 dx, a 12^3 periodic lattice)
    beside the analysis on the same lattice and over the whole Brillouin zone."""
    sc = js.Scene(name="mode3d", domain=((0.0, 2.4),) * 3, periodic=True, dx=0.2, h=0.3,
                  mode=js.StandingMode((1, 1, 0), 1.0), end_time=1.0, error_P=1.0, moving=False)
    an = stability_limit("cubic", 1.5, "symplectic", dim=3, shape=(12, 12, 12))["courant"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = measured_stability_limit("cubic", "symplectic", False, run_length=400 * 2.0 * sc.h / 340, scene=sc,
                                     lo=0.8 * an, hi=1.2 * an, iterations=5 if quick else 8)
    show(f"limit 3D cubic h/dx=1.5: measured {m:.4f} analysed {an:.4f}")
    return dict(kernel="cubic", h_over_dx=1.5, lattice="12 x 12 x 12", analysed_lattice=an, measured_3d=m,
                analysed_3d=stability_limit("cubic", 1.5, "symplectic", dim=3)["courant"])


def plot_anisotropy(path, modes):
    """Left: the semi-discrete phase-speed error against the angle of k, relative to its value
    along an axis, for each kernel (polar; |k| dx = pi/4).  Right: every standing mode's phase-speed
    error measured from its run against the analysis."""
    a = np.linspace(0, np.pi / 2, 181)
    fig = plt.figure(figsize=(12, 5))
    ax = fig.add_subplot(1, 2, 1, projection="polar")
    kd = np.pi / 4
    for (kernel, hdx), col in zip((("cubic", 3.25), ("cubic", 2.0), ("quintic", 1.3), ("quintic", 1.0)),
                                  ("C0", "C1", "C2", "C3")):
        pe = anisotropy(kernel, hdx, kd, a)["phase_error"]
        ax.plot(a, pe / pe[0], color=col, label=f"{kernel}, h/dx = {hdx:g} (axis: {pe[0]:+.3f})")
    ax.set_thetamax(90)
    ax.set_rlim(0.994, 1.006)
    ax.set_rorigin(0.99)
    ax.set_rticks([0.996, 1.0, 1.004])
    ax.set_title(f"phase-speed error against the angle of k, over its value along an axis; |k| dx = {kd:.3g}",
                 fontsize=9)
    ax.legend(loc="lower left", fontsize=7, bbox_to_anchor=(0.0, -0.25))
    bx = fig.add_subplot(1, 2, 2)
    for kernel, hdx, mk in (("cubic", 2.0, "o"), ("cubic", 3.25, "s"), ("quintic", 1.0, "^")):
        sel = [m for m in modes if m["kernel"] == kernel and m["h_over_dx"] == hdx]
        if sel:
            bx.plot([-m["analysed"] for m in sel], [-m["measured"] for m in sel], mk, mfc="none",
                    label=f"{kernel}, h/dx = {hdx:g}")
    lim = [1e-3, 1.0]
    bx.loglog(lim, lim, "k-", lw=0.8, label="measured = analysed")
    bx.set_xlabel("analysed  (c0 - c)/c0  (d-dimensional dispersion, the run's Courant number)")
    bx.set_ylabel("measured  (c0 - c)/c0  (the standing mode's frequency)")
    bx.set_title("standing modes at 0°, 26.6° and 45°, two spacings", fontsize=9)
    bx.grid(alpha=0.3, which="both")
    bx.legend(fontsize=8)
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=110)
    plt.close(fig)


def main(argv=None):
    a, show = report_args(__doc__, "dimensions", argv)
    t0 = time.perf_counter()
    pre = presets_table(a.quick, show)
    modes = modes_table(a.quick, show)
    lim = limits_table(a.quick, show)
    lim3 = limit_3d(a.quick, show) if not a.quick else None
    plot_anisotropy(Path(a.out) / "anisotropy.png", modes)
    L = [f"Machine: {machine()}; {time.perf_counter() - t0:.0f} s{' (quick: a quarter of each preset)' if a.quick else ''}.", "",
         "### The presets against their theory", "",
         "| preset | particles | pairs | steps | RMS / P | eps_pre | L2 rel | Linf / P | moving: RMS / P | fixed vs moving / P | run s |",
         "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in pre:
        L.append(f"| {r['preset']} | {r['particles']} | {r['pairs']} | {r['steps']} | {r['rms_over_P']:.3e} | "
                 f"{r['eps_pre']:.3e} | {float('nan') if r['l2_rel'] is None else r['l2_rel']:.3e} | {r['linf']:.3e} | {r.get('moving_rms_over_P', float('nan')):.3e} | "
                 f"{r.get('fixed_vs_moving', float('nan')):.2e} | {r['run_s']:.2f} |")
    L += ["", "### Standing modes: phase-speed error measured from the run and analysed", "",
          "| kernel | h/dx | (m, n) | angle | abs k dx | measured | analysed | difference |", "|---|---|---|---|---|---|---|---|"]
    for r in modes:
        L.append(f"| {r['kernel']} | {r['h_over_dx']:g} | {tuple(r['numbers'])} | {r['angle_deg']:.1f}° | {r['k_dx']:.3f} | "
                 f"{r['measured']:.4e} | {r['analysed']:.4e} | {r['measured'] - r['analysed']:.1e} |")
    L += ["", "### Symplectic stability limits", "",
          "| kernel | h/dx | analysed 1D | analysed 2D | analysed 3D | 2D lattice | analysed on it | measured on it |",
          "|---|---|---|---|---|---|---|---|"]
    for r in lim:
        L.append(f"| {r['kernel']} | {r['h_over_dx']:g} | {r['analysed_1d']:.4f} | {r['analysed_2d']:.4f} | "
                 f"{r['analysed_3d']:.4f} | {r['lattice']} | {r['analysed_lattice']:.4f} | {r['measured_2d']:.4f} |")
    if lim3 is not None:
        L += ["", f"3D, {lim3['kernel']} at h/dx = {lim3['h_over_dx']:g}: measured on a {lim3['lattice']} periodic "
              f"lattice {lim3['measured_3d']:.4f}, analysed on it {lim3['analysed_lattice']:.4f}, over the whole "
              f"Brillouin zone {lim3['analysed_3d']:.4f}."]
    print(write_report(a.out, "dimensions", L, dict(presets=pre, modes=modes, limits=lim, limit_3d=lim3,
                                                   machine=machine())))
    return 0


if __name__ == "__main__":
    sys.exit(main())
