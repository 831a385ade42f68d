"""Walls and absorbing layers against their exact reflections (docs/boundaries.md).

    python scripts/boundaries.py --out boundaries          # ~4 min on the project's 2-core VM
    python scripts/boundaries.py --quick --out boundaries  # shorter pipe, fewer layers, 3 optimiser steps

Writes OUT/boundaries.md (and .json): the boundary presets against their
image solutions beside the free pulse; the closed pipe's resonances read from
the wall sensor against n c0 / 2L and against the dispersion analysis; the
absorbing layer's reflected energy for several thicknesses and strengths,
against the rigid wall's attenuated echo exp(-4 a / (q + 1)); the profile
optimised by gradient against the hand-chosen one; and OUT/reflection.png
(reflection coefficient against wavenumber on a log scale, and the profiles).
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import jaxsph as js  # noqa: E402
from jaxsph.absorbing import damping_rate  # noqa: E402
from jaxsph.io import atomic_savefig  # noqa: E402
from jaxsph.metrics import evaluate, pipe_resonances, reflected_energy  # noqa: E402
from jaxsph.reflection import band, optimise_absorber, reflection_spectrum  # noqa: E402
from jaxsph.scene import Absorber, RadialPulse, Scene  # noqa: E402
from jaxsph.solver import make_model, simulate_timed  # noqa: E402
from timing import machine, report_args, write_report  # noqa: E402


def presets_table(quick, show):
    free1 = Scene(name="free pulse (1D)", domain=(-6.0, 26.0), dx=0.05, h=0.1, courant=0.1, end_time=8.0 / 340,
                  radial_pulses=(RadialPulse((10.0,), 0.5, 50.0),), error_P=50.0, moving=False)
    scenes = [free1, js.rigid_end(), js.soft_end(), js.rigid_end(moving=True), js.soft_end(moving=True), js.room2d()]
    if quick:
        scenes = scenes[:3]
    rows = []
    for sc in scenes:
        res, tm = simulate_timed(sc)
        e = evaluate(sc, res)
        rows.append(dict(scene=sc.name + (" (moving)" if sc.moving else ""), particles=make_model(sc).lattice.n,
                         steps=sc.n_steps, rms_over_P=e["rms"] / sc.error_P, l2_rel=e["l2_rel"], linf=e["linf"],
                         images=len(js.analytic.images(sc, sc.radial_pulses[0])), run_s=tm.run_s))
        show(f"{rows[-1]['scene']}: L2 rel {e['l2_rel']:.3e}")
    return rows


def pipe_table(quick, show):
    sc = js.pipe(end_time=js.pipe().end_time / (2 if quick else 1))  # the reading needs 8 periods of mode 1
    res, _ = simulate_timed(sc)
    modes = pipe_resonances(sc, res, 12)
    show(f"pipe: mode 12 error {modes[-1]['error']:+.3e}")
    return modes


def layer_runs(quick, show):
    base = js.PRESETS["absorber"]()
    layers = [(2.4, 10.0, 2), (2.4, 6.0, 2), (2.4, 15.0, 3), (1.2, 10.0, 2), (0.6, 10.0, 2), (4.8, 10.0, 2)]
    if quick:
        layers = layers[:2]
    rows, spectra = [], {}
    for D, S, q in layers:
        sc = base.replace(absorber=Absorber(D, S, q), end_time=(20.0 + D + 3.0) / 340)
        res, _ = simulate_timed(sc)
        k, R = reflection_spectrum(sc, res)
        rows.append(dict(thickness=D, strength=S, order=q, reflected=float(reflected_energy(sc, res)),
                         echo=float(np.exp(-4 * S / (q + 1))), max_R=float(R.max()), wavelengths=D / (4 * np.pi / band(sc))))
        spectra[(D, S, q)] = (k, R)
        show(f"layer D={D} a={S} q={q}: reflected {rows[-1]['reflected']:.3e}")
    return rows, spectra


def optimised(quick, show):
    """The thin layer (a quarter wavelength at the band's centre), where the
    discretisation's reflection is of the order of the echo: its profile optimised."""
    sc = js.PRESETS["absorber"](absorber=Absorber(0.6, 10.0, 2), end_time=23.6 / 340)
    fit = optimise_absorber(sc, iterations=3 if quick else 40, learning_rate=0.5,
                            progress=lambda i, r: show(f"optimiser {i}: reflected {r:.3e}") if i % 10 == 0 else None)
    spectra = {}
    for label, a in (("hand", fit.coefficients[0]), ("optimised", fit.coefficients[-1])):
        res, _ = simulate_timed(sc, js.default_params(sc)._replace(absorber=jax.numpy.asarray(a)))
        spectra[label] = reflection_spectrum(sc, res)
    return sc, fit, spectra


def cspm_table(quick, show):
    """CSPM on jittered particles at a rigid wall, and on the 2D lattice's long-wave floor."""
    rows = []
    for j in ((0.0, 0.2) if quick else (0.0, 0.1, 0.2)):
        for moving in ((False,) if quick else (False, True)):
            e = {}
            for kc in ("off", "cspm"):
                sc = js.rigid_end(jitter=j, moving=moving, kernel_correction=kc)
                e[kc] = evaluate(sc, js.simulate(sc))["l2_rel"]
            rows.append(dict(scene="rigid_end" + (" (moving)" if moving else ""), jitter=j, off=e["off"], cspm=e["cspm"]))
            show(f"cspm jitter {j} moving {moving}: {e['off']:.3e} -> {e['cspm']:.3e}")
    mode = None
    if not quick:
        sc = js.mode2d(snapshots=tuple(np.linspace(0.0, js.mode2d().end_time, 9)))
        from jaxsph.metrics import mode_phase_speed_error

        mode = {kc: mode_phase_speed_error(s, js.simulate(s)) for kc, s in
                (("off", sc), ("cspm", sc.replace(kernel_correction="cspm")))}
    return rows, mode


def plot(path, spectra, sc_opt, fit, opt_spectra):
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4.2))
    for (D, S, q), (k, R) in spectra.items():
        ax.semilogy(k, R, label=f"D = {D:g} m, a_{q} = {S:g}")
    for label, (k, R) in opt_spectra.items():
        ax.semilogy(k, R, "--" if label == "hand" else "-", color="k" if label == "optimised" else "0.5", lw=2,
                    label=f"D = {sc_opt.absorber.thickness:g} m, {label}")
    ax.axhline(1e-3, color="r", lw=0.8, ls=":", label="0.1%")
    ax.set_xlabel("k (1/m)")
    ax.set_ylabel("reflected energy fraction R(k)")
    ax.set_title("absorbing layer: reflection against wavenumber")
    ax.legend(fontsize=7)
    xi = np.linspace(0, 1, 101)
    for label, a in (("hand-chosen", fit.coefficients[0]), ("optimised", fit.coefficients[-1])):
        bx.plot(xi * sc_opt.absorber.thickness, np.asarray(damping_rate(sc_opt, xi, a)), label=label)
    bx.set_xlabel("depth into the layer (m)")
    bx.set_ylabel("sigma (1/s)")
    bx.set_title(f"profiles, D = {sc_opt.absorber.thickness:g} m: reflected {fit.reflected[0]:.2e} -> {fit.reflected[-1]:.2e}")
    bx.legend()
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=110)
    plt.close(fig)


