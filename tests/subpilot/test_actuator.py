"""The plane actuator (REALPL(0.667) with position and rate limits) against the
analytic lag."""
from __future__ import annotations

import math

import numpy as np
import pytest

from subpilot.actuator import PlaneActuator
from subpilot.compensators import error_limit_ft
from subpilot.conversions import DEG_PER_RAD, kn_to_fps
from subpilot.integrate import rk4_advance
from subpilot.unit import ModelError
from tests.helpers import time_to_full_deflection_s

T = 0.667
STEP_SIZES = (0.01, 0.1, 0.5)
SPEED = 15.2   # 9 kn, ft/s


def run(unit, command, h, t_end, speed=SPEED):
    """Times and angles; ``command`` is a number or a function of time (held over
    each step at its start value)."""
    unit.initialize(0.0, [0.0, speed])
    n = int(round(t_end / h))
    times, angles = [], []
    for k in range(n + 1):
        t = k * h
        c = command(t) if callable(command) else command
        times.append(t)
        angles.append(unit.outputs(t, [c, speed])[0])
        unit.advance(t, h, [c, speed])
    return np.array(times), np.array(angles)


def rate_limited_step(t, command, rate, time_constant=T):
    """Exact response from 0 of angle' = clip((c - angle)/T, -rate, rate)."""
    t1 = (abs(command) - rate * time_constant) / rate
    if t1 <= 0.0:
        return command * (1.0 - np.exp(-t / time_constant))
    sign = math.copysign(1.0, command)
    linear = sign * rate * t
    gap1 = sign * rate * time_constant
    expo = command - gap1 * np.exp(-(t - t1) / time_constant)
    return np.where(t <= t1, linear, expo)


@pytest.mark.parametrize("h", STEP_SIZES)
def test_step_response_is_the_analytic_lag_at_any_step(h):
    t, angle = run(PlaneActuator(), 10.0, h, 10.0)
    np.testing.assert_allclose(angle, 10.0 * (1.0 - np.exp(-t / T)), rtol=0, atol=1e-12)


@pytest.mark.parametrize("h", STEP_SIZES)
def test_held_ramp_command_is_the_exact_sampled_lag(h):
    # command a t_k held over each step: x_k = a h (k - (1 - q^k)/(1 - q)), q = exp(-h/T)
    a = 2.0
    t, angle = run(PlaneActuator(), lambda t: a * t, h, 12.0)
    k = np.round(t / h)
    q = math.exp(-h / T)
    np.testing.assert_allclose(angle, a * h * (k - (1.0 - q ** k) / (1.0 - q)), rtol=0, atol=1e-11)
    # and tends to the continuous ramp response a (t - T + T exp(-t/T)), one step late
    continuous = a * (t - T + T * np.exp(-t / T))
    assert np.max(np.abs(angle - continuous)) <= a * h


@pytest.mark.parametrize("h", STEP_SIZES)
def test_position_limit_holds_the_angle_exactly_at_35_deg(h):
    t, angle = run(PlaneActuator(), 100.0, h, 10.0)
    free = 100.0 * (1.0 - np.exp(-t / T))
    np.testing.assert_allclose(angle, np.minimum(free, 35.0), rtol=0, atol=1e-12)
    assert angle.max() == 35.0
    t, angle = run(PlaneActuator(max_angle_deg=20.0), -100.0, h, 10.0)
    assert angle.min() == -20.0


def test_no_wind_up_the_angle_leaves_the_limit_as_soon_as_the_command_returns():
    unit = PlaneActuator()
    unit.initialize(0.0, [0.0, SPEED])
    h = 0.01
    for k in range(10000):   # 100 s pushing against the stop
        unit.advance(k * h, h, [300.0, SPEED])
    assert unit.outputs(100.0, [300.0, SPEED]) == [35.0]
    unit.advance(100.0, h, [20.0, SPEED])
    assert unit.outputs(100.01, [20.0, SPEED])[0] == pytest.approx(20.0 + 15.0 * math.exp(-h / T), abs=1e-12)


