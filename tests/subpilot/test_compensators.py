"""The compensators of sections IV.B and IV.C against closed forms and the DSL."""
from __future__ import annotations

import math

import numpy as np
import pytest

from subpilot.compensators import (LIMIT_ZERO_SPEED_FPS, SteadyStateDecoupling, TotalDecoupling,
                                   depth_compensator, error_limit_ft, pitch_compensator,
                                   total_decoupling_elements)
from subpilot.conversions import DEG_PER_RAD, RAD_PER_DEG, kn_to_fps
from subpilot.integrate import rk4_advance
from subpilot.lti import (first_order_lag, from_transfer_matrix, gain, integrator, lead_lag,
                          parallel, series, zoh_matrices)
from subpilot.unit import ModelError

STEP_SIZES = (0.01, 0.1, 0.5)
S_POINTS = (0.05, 0.3 + 0.2j, 1j, 2.0 - 1.0j, 7j, 40.0)


def inputs(ordered_depth_ft=0.0, ordered_pitch_deg=0.0, depth_ft=0.0, pitch_deg=0.0, speed_fps=15.2):
    return [ordered_depth_ft, ordered_pitch_deg, depth_ft, pitch_deg, speed_fps]


def run(unit, u, h, t_end, t0=0.0):
    """Times and outputs (stern, bow) of ``unit`` for inputs ``u`` held from ``t0``."""
    unit.initialize(t0, u)
    n = int(round((t_end - t0) / h))
    times, outs = [], []
    for k in range(n + 1):
        t = t0 + k * h
        times.append(t)
        outs.append(unit.outputs(t, u))
        unit.advance(t, h, u)
    return np.array(times), np.array(outs)


# -- closed-form step responses (partial fractions) -----------------------------------
def step_double_leadlag(t, K, z, p):
    """Step response of K (s + z)^2/(s + p)^2."""
    return K * (z * z / (p * p) + (p * p - z * z) / (p * p) * np.exp(-p * t)
                - (p - z) ** 2 / p * t * np.exp(-p * t))


def step_leadlag(t, K, z, p):
    """Step response of K (s + z)/(s + p)."""
    return K * (z / p + (p - z) / p * np.exp(-p * t))


def step_timeconstant_leadlag(t, k, lead, lag):
    """Step response of k (lead s + 1)/(lag s + 1)."""
    return k * (1.0 + (lead / lag - 1.0) * np.exp(-t / lag))


def step_integrating(t, k, a, b, T):
    """Step response of k (a s + 1)(b s + 1)/(s (T s + 1)): a ramp plus a lag."""
    return k * (t + (a + b - T) + T * (1 - a / T) * (1 - b / T) * np.exp(-t / T))


# -- the error limit LIM(U) -------------------------------------------------------------
def test_error_limit_is_40_ft_below_11_82_fps_then_the_dsl_line():
    assert error_limit_ft(0.0) == 40.0
    assert error_limit_ft(11.81) == 40.0
    assert error_limit_ft(15.2) == pytest.approx(-1.6655 * 15.2 + 59.6875, abs=1e-12)
    assert error_limit_ft(25.33) == pytest.approx(17.5003, abs=1e-4)
    assert LIMIT_ZERO_SPEED_FPS == pytest.approx(35.838, abs=1e-3)
    assert error_limit_ft(LIMIT_ZERO_SPEED_FPS + 0.1) < 0.0


@pytest.mark.parametrize("speed_kn, plane_limit_deg",
                         [(7, 34.4), (9, 29.6), (11, 24.7), (13, 19.9), (15, 15.0)])
def test_error_limit_gives_the_plane_limits_of_the_notes(speed_kn, plane_limit_deg):
    limit_deg = 0.015 * error_limit_ft(kn_to_fps(speed_kn)) * DEG_PER_RAD
    assert limit_deg == pytest.approx(plane_limit_deg, abs=0.1)


# -- gc11 and gc22 ----------------------------------------------------------------------
def test_compensator_dc_gains_are_0_015_rad_per_ft_and_3_rad_per_rad():
    assert depth_compensator().dc_gain()[0, 0] == pytest.approx(0.015, rel=1e-12)
    assert pitch_compensator().dc_gain()[0, 0] == pytest.approx(3.0, rel=1e-12)


