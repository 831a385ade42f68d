"""The static, numpy side of a scene's program: lattice and pairs, built once
outside jit (and cached per scene)."""
from __future__ import annotations

import functools
from typing import NamedTuple

from ..pairs import Lattice, Pairs, make_lattice, make_pairs
from ..scene import Scene

__all__ = ["Model", "make_model"]


class Model(NamedTuple):
    """Static pieces of a scene's program: its :class:`~jaxsph.pairs.Lattice`
    and fixed-support :class:`~jaxsph.pairs.Pairs`."""

    scene: Scene
    lattice: Lattice
    pairs: Pairs


@functools.lru_cache(maxsize=64)
def make_model(scene: Scene) -> Model:
    """Lattice and pairs of ``scene`` (cached per scene)."""
    lat = make_lattice(scene)
    return Model(scene, lat, make_pairs(scene, lat))