@pytest.mark.parametrize("h", STEP_SIZES)
def test_rate_limit_moves_linearly_then_exponentially(h):
    rate = 10.0
    t, angle = run(PlaneActuator(rate_limit_deg_s=rate), 30.0, h, 12.0)
    np.testing.assert_allclose(angle, rate_limited_step(t, 30.0, rate), rtol=0, atol=1e-10)
    assert np.max(np.diff(angle)) <= rate * h * (1 + 1e-12)
    # small commands never reach the rate limit: a pure lag
    t, angle = run(PlaneActuator(rate_limit_deg_s=rate), -5.0, h, 5.0)
    np.testing.assert_allclose(angle, -5.0 * (1.0 - np.exp(-t / T)), rtol=0, atol=1e-12)


def test_rate_and_position_limits_together():
    t, angle = run(PlaneActuator(rate_limit_deg_s=10.0), -100.0, 0.1, 10.0)
    np.testing.assert_allclose(angle, np.maximum(-10.0 * t, -35.0), rtol=0, atol=1e-12)


def test_limiter_off_is_a_pure_lag():
    t, angle = run(PlaneActuator(limiter_on=False), 100.0, 0.1, 10.0)
    np.testing.assert_allclose(angle, 100.0 * (1.0 - np.exp(-t / T)), rtol=0, atol=1e-12)
    assert angle.max() > 99.0


@pytest.mark.parametrize("speed_kn, limit_deg", [(5, 34.38), (7, 34.4), (9, 29.6), (11, 24.7),
                                                 (13, 19.9), (15, 15.0)])
def test_speed_schedule_limits(speed_kn, limit_deg):
    unit = PlaneActuator(speed_schedule_on=True)
    speed = kn_to_fps(speed_kn)
    assert unit.angle_limit_deg(0.0, speed) == pytest.approx(limit_deg, abs=0.1)
    assert unit.angle_limit_deg(0.0, speed) == \
        pytest.approx(min(35.0, 0.015 * error_limit_ft(speed) * DEG_PER_RAD), rel=1e-15)
    assert PlaneActuator().angle_limit_deg(0.0, speed) == 35.0
    t, angle = run(unit, 100.0, 0.1, 10.0, speed=speed)
    assert angle.max() == pytest.approx(unit.angle_limit_deg(0.0, speed), abs=1e-12)


def test_speed_schedule_uses_its_own_gain():
    unit = PlaneActuator(speed_schedule_on=True, schedule_gain_rad_per_ft=0.01, max_angle_deg=20.0)
    assert unit.angle_limit_deg(0.0, 5.0) == 20.0                       # capped: 0.4 rad = 22.9 deg
    assert unit.angle_limit_deg(0.0, 25.0) == pytest.approx(0.01 * error_limit_ft(25.0) * DEG_PER_RAD)


def test_shrinking_speed_limit_clamps_the_angle_immediately():
    unit = PlaneActuator(speed_schedule_on=True)
    slow, fast = kn_to_fps(7.0), kn_to_fps(15.0)
    unit.initialize(0.0, [0.0, slow])
    for k in range(200):
        unit.advance(0.1 * k, 0.1, [34.0, slow])
    assert unit.get_state()[0] == pytest.approx(34.0, abs=1e-9)
    unit.advance(20.0, 0.01, [34.0, fast])
    assert unit.get_state()[0] == unit.angle_limit_deg(20.0, fast)
    unit.advance(20.01, 0.01, [0.0, fast])   # and leaves it at once toward the command
    assert unit.get_state()[0] == pytest.approx(unit.angle_limit_deg(0.0, fast) * math.exp(-0.01 / T))


