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
# # Courant sweep: eps_pre against the Courant number, and the run time of each
# The Courant numbers are lanes of one program (each lane its own dt = T/n and step count),
# run in turn, on a thread per core and batched with `vmap` (lanes grouped so that masked steps
# stay within 25%): the same numbers each way; `strategy="auto"` takes the one predicted fastest.
# Set `JAXSPH_NOTEBOOK_SIZE=small` for a short run.

# %%
import os
import time

import jax

jax.config.update("jax_enable_x64", True)
import matplotlib

if os.environ.get("MPLBACKEND") is None:
    matplotlib.use("Agg")
import matplotlib.pyplot as plt

import jaxsph as js
from jaxsph.sweeps import sweep

small = os.environ.get("JAXSPH_NOTEBOOK_SIZE") == "small"
sc = js.interference(end_time=0.015 if small else 0.15, snapshots=(), moving=not small)
C = [0.02, 0.04, 0.06, 0.08]

# %%
rows = sweep(sc, courant=C, strategy="sequential")  # compiles the one program (vmap compiles its batches below)
by = {}
for strategy in ("sequential", "parallel", "vmap", "auto"):
    t0 = time.perf_counter()
    by[strategy] = sweep(sc, courant=C, strategy=strategy)
    print(f"{strategy:10s} {time.perf_counter() - t0:6.2f} s  (used: {by[strategy][0]['strategy']})")
rows = by["sequential"]
for k, r in enumerate(rows):
    others = "  ".join(f"{s} {by[s][k]['eps_pre']:.6e}" for s in ("parallel", "vmap"))
    print(f"C {r['courant']:.2f}  steps {r['n_steps']:6d}  eps_pre {r['eps_pre']:.6e}  {others}")

# %%
fig, ax = plt.subplots(1, 2, figsize=(10, 3.5))
ax[0].plot(C, [r["eps_pre"] for r in rows], "o-")
ax[0].set_xlabel("Courant number")
ax[0].set_ylabel("eps_pre")
ax[1].plot(C, [r["run_s"] for r in rows], "o-")
ax[1].set_xlabel("Courant number")
ax[1].set_ylabel("run time (s)")
fig.tight_layout()
