"""Scenes from TOML files and dict tables (``preset = "..."`` then any scene field)."""
from __future__ import annotations

import dataclasses
import tomllib
from pathlib import Path

from .core import Scene, _from_table
from .fields import Pulse, RadialPulse, Source, StandingMode, _bad
from .presets import PRESETS

def scene_from_dict(table: dict) -> Scene:
    """A scene from a TOML-like table.  ``preset = "propagation"`` starts from
    a preset; other keys are Scene fields (``[[sources]]`` and ``[pulse]`` tables)."""
    table = dict(table)
    preset = table.pop("preset", None)
    fields_ = {f.name for f in dataclasses.fields(Scene)}
    unknown = set(table) - fields_
    if unknown:
        raise ValueError(f"unknown key(s) {sorted(unknown)}; valid keys are preset and {sorted(fields_)}")
    for k in ("sources",):
        if k in table:
            if not isinstance(table[k], list):
                raise _bad(k, table[k], "expected an array of tables [[sources]]")
            table[k] = tuple(_from_table(Source, t, k) if isinstance(t, dict) else t for t in table[k])
    if "pulse" in table and isinstance(table["pulse"], dict):
        table["pulse"] = _from_table(Pulse, table["pulse"], "pulse")
    if "radial_pulses" in table:
        if not isinstance(table["radial_pulses"], list):
            raise _bad("radial_pulses", table["radial_pulses"], "expected an array of tables [[radial_pulses]]")
        table["radial_pulses"] = tuple(_from_table(RadialPulse, t, "radial_pulses") if isinstance(t, dict) else t
                                       for t in table["radial_pulses"])
    if "mode" in table and isinstance(table["mode"], dict):
        table["mode"] = _from_table(StandingMode, table["mode"], "mode")
    for k in ("snapshots", "error_region", "sensors"):
        if k in table and isinstance(table[k], list):
            table[k] = tuple(table[k])
    if preset is not None:
        if preset not in PRESETS:
            raise _bad("preset", preset, f"valid presets are {sorted(PRESETS)}")
        return PRESETS[preset](**table)
    try:
        return Scene(**table)
    except TypeError as e:
        raise ValueError(str(e)) from None


def load_scene(path) -> Scene:
    """Load a scene from a TOML file (see :func:`scene_from_dict`).  A missing
    file or malformed TOML raises ``ValueError`` with the file and the reason."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as e:
        raise ValueError(f"scene file {str(path)!r}: {e.strerror}") from None
    try:
        table = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ValueError(f"scene file {str(path)!r}: malformed TOML: {e}") from None
    return scene_from_dict(table)