def test_speed_schedule_raises_where_the_limit_is_undefined():
    u = [10.0, kn_to_fps(22.0)]
    unit = PlaneActuator(speed_schedule_on=True)
    unit.initialize(0.0, [0.0, SPEED])
    with pytest.raises(ModelError, match="undefined"):
        unit.advance(0.0, 0.01, u)
    PlaneActuator().advance(0.0, 0.01, u)   # fixed limit: the speed is not used


def test_continuous_form_agrees_with_advance():
    # a command history that saturates the rate and the position limits
    def command(k):
        return 60.0 * math.sin(0.05 * k) if k < 120 else 5.0

    for kwargs in ({}, {"rate_limit_deg_s": 12.0}, {"speed_schedule_on": True}, {"limiter_on": False}):
        stepped, reference = PlaneActuator(**kwargs), PlaneActuator(**kwargs)
        speed = kn_to_fps(11.0)
        stepped.initialize(0.0, [0.0, speed])
        reference.initialize(0.0, [0.0, speed])
        x = reference.state_vector()
        h, fine = 0.1, 1e-3
        n = round(h / fine)
        for k in range(200):
            u = [command(k), speed]
            stepped.advance(k * h, h, u)
            for i in range(n):
                t = k * h + i * fine
                x = reference.project(t, rk4_advance(reference.derivatives, t, x, fine, u, fine), u)
            assert stepped.state_vector()[0] == pytest.approx(x[0], abs=1e-6), (kwargs, k)
            assert reference.outputs_at(0.0, x, u) == [x[0]]


def test_derivative_is_zero_at_the_limit_pushing_outward():
    unit = PlaneActuator(rate_limit_deg_s=5.0)
    assert unit.derivatives(0.0, np.array([35.0]), [50.0, SPEED])[0] == 0.0
    assert unit.derivatives(0.0, np.array([-35.0]), [-50.0, SPEED])[0] == 0.0
    assert unit.derivatives(0.0, np.array([35.0]), [33.0, SPEED])[0] == pytest.approx(-2.0 / T)
    assert unit.derivatives(0.0, np.array([35.0]), [-50.0, SPEED])[0] == -5.0
    np.testing.assert_array_equal(unit.project(0.0, np.array([40.0]), [0.0, SPEED]), [35.0])
    assert PlaneActuator(limiter_on=False).project(0.0, np.array([40.0]), [0.0, SPEED])[0] == 40.0


def test_state_round_trip_gives_identical_next_step():
    first = PlaneActuator(rate_limit_deg_s=20.0)
    first.initialize(0.0, [0.0, SPEED])
    for k in range(37):
        first.advance(0.01 * k, 0.01, [25.0, SPEED])
    saved = first.get_state()
    second = PlaneActuator(rate_limit_deg_s=20.0)
    second.initialize(0.0, [0.0, SPEED])
    second.set_state(saved)
    for unit in (first, second):
        unit.advance(0.37, 0.01, [-3.0, SPEED])
    assert first.get_state() == second.get_state()
    with pytest.raises(ModelError):
        second.set_state([math.nan])


def test_two_instances_are_independent():
    bow, stern = PlaneActuator(), PlaneActuator()
    for unit in (bow, stern):
        unit.initialize(0.0, [0.0, SPEED])
    for k in range(20):
        bow.advance(0.1 * k, 0.1, [10.0, SPEED])
        stern.advance(0.1 * k, 0.1, [-4.0, SPEED])
    assert bow.get_state()[0] == pytest.approx(10.0 * (1 - math.exp(-2.0 / T)))
    assert stern.get_state()[0] == pytest.approx(-4.0 * (1 - math.exp(-2.0 / T)))


def test_initial_angle():
    unit = PlaneActuator(initial_angle_deg=-12.0)
    unit.initialize(0.0, [0.0, SPEED])
    assert unit.outputs(0.0, [0.0, SPEED]) == [-12.0]
    scheduled = PlaneActuator(initial_angle_deg=30.0, speed_schedule_on=True)
    scheduled.initialize(0.0, [0.0, kn_to_fps(15.0)])
    assert scheduled.get_state()[0] == pytest.approx(15.036, abs=1e-3)


