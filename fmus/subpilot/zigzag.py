"""The switching logic of the zig-zag (overshoot) manoeuvres, as a unit of its own.

ISO 13643 and IMO MSC.137(76) judge a boat by its zig-zags: a control surface is put
over to ``amplitude_deg`` at ``execute_time_s`` (the first execute); when the
response (the heading for the horizontal zig-zag, the pitch angle for the vertical
overshoot manoeuvre ISO 13643 adds for submarines) has changed by ``trigger_deg``
from its value at the first execute, the surface is reversed to the same angle on
the other side (the second execute); when the response reaches ``trigger_deg`` on
the other side, it is reversed again, and so on.  After ``reversals`` reversals
(four in the standard manoeuvres) the surface holds its last angle; ``finished``
turns 1 once the response has then peaked (the manoeuvre is complete).

The unit takes the place of the compensator for the surface it drives: its output
``command_deg`` goes to that actuator's command.  ``first_sign`` is the sign of the
first command (+1: stern plane dive, rudder to port, as the plant's conventions
have them) and ``response_sign`` the sign of the response to a positive command
(-1 for both: a dive stern plane pitches the bow down, a port rudder decreases the
heading), so that the trigger is always reached in the direction the surface
drives the boat.

The logic is discrete: it switches at the communication points at which the
response has crossed the trigger (the response an input, held over the step), so
it has no continuous-time form and the monolithic reference cannot run it.
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from .checks import Range, check_number, check_range
from .unit import ModelError, Unit


#: the first execute is taken at every time t with t + EXECUTE_TOLERANCE_S >= execute_time_s
EXECUTE_TOLERANCE_S = 1e-9


# the unit's arithmetic, as functions of floats: the native build (fmus/native/generate.py) traces
# them into C, the switching around them is fmus/native/zigzag/model.c
def signed_change_deg(sign: float, response_sign: float, response_deg: float, r0_deg: float) -> float:
    """The change of the response from its value at the first execute, deg, in the
    direction the surface (command sign ``sign``) now drives it."""
    return sign * response_sign * (response_deg - r0_deg)


def surface_command_deg(sign: float, amplitude_deg: float) -> float:
    """The command of the surface, deg: the command sign (0 before the first execute) times the amplitude."""
    return sign * amplitude_deg


class ZigZag(Unit):
    """Zig-zag switching: ``command_deg`` from ``response_deg`` (module docstring)."""

    INPUTS = ("response_deg",)
    OUTPUTS = ("command_deg", "reversal_count", "finished")
    FEEDTHROUGH: dict[str, tuple[str, ...]] = {}
    VARIABLES = {
        "response_deg": "The response the trigger is measured on, deg: the heading (yaw) for the horizontal "
                        "zig-zag, the pitch angle for the vertical one",
        "command_deg": "The command of the surface driven, deg: 0 before the first execute, then "
                       "+-amplitude_deg, reversed at each trigger",
        "reversal_count": "Reversals made so far (0 until the second execute)",
        "finished": "1 once the last reversal is made and the response has peaked after it, else 0",
    }
    PARAMETERS = {
        "amplitude_deg": "Surface angle of each execute, deg (magnitude)",
        "trigger_deg": "Change of the response from its value at the first execute that triggers a reversal, "
                       "deg (magnitude)",
        "execute_time_s": "Time of the first execute, s",
        "first_sign": "Sign of the first command: +1 (stern plane dive, rudder to port) or -1",
        "response_sign": "Sign of the response to a positive command: -1 for a stern plane (bow down) and for a "
                         "rudder (heading decreasing), +1 for a bow plane (bow up)",
        "reversals": "Reversals to make before the surface holds (4 in the standard manoeuvres)",
    }
    UNITS_OF = {"first_sign": "1", "response_sign": "1", "reversals": "1", "reversal_count": "1",
                "finished": "1"}
    RANGES = {"amplitude_deg": Range(0.0, 35.0, exclusive_minimum=True),
              "trigger_deg": Range(0.0, exclusive_minimum=True),
              "execute_time_s": Range(0.0),
              "reversals": Range(1.0, 20.0)}

    def __init__(self, *, amplitude_deg: float = 10.0, trigger_deg: float = 10.0, execute_time_s: float = 10.0,
                 first_sign: float = 1.0, response_sign: float = -1.0, reversals: float = 4.0) -> None:
        r = self.RANGES
        self.amplitude_deg = check_range("amplitude_deg", amplitude_deg, r["amplitude_deg"])
        self.trigger_deg = check_range("trigger_deg", trigger_deg, r["trigger_deg"])
        self.execute_time_s = check_range("execute_time_s", execute_time_s, r["execute_time_s"])
        for name, value in (("first_sign", first_sign), ("response_sign", response_sign)):
            if check_number(name, value) not in (1.0, -1.0):
                raise ValueError(f"{name} = {value!r}: must be +1 or -1")
        self.first_sign = float(first_sign)
        self.response_sign = float(response_sign)
        self.reversals = check_range("reversals", reversals, r["reversals"])
        if self.reversals != math.floor(self.reversals):
            raise ValueError(f"reversals = {reversals!r}: must be a whole number")
        self._reset()

    def _reset(self) -> None:
        # started, command sign, reversals made, response at the first execute,
        # the least signed change since the last reversal (the overshoot's extreme), finished
        self._started = False
        self._sign = 0.0
        self._count = 0
        self._r0 = 0.0
        self._extreme = math.inf
        self._finished = False

    # -- co-simulation form ------------------------------------------------------
    def initialize(self, t0: float, inputs: Sequence[float]) -> None:
        self._reset()
        self._update(t0, inputs[0])

    def _update(self, t: float, response: float) -> None:
        """The switching at time ``t`` for the response held from ``t`` on."""
        if not math.isfinite(response):
            raise ModelError(f"response_deg is not finite ({response})")
        if not self._started:
            if t + EXECUTE_TOLERANCE_S < self.execute_time_s:
                return
            self._started, self._sign, self._r0 = True, self.first_sign, response
        # the change of the response in the direction the surface now drives it
        change = signed_change_deg(self._sign, self.response_sign, response, self._r0)
        if self._count < self.reversals:
            if change >= self.trigger_deg:
                self._sign = -self._sign
                self._count += 1
                self._extreme = math.inf
            return
        # after the last reversal the response overshoots against the surface (its
        # change in the surface's direction falls), peaks, and turns back
        if not self._finished:
            if change > self._extreme:
                self._finished = True    # the response has turned: its peak is behind
            self._extreme = min(self._extreme, change)

    def outputs(self, t: float, inputs: Sequence[float]) -> list[float]:
        return [surface_command_deg(self._sign, self.amplitude_deg), float(self._count),
                1.0 if self._finished else 0.0]

    def advance(self, t: float, dt: float, inputs: Sequence[float]) -> None:
        # the response at t + dt is read after the step: the master sets it before
        # the next step, and the switching for t + dt happens then
        self._update(t, inputs[0])

    def get_state(self) -> list[float]:
        return [1.0 if self._started else 0.0, self._sign, float(self._count), self._r0, self._extreme,
                1.0 if self._finished else 0.0]

    def set_state(self, state: Sequence[float]) -> None:
        started, sign, count, r0, peak, finished = state
        self._started, self._sign, self._count = bool(started), float(sign), int(count)
        self._r0, self._extreme, self._finished = float(r0), float(peak), bool(finished)

    # -- no continuous-time form ---------------------------------------------------
    def _no_reference(self):
        raise ModelError("the zig-zag's switching is discrete: it has no continuous-time form, "
                         "and the monolithic reference cannot run it (run the co-simulation)")

    def state_vector(self) -> np.ndarray:
        self._no_reference()

    def derivatives(self, t: float, x: np.ndarray, inputs: Sequence[float]) -> np.ndarray:
        self._no_reference()

    def outputs_at(self, t: float, x: np.ndarray, inputs: Sequence[float]) -> list[float]:
        self._no_reference()
