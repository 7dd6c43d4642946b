"""A signal source: the scenario's external inputs as a unit of their own.

A scenario's orders and forcing functions (the depth-order step, the rudder pulse
or schedule, the plane forcing ``A sin(B t)``) are applied by our master itself
(``master/signals.py``).  A host that only runs FMUs (libcosim from an SSP
archive, an FMU container) needs them as an FMU: this unit, packaged as
``SignalGenerator.fmu``, gives the same function of time from its parameters.

Kinds (parameter ``kind``), with the parameters each reads (the same names and
meaning as the keys of a scenario's ``[signals."unit.input"]`` table):

* ``constant``: ``value``;
* ``step``: ``time_s``, ``initial``, ``final``; final from time_s on;
* ``pulse``: ``value``, ``start_s``, ``duration_s``, ``base``; value on
  [start_s, start_s + duration_s), base elsewhere;
* ``piecewise``: ``breakpoints`` = n (1 ... :data:`MAX_BREAKPOINTS`), the breakpoints
  ``time_1_s`` ... ``time_<n>_s`` (non-decreasing) and their values ``value_1`` ...
  ``value_<n>``, ``interpolation`` = hold or linear; before the first time, the first
  value;
* ``sine``: ``amplitude``, ``omega_rad_s``, ``phase_rad``, ``offset``, ``start_s``;
  offset + amplitude sin(omega (t - start_s) + phase) from start_s on, offset before.

``kind`` and ``interpolation`` are Integer parameters of the FMU, the index of the
name in :data:`KINDS` (0 constant, 1 step, 2 pulse, 3 piecewise, 4 sine) and
:data:`INTERPOLATIONS` (0 hold, 1 linear); in Python they are the names.  FMI 2.0
has no arrays, and the piecewise table is Real parameters, a fixed maximum of
:data:`MAX_BREAKPOINTS` pairs and the Integer count ``breakpoints`` of those read
(the parameters past the count are ignored): every host sets Reals and Integers,
not every one Strings (OMSimulator has none).  A scenario's ``times_s`` and
``values`` lists are translated by the master (``master/scenario/ssp.py``);
:func:`breakpoint_parameters` does it here.

A jump at time T is taken at every time within :data:`TIME_TOLERANCE_S` of T, so
that communication points k*h that round to just below T see it.

These are the functions of ``master/signals.py``, written again on purpose (the
test ``test_signal_generator_is_the_master_signal_for_every_kind`` pins them
equal): an FMU cannot import the master, and the master does not import this
package (a pythonfmu FMU refuses a copy of ``subpilot`` from another build
already imported in its process).

The signal has no unit of its own: the outputs ``y``, ``y_ft``, ``y_deg`` ... all
carry the same value and differ only in the unit they declare, so that a host
connects the one whose unit is the input's (no conversion).  The output at time t
is the signal at t; the unit has no state and no inputs.
"""
from __future__ import annotations

import bisect
import inspect
from math import sin
from typing import Sequence

from .checks import Range, check_number
from .interpolation import blend, fraction
from .unit import ModelError, StatelessUnit

#: communication points are k*h; a jump at T is taken at the point within this of T
TIME_TOLERANCE_S = 1e-9

KINDS = ("constant", "step", "pulse", "piecewise", "sine")
INTERPOLATIONS = ("hold", "linear")

#: the most breakpoints of a piecewise signal (Real parameters time_<k>_s, value_<k> of the FMU)
MAX_BREAKPOINTS = 16
TIME_PARAMETERS = tuple(f"time_{k}_s" for k in range(1, MAX_BREAKPOINTS + 1))
VALUE_PARAMETERS = tuple(f"value_{k}" for k in range(1, MAX_BREAKPOINTS + 1))

#: the parameters each kind reads (all others are ignored)
KIND_PARAMETERS: dict[str, tuple[str, ...]] = {
    "constant": ("value",),
    "step": ("time_s", "initial", "final"),
    "pulse": ("value", "start_s", "duration_s", "base"),
    "piecewise": ("breakpoints", *TIME_PARAMETERS, *VALUE_PARAMETERS, "interpolation"),
    "sine": ("amplitude", "omega_rad_s", "phase_rad", "offset", "start_s"),
}

#: output name -> the unit it declares (by its suffix, see subpilot.fmi_adapter.unit_of)
OUTPUT_UNITS = {"y": "1", "y_ft": "ft", "y_deg": "deg", "y_deg_s": "deg/s", "y_rad_s": "rad/s",
                "y_fps": "ft/s", "y_kn": "kn", "y_lb": "lb", "y_s": "s"}


# the signal's arithmetic, as functions of floats calling sin by its module-level name
# (ELEMENTARY): the native build (fmus/native/generate.py) traces them into C, and the
# branches of value_at around them are fmus/native/signal_generator/model.c
ELEMENTARY = ("sin",)


def taken_from_s(event_s: float) -> float:
    """The earliest time at which an event (a jump) at ``event_s`` is taken, s."""
    return event_s - TIME_TOLERANCE_S