def test_depth_compensator_high_frequency_gain_is_100_times_dc():
    gc11 = depth_compensator()
    assert gc11.high_frequency_gain()[0, 0] == pytest.approx(1.5, rel=1e-12)
    assert gc11.high_frequency_gain()[0, 0] / gc11.dc_gain()[0, 0] == pytest.approx(100.0, rel=1e-12)
    assert abs(gc11.frequency_response(1e5j)[0, 0]) == pytest.approx(1.5, rel=1e-6)


def test_text_form_equals_dsl_form():
    # DSL: LC1A = -K1*LCZERR, K1 = .015, then LEDLAG(0.,2.5,.25) twice;
    #      LC2A = -K2*LCPER, K2 = 3., then LEDLAG(0.,2.,.1)
    dsl_gc11 = series(gain(0.015), lead_lag(2.5, 0.25), lead_lag(2.5, 0.25))
    dsl_gc22 = series(gain(3.0), lead_lag(2.0, 0.1))
    for s in S_POINTS:
        assert depth_compensator().frequency_response(s)[0, 0] == \
            pytest.approx(dsl_gc11.frequency_response(s)[0, 0], rel=1e-12)
        assert pitch_compensator().frequency_response(s)[0, 0] == \
            pytest.approx(dsl_gc22.frequency_response(s)[0, 0], rel=1e-12)


def test_unclamped_bow_plane_peaks_about_twelve_times_its_plateau():
    # coefficients.md, section 6: gc11 then the actuator lag, a step order: ~12x at 0.2 s,
    # ~-0.3x near 1.4 s (continuous form)
    from scipy import signal   # here, not at collection (every pytest-xdist worker's): about 1 s
    chain = series(depth_compensator(), first_order_lag(0.667))
    t = np.linspace(0.0, 10.0, 20001)
    _, y = signal.step((chain.A, chain.B, chain.C, chain.D), T=t)
    ratio = y / 0.015
    assert ratio.max() == pytest.approx(12.43, abs=0.05)
    assert t[ratio.argmax()] == pytest.approx(0.22, abs=0.01)
    assert ratio.min() == pytest.approx(-0.295, abs=0.01)
    assert t[ratio.argmin()] == pytest.approx(1.40, abs=0.02)


# -- SteadyStateDecoupling -----------------------------------------------------------------
@pytest.mark.parametrize("h", STEP_SIZES)
def test_steady_state_decoupling_step_response_is_exact_at_any_step(h):
    unit = SteadyStateDecoupling(error_limit_on=False)
    # 1 ft depth error and 1 deg pitch error applied at t0 = 0
    t, y = run(unit, inputs(ordered_depth_ft=11.0, depth_ft=10.0, ordered_pitch_deg=1.0), h, 10.0)
    bow = -step_double_leadlag(t, 1.5, 0.4, 4.0) * DEG_PER_RAD
    stern = -step_leadlag(t, 60.0, 0.5, 10.0) * RAD_PER_DEG * DEG_PER_RAD
    np.testing.assert_allclose(y[:, 1], bow, rtol=0, atol=1e-10)
    np.testing.assert_allclose(y[:, 0], stern, rtol=0, atol=1e-10)


def test_steady_state_decoupling_signs_follow_the_dsl():
    # order deeper (positive depth error): bow command negative (LC1A = -K1*LCZERR);
    # order bow up (positive pitch error): stern command negative (LC2A = -K2*LCPER)
    unit = SteadyStateDecoupling()
    unit.initialize(0.0, inputs())
    stern, bow = unit.outputs(0.0, inputs(ordered_depth_ft=1.0))
    assert bow == pytest.approx(-1.5 * DEG_PER_RAD) and stern == 0.0
    stern, bow = unit.outputs(0.0, inputs(ordered_pitch_deg=1.0))
    assert stern == pytest.approx(-60.0) and bow == 0.0


