"""The plane (and rudder) actuator: a first-order lag with position and rate limits.

Section II.C.3 (actuator model): the response of the plane hydraulics to a step looks like
``1 - exp(-lambda t)``; full travel (35 deg) in about five time constants, 3 to 3.5
s, gives a time constant of 2/3 s: the DSL's ``REALPL(0., .667, ...)`` after each
compensator.  The position limit is the mechanical 35 deg, or, for the bow and
stern planes, the speed-dependent limit that section IV.B.c draws "according to
diagram" (the figure is lost): ``0.015 rad/ft * LIM(U)``
(:func:`subpilot.compensators.error_limit_ft`), capped at 35 deg (coefficients.md, section 6:
34.4 deg at 7 kn, 29.6 at 9, 24.7 at 11, 19.9 at 13, 15.0 at 15 kn).

The configurations the scenarios use:

* **the thesis's** (the ``*_thesis`` scenarios: ``limiter_on = false``): the DSL's
  lag alone, its input and output unclamped, no rate limit (a 2470 deg bow command
  drives it at thousands of deg/s);
* **the physical boat's** (every other closed-loop scenario: :data:`PHYSICAL_ACTUATOR`):
  the command limited to the position limit *before* the lag (``command_limit_on``),
  the lag, and the slew-rate limit :data:`PHYSICAL_RATE_LIMIT_DEG_S`, so that "the
  maximum deflection is reached in 5 time constants", 3.3 s, and "the rate limit is
  taken care of by the actuator" (section III), whatever the compensator commands;
* the unit's defaults: the lag with the position limit applied to the angle only
  (the physical scenarios until the command limit and the slew limit were added).

The slew rate, read from section II.C.3: the lag's rate is proportional to the gap
between command and angle, so, "as the rate of the rudder deflection depends on the
magnitude of the desired angle", its largest rate from rest is that of the largest
command, the mechanical 35 deg: 35 deg / 0.667 s = 52.47 deg/s.  52.5 deg/s keeps
that maximum: a command within the limit, from rest, moves as the thesis's lag, not
touched by the rate limit, and reaches 99.3 % of its deflection (within 35 deg x
exp(-5) = 0.24 deg of it: the thesis's "5 time constants") in 5 x 0.667 = 3.335 s,
within the thesis's "3 to 3.5 sec" (tests/subpilot/test_actuator.py,
``test_full_command_from_rest_reaches_full_deflection_in_five_time_constants``); a
reversal (a gap of up to 70 deg, which the lag alone would cross at up to
105 deg/s) moves at 52.5 deg/s until the gap is 35 deg, then as the lag.  Any rate
from 28 deg/s up gives 99.3 % within 3.5 s; below 52.47 deg/s the rate limit would
slow a full command from rest, and the lag alone could no longer be the thesis's.

There is no wind-up: the angle itself is held at the limit, so it leaves the limit
as soon as the command comes back inside.  Over a communication step the command
and the speed are held and the motion is solved exactly: linear at the rate limit
while the lag would move faster, then the exponential approach
``x = c + (x1 - c) exp(-(t - t1)/T)``; the motion is monotone toward the command,
so clamping the end point at the position limit is exact too.
"""
from __future__ import annotations

import math
from math import copysign, exp, fabs
from typing import Sequence

import numpy as np

from .checks import Range, check_bool, check_number, check_range
from .compensators import positive_error_limit_ft
from .conversions import DEG_PER_RAD
from .unit import ModelError, Unit


#: the parameters of every actuator (one surface, or the three in one unit)
_COMMON_PARAMETERS = {
    "time_constant_s": "Time constant of the first-order actuator lag, s (DSL REALPL(0.667))",
    "limiter_on": "Apply the position limit (max_angle_deg, or the speed schedule) to the angle; off reproduces "
                  "the thesis's unclamped runs",
    "command_limit_on": "With the limiter on: limit the command to the position limit before the lag too "
                        "(the physical actuator; off: only the angle is clamped)",
    "max_angle_deg": "Mechanical position limit, deg",
    "speed_schedule_on": "Use the speed-dependent limit min(max_angle, gain * LIM(U)) on the measured speed",
    "schedule_gain_rad_per_ft": "Design gain of the speed-dependent plane limit, rad/ft (0.015)",
    "rate_limit_deg_s": "Slew-rate limit, deg/s (0: none; the physical actuator's 52.5, 35 deg per time constant)",
}
#: the physical actuator's slew-rate limit, deg/s: the lag's own largest rate from rest for a
#: command within the mechanical 35 deg, 35 deg / 0.667 s = 52.47 deg/s, kept (module docstring)
PHYSICAL_RATE_LIMIT_DEG_S = 52.5
#: the physical boat's actuator parameters, as every closed-loop scenario but the ``*_thesis``
#: ones sets them (tests/master/test_physical_boat.py holds the scenarios to these)
PHYSICAL_ACTUATOR = {"limiter_on": True, "command_limit_on": True, "speed_schedule_on": True,
                     "max_angle_deg": 35.0, "rate_limit_deg_s": PHYSICAL_RATE_LIMIT_DEG_S}