@pytest.mark.parametrize("kwargs, name", [
    ({"time_constant_s": 0.0}, "time_constant_s"), ({"time_constant_s": math.nan}, "time_constant_s"),
    ({"limiter_on": 1}, "limiter_on"), ({"max_angle_deg": -35.0}, "max_angle_deg"),
    ({"speed_schedule_on": "no"}, "speed_schedule_on"),
    ({"schedule_gain_rad_per_ft": 0.0}, "schedule_gain_rad_per_ft"),
    ({"rate_limit_deg_s": -1.0}, "rate_limit_deg_s"), ({"initial_angle_deg": 40.0}, "initial_angle_deg"),
])
def test_rejects_bad_parameters(kwargs, name):
    with pytest.raises(ValueError, match=name):
        PlaneActuator(**kwargs)


def test_non_finite_command_or_negative_step_raises_model_error():
    unit = PlaneActuator()
    unit.initialize(0.0, [0.0, SPEED])
    with pytest.raises(ModelError, match="command_deg"):
        unit.advance(0.0, 0.1, [math.nan, SPEED])
    with pytest.raises(ModelError, match="dt"):
        unit.advance(0.0, -0.1, [0.0, SPEED])


def test_interface():
    assert PlaneActuator.INPUTS == ("command_deg", "speed_fps")
    assert PlaneActuator.OUTPUTS == ("angle_deg",)
    assert PlaneActuator.FEEDTHROUGH == {}


# -- the three actuators as one unit -----------------------------------------------------
def test_plane_actuators_unit_is_three_single_actuators():
    """PlaneActuators (stern, bow, rudder) steps each channel exactly as a single
    PlaneActuator with the same parameters: bit for bit, with the speed schedule
    on the planes only, through a speed that falls so far that the schedule clamps."""
    from subpilot.actuator import PlaneActuators
    params = dict(limiter_on=True, speed_schedule_on=True, rate_limit_deg_s=8.0, time_constant_s=0.5)
    both = PlaneActuators(**params, initial_bow_plane_deg=3.0)
    singles = [PlaneActuator(**params), PlaneActuator(**params, initial_angle_deg=3.0),
               PlaneActuator(**dict(params, speed_schedule_on=False))]
    h = 0.01
    both.initialize(0.0, [0.0, 0.0, 0.0, 26.0])
    for s in singles:
        s.initialize(0.0, [0.0, 26.0])
    clamped = False
    for k in range(3000):
        t = k * h
        speed = 26.0 - 0.004 * k          # 15.4 kn down to about 5 kn
        commands = [35.0 * math.sin(0.4 * t), -30.0, 40.0 if t < 15 else -40.0]
        out = both.outputs(t, commands + [speed])
        assert out == [s.outputs(t, [c, speed])[0] for s, c in zip(singles, commands)]
        clamped |= abs(out[1]) < 29.0 < abs(out[2])
        both.advance(t, h, commands + [speed])
        for s, c in zip(singles, commands):
            s.advance(t, h, [c, speed])
    assert clamped   # the bow plane on its schedule while the rudder sat at 35 deg
    state = both.get_state()
    assert state == [s.get_state()[0] for s in singles]


