"""Parameter and value checks shared by every unit (one copy of each).

A unit's constructor validates its parameters with :func:`check_number`,
:func:`check_bool` and :func:`check_finite`: an invalid value raises
:class:`ValueError` naming the parameter, the value and what is allowed (the FMU
adapter logs that message as an invalid parameter).  :func:`all_finite` is the
hot-path test of a whole state or output vector.
"""
from __future__ import annotations

import math
from typing import NamedTuple, Sequence

import numpy as np


def check_number(name: str, value, *, minimum: float | None = None,
                 maximum: float | None = None, exclusive_minimum: bool = False) -> float:
    """``value`` as a float, or :class:`ValueError` naming the parameter, the value and
    the allowed range."""
    low = "" if minimum is None else (f"> {minimum:g}" if exclusive_minimum else f">= {minimum:g}")
    high = "" if maximum is None else f"<= {maximum:g}"
    allowed = " and ".join(p for p in (low, high) if p) or "any"
    allowed = f"a finite number {allowed}" if allowed != "any" else "a finite number"
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} = {value!r}: must be {allowed}") from None
    if isinstance(value, bool) or not math.isfinite(number) \
            or (minimum is not None and (number <= minimum if exclusive_minimum else number < minimum)) \
            or (maximum is not None and number > maximum):
        raise ValueError(f"{name} = {value!r}: must be {allowed}")
    return number


class Range(NamedTuple):
    """The values a real parameter may take: ``minimum`` (exclusive if
    ``exclusive_minimum``) and ``maximum`` (None: unbounded).  A unit declares its
    ranges in ``RANGES``, checks its constructor's arguments with :func:`check_range`,
    and the FMU's model description declares them as ``min``/``max`` (FMI has no
    exclusive minimum: the value itself is then still refused by the FMU)."""

    minimum: float | None = None
    maximum: float | None = None
    exclusive_minimum: bool = False


def check_range(name: str, value, allowed: Range) -> float:
    """:func:`check_number` with a declared :class:`Range`."""
    return check_number(name, value, minimum=allowed.minimum, maximum=allowed.maximum,
                        exclusive_minimum=allowed.exclusive_minimum)


def check_bool(name: str, value) -> bool:
    """``value`` if it is a bool, else :class:`ValueError`."""
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} = {value!r}: must be True or False")
    return bool(value)


def check_finite(name: str, value) -> float:
    """``value`` as a finite float, or :class:`ValueError` saying ``name=value!r;
    allowed: a finite number`` (``value`` after conversion to float)."""
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name}={value!r}; allowed: a finite number")
    return value


def all_finite(xs: Sequence[float]) -> bool:
    """Whether every float of ``xs`` is finite.  The sum is finite only if every
    term is (inf - inf and nan are nan), so one ``sum`` answers the usual case; a sum
    that overflowed from finite terms takes the long way."""
    total = sum(xs)
    return total - total == 0.0 or all(map(math.isfinite, xs))


def check_positive(name: str, value, why: str = "") -> float:
    """:func:`check_finite`, and > 0 (``why`` completes the message: ``" (ahead motion)"``)."""
    value = check_finite(name, value)
    if value <= 0.0:
        raise ValueError(f"{name}={value!r}; allowed: > 0{why}")
    return value