#: the values those real parameters may take (declared as min/max in the FMUs)
ACTUATOR_RANGES = {"time_constant_s": Range(0.0, exclusive_minimum=True),
                   "max_angle_deg": Range(0.0, exclusive_minimum=True),
                   "schedule_gain_rad_per_ft": Range(0.0, exclusive_minimum=True),
                   "rate_limit_deg_s": Range(0.0)}


# -- the arithmetic of the exact step ---------------------------------------------------
# Each piece of PlaneActuator.advance that computes, as a function of floats, calling its
# elementary functions by the module-level names of ELEMENTARY: the native build traces
# these very functions into C (fmus/native/generate.py, sympy's exp, fabs and a printed
# copysign bound to those names), and the native step's branches call what they print.
#: the elementary functions the step's arithmetic calls by name
ELEMENTARY = ("exp", "copysign", "fabs")


def decay_factor(h: float, time_constant_s: float) -> float:
    """exp(-h/T): the lag's decay over ``h`` seconds."""
    return exp(-h / time_constant_s)


def lag_approach(x: float, c: float, decay: float) -> float:
    """The lag's exact approach to the held command: ``c + (x - c) exp(-h/T)``."""
    return c + (x - c) * decay


def linear_phase_s(gap: float, rate: float, time_constant_s: float) -> float:
    """How long the rate limit holds: the lag would move faster than ``rate`` while
    ``|c - x| > rate T``, until the gap has shrunk to ``rate T``."""
    return (fabs(gap) - rate * time_constant_s) / rate


def slew(x: float, gap: float, rate: float, dt: float) -> float:
    """``dt`` seconds at the rate limit, toward the command."""
    return x + copysign(rate * dt, gap)


def slew_end(c: float, gap: float, rate: float, time_constant_s: float) -> float:
    """The angle where the rate limit lets go: ``rate T`` short of the command."""
    return c - copysign(rate * time_constant_s, gap)


def scheduled_limit_deg(max_angle_deg: float, schedule_deg_per_ft: float, limit_ft: float) -> float:
    """The speed-dependent plane limit ``min(max_angle, gain LIM(U))``, deg."""
    return min(max_angle_deg, schedule_deg_per_ft * limit_ft)