def test_plane_actuators_continuous_form_and_parameter_names():
    from subpilot.actuator import PlaneActuators
    unit = PlaneActuators(limiter_on=True, speed_schedule_on=True)
    x = np.array([10.0, 40.0, -35.0])
    inputs = [20.0, 50.0, -50.0, kn_to_fps(11.0)]
    single = PlaneActuator(limiter_on=True, speed_schedule_on=True)
    rudder = PlaneActuator(limiter_on=True)
    expect = [single.derivatives(0.0, x[0:1], [20.0, inputs[3]])[0],
              single.derivatives(0.0, x[1:2], [50.0, inputs[3]])[0],
              rudder.derivatives(0.0, x[2:3], [-50.0, inputs[3]])[0]]
    assert unit.derivatives(0.0, x, inputs).tolist() == expect
    assert expect[1] == 0.0 and expect[2] == 0.0      # at (beyond) their limits, pushing outward
    limit = unit.channels[1].angle_limit_deg(0.0, inputs[3])
    assert unit.project(0.0, x, inputs).tolist() == [10.0, limit, -35.0]
    with pytest.raises(ValueError, match="initial_rudder_deg"):
        PlaneActuators(initial_rudder_deg=40.0)
    with pytest.raises(ValueError, match="time_constant_s"):
        PlaneActuators(time_constant_s=0.0)


# -- the physical actuator: the command limited before the lag, the slew-rate limit ----------
def test_physical_rate_limit_is_the_lags_own_largest_rate_from_rest():
    from subpilot.actuator import PHYSICAL_ACTUATOR, PHYSICAL_RATE_LIMIT_DEG_S
    assert PHYSICAL_RATE_LIMIT_DEG_S >= 35.0 / T > 0.999 * PHYSICAL_RATE_LIMIT_DEG_S   # 52.47 deg/s, kept
    assert PHYSICAL_ACTUATOR == {"limiter_on": True, "command_limit_on": True, "speed_schedule_on": True,
                                 "max_angle_deg": 35.0, "rate_limit_deg_s": 52.5}


@pytest.mark.parametrize("command", [35.0, 100.0, 2470.0])
@pytest.mark.parametrize("h", (0.001, 0.01))
def test_full_command_from_rest_reaches_full_deflection_in_five_time_constants(command, h):
    """The physical actuator from rest, commanded to (or beyond) the mechanical 35 deg:
    the thesis's lag, untouched by the slew limit, 99.3 % of 35 deg in 5 T = 3.335 s,
    within the thesis's "3 to 3.5 sec"; the slew limit never reached."""
    from subpilot.actuator import PHYSICAL_ACTUATOR
    rudder = PlaneActuator(**dict(PHYSICAL_ACTUATOR, speed_schedule_on=False))
    t, angle = run(rudder, command, h, 6.0)
    np.testing.assert_allclose(angle, 35.0 * (1.0 - np.exp(-t / T)), rtol=0, atol=1e-12)
    full_s = time_to_full_deflection_s(t, angle, 35.0)
    interpolation_s = h * h / T             # the samples interpolated linearly along an exponential
    assert 3.0 <= full_s <= 3.5
    assert full_s == pytest.approx(5.0 * T, abs=interpolation_s)
    assert np.max(np.diff(angle)) / h <= 35.0 / T
    # the planes at their full deflection of the schedule (34.4 deg at 3 kn): the same 5 T
    plane = PlaneActuator(**PHYSICAL_ACTUATOR)
    speed = kn_to_fps(3.0)
    full = plane.angle_limit_deg(0.0, speed)
    t, angle = run(plane, -command, h, 6.0, speed=speed)
    assert time_to_full_deflection_s(t, -angle, full) == pytest.approx(5.0 * T, abs=interpolation_s)


def test_without_the_command_limit_a_large_command_reaches_35_deg_in_a_fraction_of_a_second():
    t, angle = run(PlaneActuator(), 2470.0, 0.001, 1.0)     # the clamp after the lag only
    assert t[int(np.argmax(angle >= 35.0))] <= 0.01 and angle.max() == 35.0
    t, angle = run(PlaneActuator(command_limit_on=True), 2470.0, 0.001, 6.0)
    assert time_to_full_deflection_s(t, angle, 35.0) == pytest.approx(5.0 * T, abs=1e-6)