def test_steady_state_decoupling_channels_are_decoupled():
    unit = SteadyStateDecoupling()
    t, y = run(unit, inputs(ordered_depth_ft=5.0), 0.1, 20.0)
    assert np.all(y[:, 0] == 0.0)
    t, y = run(unit, inputs(ordered_pitch_deg=2.0), 0.1, 20.0)
    assert np.all(y[:, 1] == 0.0)


def test_steady_state_decoupling_plateau_is_k1_dc_times_limited_error():
    # 100 ft order at 15 kn measured speed: the error is limited to LIM(U)
    speed = kn_to_fps(15.0)
    unit = SteadyStateDecoupling()
    t, y = run(unit, inputs(ordered_depth_ft=100.0, speed_fps=speed), 0.5, 30.0)
    lim = error_limit_ft(speed)
    assert y[0, 1] == pytest.approx(-1.5 * lim * DEG_PER_RAD, rel=1e-12)
    assert y[-1, 1] == pytest.approx(-0.015 * lim * DEG_PER_RAD, rel=1e-8)
    assert y[-1, 1] == pytest.approx(-15.036, abs=1e-3)


def test_steady_state_decoupling_speed_source():
    u = inputs(ordered_depth_ft=-100.0, speed_fps=kn_to_fps(15.0))
    measured = SteadyStateDecoupling(limit_speed_source="measured")
    command = SteadyStateDecoupling(limit_speed_source="command", command_speed_kn=9.0)
    for unit in (measured, command):
        unit.initialize(0.0, u)
    assert measured.outputs(0.0, u)[1] == pytest.approx(1.5 * error_limit_ft(kn_to_fps(15.0)) * DEG_PER_RAD)
    assert command.outputs(0.0, u)[1] == pytest.approx(1.5 * error_limit_ft(15.2) * DEG_PER_RAD, rel=1e-4)
    assert command.error_limit_at(0.0, 1e9) == pytest.approx(34.37, abs=0.01)


def test_steady_state_decoupling_undefined_limit_raises_model_error():
    unit = SteadyStateDecoupling()
    u = inputs(ordered_depth_ft=10.0, speed_fps=kn_to_fps(22.0))
    unit.initialize(0.0, u)
    with pytest.raises(ModelError, match="undefined"):
        unit.outputs(0.0, u)
    with pytest.raises(ModelError, match="undefined"):
        unit.advance(0.0, 0.01, u)
    SteadyStateDecoupling(error_limit_on=False).outputs(0.0, u)   # no limit, no error


@pytest.mark.parametrize("kwargs, name", [
    ({"K1": -1.0}, "K1"), ({"K2": float("nan")}, "K2"), ({"K1": "big"}, "K1"),
    ({"depth_zero_rad_s": 0.0}, "depth_zero_rad_s"), ({"depth_pole_rad_s": -4.0}, "depth_pole_rad_s"),
    ({"pitch_zero_rad_s": math.inf}, "pitch_zero_rad_s"), ({"pitch_pole_rad_s": 0.0}, "pitch_pole_rad_s"),
    ({"error_limit_on": "yes"}, "error_limit_on"), ({"limit_speed_source": "actual"}, "limit_speed_source"),
    ({"command_speed_kn": 0.0}, "command_speed_kn"),
    ({"command_speed_kn": 22.0, "limit_speed_source": "command"}, "command_speed_kn"),
])
def test_steady_state_decoupling_rejects_bad_parameters(kwargs, name):
    with pytest.raises(ValueError, match=name):
        SteadyStateDecoupling(**kwargs)


