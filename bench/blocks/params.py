"""Checking block parameters: one clear line naming the parameter, what was expected and got.

Usage::

    delay_s = number("delay_s", value, nonneg=True, high=3600.0)    # [s]
    n = whole("substeps", value, low=1, high=1000)

The system YAML loader points a message that starts with ``<parameter>:`` at that parameter's
line, so every check here starts its message with the parameter name.
"""

from __future__ import annotations

import math

from bench.errors import ConfigError
from bench.yamlio import as_float, describe


def number(name: str, value, *, positive: bool = False, nonneg: bool = False,
           allow_inf: bool = False, high: float | None = None) -> float:
    """``value`` as a float, or :class:`ConfigError` ``"name: expected ..., got ..."``.

    ``high``: the largest value accepted (a documented physical range, e.g. 3600 s for a delay).
    """
    v = as_float(name, value)
    if math.isnan(v) or (math.isinf(v) and not allow_inf):
        raise ConfigError(f"{name}: expected a finite number, got {describe(value)}")
    if positive and not v > 0:
        raise ConfigError(f"{name}: expected a number > 0, got {describe(value)}")
    if nonneg and not v >= 0:
        raise ConfigError(f"{name}: expected a number >= 0, got {describe(value)}")
    if high is not None and v > high:
        raise ConfigError(f"{name}: expected a number <= {high:g}, got {describe(value)}")
    return v


def whole(name: str, value, *, low: int | None = None, high: int | None = None) -> int:
    """``value`` as an int within ``[low, high]``, or :class:`ConfigError`."""
    ok = isinstance(value, int) and not isinstance(value, bool)
    if ok and low is not None and value < low:
        ok = False
    if ok and high is not None and value > high:
        ok = False
    if not ok:
        rng = (f" {low}..{high}" if low is not None and high is not None
               else f" >= {low}" if low is not None else "")
        raise ConfigError(f"{name}: expected a whole number{rng}, got {describe(value)}")
    return int(value)