@pytest.mark.parametrize("h", STEP_SIZES)
def test_physical_full_reversal_moves_at_the_slew_limit_then_as_the_lag(h):
    """From +35 deg to a full command the other way (a gap of 70 deg, 105 deg/s for the lag
    alone): linear at 52.5 deg/s until the gap is 52.5 T = 35.0 deg, then the lag."""
    from subpilot.actuator import PHYSICAL_ACTUATOR, PHYSICAL_RATE_LIMIT_DEG_S as rate
    unit = PlaneActuator(**dict(PHYSICAL_ACTUATOR, speed_schedule_on=False), initial_angle_deg=35.0)
    t, angle = run(unit, -300.0, h, 8.0)
    np.testing.assert_allclose(angle, 35.0 + rate_limited_step(t, -70.0, rate), rtol=0, atol=1e-10)
    assert np.max(np.abs(np.diff(angle))) <= rate * h * (1 + 1e-12)
    assert angle.min() >= -35.0


def test_command_limit_follows_the_speed_schedule_and_needs_the_limiter():
    speed = kn_to_fps(11.0)
    unit = PlaneActuator(speed_schedule_on=True, command_limit_on=True)
    lim = unit.angle_limit_deg(0.0, speed)              # 24.7 deg
    t, angle = run(unit, 500.0, 0.01, 5.0, speed=speed)
    np.testing.assert_allclose(angle, lim * (1.0 - np.exp(-t / T)), rtol=0, atol=1e-12)
    # with the limiter off nothing is limited: the thesis's lag
    t, angle = run(PlaneActuator(limiter_on=False, command_limit_on=True), 500.0, 0.01, 5.0, speed=speed)
    np.testing.assert_allclose(angle, 500.0 * (1.0 - np.exp(-t / T)), rtol=0, atol=1e-10)


def test_continuous_form_limits_the_command_too():
    from subpilot.actuator import PHYSICAL_ACTUATOR
    unit = PlaneActuator(**PHYSICAL_ACTUATOR)
    speed = kn_to_fps(11.0)
    lim = unit.angle_limit_deg(0.0, speed)
    assert unit.derivatives(0.0, np.array([0.0]), [2470.0, speed])[0] == pytest.approx(lim / T)
    assert unit.derivatives(0.0, np.array([lim]), [-2470.0, speed])[0] == -52.5          # the slew limit
    assert PlaneActuator(limiter_on=False, command_limit_on=True).derivatives(
        0.0, np.array([0.0]), [2470.0, speed])[0] == pytest.approx(2470.0 / T)
    # integrated finely, the full command from rest reaches full deflection in 5 T as the step does
    x, fine, times, angles = unit.state_vector(), 1e-3, [0.0], [0.0]
    for i in range(6000):
        x = unit.project(i * fine, rk4_advance(unit.derivatives, i * fine, x, fine, [2470.0, speed], fine),
                         [2470.0, speed])
        times.append((i + 1) * fine)
        angles.append(x[0])
    assert time_to_full_deflection_s(np.array(times), np.array(angles), lim) == pytest.approx(5.0 * T, abs=1e-6)


def test_plane_actuators_full_command_from_rest_each_channel_in_five_time_constants():
    from subpilot.actuator import PHYSICAL_ACTUATOR, PlaneActuators
    unit = PlaneActuators(**PHYSICAL_ACTUATOR)
    speed, h = kn_to_fps(3.0), 0.001
    unit.initialize(0.0, [0.0, 0.0, 0.0, speed])
    commands = [2470.0, -2470.0, 35.0]
    rows = [unit.outputs(0.0, commands + [speed])]
    for k in range(6000):
        unit.advance(k * h, h, commands + [speed])
        rows.append(unit.outputs((k + 1) * h, commands + [speed]))
    angles, t = np.abs(np.array(rows)), h * np.arange(len(rows))
    plane_full = unit.channels[0].angle_limit_deg(0.0, speed)       # 34.4 deg: the schedule at 3 kn
    for i, full in enumerate((plane_full, plane_full, 35.0)):
        assert time_to_full_deflection_s(t, angles[:, i], full) == pytest.approx(5.0 * T, abs=1e-6)