# -- TotalDecoupling --------------------------------------------------------------------------
def test_total_decoupling_printed_factors_equal_the_dsl_factorisation():
    # DSL: LCCB = -.031945*LC11 + 1.9831*LC12C,  LC12C = LC12A - INTGRL(.1926*LC12A)
    #      LCCS = .0015017*LC21 - .1637*LC22C,   LC22C = LC22A + INTGRL(.1775*LC22A)
    dsl = {
        "c11": series(lead_lag(25.452, 2.5), gain(-0.031945)),
        "c12": series(lead_lag(18.671, 2.5), parallel(gain(1.0), series(gain(-0.1926), integrator())),
                      gain(1.9831)),
        "c21": series(lead_lag(-117.87, 2.5), gain(0.0015017)),
        "c22": series(lead_lag(131.234, 2.5), parallel(gain(1.0), series(gain(0.1775), integrator())),
                      gain(-0.1637)),
    }
    printed = total_decoupling_elements()
    for name, element in printed.items():
        for s in S_POINTS:
            assert element.frequency_response(s)[0, 0] == \
                pytest.approx(dsl[name].frequency_response(s)[0, 0], rel=1e-4), (name, s)
    # the DSL's constants are the printed factors regrouped
    assert 0.38194 * 5.1921 == pytest.approx(1.9831, abs=1e-4)
    assert 1 / 5.1921 == pytest.approx(0.1926, abs=1e-4)
    assert 0.029056 * 5.6338 == pytest.approx(0.1637, abs=1e-4)
    assert 1 / 5.6338 == pytest.approx(0.1775, abs=1e-4)


@pytest.mark.parametrize("t, limit_ft", [(0.0, 2.5), (2.0, 2.5), (3.5, 2.5), (13.5, 4.5),
                                         (53.5, 12.5), (100.0, 12.5)])
def test_total_decoupling_limit_schedule(t, limit_ft):
    assert TotalDecoupling().error_limit_at(t) == pytest.approx(limit_ft, abs=1e-12)
    assert TotalDecoupling(error_limit_on=False).error_limit_at(t) == math.inf


@pytest.mark.parametrize("h", STEP_SIZES)
def test_total_decoupling_step_response_is_exact_at_any_step(h):
    unit = TotalDecoupling(error_limit_on=False)
    t, y = run(unit, inputs(ordered_depth_ft=1.0), h, 20.0)
    np.testing.assert_allclose(y[:, 1], step_timeconstant_leadlag(t, -0.031945, 25.452, 2.5) * DEG_PER_RAD,
                               rtol=0, atol=1e-10)
    np.testing.assert_allclose(y[:, 0], step_timeconstant_leadlag(t, 0.0015017, -117.87, 2.5) * DEG_PER_RAD,
                               rtol=0, atol=1e-10)
    t, y = run(unit, inputs(ordered_pitch_deg=1.0), h, 20.0)   # e_th = 1 deg
    np.testing.assert_allclose(y[:, 1], step_integrating(t, -0.38194, -5.1921, 18.671, 2.5),
                               rtol=0, atol=1e-10)
    np.testing.assert_allclose(y[:, 0], step_integrating(t, -0.029056, 5.6338, 131.23, 2.5),
                               rtol=0, atol=1e-10)


def test_total_decoupling_limits_the_depth_error_by_absolute_time():
    unit = TotalDecoupling()
    u = inputs(ordered_depth_ft=100.0)
    unit.initialize(0.0, u)
    c11_direct = -0.031945 * 25.452 / 2.5 * DEG_PER_RAD
    assert unit.outputs(2.0, u)[1] == pytest.approx(2.5 * c11_direct, rel=1e-12)
    assert unit.outputs(13.5, u)[1] == pytest.approx(4.5 * c11_direct, rel=1e-12)
    assert unit.outputs(13.5, inputs(ordered_depth_ft=-100.0))[1] == pytest.approx(-4.5 * c11_direct)
    # the pitch error is not limited
    assert unit.outputs(0.0, inputs(ordered_pitch_deg=50.0))[1] == \
        pytest.approx(50.0 * -0.38194 * -5.1921 * 18.671 / 2.5, rel=1e-12)


def test_total_decoupling_ignores_speed():
    unit = TotalDecoupling()
    _, slow = run(unit, inputs(ordered_depth_ft=10.0, speed_fps=1.0), 0.1, 10.0)
    _, fast = run(unit, inputs(ordered_depth_ft=10.0, speed_fps=1e6), 0.1, 10.0)
    np.testing.assert_array_equal(slow, fast)
    assert all("speed_fps" not in deps for deps in TotalDecoupling.FEEDTHROUGH.values())


