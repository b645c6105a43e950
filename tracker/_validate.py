"""Small validators shared by the frozen config dataclasses (internal)."""

from __future__ import annotations

import math

from tracker.errors import config_error

__all__ = ["check_float", "check_int"]


def _is_real(value: object) -> bool:
    # bool is an int subclass; a flag passed for a number is a mistake, not a 1.
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def check_float(
    cls_name: str,
    field: str,
    value: object,
    *,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = True,
    high_open: bool = True,
) -> float:
    """Return ``value`` as a float or raise the project's ConfigError.

    The interval is written into the message exactly as checked, e.g. ``a float in (0, 1)``,
    ``a float > 0`` or ``a float >= 0``.
    """
    if low is not None and high is not None:
        expected = (
            f"a float in {'(' if low_open else '['}{_fmt(low)}, {_fmt(high)}"
            f"{')' if high_open else ']'}"
        )
    elif low is not None:
        expected = f"a float {'>' if low_open else '>='} {_fmt(low)}"
    elif high is not None:
        expected = f"a float {'<' if high_open else '<='} {_fmt(high)}"
    else:
        expected = "a finite float"
    if not _is_real(value) or not math.isfinite(value):  # type: ignore[arg-type]
        raise config_error(cls_name, field, expected, value)
    x = float(value)  # type: ignore[arg-type]
    if low is not None and (x <= low if low_open else x < low):
        raise config_error(cls_name, field, expected, value)
    if high is not None and (x >= high if high_open else x > high):
        raise config_error(cls_name, field, expected, value)
    return x


def check_int(
    cls_name: str, field: str, value: object, *, low: int, high: int | None = None,
    high_name: str | None = None,
) -> int:
    """Return ``value`` as an int in ``[low, high]`` or raise the project's ConfigError."""
    if high is None:
        expected = f"an int >= {low}"
    else:
        bound = f"{high_name}={high}" if high_name else str(high)
        expected = f"an int in [{low}, {bound}]"
    if not isinstance(value, int) or isinstance(value, bool):
        raise config_error(cls_name, field, expected, value)
    if value < low or (high is not None and value > high):
        raise config_error(cls_name, field, expected, value)
    return int(value)


def _fmt(x: float) -> str:
    # 1.0 -> "1", 0.5 -> "0.5": the bounds read as written in the docs.
    return str(int(x)) if float(x).is_integer() else repr(float(x))
