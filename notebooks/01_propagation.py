# ---
# jupyter:
#   jupytext:
#     cell_metadata_filter: -all
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#       format_version: '1.3'
#       jupytext_version: 1.19.8
# ---

# %% [markdown]
# # Propagation: the field at 0.25 s, with and without viscosity
# The study's propagation scene (docs/physics.md §5). Set `JAXSPH_NOTEBOOK_SIZE=small` for a short run.

# %%
import os

import jax

jax.config.update("jax_enable_x64", True)
import matplotlib

if os.environ.get("MPLBACKEND") is None:
    matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import jaxsph as js
from jaxsph.analytic import theory_pressure
from jaxsph.metrics import evaluate

small = os.environ.get("JAXSPH_NOTEBOOK_SIZE") == "small"
shrink = 10.0 if small else 1.0

# %%
base = js.propagation(end_time=0.25 / shrink)
runs = {"standard SPH": base, "alpha 0.04, beta 0.5": base.replace(viscosity="monaghan", alpha=0.04, beta=0.5)}
results = {k: js.simulate(s) for k, s in runs.items()}
for k, r in results.items():
    e = evaluate(runs[k], r)
    print(f"{k:22s} eps_pre {e['eps_pre']:.4e}  RMS {e['rms']:.4f} Pa")

# %%
fig, axes = plt.subplots(1, 3, figsize=(15, 4))
xs = np.linspace(-10, 90, 5000)
th = np.asarray(theory_pressure(base, xs, base.end_time))
for ax, win in zip(axes, [None, (26 / shrink, 38 / shrink), (48 / shrink, 58 / shrink)]):
    sel = slice(None) if win is None else (xs >= win[0]) & (xs <= win[1])
    ax.plot(xs[sel], th[sel], "k-", label="theory")
    for (k, r), mk in zip(results.items(), "ox"):
        x, p = np.asarray(r.final.x[:, 0]), np.asarray(r.final.p)
        m = slice(None, None, 20) if win is None else (x >= win[0]) & (x <= win[1])
        ax.plot(x[m], p[m], mk, ms=3, mfc="none", label=k)
    if win:
        ax.set_xlim(*win)
    ax.set_xlabel("x (m)")
axes[0].set_ylabel("p (Pa)")
axes[0].legend(fontsize=7)
fig.tight_layout()
