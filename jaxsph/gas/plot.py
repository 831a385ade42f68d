"""Figures of a gas run: ρ, u, p and e against x beside the exact solution
(one PNG), and a calibration's objective and parameters per iteration."""
from __future__ import annotations

import numpy as np

from ..io import atomic_savefig
from .particles import particles
from .scene import GasScene, exact

__all__ = ["plot_gas", "plot_gas_calibration", "plot_wave", "plot_driven"]


def plot_gas(scene: GasScene, res, path, title: str = "") -> None:
    """Four panels (ρ, u, p, e against x at the end time): the tube's
    particles as dots, the exact solution as a line (e from p/((γ − 1) ρ))."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    inside = particles(scene).inside
    x = np.asarray(res.x)[inside]
    fields = {"rho": np.asarray(res.rho)[inside], "u": np.asarray(res.u)[inside], "p": np.asarray(res.p)[inside]}
    if res.e is not None:
        fields["e"] = np.asarray(res.e)[inside]
    xs = np.linspace(x.min(), x.max(), 4000)
    ex = None
    if scene.exact != "none":
        r, u, p = exact(scene, xs, scene.t_end)
        ex = {"rho": r, "u": u, "p": p, "e": p / ((scene.gamma - 1.0) * r)}
    labels = {"rho": "ρ (kg/m³)", "u": "u (m/s)", "p": "p (Pa)", "e": "e (J/kg)"}
    fig, axes = plt.subplots(2, 2, figsize=(10, 7), sharex=True)
    for ax, (k, v) in zip(axes.flat, fields.items()):
        if ex is not None:
            ax.plot(xs, ex[k], "k-", lw=1.0, label="exact")
        ax.plot(x, v, ".", ms=2.5, color="C0", label="SPH")
        ax.set_ylabel(labels[k])
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("x (m)")
    axes.flat[0].legend(loc="best", fontsize=8)
    fig.suptitle(title or f"{scene.name}: {scene.n} particles, t = {scene.t_end:g} s")
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=110)
    plt.close(fig)


def plot_gas_calibration(history, names, path, title: str = "") -> None:
    """The objective and each free parameter per iteration (one PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    it = [r["iteration"] for r in history]
    fig, axes = plt.subplots(1, 1 + len(names), figsize=(4 * (1 + len(names)), 3.2))
    axes[0].semilogy(it, [r["objective"] for r in history], "o-", ms=3)
    axes[0].set_xlabel("iteration")
    axes[0].set_ylabel("objective J")
    for ax, n in zip(axes[1:], names):
        ax.plot(it, [r[n] for r in history], "o-", ms=3)
        ax.set_xlabel("iteration")
        ax.set_ylabel(n)
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=110)
    plt.close(fig)


def plot_wave(scene, res, err: dict, path) -> None:
    """The steepening sine at its end: u/u0 against the phase k(x − c0 t) beside the exact
    solution, and the harmonics' amplitudes |B_n| against σ, Fubini's and the weak-shock
    solution's curves (n = 1..5) with the run's values at its σ as markers (one PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..exact_wave import simple_wave, wave_harmonics

    x, u = np.asarray(res.x), np.asarray(res.u)
    xi = np.mod(scene.k * (x - scene.c0 * scene.t_end) + np.pi, 2 * np.pi) - np.pi
    order = np.argsort(xi)
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4))
    g = np.linspace(-np.pi, np.pi, 2001)
    a.plot(g, simple_wave(g, scene.sigma_end), "k-", lw=1, label="exact")
    a.plot(xi[order], u[order] / scene.amplitude, ".", ms=3, label="SPH")
    a.set_xlabel("phase k(x − c0 t)")
    a.set_ylabel("u / u0")
    a.set_title(f"σ = {scene.sigma_end:g}, u0 = {scene.amplitude:g} m/s, {scene.particles} particles/λ")
    a.legend()
    top = max(1.5, 1.2 * scene.sigma_end)
    s = np.linspace(0.0, top, 200)
    curves = np.array([wave_harmonics(v, 5) for v in s])
    for n in range(5):
        line, = b.plot(s, np.abs(curves[:, n]), lw=1, label=f"B{n + 1}")
        b.plot([scene.sigma_end], [abs(err["harmonics"][n])], "o", color=line.get_color())
    b.axvline(1.0, color="0.7", lw=0.8)
    b.set_xlabel("σ = t / t_s")
    b.set_ylabel("|B_n|")
    b.set_title("harmonics: theory (lines), SPH (dots)")
    b.legend()
    fig.tight_layout()
    atomic_savefig(fig, path)
    plt.close(fig)


def plot_driven(scene, res, err: dict, path) -> None:
    """The driven scene at its end: δp/P_A against x, SPH beside the exact finite-amplitude
    solution and the linear wave; and the harmonics' magnitudes |B_n| (n = 1..5) against
    σ = x/x̄, Fubini's curves with the sensors' SPH values as markers (one PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..exact_wave import fubini_harmonics
    from .driven import exact_driven_at

    x, dp = np.asarray(res.x, np.float64), np.asarray(res.dp, np.float64)
    t = scene.end_time
    field = scene.sites > 0
    _, pe, ok = exact_driven_at(scene, x, t)
    lin = np.where(x < scene.c0 * t, scene.amplitude * np.sin(scene.omega * (t - x / scene.c0)), 0.0)
    fig, (a, b) = plt.subplots(1, 2, figsize=(12, 4))
    a.plot(x, lin / scene.amplitude, color="0.6", lw=1, label="linear wave")
    a.plot(x[field & ok], pe[field & ok] / scene.amplitude, "k-", lw=1, label="exact")
    a.plot(x, dp / scene.amplitude, ".", ms=2, label="SPH")
    a.axvspan(-scene.strip, 0.0, color="0.9", label="source strip")
    a.set_xlabel("x (m)")
    a.set_ylabel("δp / P_A")
    a.set_title(f"t = {t:g} s, P_A = {scene.amplitude:g} Pa (Mach {scene.u0 / scene.c0:.3g}), "
                f"drive {scene.source_drive}")
    a.legend(fontsize=8)
    s = np.linspace(0.0, 0.99, 200)
    curves = np.array([np.abs(fubini_harmonics(v, 5)) for v in s])
    for n in range(5):
        line, = b.plot(s, curves[:, n], lw=1, label=f"B{n + 1} (Fubini)")
        b.plot([q["sigma"] for q in err["sensors"]], [q["harmonics"][n] for q in err["sensors"]], "o",
               color=line.get_color())
    b.set_xlabel("σ = x / x̄")
    b.set_ylabel("|B_n|")
    b.set_yscale("log")
    b.set_ylim(1e-4, 1.5)
    b.set_title("harmonics at the sensors: Fubini (lines), SPH (dots)")
    b.legend(fontsize=7)
    fig.tight_layout()
    atomic_savefig(fig, path)
    plt.close(fig)
