"""The design specifications of section III, one judgement for every study that
checks them (``python -m master report``'s specification table and ``python -m
master specs``).

Section III of the thesis (Nitsche & Luessow 1976), as printed:

* time: depth changes at even keel, for speeds <= 9 kn 10 ft in <= 120 s and 100 ft
  in <= 240 s; for speeds >= 9 kn 10 ft in <= 60 s and 100 ft in <= 100 s.  Both
  classes include 9 kn: it is judged by the faster requirement (the thesis's own
  Table 12 judges its 9 kn run by 60 s).  No other change is given a time (300 ft:
  reported, not judged);
* overshoot: for depth changes <= 100 ft at most 5 %, >= 100 ft at most 5 ft;
* pitch: "always less than +-2 deg from ordered pitch" (whole run, strictly less);
* mechanical constraints: "plane angle limits according to diagram" (the speed
  schedule 0.015 rad/ft x LIM(U), at most 35 deg) and a pitch of at most 45 deg
  (implied by the 2 deg above).

What is judged are the compensator's plane *commands* (its outputs
``stern_plane_command_deg`` and ``bow_plane_command_deg``), not the plane angles:
the physical boat's actuators clamp the angles to the schedule, so the angles
would always pass.  The commands must stay within the speed schedule at the
measured speed from 5 s after the order (the thesis's plane metric, which quotes
the plateau after the initial spike) and within 35 deg over the whole run.

Turns and out-of-trim runs are not depth changes at even keel in trim: they are
judged on pitch, the plane commands and ``depth_kept`` (the depth within 5 ft of the
order: the largest excursion section III tolerates once a depth is reached); a turn
during a depth change and an out-of-trim depth change also on overshoot.

:func:`judge` takes plain numbers (the run's metrics and
:func:`plane_command_figures`), so it is tested on synthetic ones.
"""
from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from master.outputs.metrics import PLANE_SETTLE_S
from master.studies import thesis_tables as thesis

#: the speed from which the faster time requirement applies (9 kn included), kn
FAST_CLASS_FROM_KN = 9.0
#: section III's time requirements: change ft -> (below 9 kn, from 9 kn on), s
TIME_REQUIREMENTS_S = {10.0: (120.0, 60.0), 100.0: (240.0, 100.0)}
#: the largest depth error, ft, a kept depth may show (the overshoot limit of section III)
DEPTH_KEPT_FT = 5.0
#: angles are recorded at 0.1 s and printed to 0.1 deg: a command on the schedule passes within this
PLANE_LIMIT_TOLERANCE_DEG = 0.05
#: the recorded signals the plane-command figures come from
COMMAND_SIGNALS = {"bow": "compensator.bow_plane_command_deg", "stern": "compensator.stern_plane_command_deg"}
SPEED_SIGNAL = "plant.u_fps"
#: every criterion, in table order
CRITERIA = ("time", "overshoot", "depth_kept", "pitch", "plane_schedule", "plane_limit")
#: scenario kinds judged as depth changes at even keel (time requirement); others as manoeuvres
DEPTH_CHANGE_KINDS = ("depth_change",)


def time_requirement_s(speed_kn: float, depth_change_ft: float) -> float | None:
    """Section III's time for a depth change of ``depth_change_ft`` at ``speed_kn``:
    below 9 kn 10 ft in 120 s and 100 ft in 240 s, from 9 kn on (9 included) 10 ft
    in 60 s and 100 ft in 100 s.  None for any other change (section III gives none)."""
    for change, (slow, fast) in TIME_REQUIREMENTS_S.items():
        if abs(abs(depth_change_ft) - change) < 1e-6:
            return fast if speed_kn >= FAST_CLASS_FROM_KN else slow
    return None


def overshoot_requirement_ft(depth_change_ft: float) -> float | None:
    """Section III's overshoot limit: 5 % of changes up to 100 ft, 5 ft above.
    None without a change."""
    change = abs(depth_change_ft)
    if change < 1e-9:
        return None
    return 0.05 * change if change <= 100.0 else 5.0


def plane_schedule_deg(u_fps) -> np.ndarray:
    """The speed-dependent plane limit of section III at the speeds ``u_fps`` (ft/s):
    0.015 rad/ft x LIM(u), at most 35 deg."""
    from subpilot.compensators import error_limit_ft
    lim = np.array([error_limit_ft(float(u)) for u in np.atleast_1d(np.asarray(u_fps, float))])
    return np.minimum(thesis.MECHANICAL_PLANE_LIMIT_DEG, np.degrees(thesis.PLANE_SCHEDULE_RAD_PER_FT * lim))


