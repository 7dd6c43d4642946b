"""External input signals: the scenario's orders and forcing functions.

A signal is a function of time only, evaluated by the master at the start of
every communication step and held over it (zero-order hold, as the FMUs hold
their inputs).  Each signal also lists its ``breakpoints`` (times where it jumps
or kinks) so the monolithic reference can stop its adaptive integrator there.

Kinds (the ``kind`` key of a ``[signals."unit.input"]`` table):

* ``constant``: ``value``;
* ``step``: ``time_s``, ``initial``, ``final`` (the DSL's STEP: final from time_s on);
* ``pulse``: ``value``, ``start_s``, ``duration_s``, ``base`` = 0 (``value`` on
  [start_s, start_s + duration_s), e.g. a rudder held then reset);
* ``piecewise``: ``times_s``, ``values``, ``interpolation`` = ``"hold"`` or
  ``"linear"`` (before the first time: the first value);
* ``sine``: ``amplitude``, ``omega_rad_s``, ``phase_rad`` = 0, ``offset`` = 0,
  ``start_s`` = 0 (offset + amplitude sin(omega (t - start_s) + phase) from start_s on;
  the thesis's plane forcing A sin(B t)).
"""
from __future__ import annotations

import bisect
import math
from typing import Any, Callable, Mapping, Sequence

#: communication points are k*h; a jump at T is taken at the point within this of T
TIME_TOLERANCE_S = 1e-9


class SignalError(ValueError):
    """A signal definition is invalid."""


class Signal:
    """Base: ``value(t)`` and ``breakpoints``."""

    kind = ""
    breakpoints: tuple[float, ...] = ()

    def value(self, t: float) -> float:  # pragma: no cover - abstract
        raise NotImplementedError

    def __call__(self, t: float) -> float:
        return self.value(t)

    @property
    def is_constant(self) -> bool:
        return False


class Constant(Signal):
    kind = "constant"

    def __init__(self, value: float):
        self.v = float(value)

    def value(self, t: float) -> float:
        return self.v

    @property
    def is_constant(self) -> bool:
        return True


class Step(Signal):
    kind = "step"

    def __init__(self, time_s: float, initial: float, final: float):
        self.time_s = float(time_s)
        self.initial = float(initial)
        self.final = float(final)
        self._t = self.time_s - TIME_TOLERANCE_S
        self.breakpoints = (self.time_s,)

    def value(self, t: float) -> float:
        return self.final if t >= self._t else self.initial


class Pulse(Signal):
    kind = "pulse"

    def __init__(self, value: float, start_s: float, duration_s: float, base: float = 0.0):
        if duration_s < 0:
            raise SignalError(f"pulse duration_s must be >= 0, got {duration_s}")
        self.v = float(value)
        self.base = float(base)
        self.start_s = float(start_s)
        self.end_s = float(start_s) + float(duration_s)
        self._a = self.start_s - TIME_TOLERANCE_S
        self._b = self.end_s - TIME_TOLERANCE_S
        self.breakpoints = (self.start_s, self.end_s)

    def value(self, t: float) -> float:
        return self.v if self._a <= t < self._b else self.base


class Piecewise(Signal):
    kind = "piecewise"

    def __init__(self, times_s: Sequence[float], values: Sequence[float], interpolation: str = "hold"):
        if len(times_s) == 0 or len(times_s) != len(values):
            raise SignalError("piecewise: times_s and values must be non-empty and of equal length")
        times = [float(x) for x in times_s]
        if any(b < a for a, b in zip(times, times[1:])):
            raise SignalError(f"piecewise: times_s must be non-decreasing, got {times}")
        if interpolation not in ("hold", "linear"):
            raise SignalError(f"piecewise: interpolation must be 'hold' or 'linear', got {interpolation!r}")
        self.times = times
        self.values = [float(v) for v in values]
        self.linear = interpolation == "linear"
        self._shifted = [x - TIME_TOLERANCE_S for x in times]
        self.breakpoints = tuple(times)

    def value(self, t: float) -> float:
        i = bisect.bisect_right(self._shifted, t) - 1
        if i < 0:
            return self.values[0]
        if not self.linear or i == len(self.times) - 1:
            return self.values[i]
        t0, t1 = self.times[i], self.times[i + 1]
        if t1 <= t0:
            return self.values[i + 1]
        a = (t - t0) / (t1 - t0)
        return self.values[i] + a * (self.values[i + 1] - self.values[i])


