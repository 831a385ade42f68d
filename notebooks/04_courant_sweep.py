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
# A `vmap` sweep (each lane its own dt = T/n, masked past its own steps) beside the
# sequential one, which is faster on one CPU. Set `JAXSPH_NOTEBOOK_SIZE=small` for a short run.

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
t0 = time.perf_counter()
rows_v = sweep(sc, courant=C, strategy="vmap")
t_v = time.perf_counter() - t0
rows = sweep(sc, courant=C, strategy="sequential")
print(f"vmap sweep {t_v:.2f} s (with compile); sequential {sum(r['run_s'] for r in rows):.2f} s")
for a, b in zip(rows_v, rows):
    print(f"C {a['courant']:.2f}  steps {a['n_steps']:6d}  eps_pre vmap {a['eps_pre']:.6e}  alone {b['eps_pre']:.6e}")

# %%
fig, ax = plt.subplots(1, 2, figsize=(10, 3.5))
ax[0].plot(C, [r["eps_pre"] for r in rows], "o-")
ax[0].set_xlabel("Courant number")
ax[0].set_ylabel("eps_pre")
ax[1].plot(C, [r["run_s"] for r in rows], "o-")
ax[1].set_xlabel("Courant number")
ax[1].set_ylabel("run time (s)")
fig.tight_layout()
