"""Figures in the study's style (theory as a line, SPH as points)."""
from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .analytic import theory_at  # noqa: E402
from .io import atomic_savefig  # noqa: E402
from .scene import Scene  # noqa: E402

__all__ = ["plot_field", "plot_field_nd", "plot_map"]


def _profile(scene: Scene, x, p, t):
    """(coordinate, p) of the particles and (coordinate, theory) on a fine line,
    and the coordinate's name: the distance from the first radial pulse's
    centre, or x along the row through the middle of the box."""
    if scene.radial_pulses:
        c = np.asarray(scene.radial_pulses[0].center)
        r = np.linalg.norm(x - c, axis=1)
        rs = np.linspace(0.0, r.max(), 2000)
        line = c[None, :] + rs[:, None] * np.eye(scene.dim)[0][None, :]
        return r, p, rs, theory_at(scene, line, float(t)), "distance from the pulse's centre r (m)"
    mid = np.array([(lo + hi) / 2 for lo, hi in scene.domain])
    near = np.all(np.abs(x[:, 1:] - mid[1:]) <= 0.5 * scene.dx + 1e-9 * scene.dx, axis=1)
    if not near.any():
        near = np.all(np.abs(x[:, 1:] - x[np.argmin(np.sum((x[:, 1:] - mid[1:]) ** 2, axis=1)), 1:]) < 1e-9, axis=1)
    xs = np.linspace(scene.domain[0][0], scene.domain[0][1], 4000)
    line = np.repeat(x[near][:1], len(xs), axis=0)
    line[:, 0] = xs
    return x[near, 0], p[near], xs, theory_at(scene, line, float(t)), "x (m), the middle row"


def plot_field_nd(scene: Scene, x0, shape, x, p, t, path):
    """A 2D or 3D pressure field at time ``t``: the field as an image (3D: the
    mid-plane of axis 2), its error ``p - p_th`` beside it, and a profile: the
    theory as a line and the particles as points against the distance from a
    radial pulse's centre (or along the middle row).  ``x0`` (N, d) lattice
    sites, ``shape`` sites per axis, ``x`` (N, d) positions, ``p`` (N,)."""
    x0, x, p = np.asarray(x0), np.asarray(x), np.asarray(p)
    err = p - theory_at(scene, x, float(t))
    grid_p, grid_e = p.reshape(shape), err.reshape(shape)
    title = f"{scene.name}, t = {float(t):.4g} s"
    if scene.dim == 3:
        k = shape[2] // 2
        grid_p, grid_e = grid_p[:, :, k], grid_e[:, :, k]
        title += f", mid-plane z = {x0.reshape(*shape, 3)[0, 0, k, 2]:.3g} m"
    ext = (x0[:, 0].min(), x0[:, 0].max(), x0[:, 1].min(), x0[:, 1].max())
    fig, ax = plt.subplots(1, 3, figsize=(15, 4.4))
    vmax = float(np.max(np.abs(grid_p))) or 1.0
    im = ax[0].imshow(grid_p.T, origin="lower", extent=ext, cmap="RdBu_r", vmin=-vmax, vmax=vmax)
    fig.colorbar(im, ax=ax[0], label="acoustic pressure (Pa)")
    ax[0].set_title(title, fontsize=9)
    emax = float(np.max(np.abs(grid_e))) or 1.0
    im = ax[1].imshow(grid_e.T, origin="lower", extent=ext, cmap="PuOr_r", vmin=-emax, vmax=emax)
    fig.colorbar(im, ax=ax[1], label="p - p_th (Pa)")
    ax[1].set_title("error against the theory", fontsize=9)
    for a in ax[:2]:
        a.set_xlabel("x (m)")
        a.set_ylabel("y (m)")
    r, pr, rs, th, name = _profile(scene, x, p, t)
    # at most two particles per r-bin of 1/1500 of the range, so that the few near the centre show
    bins = np.floor(r / (max(float(r.max() - r.min()), 1e-300) / 1500)).astype(np.int64)
    order = np.lexsort((np.arange(len(r)), bins))
    first = np.unique(bins[order], return_index=True)[1]
    keep = np.union1d(order[first], order[np.minimum(first + 1, len(r) - 1)])
    ax[2].plot(r[keep], pr[keep], ".", ms=2.5, color="C3", alpha=0.6, label="SPH particles")
    ax[2].plot(rs, th, "k-", lw=1.2, label="theory")
    ax[2].set_xlabel(name)
    ax[2].set_ylabel("acoustic pressure (Pa)")
    ax[2].grid(alpha=0.3)
    ax[2].legend(fontsize=8)
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=100)
    plt.close(fig)


def plot_field(scene: Scene, x, p, t, path, every: int = 20, label: str = "SPH", zooms=()):
    """Pressure against x at time t: the theory as a line, every ``every``-th
    particle as a point (the study's Figure 1), and under it the error
    ``p - p_th`` at every particle (invisible at the field's scale).  ``zooms``:
    (lo, hi) windows drawn as extra columns.  Written atomically to ``path`` (PNG)."""
    x = np.asarray(x)[:, 0]
    p = np.asarray(p)
    xs = np.linspace(x.min(), x.max(), 4000)
    th = theory_at(scene, xs, float(t))
    err = p - theory_at(scene, x, float(t))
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