def pulse_end_s(start_s: float, duration_s: float) -> float:
    """The end of a pulse, s."""
    return start_s + duration_s


def sine_value(offset: float, amplitude: float, omega_rad_s: float, phase_rad: float, start_s: float,
               t: float) -> float:
    """offset + amplitude sin(omega (t - start_s) + phase) at time ``t``."""
    return offset + amplitude * sin(omega_rad_s * (t - start_s) + phase_rad)


def breakpoint_parameters(times_s: Sequence[float], values: Sequence[float]) -> dict[str, float | int]:
    """A piecewise table as the parameters of the generator: ``breakpoints`` and the
    first ``time_<k>_s``, ``value_<k>``; :class:`ValueError` for tables of unequal
    length, empty or longer than :data:`MAX_BREAKPOINTS`."""
    if not 1 <= len(times_s) <= MAX_BREAKPOINTS or len(times_s) != len(values):
        raise ValueError(f"times_s = {list(times_s)!r}, values = {list(values)!r}: need the same number, "
                         f"1 to {MAX_BREAKPOINTS}, of times and values")
    return {"breakpoints": len(times_s), **dict(zip(TIME_PARAMETERS, map(float, times_s))),
            **dict(zip(VALUE_PARAMETERS, map(float, values)))}


class SignalGenerator(StatelessUnit):
    """A function of time given by its parameters (see the module doc for the kinds).

    Parameters
    ----------
    kind : str
        constant, step, pulse, piecewise or sine.
    value : float
        constant value; pulse height.
    time_s, initial, final : float
        step time (s), value before it and from it on.
    start_s, duration_s, base : float
        pulse (and sine) start (s), pulse length (s, >= 0), value outside the pulse.
    breakpoints : int
        piecewise: the number n of breakpoints read, 1 to :data:`MAX_BREAKPOINTS`.
    time_1_s ... time_16_s, value_1 ... value_16 : float
        piecewise: the breakpoints (s, the first n non-decreasing) and their values
        (:func:`breakpoint_parameters` makes them from two lists).
    interpolation : str
        piecewise: hold (value of the last breakpoint passed) or linear.
    amplitude, omega_rad_s, phase_rad, offset : float
        sine: offset + amplitude sin(omega_rad_s (t - start_s) + phase_rad).
    """

    INPUTS: tuple[str, ...] = ()
    OUTPUTS = tuple(OUTPUT_UNITS)
    FEEDTHROUGH: dict[str, tuple[str, ...]] = {}
    VARIABLES = {name: (f"The signal in {unit}" if unit != "1" else
                        "The signal, dimensionless (or of an undeclared unit)")
                 + "; every output has the same value, each declares another unit (connect the one of the input)"
                 for name, unit in OUTPUT_UNITS.items()}
    PARAMETERS = {
        "kind": "The signal's kind, each reading only its own parameters",
        "value": "constant: the value; pulse: the value on [start_s, start_s + duration_s)",
        "time_s": "step: the time from which the signal is final, s",
        "initial": "step: the value before time_s",
        "final": "step: the value from time_s on",
        "start_s": "pulse: start of the pulse, s; sine: start of the sine (offset before), s",
        "duration_s": "pulse: length of the pulse, s (>= 0)",
        "base": "pulse: the value outside the pulse",
        "breakpoints": f"piecewise: the number n of breakpoints read (time_1_s, value_1 ... time_n_s, value_n), "
                       f"1 to {MAX_BREAKPOINTS}",
        **{t: f"piecewise: time of breakpoint {k}, s (the first n non-decreasing)"
           for k, t in enumerate(TIME_PARAMETERS, 1)},
        **{v: f"piecewise: value at breakpoint {k}" for k, v in enumerate(VALUE_PARAMETERS, 1)},
        "interpolation": "piecewise: hold (last breakpoint's value) or linear; before the first time the first "
                         "value",
        "amplitude": "sine: amplitude A of offset + A sin(omega (t - start_s) + phase)",
        "omega_rad_s": "sine: angular frequency omega, rad/s",
        "phase_rad": "sine: phase, rad",
        "offset": "sine: offset (also the value before start_s)",
    }
    #: the signal's values carry the unit of the output read; rad counts as dimensionless
    UNITS_OF = {"y": "1", "value": "1", "initial": "1", "final": "1", "base": "1", "amplitude": "1",
                "offset": "1", "phase_rad": "1", **{v: "1" for v in VALUE_PARAMETERS}}
    CHOICES = {"kind": KINDS, "interpolation": INTERPOLATIONS}
    INTEGER_PARAMETERS = ("breakpoints",)
    RANGES = {"breakpoints": Range(1.0, float(MAX_BREAKPOINTS))}

    def __init__(self, *, kind: str = "constant", value: float = 0.0, time_s: float = 0.0,
                 initial: float = 0.0, final: float = 0.0, start_s: float = 0.0, duration_s: float = 0.0,
                 base: float = 0.0, breakpoints: int = 1, interpolation: str = "hold",
                 amplitude: float = 0.0, omega_rad_s: float = 0.0, phase_rad: float = 0.0,
                 offset: float = 0.0, **table: float) -> None:
        # ``table``: time_<k>_s and value_<k>, keywords of the signature set below the class
        unknown = sorted(set(table) - set(TIME_PARAMETERS) - set(VALUE_PARAMETERS))
        if unknown:
            raise TypeError(f"SignalGenerator: unexpected keyword(s) {', '.join(unknown)}")
        if kind not in KINDS:
            raise ValueError(f"kind = {kind!r}: must be one of {', '.join(KINDS)}")
        self.kind = kind
        self.value = check_number("value", value)
        self.time_s = check_number("time_s", time_s)
        self.initial = check_number("initial", initial)
        self.final = check_number("final", final)
        self.start_s = check_number("start_s", start_s)
        self.duration_s = check_number("duration_s", duration_s)
        self.base = check_number("base", base)
        self.amplitude = check_number("amplitude", amplitude)
        self.omega_rad_s = check_number("omega_rad_s", omega_rad_s)
        self.phase_rad = check_number("phase_rad", phase_rad)
        self.offset = check_number("offset", offset)
        if interpolation not in INTERPOLATIONS:
            raise ValueError(f"interpolation = {interpolation!r}: must be one of {', '.join(INTERPOLATIONS)}")
        self.interpolation = interpolation
        if isinstance(breakpoints, bool) or not isinstance(breakpoints, (int, float)) or breakpoints != int(breakpoints) \
                or not 1 <= breakpoints <= MAX_BREAKPOINTS:
            raise ValueError(f"breakpoints = {breakpoints!r}: must be an integer from 1 to {MAX_BREAKPOINTS}")
        n = int(breakpoints)
        self.times = [check_number(t, table.get(t, 0.0)) for t in TIME_PARAMETERS[:n]]
        self.values = [check_number(v, table.get(v, 0.0)) for v in VALUE_PARAMETERS[:n]]
        if kind == "pulse" and self.duration_s < 0.0:
            raise ValueError(f"duration_s = {duration_s!r}: must be >= 0")
        if kind == "piecewise" and any(b < a for a, b in zip(self.times, self.times[1:])):
            raise ValueError(f"time_1_s ... time_{n}_s = {self.times!r}: must be non-decreasing")
        self._shifted = [taken_from_s(x) for x in self.times]

    # -- the signal ------------------------------------------------------------
    def value_at(self, t: float) -> float:
        """The signal at time ``t`` (s)."""
        kind = self.kind
        if kind == "constant":
            return self.value
        if kind == "step":
            return self.final if t >= taken_from_s(self.time_s) else self.initial
        if kind == "pulse":
            inside = taken_from_s(self.start_s) <= t < taken_from_s(pulse_end_s(self.start_s, self.duration_s))
            return self.value if inside else self.base
        if kind == "sine":
            if t < taken_from_s(self.start_s):
                return self.offset
            return sine_value(self.offset, self.amplitude, self.omega_rad_s, self.phase_rad, self.start_s, t)
        # piecewise
        i = bisect.bisect_right(self._shifted, t) - 1
        if i < 0:
            return self.values[0]
        if self.interpolation == "hold" or i == len(self.times) - 1:
            return self.values[i]
        t0, t1 = self.times[i], self.times[i + 1]
        if t1 <= t0:
            return self.values[i + 1]
        return blend(self.values[i], self.values[i + 1], fraction(t, t0, t1))

    @property
    def breakpoints(self) -> tuple[float, ...]:
        """Times where the signal jumps or kinks."""
        if self.kind == "step":
            return (self.time_s,)
        if self.kind == "pulse":
            return (self.start_s, self.start_s + self.duration_s)
        if self.kind == "piecewise":
            return tuple(self.times)
        if self.kind == "sine" and self.start_s > 0:
            return (self.start_s,)
        return ()

    # -- co-simulation form ------------------------------------------------------
    def initialize(self, t0: float, inputs: Sequence[float]) -> None:
        pass

    def outputs(self, t: float, inputs: Sequence[float]) -> list[float]:
        return [self.value_at(t)] * len(self.OUTPUTS)

    def advance(self, t: float, dt: float, inputs: Sequence[float]) -> None:
        if not dt >= 0.0:
            raise ModelError(f"SignalGenerator: step dt = {dt!r} at t = {t:g} s must be >= 0")


# the breakpoint table's keywords, explicit in the signature (what subpilot.fmi_adapter.parameters_of
# reads: every FMU parameter is a constructor keyword with its default)
_signature = inspect.signature(SignalGenerator.__init__)
SignalGenerator.__init__.__signature__ = _signature.replace(parameters=[
    *(p for p in _signature.parameters.values() if p.kind != inspect.Parameter.VAR_KEYWORD),
    *(inspect.Parameter(name, inspect.Parameter.KEYWORD_ONLY, default=0.0, annotation=float)
      for name in TIME_PARAMETERS + VALUE_PARAMETERS)])
del _signature
