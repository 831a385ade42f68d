# ---
# jupyter:
#   jupytext:
#     cell_metadata_filter: title,-all
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#       format_version: '1.3'
#       jupytext_version: 1.19.8
# ---

# %% [markdown]
# # Calibration: gradient descent on (alpha_Pi, beta_Pi) over the eps_pre landscape
# Forward- against reverse-mode gradients, and what each costs.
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
import numpy as np

import jaxsph as js
from jaxsph.calibration import calibrate, landscape, value_and_grad

small = os.environ.get("JAXSPH_NOTEBOOK_SIZE") == "small"
sc = js.propagation(moving=False, end_time=0.01 if small else 0.05, alpha=0.0, beta=0.5)

# %% forward against reverse mode
for mode in ("forward", "reverse"):
    value_and_grad(sc, 0.03, 0.5, mode=mode)  # compile
    t0 = time.perf_counter()
    v, g = value_and_grad(sc, 0.03, 0.5, mode=mode)
    print(f"{mode:8s} eps_pre {float(v):.6e}  grad {np.asarray(g)}  {time.perf_counter() - t0:.2f} s")

# %% gradient descent
cal = calibrate(sc, iterations=6 if small else 30)
print(f"alpha {cal.alpha:.4f} beta {cal.beta:.3f} eps_pre {cal.eps_pre:.6e} (start {cal.eps_pre_start:.6e})")

# %% the path over the landscape
A = np.linspace(0, 0.1, 5 if small else 21)
B = np.linspace(0, 2, 3 if small else 9)
E = landscape(sc, A, B)
fig, ax = plt.subplots(figsize=(6, 4))
cs = ax.contourf(A, B, E.T, levels=20)
fig.colorbar(cs, label="eps_pre")
ax.plot([r["alpha"] for r in cal.history], [r["beta"] for r in cal.history], "w.-")
ax.set_xlabel("alpha_Pi")
ax.set_ylabel("beta_Pi")