class PlaneActuator(Unit):
    """First-order plane actuator ``angle' = (command - angle)/T`` with limits.

    Parameters
    ----------
    time_constant_s : float
        T, 0.667 s (DSL ``REALPL(.667)``), > 0.
    limiter_on : bool
        apply the position limit to the angle (default True); False gives a pure lag
        (and the rate limit, if set), the command unclamped whatever ``command_limit_on``.
    command_limit_on : bool
        with the limiter on, limit the command to the same position limit before the
        lag (default False: only the angle is clamped, after the lag).  The physical
        actuator: a command beyond the limit then moves the angle as a full command
        does, at most ``limit / T`` from rest, not at ``command / T``.  The last
        keyword, so that the FMUs' earlier value references stay as they were.
    max_angle_deg : float
        mechanical limit, 35 deg, > 0.
    speed_schedule_on : bool
        limit the angle to ``min(max_angle_deg, schedule_gain_rad_per_ft * LIM(U))``
        with U the input ``speed_fps`` (bow and stern planes; default False, the
        rudder's fixed 35 deg).  LIM(U) <= 0 (above about 21.2 kn) raises
        :class:`ModelError`.
    schedule_gain_rad_per_ft : float
        0.015 rad/ft: the design value of gc11's DC gain that turns the error limit
        into a plane limit; deliberately not tied to a compensator's K1.  > 0.
    rate_limit_deg_s : float
        maximum angular rate, deg/s; 0 (default) means no rate limit.  >= 0.  The
        physical actuator's is :data:`PHYSICAL_RATE_LIMIT_DEG_S`.
    initial_angle_deg : float
        angle at ``initialize`` (0 deg); within +-max_angle_deg when limited.

    When the speed-dependent limit shrinks below the current angle, the angle is
    clamped at the start of the next step (the output has no direct feedthrough).
    """

    INPUTS = ("command_deg", "speed_fps")
    OUTPUTS = ("angle_deg",)
    FEEDTHROUGH: dict[str, tuple[str, ...]] = {}
    #: the initial angle is clamped to the limit at the initial speed (initialize)
    INITIAL_FEEDTHROUGH = {"angle_deg": ("speed_fps",)}
    VARIABLES = {
        "command_deg": "Commanded plane or rudder angle, deg",
        "speed_fps": "Measured forward speed, ft/s, for the speed-dependent limit schedule",
        "angle_deg": "Actual plane or rudder angle, deg (lagged, limited)",
    }
    PARAMETERS = {**_COMMON_PARAMETERS, "initial_angle_deg": "Initial angle, deg"}
    RANGES = ACTUATOR_RANGES

    def __init__(self, *, time_constant_s: float = 0.667, limiter_on: bool = True,
                 max_angle_deg: float = 35.0, speed_schedule_on: bool = False,
                 schedule_gain_rad_per_ft: float = 0.015, rate_limit_deg_s: float = 0.0,
                 initial_angle_deg: float = 0.0, command_limit_on: bool = False) -> None:
        r = ACTUATOR_RANGES
        self.time_constant_s = check_range("time_constant_s", time_constant_s, r["time_constant_s"])
        self.limiter_on = check_bool("limiter_on", limiter_on)
        self.command_limit_on = check_bool("command_limit_on", command_limit_on)
        self.max_angle_deg = check_range("max_angle_deg", max_angle_deg, r["max_angle_deg"])
        self.speed_schedule_on = check_bool("speed_schedule_on", speed_schedule_on)
        self.schedule_gain_rad_per_ft = check_range("schedule_gain_rad_per_ft", schedule_gain_rad_per_ft,
                                                    r["schedule_gain_rad_per_ft"])
        self.rate_limit_deg_s = check_range("rate_limit_deg_s", rate_limit_deg_s, r["rate_limit_deg_s"])
        bound = self.max_angle_deg if self.limiter_on else None
        self.initial_angle_deg = check_number(
            "initial_angle_deg", initial_angle_deg,
            minimum=None if bound is None else -bound, maximum=bound)
        self._rate = self.rate_limit_deg_s if self.rate_limit_deg_s > 0.0 else math.inf
        self._schedule_deg_per_ft = self.schedule_gain_rad_per_ft * DEG_PER_RAD
        self._decay: dict[float, float] = {}   # exp(-h/T) per step size
        self._x = self.initial_angle_deg

    # -- the limits -------------------------------------------------------------
    def angle_limit_deg(self, t: float, speed_fps: float) -> float:
        """The position limit (deg) in force for ``speed_fps`` (inf if off)."""
        if not self.limiter_on:
            return math.inf
        if not self.speed_schedule_on:
            return self.max_angle_deg
        lim_ft = positive_error_limit_ft(speed_fps, t, type(self).__name__)
        return scheduled_limit_deg(self.max_angle_deg, self._schedule_deg_per_ft, lim_ft)

    def _command(self, t: float, inputs: Sequence[float]) -> float:
        c = inputs[0]
        if not math.isfinite(c):
            raise ModelError(f"{type(self).__name__}: command_deg = {c!r} at t = {t:g} s is not finite")
        return c

    # -- co-simulation form ------------------------------------------------------
    def initialize(self, t0: float, inputs: Sequence[float]) -> None:
        lim = self.angle_limit_deg(t0, inputs[1])
        self._x = min(lim, max(-lim, self.initial_angle_deg))

    def outputs(self, t: float, inputs: Sequence[float]) -> list[float]:
        return [self._x]

    def advance(self, t: float, dt: float, inputs: Sequence[float]) -> None:
        c = inputs[0]
        if not dt > 0.0 or c - c != 0.0:      # dt <= 0 or NaN, or a command that is not finite
            if not dt >= 0.0:
                raise ModelError(f"{type(self).__name__}: step dt = {dt!r} at t = {t:g} s must be >= 0")
            c = self._command(t, inputs)      # raises for a command that is not finite
        if self.limiter_on:
            lim = self.angle_limit_deg(t, inputs[1])
            x = self._x
            x = -lim if x < -lim else (lim if x > lim else x)
            if self.command_limit_on:         # the command limited before the lag
                c = -lim if c < -lim else (lim if c > lim else c)
        else:
            lim, x = math.inf, self._x
        if dt == 0.0:
            self._x = x
            return
        rate = self._rate
        if rate == math.inf:                  # no rate limit: the exponential approach only
            x = lag_approach(x, c, self._decay.get(dt) or self._new_decay(dt))
        else:
            T = self.time_constant_s
            gap = c - x
            linear_s = linear_phase_s(gap, rate, T)   # the linear phase, then the lag
            if linear_s >= dt:
                x = slew(x, gap, rate, dt)
            elif linear_s > 0.0:
                x = lag_approach(slew_end(c, gap, rate, T), c, decay_factor(dt - linear_s, T))
            else:
                x = lag_approach(x, c, self._decay.get(dt) or self._new_decay(dt))
        self._x = -lim if x < -lim else (lim if x > lim else x)

    def _new_decay(self, h: float) -> float:
        """exp(-h/T), cached per step size (a lookup that finds 0.0, an underflow, computes it again)."""
        if len(self._decay) >= 32:
            self._decay.clear()
        decay = self._decay[h] = decay_factor(h, self.time_constant_s)
        return decay

    def get_state(self) -> list[float]:
        return [self._x]

    def set_state(self, state: Sequence[float]) -> None:
        if len(state) != 1 or not math.isfinite(state[0]):
            raise ModelError(f"{type(self).__name__}: set_state needs one finite float, got {list(state)!r}")
        self._x = float(state[0])

    # -- continuous form ---------------------------------------------------------
    def state_vector(self) -> np.ndarray:
        return np.array([self._x])

    def derivatives(self, t: float, x: np.ndarray, inputs: Sequence[float]) -> np.ndarray:
        angle, c = x[0], self._command(t, inputs)
        lim = self.angle_limit_deg(t, inputs[1])        # inf with the limiter off
        if self.command_limit_on:
            c = min(lim, max(-lim, c))
        rate = (c - angle) / self.time_constant_s
        rate = max(-self._rate, min(self._rate, rate))
        if (angle >= lim and rate > 0.0) or (angle <= -lim and rate < 0.0):
            rate = 0.0
        return np.array([rate])

    def outputs_at(self, t: float, x: np.ndarray, inputs: Sequence[float]) -> list[float]:
        return [float(x[0])]

    def project(self, t: float, x: np.ndarray, inputs: Sequence[float]) -> np.ndarray:
        if not self.limiter_on:
            return x
        lim = self.angle_limit_deg(t, inputs[1])
        return np.array([min(lim, max(-lim, x[0]))])


