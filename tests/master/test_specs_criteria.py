"""Section III's judgement (master.studies.criteria.judge) on synthetic numbers:
each boundary of the time classes, 300 ft reported but not judged, overshoot,
pitch, and the plane commands (not the angles) against the schedule and 35 deg;
the report's specification check makes the same judgement."""
from __future__ import annotations

import numpy as np
import pytest

from master.studies import criteria
from master.studies.report.checks import spec_check
from master.studies.report.suite import RunSpec
from master.studies.specs import exit_code

#: figures of a run that meets everything (planes well inside the schedule and 35 deg)
GOOD = {"depth_reached_s": 50.0, "overshoot_ft": 0.1, "max_pitch_deg": 0.5, "max_depth_deviation_ft": 10.0,
        "final_depth_error_ft": 0.01, "bow_plane_command_excess_deg": -5.0, "stern_plane_command_excess_deg": -8.0,
        "peak_bow_plane_command_deg": 20.0, "peak_stern_plane_command_deg": 10.0}


def judge(change=10.0, kn=11.0, kind="depth_change", status="ok", **figures):
    return criteria.judge({**GOOD, **figures}, speed_kn=kn, depth_change_ft=change, kind=kind, status=status)


@pytest.mark.parametrize("kn, change, required", [(3.0, 10.0, 120.0), (8.99, 10.0, 120.0), (9.0, 10.0, 60.0),
                                                  (15.0, 10.0, 60.0), (8.99, 100.0, 240.0), (9.0, 100.0, 100.0),
                                                  (9.0, -100.0, 100.0)])
def test_time_classes_put_9_kn_in_the_fast_class(kn, change, required):
    assert criteria.time_requirement_s(kn, change) == required
    assert judge(change, kn, depth_reached_s=required)["criteria"]["time"]["pass"]
    v = judge(change, kn, depth_reached_s=required + 0.1)
    assert v["failed"] == ["time"] and not v["passed"]


def test_300_ft_is_reported_not_judged_on_time_but_must_get_there():
    assert criteria.time_requirement_s(11.0, 300.0) is None
    v = judge(300.0, 11.0, depth_reached_s=500.0, overshoot_ft=4.9)
    assert v["passed"] and "time" not in v["criteria"] and "300 ft" in v["not_judged"]["time"]
    assert v["criteria"]["overshoot"]["required"] == 5.0            # 5 ft above 100 ft
    assert judge(300.0, 11.0, overshoot_ft=5.1)["failed"] == ["overshoot"]
    assert judge(300.0, 11.0, final_depth_error_ft=-6.0)["failed"] == ["depth_kept"]   # never got there


@pytest.mark.parametrize("change, limit", [(10.0, 0.5), (100.0, 5.0), (50.0, 2.5)])
def test_overshoot_is_5_percent_up_to_100_ft(change, limit):
    assert judge(change, overshoot_ft=limit)["passed"]
    assert judge(change, overshoot_ft=limit * 1.01)["failed"] == ["overshoot"]
    never = judge(change, overshoot_ft=None, depth_reached_s=None, final_depth_error_ft=-change)
    assert never["failed"] == (["time"] if change != 50.0 else ["depth_kept"])   # 50 ft: no time given


def test_pitch_must_stay_strictly_below_2_deg():
    assert judge(max_pitch_deg=1.999)["passed"]
    assert judge(max_pitch_deg=2.0)["failed"] == ["pitch"]
    assert judge(max_pitch_deg=None)["failed"] == ["pitch"]


def test_plane_commands_against_schedule_and_35_deg():
    assert judge(bow_plane_command_excess_deg=0.05)["passed"]           # the tolerance
    assert judge(bow_plane_command_excess_deg=0.06)["failed"] == ["plane_schedule"]
    assert judge(peak_stern_plane_command_deg=35.05)["passed"]
    assert judge(peak_stern_plane_command_deg=35.1)["failed"] == ["plane_limit"]
    v = judge(bow_plane_command_excess_deg=None, stern_plane_command_excess_deg=None)
    assert v["failed"] == ["plane_schedule"]                           # no commands recorded: not a pass