@pytest.mark.parametrize("kwargs, name", [
    ({"error_limit_on": 1}, "error_limit_on"), ({"limit_initial_ft": 0.0}, "limit_initial_ft"),
    ({"limit_ramp_start_s": -1.0}, "limit_ramp_start_s"), ({"limit_rate_ft_s": -0.2}, "limit_rate_ft_s"),
    ({"limit_final_ft": 2.0}, "limit_final_ft"), ({"limit_final_ft": math.nan}, "limit_final_ft"),
])
def test_total_decoupling_rejects_bad_parameters(kwargs, name):
    with pytest.raises(ValueError, match=name):
        TotalDecoupling(**kwargs)


# -- both: the Unit contract -----------------------------------------------------------------
UNITS = [SteadyStateDecoupling, TotalDecoupling]


def varying_inputs(k):
    """A deterministic, piecewise-constant input history (errors inside the limits)."""
    return inputs(ordered_depth_ft=1.5 * math.sin(0.3 * k), ordered_pitch_deg=0.5,
                  depth_ft=0.2 * math.cos(0.7 * k), pitch_deg=0.3 * math.sin(0.11 * k), speed_fps=15.2)


@pytest.mark.parametrize("cls", UNITS)
def test_same_inputs_and_outputs_so_one_replaces_the_other(cls):
    assert cls.INPUTS == ("ordered_depth_ft", "ordered_pitch_deg", "depth_ft", "pitch_deg", "speed_fps")
    assert cls.OUTPUTS == ("stern_plane_command_deg", "bow_plane_command_deg")
    assert set(cls.FEEDTHROUGH) == set(cls.OUTPUTS)
    assert all(set(deps) <= set(cls.INPUTS) for deps in cls.FEEDTHROUGH.values())


@pytest.mark.parametrize("cls", UNITS)
def test_outputs_depend_only_on_declared_feedthrough(cls):
    unit = cls()
    unit.initialize(0.0, varying_inputs(0))
    for k in range(5):
        unit.advance(0.1 * k, 0.1, varying_inputs(k))
    base = varying_inputs(5)
    y0 = unit.outputs(0.5, base)
    for i, name in enumerate(cls.INPUTS):
        bumped = list(base)
        bumped[i] += 0.37 if name != "speed_fps" else 5.0
        y1 = unit.outputs(0.5, bumped)
        for j, out in enumerate(cls.OUTPUTS):
            if name not in cls.FEEDTHROUGH[out]:
                assert y1[j] == y0[j], (name, out)