class Sine(Signal):
    kind = "sine"

    def __init__(self, amplitude: float, omega_rad_s: float, phase_rad: float = 0.0,
                 offset: float = 0.0, start_s: float = 0.0):
        self.amplitude = float(amplitude)
        self.omega = float(omega_rad_s)
        self.phase = float(phase_rad)
        self.offset = float(offset)
        self.start_s = float(start_s)
        self._a = self.start_s - TIME_TOLERANCE_S
        self.breakpoints = (self.start_s,) if self.start_s > 0 else ()

    def value(self, t: float) -> float:
        if t < self._a:
            return self.offset
        return self.offset + self.amplitude * math.sin(self.omega * (t - self.start_s) + self.phase)

    @property
    def is_constant(self) -> bool:
        return self.amplitude == 0.0


_KINDS: dict[str, tuple[type[Signal], tuple[str, ...], tuple[str, ...]]] = {
    # kind: (class, required keys, optional keys)
    "constant": (Constant, ("value",), ()),
    "step": (Step, ("time_s", "initial", "final"), ()),
    "pulse": (Pulse, ("value", "start_s", "duration_s"), ("base",)),
    "piecewise": (Piecewise, ("times_s", "values"), ("interpolation",)),
    "sine": (Sine, ("amplitude", "omega_rad_s"), ("phase_rad", "offset", "start_s")),
}


def signal_keys(kind: str) -> tuple[str, ...]:
    cls, req, opt = _KINDS[kind]
    return ("kind",) + req + opt


def make_signal(spec: Mapping[str, Any], where: str = "signal") -> Signal:
    """Build a signal from a resolved table (numbers, not expressions)."""
    kind = spec.get("kind")
    if not isinstance(kind, str) or kind not in _KINDS:
        import difflib
        hint = difflib.get_close_matches(str(kind), list(_KINDS), n=1, cutoff=0.5)
        raise SignalError(f"{where}: kind = {kind!r}" + (f" (did you mean {hint[0]!r}?)" if hint else "")
                          + f"; allowed: {', '.join(_KINDS)}")
    cls, req, opt = _KINDS[kind]
    extra = [k for k in spec if k != "kind" and k not in req and k not in opt]
    if extra:
        import difflib
        hints = {k: difflib.get_close_matches(k, req + opt, n=1) for k in extra}
        raise SignalError(f"{where}: unknown key(s) {extra} for a {kind} signal"
                          + "".join(f" (did you mean {h[0]!r} for {k!r}?)" for k, h in hints.items() if h)
                          + f"; allowed: {list(req + opt)}")
    missing = [k for k in req if k not in spec]
    if missing:
        raise SignalError(f"{where}: {kind} signal needs {missing}")
    kwargs = {k: spec[k] for k in req + opt if k in spec}
    for k, v in kwargs.items():
        if k == "interpolation":
            continue
        is_list = k in ("times_s", "values")
        if is_list != isinstance(v, (list, tuple)):
            raise SignalError(f"{where}: {k} = {v!r}; allowed: "
                              + ("a list of finite numbers" if is_list else "a finite number"))
        for x in (v if is_list else [v]):
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not _finite(x):
                raise SignalError(f"{where}: {k} = {v!r}; allowed: "
                                  + ("a list of finite numbers" if is_list else "a finite number"))
    if kind == "sine" and not kwargs["omega_rad_s"] > 0:
        raise SignalError(f"{where}: omega_rad_s = {kwargs['omega_rad_s']!r}; allowed: above 0 rad/s "
                          "(a constant is kind = \"constant\")")
    try:
        return cls(**kwargs)
    except (SignalError, TypeError, ValueError, OverflowError) as exc:
        raise SignalError(f"{where}: {exc}") from None


def _finite(x) -> bool:
    try:
        return math.isfinite(x)
    except OverflowError:  # an int beyond the float range
        return False


def breakpoints(signals: Sequence[Signal], t0: float, t1: float) -> list[float]:
    """Sorted distinct breakpoints of all signals strictly inside (t0, t1)."""
    return sorted({b for s in signals for b in s.breakpoints if t0 < b < t1})


SignalFunction = Callable[[float], float]
