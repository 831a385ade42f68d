"""One scene across devices: the particle arrays sharded along the lattice's axis 0.

The particles are stored in lattice order, axis 0 slowest, so blocks of the
flat particle axis are slabs of axis 0.  With ``devices = N > 1`` the run's
state (every per-particle array: δρ, u, the displacement, the monitors) is
constrained, after its start and after every step, to a
``NamedSharding(Mesh(N devices, ("slab",)), PartitionSpec("slab"))``; the
pair sums' shifted slices of the padded fields are left to the compiler
(GSPMD), which exchanges the slabs' edges between neighbouring devices.
The arithmetic is the same as on one device: the numbers agree to round-off
(tested to 1e-12 with forced host devices).
"""
from __future__ import annotations

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

__all__ = ["check_devices", "slab_mesh", "constrain"]


def check_devices(devices) -> int | None:
    """``devices`` as a device count (None or 1: one device); ``ValueError``
    naming what this process has where it asks for more."""
    if devices is None:
        return None
    if isinstance(devices, bool) or not isinstance(devices, (int, np.integer)) or devices < 1:
        raise ValueError(f"devices: got {devices!r}; expected a whole number >= 1")
    have = len(jax.devices())
    if devices > have:
        raise ValueError(f"devices: got {devices}; this process has {have} {jax.default_backend()} device(s) "
                         f"(on a CPU, XLA_FLAGS=--xla_force_host_platform_device_count={devices} makes that many "
                         f"host devices; across hosts, call jax.distributed.initialize() first)")
    return int(devices) if devices > 1 else None


def slab_mesh(devices: int) -> Mesh:
    """The mesh of the first ``devices`` devices, one axis ``"slab"``."""
    return Mesh(np.array(jax.devices()[:devices]), ("slab",))


def constrain(tree, mesh: Mesh, n: int):
    """Every array of ``tree`` whose leading axis is the ``n`` particles,
    sharded along it over ``mesh``; the rest as it is."""
    def one(a):
        if a is None or getattr(a, "ndim", 0) == 0 or a.shape[0] != n:
            return a
        return jax.lax.with_sharding_constraint(a, NamedSharding(mesh, PartitionSpec("slab")))

    return jax.tree.map(one, tree)