@pytest.mark.parametrize("cls", UNITS)
def test_continuous_form_agrees_with_advance(cls):
    stepped, reference = cls(), cls()
    stepped.initialize(0.0, varying_inputs(0))
    reference.initialize(0.0, varying_inputs(0))
    x = reference.state_vector()
    h = 0.1
    for k in range(60):
        u = varying_inputs(k)
        stepped.advance(k * h, h, u)
        x = rk4_advance(reference.derivatives, k * h, x, h, u, max_step=1e-3)
        scale = max(1.0, np.abs(x).max())
        np.testing.assert_allclose(stepped.state_vector(), x, rtol=0, atol=1e-8 * scale)
        u_next = varying_inputs(k + 1)
        np.testing.assert_allclose(stepped.outputs((k + 1) * h, u_next),
                                   reference.outputs_at((k + 1) * h, x, u_next), rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("cls", UNITS)
def test_state_round_trip_gives_identical_next_step(cls):
    first = cls()
    first.initialize(0.0, varying_inputs(0))
    for k in range(30):
        first.advance(0.01 * k, 0.01, varying_inputs(k))
    saved = first.get_state()
    assert all(isinstance(v, float) for v in saved)
    second = cls()
    second.initialize(0.0, varying_inputs(0))
    second.set_state(saved)
    for unit in (first, second):
        unit.advance(0.30, 0.01, varying_inputs(30))
    assert first.get_state() == second.get_state()
    assert first.outputs(0.31, varying_inputs(31)) == second.outputs(0.31, varying_inputs(31))
    with pytest.raises(ModelError):
        second.set_state(saved[:-1])


@pytest.mark.parametrize("cls", UNITS)
def test_two_instances_are_independent(cls):
    a, b, alone = cls(), cls(), cls()
    for unit in (a, b, alone):
        unit.initialize(0.0, inputs())
    for k in range(50):
        a.advance(0.1 * k, 0.1, inputs(ordered_depth_ft=2.0, ordered_pitch_deg=1.0))
        b.advance(0.1 * k, 0.1, inputs(ordered_depth_ft=-3.0))
        alone.advance(0.1 * k, 0.1, inputs(ordered_depth_ft=2.0, ordered_pitch_deg=1.0))
    assert a.get_state() == alone.get_state() != b.get_state()


@pytest.mark.parametrize("cls", UNITS)
def test_non_finite_input_or_negative_step_raises_model_error(cls):
    unit = cls()
    unit.initialize(0.0, inputs())
    with pytest.raises(ModelError, match="non-finite"):
        unit.outputs(0.0, inputs(depth_ft=math.nan))
    with pytest.raises(ModelError, match="non-finite"):
        unit.advance(0.0, 0.1, inputs(pitch_deg=math.inf))
    with pytest.raises(ModelError, match="dt"):
        unit.advance(0.0, -0.1, inputs())


# -- lti helpers ------------------------------------------------------------------------------
def test_zoh_matrices_match_scipy_cont2discrete():
    from scipy import signal
    elements = total_decoupling_elements()
    system = from_transfer_matrix([[elements["c11"], elements["c12"]]])
    for h in STEP_SIZES:
        ad, bd = zoh_matrices(system.A, system.B, h)
        ad_ref, bd_ref, *_ = signal.cont2discrete((system.A, system.B, system.C, system.D), h, method="zoh")
        np.testing.assert_allclose(ad, ad_ref, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(bd, bd_ref, rtol=1e-12, atol=1e-14)


def test_series_composes_transfer_functions():
    a, b = lead_lag(2.0, 0.5), first_order_lag(0.667)
    for s in S_POINTS:
        assert series(a, b).frequency_response(s)[0, 0] == \
            pytest.approx(a.frequency_response(s)[0, 0] * b.frequency_response(s)[0, 0], rel=1e-12)


# -- feedback_lti: the compensator's linear map, the interface of `master analyze` ----------
@pytest.mark.parametrize("cls, parameters", [(SteadyStateDecoupling, {"K1": 2.0, "K2": 40.0}),
                                             (TotalDecoupling, {})])
def test_feedback_lti_matches_a_simulation_of_the_unit(cls, parameters):
    """A small step of the measured depth (0.5 ft) and pitch (0.1 deg), the orders at
    zero, inside every limit: the unit's plane commands are the LTI's step response."""
    from subpilot.lti import ZohStepper
    lti = cls.feedback_lti(9.0, **parameters)
    unit = cls(**parameters)
    y = [0.5, 0.1]                                     # depth_ft, pitch_deg
    inputs = [0.0, 0.0, y[0], y[1], 15.2]              # orders 0, measured, speed 9 kn
    unit.initialize(0.0, inputs)
    stepper, x, dt = ZohStepper(lti), np.zeros(lti.n_states), 0.05
    for k in range(400):                               # 20 s
        t = k * dt
        got = unit.outputs(t, inputs)
        want = lti.output(x, np.array(y))
        assert got == pytest.approx(want.tolist(), rel=1e-9, abs=1e-12), t
        unit.advance(t, dt, inputs)
        x = stepper.step(x, np.array(y), dt)


def test_feedback_lti_steady_state_gains_and_signs():
    """DC gains of the steady-state decoupling's map: bow = K1 (z1/p1)^2 rad/ft (deeper ->
    bow plane up), stern = K2 z2/p2 per unit pitch (bow up -> stern plane down), no
    cross terms."""
    dc = SteadyStateDecoupling.feedback_lti(9.0).dc_gain()   # rows stern, bow; columns depth, pitch
    assert dc[1, 0] == pytest.approx(1.5 * 0.01 * 180.0 / np.pi)
    assert dc[0, 1] == pytest.approx(60.0 * 0.05)
    assert dc[0, 0] == 0.0 and dc[1, 1] == 0.0
    with pytest.raises(ValueError, match="speed_kn"):
        SteadyStateDecoupling.feedback_lti(0.0)
