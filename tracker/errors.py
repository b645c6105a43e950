"""Errors raised by the tracker package.

Every error a user can cause is raised with a message that names the field, the value and
what was expected; nothing in the library uses ``assert``.
"""

from __future__ import annotations

__all__ = ["ConfigError", "config_error"]


class ConfigError(ValueError):
    """A configuration value is out of its valid range or of the wrong type."""


def config_error(cls_name: str, field: str, expected: str, value: object) -> ConfigError:
    """Build a :class:`ConfigError` with the project's one message template.

    Example: ``the 'gate_probability' parameter of TrackerConfig must be a float in (0, 1);
    got 1.5``.
    """
    return ConfigError(f"the {field!r} parameter of {cls_name} must be {expected}; got {value!r}")