def plot_calibration(history, path, landscape=None, title="", identifiability=(), start=None):
    """ε_pre and the parameters against iteration, and the path over the
    ε_pre(α_Π, β_Π) landscape ``(alphas, betas, eps grid (A, B))`` if given.
    ``identifiability``: the calibration's per-parameter account, written
    under the parameter panel (sensitivity; held, or the uncertainty, shown
    as a band around the calibrated value); ``start``: the point to draw when
    the history is empty (nothing was left free)."""
    it = [r["iteration"] for r in history] or [0]
    eps = [r["eps_pre"] for r in history] or [float("nan")]
    al = [r["alpha"] for r in history] or [start[0] if start else float("nan")]
    be = [r["beta"] for r in history] or [start[1] if start else float("nan")]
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
    k = int(np.nanargmin(eps)) if np.isfinite(eps).any() else 0
    notes = []
    for idf in identifiability:
        sym = {"alpha": "α_Π", "beta": "β_Π"}[idf.name]
        s_txt = "∞" if not np.isfinite(idf.sensitivity) else f"{100 * idf.sensitivity:.2g}%"
        if idf.held:
            notes.append(f"{sym}: S = {s_txt}, not identifiable: held")
        else:
            u = "" if idf.uncertainty is None else f", ± {idf.uncertainty:.2g}"
            notes.append(f"{sym}: S = {s_txt}{u}")
            if idf.uncertainty is not None:
                axis, v = (ax[1], al[k]) if idf.name == "alpha" else (ax2, be[k])
                axis.axhspan(v - idf.uncertainty, v + idf.uncertainty, color="C0" if idf.name == "alpha" else "C1",
                             alpha=0.15)
    if notes:
        ax[1].set_title("; ".join(notes), fontsize=8)
    if landscape is not None:
        A, B, E = landscape
        cs = ax[2].contourf(np.asarray(A), np.asarray(B), np.asarray(E).T, levels=20, cmap="viridis")
        fig.colorbar(cs, ax=ax[2], label="ε_pre")
        ax[2].plot(al, be, "w.-", ms=4, lw=1)
        ax[2].plot(al[0], be[0], "wo", ms=7, mfc="none")
        ax[2].plot(al[k], be[k], "r*", ms=12)
        ax[2].set_xlabel("α_Π")
        ax[2].set_ylabel("β_Π")
        ax[2].set_title("path over the ε_pre landscape")
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=110)
    plt.close(fig)


def plot_map(rows, path, law=None, title=""):
    """The viscosity map (:mod:`jaxsph.viscosity_map`): calibrated α_Π (with
    its uncertainty) and the gain ``1 - ε(α*)/ε(0)`` against particles per
    wavelength, one column of panels per kernel, one series per scene,
    h/Δx, Courant number, integrator, fixed/moving and dimension; the law's α as a line where ``law`` is given."""
    ok = [r for r in rows if r["status"] == "ok"]
    kernels = sorted({r["kernel"] for r in ok}) or ["-"]
    fig, axes = plt.subplots(2, len(kernels), figsize=(6.0 * len(kernels), 7.5), squeeze=False, sharex="col")
    for j, k in enumerate(kernels):
        rk = [r for r in ok if r["kernel"] == k]
        def key(r):
            return r["scene"], round(r["h_ratio"], 6), r["courant"], r["integrator"], r["moving"], r["dim"]

        for s in sorted({key(r) for r in rk}, key=str):
            rs = sorted((r for r in rk if key(r) == s), key=lambda r: r["ppw"])
            ppw = [r["ppw"] for r in rs]
            lab = f"{s[0]}, h={s[1]:g}dx, C={s[2]:g}, {s[3]}, {'moving' if s[4] else 'fixed'}, {s[5]}D"
            unc = [r["alpha_uncertainty"] or 0.0 for r in rs]
            ln = axes[0, j].errorbar(ppw, [r["alpha_star"] for r in rs], yerr=unc, marker="o", ms=4, capsize=2,
                                     label=lab)
            axes[1, j].plot(ppw, [100 * r["gain"] for r in rs], "o-", ms=4, color=ln[0].get_color())
            if law is not None and rs[0]["kind"] in law.fits:  # a kind without the points for a law has none
                axes[0, j].plot(ppw, [law.predict(r)[0] for r in rs], "--", color=ln[0].get_color(), lw=1)
        axes[0, j].set_title(f"kernel {k}")
        axes[0, j].set_ylabel("calibrated alpha_Pi" + (" (dashed: the law)" if law is not None else ""))
        axes[1, j].set_ylabel("gain 1 - eps(alpha*)/eps(0) (%)")
        axes[1, j].set_xlabel("particles per wavelength")
        axes[1, j].axhline(0, color="k", lw=0.5)
        for ax in axes[:, j]:
            ax.set_xscale("log")
            ax.grid(alpha=0.3, which="both")
        axes[0, j].legend(fontsize=6)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=110)
    plt.close(fig)