def main(argv=None):
    a, show = report_args(__doc__, "boundaries", argv)
    t0 = time.perf_counter()
    pre = presets_table(a.quick, show)
    modes = pipe_table(a.quick, show)
    layers, spectra = layer_runs(a.quick, show)
    sc_opt, fit, opt_spectra = optimised(a.quick, show)
    cspm, mode = cspm_table(a.quick, show)
    plot(Path(a.out) / "reflection.png", spectra, sc_opt, fit, opt_spectra)
    L = [f"Machine: {machine()}; {time.perf_counter() - t0:.0f} s{' (quick)' if a.quick else ''}.", "",
         "### Reflections against the image solution", "",
         "| scene | particles | steps | images | RMS / P | L2 rel | Linf / P | run s |", "|---|---|---|---|---|---|---|---|"]
    for r in pre:
        L.append(f"| {r['scene']} | {r['particles']} | {r['steps']} | {r['images']} | {r['rms_over_P']:.3e} | "
                 f"{r['l2_rel']:.3e} | {r['linf']:.3e} | {r['run_s']:.2f} |")
    L += ["", "### Closed pipe: resonances from the wall sensor", "",
          "| n | n c0 / 2L (Hz) | measured (Hz) | error | analysis | difference |", "|---|---|---|---|---|---|"]
    for m in modes:
        L.append(f"| {m['n']} | {m['f_theory']:.3f} | {m['f_measured']:.4f} | {m['error']:+.3e} | "
                 f"{m['predicted_error']:+.3e} | {m['error'] - m['predicted_error']:+.1e} |")
    L += ["", "### Absorbing layer: reflected energy", "",
          "| thickness (m) | wavelengths at band centre | a_q | q | reflected | echo exp(-4a/(q+1)) | max R(k) over the band |",
          "|---|---|---|---|---|---|---|"]
    for r in layers:
        L.append(f"| {r['thickness']:g} | {r['wavelengths']:.2f} | {r['strength']:g} | {r['order']} | {r['reflected']:.3e} | "
                 f"{r['echo']:.3e} | {r['max_R']:.3e} |")
    c0, c1 = fit.coefficients[0], fit.coefficients[-1]
    L += ["", f"Optimised profile (D = {sc_opt.absorber.thickness:g} m, {len(fit.reflected) - 1} Adam steps): "
          f"a = ({', '.join(f'{v:.2f}' for v in c0)}) reflects {fit.reflected[0]:.3e}; "
          f"a = ({', '.join(f'{v:.2f}' for v in c1)}) reflects {fit.reflected[-1]:.3e} "
          f"({fit.reflected[0] / fit.reflected[-1]:.2f}x less)."]
    L += ["", "### CSPM: jittered particles at a rigid wall (L2 rel against the image solution)", "",
          "| scene | jitter / dx | off | CSPM | off / CSPM |", "|---|---|---|---|---|"]
    for r in cspm:
        L.append(f"| {r['scene']} | {r['jitter']:g} | {r['off']:.3e} | {r['cspm']:.3e} | {r['off'] / r['cspm']:.2f} |")
    if mode is not None:
        L += ["", f"mode2d (cubic, h = 2 dx): phase-speed error {mode['off']:+.4e} without CSPM, {mode['cspm']:+.4e} "
              f"with it (the lattice's first moment of the kernel gradient divided out)."]
    data = dict(cspm=cspm, mode2d_cspm=mode, presets=pre, pipe=modes, layers=layers, optimised=dict(coefficients=fit.coefficients.tolist(),
                                                                        reflected=fit.reflected.tolist()),
                machine=machine())
    print(write_report(a.out, "boundaries", L, data))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
