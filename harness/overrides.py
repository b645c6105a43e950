"""Apply a scenario's ``[radar]`` overrides (dotted keys) to a frozen :class:`RadarConfig`.

``{"scene.swerling": "swerling1", "detection.pfa": 1e-5}`` replaces those fields and
re-validates every config on the way up; an unknown key is a ConfigError naming the closest
valid one.
"""

from __future__ import annotations

import dataclasses
import difflib
from collections.abc import Mapping

from radar.config import RadarConfig
from radar.errors import ConfigError

__all__ = ["apply_radar_overrides"]


def _replace_path(obj: object, path: list[str], value: object, full_key: str) -> object:
    names = [f.name for f in dataclasses.fields(obj)]
    head = path[0]
    if head not in names:
        close = difflib.get_close_matches(head, names, n=1)
        hint = f"; did you mean {close[0]!r}?" if close else f"; valid keys: {', '.join(names)}"
        raise ConfigError(f"unknown radar override {full_key!r}: {type(obj).__name__} has no "
                          f"field {head!r}{hint}")
    current = getattr(obj, head)
    if len(path) == 1:
        if dataclasses.is_dataclass(current):
            raise ConfigError(f"radar override {full_key!r} names a section; give one of its "
                              f"fields, e.g. {full_key}.{dataclasses.fields(current)[0].name}")
        if isinstance(current, tuple) and isinstance(value, (list, tuple)):
            value = tuple(tuple(v) if isinstance(v, (list, tuple)) else v for v in value)
        return dataclasses.replace(obj, **{head: value})
    if not dataclasses.is_dataclass(current):
        raise ConfigError(f"unknown radar override {full_key!r}: {head!r} is a value, not a "
                          f"section")
    return dataclasses.replace(obj, **{head: _replace_path(current, path[1:], value, full_key)})


def apply_radar_overrides(config: RadarConfig, overrides: Mapping[str, object]) -> RadarConfig:
    """A new config with the overrides applied, in sorted key order (deterministic)."""
    for key in sorted(overrides):
        config = _replace_path(config, key.split("."), overrides[key], key)
    return config
