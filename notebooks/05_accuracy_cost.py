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
# # Accuracy against cost: the Pareto front
# RMS error against run time for variants of the propagation scene, one factor at a time
# (`jaxsph.cost`). Set `JAXSPH_NOTEBOOK_SIZE=small` for a short run.

# %%
import os

import jax

jax.config.update("jax_enable_x64", True)
import matplotlib

if os.environ.get("MPLBACKEND") is None:
    matplotlib.use("Agg")
import matplotlib.pyplot as plt

from jaxsph.cost import headline, measure, pareto

small = os.environ.get("JAXSPH_NOTEBOOK_SIZE") == "small"
rows = pareto(measure("propagation", quick=small, repeats=1 if small else 3))
ref, best = headline(rows)
print(f"study settings: RMS {ref['rms']:.4g} Pa in {ref['run_s']:.3f} s; "
      f"as accurate and fastest: {best['label']} in {best['run_s']:.3f} s")

# %%
fig, ax = plt.subplots(figsize=(8, 5))
for r in rows:
    ax.loglog(r["run_s"], r["rms"], "o", color="C3" if r["pareto"] else "C0")
    ax.annotate(r["label"], (r["run_s"], r["rms"]), fontsize=6)
front = sorted((r for r in rows if r["pareto"]), key=lambda r: r["run_s"])
ax.loglog([r["run_s"] for r in front], [r["rms"] for r in front], "C3-")
ax.set_xlabel("run time (s)")
ax.set_ylabel("RMS error (Pa)")
