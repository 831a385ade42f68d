"""Figures in the study's style (theory as a line, SPH as points)."""
from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .analytic import theory_pressure  # noqa: E402
from .io import atomic_savefig  # noqa: E402
from .scene import Scene  # noqa: E402

__all__ = ["plot_field"]


def plot_field(scene: Scene, x, p, t, path, every: int = 20, label: str = "SPH", zooms=()):
    """Pressure against x at time t: the theory as a line, every ``every``-th
    particle as a point (the study's Figure 1), and under it the error
    ``p - p_th`` at every particle (invisible at the field's scale).  ``zooms``:
    (lo, hi) windows drawn as extra columns.  Written atomically to ``path`` (PNG)."""
    x = np.asarray(x)[:, 0]
    p = np.asarray(p)
    xs = np.linspace(x.min(), x.max(), 4000)
    th = np.asarray(theory_pressure(scene, xs, float(t)))
    err = p - np.asarray(theory_pressure(scene, x, float(t)))
    ncol = 1 + len(zooms)
    fig, axes = plt.subplots(2, ncol, figsize=(7 + 3.5 * len(zooms), 5.6), squeeze=False, sharex="col",
                             gridspec_kw=dict(height_ratios=(2.2, 1)))
    for k, win in enumerate([None, *zooms]):
        ax, ax_e = axes[0][k], axes[1][k]
        sel = slice(None) if win is None else (xs >= win[0]) & (xs <= win[1])
        m = slice(None) if win is None else (x >= win[0]) & (x <= win[1])
        ax.plot(xs[sel], th[sel], "k-", lw=1.2, label="theory")
        if win is None:
            ax.plot(x[::every], p[::every], "o", ms=3, mfc="none", color="C3", label=f"{label} (every {every}th)")
        else:
            ax.plot(x[m], p[m], "o", ms=3, mfc="none", color="C3", label=label)
            ax.set_xlim(*win)
        ax_e.plot(x[m], err[m], "-", lw=0.8, color="C3")
        ax_e.axhline(0.0, color="k", lw=0.6)
        ax_e.set_xlabel("x (m)")
        ax_e.set_ylabel("p - p_th (Pa)")
        ax.set_ylabel("acoustic pressure (Pa)")
        ax.grid(alpha=0.3)
        ax_e.grid(alpha=0.3)
    axes[0][0].set_title(f"{scene.name}, t = {float(t):.4g} s")
    axes[0][0].legend(loc="best", fontsize=8, framealpha=0.8)
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=110)
    plt.close(fig)


def plot_calibration(history, path, landscape=None, title=""):
    """ε_pre and the parameters against iteration, and the path over the
    ε_pre(α_Π, β_Π) landscape ``(alphas, betas, eps grid (A, B))`` if given."""
    it = [r["iteration"] for r in history]
    eps = [r["eps_pre"] for r in history]
    al = [r["alpha"] for r in history]
    be = [r["beta"] for r in history]
    n = 3 if landscape is not None else 2
    fig, ax = plt.subplots(1, n, figsize=(4.6 * n, 3.8))
    ax[0].plot(it, eps, "o-", ms=3)
    ax[0].set_xlabel("iteration")
    ax[0].set_ylabel("ε_pre")
    ax[0].set_title(title or "calibration")
    ax[0].grid(alpha=0.3)
    ax[1].plot(it, al, "o-", ms=3, label="α_Π")
    ax2 = ax[1].twinx()
    ax2.plot(it, be, "s--", ms=3, color="C1", label="β_Π")
    ax[1].set_xlabel("iteration")
    ax[1].set_ylabel("α_Π")
    ax2.set_ylabel("β_Π", color="C1")
    ax[1].grid(alpha=0.3)
    if landscape is not None:
        A, B, E = landscape
        cs = ax[2].contourf(np.asarray(A), np.asarray(B), np.asarray(E).T, levels=20, cmap="viridis")
        fig.colorbar(cs, ax=ax[2], label="ε_pre")
        ax[2].plot(al, be, "w.-", ms=4, lw=1)
        ax[2].plot(al[0], be[0], "wo", ms=7, mfc="none")
        k = int(np.argmin(eps))
        ax[2].plot(al[k], be[k], "r*", ms=12)
        ax[2].set_xlabel("α_Π")
        ax[2].set_ylabel("β_Π")
        ax[2].set_title("path over the ε_pre landscape")
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=110)
    plt.close(fig)
