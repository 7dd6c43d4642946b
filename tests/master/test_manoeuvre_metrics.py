"""The manoeuvre metrics on synthetic trajectories with known answers."""
from __future__ import annotations

import math

import numpy as np
import pytest

from master.outputs.manoeuvres import fit_circle, turning_circle_metrics, zigzag_metrics


def circle_track(radius_ft=500.0, speed_fps=10.0, order_s=10.0, stop_s=800.0, port=True, n=80001):
    """Straight north until ``order_s``, then a perfect circle of ``radius_ft``."""
    t = np.linspace(0.0, stop_s, n)
    a = np.where(t < order_s, 0.0, speed_fps / radius_ft * (t - order_s))
    side = -1.0 if port else 1.0                 # port: yaw decreasing, centre to the west
    yaw = side * np.degrees(a)
    x = np.where(t < order_s, speed_fps * (t - order_s), radius_ft * np.sin(a))
    y = np.where(t < order_s, 0.0, side * radius_ft * (1.0 - np.cos(a)))
    return t, x, y, yaw


def test_a_perfect_circle_gives_its_radius_everywhere():
    R, V = 500.0, 10.0
    t, x, y, yaw = circle_track(R, V)
    m, notes = turning_circle_metrics(t, x, y, yaw, order_time_s=10.0, speed_kn=np.full_like(t, 5.0),
                                      roll_deg=np.full_like(t, 2.0), pitch_deg=np.zeros_like(t),
                                      depth_ft=np.full_like(t, 100.0))
    assert notes == []
    assert m["turn_direction"] == "port"
    assert m["advance_ft"] == pytest.approx(R, rel=1e-6)
    assert m["transfer_ft"] == pytest.approx(R, rel=1e-6)
    assert m["tactical_diameter_ft"] == pytest.approx(2 * R, rel=1e-6)
    assert m["time_to_90_deg_s"] == pytest.approx(math.pi / 2 * R / V, rel=1e-6)
    assert m["time_to_180_deg_s"] == pytest.approx(math.pi * R / V, rel=1e-6)
    assert m["steady_turning_diameter_ft"] == pytest.approx(2 * R, rel=1e-9)
    assert m["steady_window"] == "360-540 deg"
    assert m["steady_yaw_rate_deg_s"] == pytest.approx(math.degrees(V / R), rel=1e-6)
    assert m["steady_speed_kn"] == 5.0 and m["steady_roll_deg"] == 2.0 and m["max_depth_deviation_ft"] == 0.0


def test_the_mirror_turn_mirrors_the_track_and_keeps_the_figures():
    port = turning_circle_metrics(*circle_track(port=True), order_time_s=10.0)[0]
    stbd = turning_circle_metrics(*circle_track(port=False), order_time_s=10.0)[0]
    assert stbd["turn_direction"] == "starboard"
    for key in ("advance_ft", "transfer_ft", "tactical_diameter_ft", "steady_turning_diameter_ft"):
        assert stbd[key] == pytest.approx(port[key], rel=1e-9)


def test_a_short_run_flags_the_steady_window_and_nulls_what_it_never_reached():
    t, x, y, yaw = circle_track(stop_s=10.0 + math.pi * 500.0 / 10.0 * 0.75)   # 135 deg of heading change
    m, notes = turning_circle_metrics(t, x, y, yaw, order_time_s=10.0)
    assert m["advance_ft"] is not None and m["tactical_diameter_ft"] is None and m["time_to_180_deg_s"] is None
    assert m["steady_turning_diameter_ft"] is None
    assert any("180" in n for n in notes)
    t, x, y, yaw = circle_track(stop_s=10.0 + 2 * math.pi * 500.0 / 10.0 * 1.2)  # 432 deg
    m, notes = turning_circle_metrics(t, x, y, yaw, order_time_s=10.0)
    assert m["steady_window"].startswith("last 180 deg")
    assert m["steady_turning_diameter_ft"] == pytest.approx(1000.0, rel=1e-9)


def test_circle_fit_recovers_centre_and_radius():
    a = np.linspace(0, 2, 50)
    xc, yc, r = fit_circle(3.0 + 7.0 * np.cos(a), -2.0 + 7.0 * np.sin(a))
    assert (xc, yc, r) == pytest.approx((3.0, -2.0, 7.0), rel=1e-9)


def test_a_known_zigzag():
    """A response that ramps at 1 deg/s towards each side and overshoots the trigger
    by a known amount: reversals at the triggers, overshoots and period as built."""
    trigger, over = 10.0, 2.0
    t = np.arange(0.0, 200.0, 0.01)
    # the triangle wave the response follows from the first execute at 10 s: down to
    # -(trigger + over), up to +(trigger + over), ...; it crosses each trigger 'over'
    # seconds before turning
    amp = trigger + over
    phase = np.clip(t - 10.0, 0.0, None)
    period = 4 * amp
    tri = amp * (2 / math.pi) * np.arcsin(np.sin(2 * math.pi * phase / period))
    response = -tri                                   # down first: first_sign -1
    m, notes = zigzag_metrics(t, response, first_execute_s=10.0, trigger=trigger, first_sign=-1.0, name="yaw_deg")
    assert m["time_to_first_reversal_s"] == pytest.approx(trigger, abs=0.02)
    assert m["first_overshoot_yaw_deg"] == pytest.approx(over, abs=0.02)
    assert m["second_overshoot_yaw_deg"] == pytest.approx(over, abs=0.02)
    assert m["period_s"] == pytest.approx(period, abs=0.05)
    assert notes == []
