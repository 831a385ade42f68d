"""One scene across devices: the particle arrays sharded along the lattice's axis 0.

The particles are stored in lattice order, axis 0 slowest, so blocks of the
flat particle axis are slabs of axis 0.  With ``devices = N > 1`` the run's
state (every per-particle array: δρ, u, the displacement, the monitors) is
constrained, after its start and after every step, to a
``NamedSharding(Mesh(N devices, ("slab",)), PartitionSpec("slab"))``.  The
pair sums run in one of two forms:

- **halo exchange** (2D and 3D lattices, :func:`halo_rates`): the rates run
  under ``jax.shard_map``, each device on its own slab
  (:class:`~.backends.SlabGrid`), padded along axis 0 with the ``K_0`` planes
  of each neighbour that its pairs reach, sent by ``lax.ppermute``; a device
  holds its slab and its halos, never the whole box, so memory per device
  falls as 1/N.  The offsets run as the loop (``unrolled_offsets`` off).
- **compiler-partitioned** (everything else: the 1D lattice, jittered
  particles, absorbing layers, CSPM, the general pair path): the shifted
  slices of the padded fields are left to GSPMD, which gathers what it needs.

The arithmetic is the same as on one device: the numbers agree to round-off
(tested to 1e-12 with forced host devices).
"""
from __future__ import annotations

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from .backends import check_slabs, uses_stencil

__all__ = ["check_devices", "check_slabs", "slab_mesh", "constrain", "halo_form", "halo_rates"]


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


def halo_form(scene, effects) -> bool:
    """Whether ``scene``'s sharded run takes the halo-exchange form: a 2D or 3D
    lattice scene with no jitter and no effect with local rates (an
    absorbing layer) or a gradient correction (CSPM)."""
    return (scene.dim >= 2 and uses_stencil(scene) and not scene.jitter
            and not any(getattr(e, "local_rates", None) is not None or getattr(e, "gradient_correction", False)
                        for e in effects))


def halo_rates(scene, pairs, effects, tuning, mesh: Mesh):
    """The :class:`~.rates.Rates` of ``scene`` with every pair sum run under
    ``jax.shard_map`` over ``mesh``, each device on its slab of axis 0
    (:class:`~.backends.SlabGrid`, halos by ``lax.ppermute``).  Per-particle
    inputs and outputs are sharded along the particles (``PartitionSpec("slab")``),
    a moving scene's padded displacement per slab (``PartitionSpec(None, "slab")``),
    the parameters replicated.  Returns the rates and the tuning they run
    with (the offsets as the loop)."""
    from .rates import Rates, make_rates

    tuning = tuning.replace(unrolled_offsets=False)
    R = make_rates(scene, pairs, effects, tuning, slabs=mesh.size)
    part, rep, geo = PartitionSpec("slab"), PartitionSpec(), PartitionSpec(None, "slab")

    def smap(f, geom, args, specs, out_specs):
        """``f(geom, *args)`` per slab; ``geom`` None (fixed particles) rides in the closure."""
        if geom is None:
            return jax.shard_map(lambda *a: f(None, *a), mesh=mesh, in_specs=specs, out_specs=out_specs,
                                 check_vma=False)(*args)
        return jax.shard_map(f, mesh=mesh, in_specs=(geo, *specs), out_specs=out_specs, check_vma=False)(geom, *args)

    def geometry(xi):
        if xi is None or not scene.moving:
            return R.geometry(None)  # the offsets' tables: None
        return smap(lambda _, x: R.geometry(x), None, (xi,), (part,), geo)

    def continuity(geom, u, drho=None, params=None, corr=None):
        return smap(lambda g, u_, p_: R.continuity(g, u_, None, p_), geom, (u, params), (part, rep), part)

    def acceleration(geom, drho, u, params, keep=None, corr=None):
        return smap(lambda g, d_, u_, p_: R.acceleration(g, d_, u_, p_), geom, (drho, u, params),
                    (part, part, rep), part)

    def rates(geom, drho, u, params, keep=None):
        return smap(lambda g, d_, u_, p_: R.rates(g, d_, u_, p_), geom, (drho, u, params), (part, part, rep),
                    (part, part))

    return Rates(geometry, continuity, acceleration, rates, pairs.n), tuning