def plane_command_figures(time, u_fps, commands: Mapping[str, Any], order_time_s: float = 0.0
                          ) -> dict[str, float | None]:
    """The plane-command figures of one run: for each plane (``commands``: ``bow``,
    ``stern`` -> the command, deg, at ``time``) its largest excess over the speed
    schedule at the measured speed ``u_fps`` from 5 s after the order
    (``<plane>_plane_command_excess_deg``, negative: the margin left) and its
    largest magnitude over the whole run (``peak_<plane>_plane_command_deg``)."""
    t = np.asarray(time, float)
    out: dict[str, float | None] = {}
    if t.size == 0:
        return out
    settled = t >= order_time_s + PLANE_SETTLE_S - 1e-9
    limit = plane_schedule_deg(u_fps)
    for plane, command in commands.items():
        if command is None:
            continue
        a = np.abs(np.asarray(command, float))
        out[f"{plane}_plane_command_excess_deg"] = float(np.max(a[settled] - limit[settled])) if settled.any() \
            else None
        out[f"peak_{plane}_plane_command_deg"] = float(np.max(a))
    return out


def _largest(figures: Mapping[str, Any], pattern: str) -> float | None:
    values = [figures.get(pattern.format(p)) for p in COMMAND_SIGNALS]
    values = [float(v) for v in values if v is not None]
    return max(values) if values else None


def _criterion(required, value, ok: bool, unit: str, what: str) -> dict[str, Any]:
    return {"required": required, "value": value, "unit": unit, "pass": bool(ok), "what": what}


def judge(figures: Mapping[str, Any], *, speed_kn: float, depth_change_ft: float, kind: str = "depth_change",
          status: str = "ok") -> dict[str, Any]:
    """One run against section III.  ``figures``: the run's metrics
    (``depth_reached_s``, ``overshoot_ft``, ``max_pitch_deg``, ``max_depth_deviation_ft``,
    ``final_depth_error_ft``) and :func:`plane_command_figures`; ``speed_kn``: the
    command speed (its class); ``kind``: the scenario's kind (``depth_change`` is
    judged on time, ``turn`` and ``out_of_trim`` on ``depth_kept``).  Returns
    ``{"passed", "failed": [criteria], "criteria": {name: {required, value, unit,
    pass, what}}, "not_judged": {name: reason}}``; a run that did not complete
    fails ``simulation``."""
    crit: dict[str, dict[str, Any]] = {}
    not_judged: dict[str, str] = {}
    change = float(depth_change_ft or 0.0)
    reached = figures.get("depth_reached_s")
    if abs(change) > 1e-9:
        req_t = time_requirement_s(speed_kn, change)
        if kind not in DEPTH_CHANGE_KINDS:
            not_judged["time"] = f"a {kind} run is not a depth change at even keel in trim"
        elif req_t is None:
            not_judged["time"] = f"section III gives no time for a {abs(change):g} ft change"
        else:
            crit["time"] = _criterion(req_t, reached, reached is not None and reached <= req_t, "s",
                                      f"depth reached within {req_t:g} s of the order")
        req_o = overshoot_requirement_ft(change)
        got = figures.get("overshoot_ft")
        crit["overshoot"] = _criterion(req_o, got, got is None or got <= req_o + 1e-12, "ft",
                                       "overshoot beyond the ordered depth (none if never reached)")
    if "time" not in crit:
        key, what = (("max_depth_deviation_ft", "largest |depth - order| over the run") if abs(change) <= 1e-9
                     else ("final_depth_error_ft", "|depth - order| at the end of the run"))
        got = figures.get(key)
        got = None if got is None else abs(float(got))
        crit["depth_kept"] = _criterion(DEPTH_KEPT_FT, got, got is not None and got <= DEPTH_KEPT_FT, "ft", what)
    got = figures.get("max_pitch_deg")
    crit["pitch"] = _criterion(thesis.PITCH_DEVIATION_LIMIT_DEG, got,
                               got is not None and got < thesis.PITCH_DEVIATION_LIMIT_DEG, "deg",
                               "largest |pitch - ordered pitch| over the run, strictly below")
    excess = _largest(figures, "{}_plane_command_excess_deg")
    crit["plane_schedule"] = _criterion(PLANE_LIMIT_TOLERANCE_DEG, excess,
                                        excess is not None and excess <= PLANE_LIMIT_TOLERANCE_DEG, "deg",
                                        "largest excess of a plane command over the speed schedule from "
                                        f"{PLANE_SETTLE_S:g} s after the order")
    peak = _largest(figures, "peak_{}_plane_command_deg")
    limit = thesis.MECHANICAL_PLANE_LIMIT_DEG
    crit["plane_limit"] = _criterion(limit, peak, peak is not None and peak <= limit + PLANE_LIMIT_TOLERANCE_DEG,
                                     "deg", "largest |plane command| over the run")
    failed = [name for name in CRITERIA if name in crit and not crit[name]["pass"]]
    if status != "ok":
        failed.insert(0, "simulation")
    return {"passed": not failed, "failed": failed, "criteria": crit, "not_judged": not_judged}


def command_figures_of(signals: Mapping[str, Any], order_time_s: float) -> dict[str, float | None]:
    """:func:`plane_command_figures` from recorded signals (``time``,
    :data:`SPEED_SIGNAL`, :data:`COMMAND_SIGNALS`); empty if they are missing."""
    if not signals or SPEED_SIGNAL not in signals or "time" not in signals:
        return {}
    commands = {p: signals.get(name) for p, name in COMMAND_SIGNALS.items() if name in signals}
    return plane_command_figures(signals["time"], signals[SPEED_SIGNAL], commands, order_time_s)

