"""A stern-plane jam and the recovery from it, as a unit of its own.

The casualty the safe operating envelope of a submarine is drawn for: at
``jam_time_s`` the stern planes jam at ``jam_deg`` (+ = dive) and stay there; after
``reaction_s`` (the crew's reaction) the recovery starts, if ``recovery`` is on:
bow planes ordered to full rise (``recovery_bow_deg``, + = rise), the propulsion's
command speed to ``recovery_speed_kn`` (0: stopped) and, if ``recovery_blow_lb_s`` > 0, the
ballast blow (lb/s from the auxiliary tank).

Where it sits: the stern plane *angle* passes through it on its way from the
actuators to the plant (a jam is the plane stuck, so it bypasses the actuator's
lag and limits: jammed means the angle is ``jam_deg`` from ``jam_time_s`` on, a
step), the bow plane *command* on its way from the compensator to the actuators
(the recovery's full rise is an order, which the actuator carries out with its lag
and its limits), and its ``speed_command_kn`` and ``blow_lb_s`` go to the plant's
inputs of those names.  Before the jam everything passes unchanged and the command
speed is ``command_speed_kn``.

A unit rather than the scenario's signals: a signal can only drive an input that
nothing is connected to, while the jam and the recovery take over connected
values (the actuator's angle, the compensator's order) at a time; and one unit
makes the whole sequence one named, tested piece whose ``phase`` output (0 before
the jam, 1 jammed, 2 recovering) is recorded with the run.

It has no state: its outputs are functions of the time and its inputs (direct
feedthrough), so the monolithic reference runs it as well.
"""
from __future__ import annotations

from typing import Sequence

from .checks import Range, check_bool, check_range
from .unit import ModelError, StatelessUnit

#: phase output values
NORMAL, JAMMED, RECOVERING = 0.0, 1.0, 2.0


#: a time t is at or past an event at T when t + EVENT_TOLERANCE_S >= T (communication points k h
#: that round to just below T see it)
EVENT_TOLERANCE_S = 1e-9


def recovery_start_s(jam_time_s: float, reaction_s: float) -> float:
    """The time the recovery starts, s: the jam's time and the crew's reaction (traced into
    the native unit by fmus/native/generate.py)."""
    return jam_time_s + reaction_s


class JamRecovery(StatelessUnit):
    """Stern-plane jam and recovery sequence (module docstring)."""

    INPUTS = ("stern_plane_in_deg", "bow_plane_command_in_deg")
    OUTPUTS = ("stern_plane_deg", "bow_plane_command_deg", "speed_command_kn", "blow_lb_s", "phase")
    FEEDTHROUGH = {"stern_plane_deg": ("stern_plane_in_deg",),
                   "bow_plane_command_deg": ("bow_plane_command_in_deg",)}
    VARIABLES = {
        "stern_plane_in_deg": "Stern plane angle from the actuators, deg (+ dive)",
        "bow_plane_command_in_deg": "Bow plane command from the compensator, deg (+ rise)",
        "stern_plane_deg": "Stern plane angle to the plant, deg (+ dive): the actuators' before the jam, jam_deg "
                           "from jam_time_s on",
        "bow_plane_command_deg": "Bow plane command to the actuators, deg (+ rise): the compensator's, "
                                 "recovery_bow_deg once the recovery starts",
        "speed_command_kn": "Command speed to the plant, kn: command_speed_kn, recovery_speed_kn once the recovery "
                            "starts",
        "blow_lb_s": "Ballast blow to the plant, lb/s: 0, recovery_blow_lb_s once the recovery starts",
        "phase": "0 before the jam, 1 jammed (the crew reacting), 2 recovering",
    }
    PARAMETERS = {
        "jam_time_s": "Time the stern planes jam, s",
        "jam_deg": "Angle the stern planes jam at, deg (+ dive)",
        "reaction_s": "Time from the jam to the recovery, s",
        "recovery": "Recover (bow planes, speed, blow) after reaction_s; false: the jam with nothing done",
        "recovery_bow_deg": "Bow plane order of the recovery, deg (+ rise; full rise is 35)",
        "recovery_speed_kn": "Command speed of the recovery, kn (0: propulsion stopped)",
        "recovery_blow_lb_s": "Ballast blow of the recovery, lb/s from the auxiliary tank (0: none)",
        "command_speed_kn": "Command speed before the recovery, kn (the plant's command_speed_kn)",
    }
    UNITS_OF = {"phase": "1"}
    RANGES = {"jam_time_s": Range(0.0), "jam_deg": Range(-35.0, 35.0), "reaction_s": Range(0.0),
              "recovery_bow_deg": Range(-35.0, 35.0), "recovery_speed_kn": Range(0.0, 20.0),
              "recovery_blow_lb_s": Range(0.0), "command_speed_kn": Range(0.0, 20.0, exclusive_minimum=True)}

    def __init__(self, *, jam_time_s: float = 10.0, jam_deg: float = 20.0, reaction_s: float = 3.0,
                 recovery: bool = True, recovery_bow_deg: float = 35.0, recovery_speed_kn: float = 0.0,
                 recovery_blow_lb_s: float = 0.0, command_speed_kn: float = 11.0) -> None:
        r = self.RANGES
        self.jam_time_s = check_range("jam_time_s", jam_time_s, r["jam_time_s"])
        self.jam_deg = check_range("jam_deg", jam_deg, r["jam_deg"])
        self.reaction_s = check_range("reaction_s", reaction_s, r["reaction_s"])
        self.recovery = check_bool("recovery", recovery)
        self.recovery_bow_deg = check_range("recovery_bow_deg", recovery_bow_deg, r["recovery_bow_deg"])
        self.recovery_speed_kn = check_range("recovery_speed_kn", recovery_speed_kn, r["recovery_speed_kn"])
        self.recovery_blow_lb_s = check_range("recovery_blow_lb_s", recovery_blow_lb_s, r["recovery_blow_lb_s"])
        self.command_speed_kn = check_range("command_speed_kn", command_speed_kn, r["command_speed_kn"])
        self.recovery_time_s = recovery_start_s(self.jam_time_s, self.reaction_s)

    def phase_at(self, t: float) -> float:
        """The phase at time ``t`` (s): :data:`NORMAL`, :data:`JAMMED` or :data:`RECOVERING`."""
        if t + EVENT_TOLERANCE_S < self.jam_time_s:
            return NORMAL
        if self.recovery and t + EVENT_TOLERANCE_S >= self.recovery_time_s:
            return RECOVERING
        return JAMMED

    # -- co-simulation form ------------------------------------------------------------
    def initialize(self, t0: float, inputs: Sequence[float]) -> None:
        pass

    def outputs(self, t: float, inputs: Sequence[float]) -> list[float]:
        stern, bow = inputs[0], inputs[1]
        if not (stern - stern == 0.0 and bow - bow == 0.0):
            raise ModelError(f"JamRecovery at t={t:.6g} s: input not finite (stern {stern}, bow {bow})")
        phase = self.phase_at(t)
        if phase == NORMAL:
            return [stern, bow, self.command_speed_kn, 0.0, phase]
        if phase == JAMMED:
            return [self.jam_deg, bow, self.command_speed_kn, 0.0, phase]
        return [self.jam_deg, self.recovery_bow_deg, self.recovery_speed_kn, self.recovery_blow_lb_s, phase]

    def advance(self, t: float, dt: float, inputs: Sequence[float]) -> None:
        pass   # no state: the outputs are functions of the time and the inputs
