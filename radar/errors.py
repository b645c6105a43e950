"""Errors raised by the radar package, and the one validation template used everywhere.

Every bad parameter reads the same way (scikit-learn's template):

    the 'n_antennas' parameter of UniformLinearArray must be an int >= 3; got 2
"""

from __future__ import annotations

import math
from numbers import Integral, Real

__all__ = ["ConfigError", "check_int", "check_real", "check_choice", "param_error"]


class ConfigError(ValueError):
    """A configuration value is invalid. The message names the field, what was expected and
    what was given."""


def param_error(owner: str, name: str, expected: str, got: object) -> ConfigError:
    return ConfigError(f"the {name!r} parameter of {owner} must be {expected}; got {got!r}")


def check_int(owner: str, name: str, value: object, *, minimum: int | None = None,
              maximum: int | None = None) -> int:
    """Return ``value`` as int if it is an integer (not bool) in [minimum, maximum]."""
    expected = "an int"
    if minimum is not None and maximum is not None:
        expected += f" in [{minimum}, {maximum}]"
    elif minimum is not None:
        expected += f" >= {minimum}"
    elif maximum is not None:
        expected += f" <= {maximum}"
    if isinstance(value, bool) or not isinstance(value, Integral):
        raise param_error(owner, name, expected, value)
    if (minimum is not None and value < minimum) or (maximum is not None and value > maximum):
        raise param_error(owner, name, expected, value)
    return int(value)


def check_real(owner: str, name: str, value: object, *, low: float | None = None,
               high: float | None = None, low_open: bool = False,
               high_open: bool = False) -> float:
    """Return ``value`` as float if it is a finite real inside the stated interval."""
    lo_b = "(" if low_open else "["
    hi_b = ")" if high_open else "]"
    if low is not None and high is not None:
        expected = f"a finite float in {lo_b}{low}, {high}{hi_b}"
    elif low is not None:
        expected = f"a finite float {'>' if low_open else '>='} {low}"
    elif high is not None:
        expected = f"a finite float {'<' if high_open else '<='} {high}"
    else:
        expected = "a finite float"
    if isinstance(value, bool) or not isinstance(value, Real) or not math.isfinite(value):
        raise param_error(owner, name, expected, value)
    v = float(value)
    if low is not None and (v < low or (low_open and v == low)):
        raise param_error(owner, name, expected, value)
    if high is not None and (v > high or (high_open and v == high)):
        raise param_error(owner, name, expected, value)
    return v


def check_choice(owner: str, name: str, value: object, choices: tuple[str, ...]) -> str:
    if not isinstance(value, str) or value not in choices:
        expected = "one of " + ", ".join(repr(c) for c in choices)
        raise param_error(owner, name, expected, value)
    return value