def test_turns_and_out_of_trim_are_judged_on_depth_kept_not_time():
    v = judge(0.0, kind="turn", depth_reached_s=None, overshoot_ft=None, max_depth_deviation_ft=4.9)
    assert v["passed"] and set(v["criteria"]) == {"depth_kept", "pitch", "plane_schedule", "plane_limit"}
    assert judge(0.0, kind="turn", max_depth_deviation_ft=5.1)["failed"] == ["depth_kept"]
    v = judge(100.0, kind="out_of_trim", depth_reached_s=400.0, final_depth_error_ft=-4.0)
    assert v["passed"] and "time" in v["not_judged"] and "overshoot" in v["criteria"]
    assert judge(100.0, kind="turn", final_depth_error_ft=-5.5)["failed"] == ["depth_kept"]


def test_a_run_that_failed_to_simulate_fails_simulation_first():
    v = judge(status="failed", max_pitch_deg=3.0)
    assert v["failed"] == ["simulation", "pitch"]


def _signals(t, u_fps, bow_cmd, stern_cmd, bow_angle, stern_angle):
    return {"time": t, "plant.u_fps": np.full_like(t, u_fps),
            "compensator.bow_plane_command_deg": bow_cmd, "compensator.stern_plane_command_deg": stern_cmd,
            "actuators.bow_plane_deg": bow_angle, "actuators.stern_plane_deg": stern_angle}


def test_the_commands_are_judged_not_the_clamped_plane_angles():
    """11 kn: the schedule is 0.015 rad/ft x LIM(18.58 ft/s) = 24.7 deg.  A bow command
    of 60 deg in the first 2 s (clamped by the actuator, whose angle stays within)
    fails 35 deg over the whole run but not the schedule (before 5 s after the order);
    a stern command of 25 deg from 10 s fails the schedule."""
    from subpilot.conversions import kn_to_fps
    u = kn_to_fps(11.0)
    schedule = float(criteria.plane_schedule_deg([u])[0])
    assert schedule == pytest.approx(np.degrees(0.015 * (-1.6655 * u + 59.6875)))
    t = np.arange(0.0, 60.0, 0.1)
    bow = np.where(t < 2.0, 60.0, 10.0)
    stern = np.where(t >= 10.0, schedule + 0.3, 5.0)
    sig = _signals(t, u, bow, stern, np.clip(bow, -schedule, schedule), np.clip(stern, -schedule, schedule))
    fig = criteria.command_figures_of(sig, order_time_s=0.0)
    assert fig["peak_bow_plane_command_deg"] == 60.0
    assert fig["bow_plane_command_excess_deg"] == pytest.approx(10.0 - schedule)
    assert fig["stern_plane_command_excess_deg"] == pytest.approx(0.3)
    v = criteria.judge({**GOOD, **fig}, speed_kn=11.0, depth_change_ft=10.0)
    assert v["failed"] == ["plane_schedule", "plane_limit"]
    # the report's check: the same verdict from the same signals (the angles alone would pass)
    result = {"status": "ok", "kind": "depth_change", "signals": sig, "metrics": GOOD,
              "parameters": {"speed_kn": 11.0, "depth_change_ft": 10.0, "order_time_s": 0.0}}
    check = spec_check(RunSpec("k", "depth_change", "depth_change", (), "label"), result)
    assert check["failed"] == ["plane_schedule", "plane_limit"] and check["pass"] is False
    assert check["mechanical"]["peak_deg"] == 60.0 and check["planes"]["largest_excess_deg"] == pytest.approx(0.3)


def test_exit_code_3_wins_over_1():
    ok = {"status": "ok", "passed": True}
    bad = {"status": "ok", "passed": False}
    broken = {"status": "failed", "passed": False}
    assert exit_code([{"results": [ok, ok]}]) == 0
    assert exit_code([{"results": [ok]}, {"results": [bad]}]) == 1
    assert exit_code([{"results": [bad, broken]}]) == 3
