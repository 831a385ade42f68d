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
    particle as a point (the study's Figure 1).  ``zooms``: (lo, hi) windows
    drawn as extra panels.  Written atomically to ``path`` (PNG)."""
    x = np.asarray(x)[:, 0]
    p = np.asarray(p)
    xs = np.linspace(x.min(), x.max(), 4000)
    th = np.asarray(theory_pressure(scene, xs, float(t)))
    ncol = 1 + len(zooms)
    fig, axes = plt.subplots(1, ncol, figsize=(7 + 3.5 * len(zooms), 3.8), squeeze=False)
    for ax, win in zip(axes[0], [None, *zooms]):
        sel = slice(None) if win is None else (xs >= win[0]) & (xs <= win[1])
        ax.plot(xs[sel], th[sel], "k-", lw=1.2, label="theory")
        if win is None:
            ax.plot(x[::every], p[::every], "o", ms=3, mfc="none", color="C3", label=f"{label} (every {every}th)")
        else:
            m = (x >= win[0]) & (x <= win[1])
            ax.plot(x[m], p[m], "o", ms=3, mfc="none", color="C3", label=label)
            ax.set_xlim(*win)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("acoustic pressure (Pa)")
        ax.grid(alpha=0.3)
    axes[0][0].set_title(f"{scene.name}, t = {float(t):.4g} s")
    axes[0][0].legend(loc="lower left", fontsize=8)
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=120)
    plt.close(fig)
