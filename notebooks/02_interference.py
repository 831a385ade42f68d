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
# # Interference: snapshots from 0 to 0.15 s and the field at 0.15 s
# Two waves, 30 Pa right-going and 10 Pa left-going, meet after about 0.1 s.
# Set `JAXSPH_NOTEBOOK_SIZE=small` for a short run.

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
sc = js.interference(end_time=0.15 / shrink, snapshots=tuple(t / shrink for t in (0, 0.03, 0.06, 0.09, 0.12, 0.15)))
r = js.simulate(sc)
print(evaluate(sc, r))

# %%
xs = np.linspace(-10, 80, 5000)
fig, axes = plt.subplots(len(sc.snapshots), 1, figsize=(8, 9), sharex=True)
for k, t in enumerate(np.asarray(r.snapshot_times)):
    axes[k].plot(xs, np.asarray(theory_pressure(sc, xs, float(t))), "k-", lw=1)
    axes[k].plot(np.asarray(r.snapshots.x[k][::20, 0]), np.asarray(r.snapshots.p[k][::20]), "o", ms=2, mfc="none")
    axes[k].set_ylabel(f"{t:.3f} s")
axes[-1].set_xlabel("x (m)")
fig.tight_layout()

# %%
fig, ax = plt.subplots(figsize=(8, 3.5))
ax.plot(xs, np.asarray(theory_pressure(sc, xs, sc.end_time)), "k-", label="theory")
ax.plot(np.asarray(r.final.x[::20, 0]), np.asarray(r.final.p[::20]), "o", ms=3, mfc="none", label="SPH")
ax.legend()
ax.set_xlabel("x (m)")
ax.set_ylabel("p (Pa)")