class PlaneActuators(Unit):
    """The boat's three actuators as one unit: stern plane, bow plane and rudder,
    each a :class:`PlaneActuator` (the same lag, limits and exact step), with the
    measured speed shared.  One unit instead of three is one FMU, so a master makes
    three FMI calls a step for the actuators, not nine.

    Parameters are those of :class:`PlaneActuator`, for all three channels, except:

    speed_schedule_on : bool
        the speed-dependent limit for the stern and bow planes (section IV.B.c);
        the rudder keeps its fixed ``max_angle_deg``.
    initial_stern_plane_deg, initial_bow_plane_deg, initial_rudder_deg : float
        each channel's ``initial_angle_deg``.
    """

    CHANNELS = ("stern_plane", "bow_plane", "rudder")
    INPUTS = ("stern_plane_command_deg", "bow_plane_command_deg", "rudder_command_deg", "speed_fps")
    OUTPUTS = ("stern_plane_deg", "bow_plane_deg", "rudder_deg")
    FEEDTHROUGH: dict[str, tuple[str, ...]] = {}
    #: the planes' initial angles are clamped to their limit at the initial speed (initialize;
    #: the rudder's limit is fixed)
    INITIAL_FEEDTHROUGH = {"stern_plane_deg": ("speed_fps",), "bow_plane_deg": ("speed_fps",)}
    VARIABLES = {
        "stern_plane_command_deg": "Commanded stern plane angle, deg",
        "bow_plane_command_deg": "Commanded bow plane angle, deg",
        "rudder_command_deg": "Commanded rudder angle, deg",
        "speed_fps": "Measured forward speed, ft/s, for the speed-dependent limit schedule of the planes",
        "stern_plane_deg": "Actual stern plane angle delta_s, deg (lagged, limited)",
        "bow_plane_deg": "Actual bow plane angle delta_b, deg (lagged, limited)",
        "rudder_deg": "Actual rudder angle delta_r, deg (lagged, limited)",
    }
    PARAMETERS = {
        **_COMMON_PARAMETERS,
        # the schedule applies to the planes, not the rudder
        "speed_schedule_on": "Stern and bow planes: use the speed-dependent limit min(max_angle, gain * LIM(U)) "
                             "on the measured speed (the rudder keeps max_angle_deg)",
        "initial_stern_plane_deg": "Initial stern plane angle, deg",
        "initial_bow_plane_deg": "Initial bow plane angle, deg",
        "initial_rudder_deg": "Initial rudder angle, deg",
    }
    RANGES = ACTUATOR_RANGES

    def __init__(self, *, time_constant_s: float = 0.667, limiter_on: bool = True,
                 max_angle_deg: float = 35.0, speed_schedule_on: bool = False,
                 schedule_gain_rad_per_ft: float = 0.015, rate_limit_deg_s: float = 0.0,
                 initial_stern_plane_deg: float = 0.0, initial_bow_plane_deg: float = 0.0,
                 initial_rudder_deg: float = 0.0, command_limit_on: bool = False) -> None:
        common = dict(time_constant_s=time_constant_s, limiter_on=limiter_on,
                      command_limit_on=command_limit_on, max_angle_deg=max_angle_deg,
                      schedule_gain_rad_per_ft=schedule_gain_rad_per_ft, rate_limit_deg_s=rate_limit_deg_s)
        initial = (initial_stern_plane_deg, initial_bow_plane_deg, initial_rudder_deg)
        channels = []
        for name, angle, schedule in zip(self.CHANNELS, initial, (speed_schedule_on, speed_schedule_on, False)):
            try:
                channels.append(PlaneActuator(**common, speed_schedule_on=schedule, initial_angle_deg=angle))
            except ValueError as exc:   # name the parameter as this unit calls it
                raise ValueError(str(exc).replace("initial_angle_deg", f"initial_{name}_deg")) from None
        self.channels: tuple[PlaneActuator, PlaneActuator, PlaneActuator] = tuple(channels)
        self.speed_schedule_on = check_bool("speed_schedule_on", speed_schedule_on)

    # -- co-simulation form ------------------------------------------------------
    def initialize(self, t0: float, inputs: Sequence[float]) -> None:
        speed = inputs[3]
        for i, ch in enumerate(self.channels):
            ch.initialize(t0, (inputs[i], speed))

    def outputs(self, t: float, inputs: Sequence[float]) -> list[float]:
        s, b, r = self.channels
        return [s._x, b._x, r._x]

    def advance(self, t: float, dt: float, inputs: Sequence[float]) -> None:
        s, b, r = self.channels
        speed = inputs[3]
        s.advance(t, dt, (inputs[0], speed))
        b.advance(t, dt, (inputs[1], speed))
        r.advance(t, dt, (inputs[2], speed))

    def get_state(self) -> list[float]:
        return [ch._x for ch in self.channels]

    def set_state(self, state: Sequence[float]) -> None:
        if len(state) != 3:
            raise ModelError(f"PlaneActuators: set_state needs three floats (stern, bow, rudder), "
                             f"got {list(state)!r}")
        for ch, x in zip(self.channels, state):
            ch.set_state([x])

    # -- continuous form ---------------------------------------------------------
    def state_vector(self) -> np.ndarray:
        return np.array(self.get_state(), dtype=float)

    def derivatives(self, t: float, x: np.ndarray, inputs: Sequence[float]) -> np.ndarray:
        speed = inputs[3]
        return np.concatenate([ch.derivatives(t, x[i:i + 1], (inputs[i], speed))
                               for i, ch in enumerate(self.channels)])

    def outputs_at(self, t: float, x: np.ndarray, inputs: Sequence[float]) -> list[float]:
        return [float(v) for v in x]

    def project(self, t: float, x: np.ndarray, inputs: Sequence[float]) -> np.ndarray:
        speed = inputs[3]
        return np.concatenate([ch.project(t, x[i:i + 1], (inputs[i], speed))
                               for i, ch in enumerate(self.channels)])
