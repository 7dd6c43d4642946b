"""The plant units: trim, symmetry, agreement of the non-linear and linear models,
and the unit contract (state round trip, errors)."""
import dataclasses
import math

import numpy as np
import pytest

from subpilot.coefficients import load_coefficients
from subpilot.conversions import kn_to_fps
from subpilot.plant import LinearPlant, SixDofPlant
from subpilot.sixdof import P, PHI, R, V, Y0, Z0
from subpilot.sixdof_compiled import SixDofModel
from subpilot.trim import TankLoad, neutral_trim, solve_neutral_trim
from subpilot.unit import ModelError

ZERO = [0.0, 0.0, 0.0]


def run(plant, seconds, inputs=ZERO, dt=1.0):
    """Advance ``plant`` from t = 0 for ``seconds`` in steps ``dt``; outputs by name
    at every step."""
    plant.initialize(0.0, inputs)
    history = []
    for i in range(int(round(seconds / dt))):
        plant.advance(i * dt, dt, inputs)
        history.append(dict(zip(plant.OUTPUTS, plant.outputs((i + 1) * dt, inputs))))
    return history


# -- trim ---------------------------------------------------------------------------
def test_neutral_trim_matches_dsl_tanks_at_11_kn():
    """Closed-form trim at 11 kn (UC = 18.58 ft/s) against the DSL's AU, FT, AT."""
    c = load_coefficients()
    got = neutral_trim(18.58).normalised()
    for value, dsl in zip(got, (c.AU_11kn, c.FT_11kn, c.AT_11kn)):
        assert value == pytest.approx(dsl, rel=0.02)


@pytest.mark.parametrize("speed_kn", [3.0, 11.0, 15.0])
def test_numerical_trim_agrees_with_closed_form(speed_kn):
    closed = neutral_trim(kn_to_fps(speed_kn))
    numeric = solve_neutral_trim(kn_to_fps(speed_kn))
    for a, b in zip((numeric.aux_lb, numeric.forward_lb, numeric.aft_lb),
                    (closed.aux_lb, closed.forward_lb, closed.aft_lb)):
        assert a == pytest.approx(b, rel=1e-7)


def test_out_of_trim_offsets():
    base = TankLoad(100.0, 50.0, -50.0)
    assert base.out_of_trim(weight_error_lb=1000.0) == TankLoad(1100.0, 50.0, -50.0)
    assert base.out_of_trim(forward_trim_lb=400.0) == TankLoad(100.0, 450.0, -450.0)
    plant = SixDofPlant(command_speed_kn=11.0, weight_error_lb=-2000.0, forward_trim_lb=800.0)
    trim = neutral_trim(kn_to_fps(11.0))
    assert plant.tanks.aux_lb == pytest.approx(trim.aux_lb - 2000.0)
    assert plant.tanks.forward_lb == pytest.approx(trim.forward_lb + 800.0)
    assert plant.tanks.aft_lb == pytest.approx(trim.aft_lb - 800.0)


def test_in_trim_the_boat_holds_depth_and_speed_for_400_s():
    plant = SixDofPlant(command_speed_kn=11.0, initial_depth_ft=100.0)
    history = run(plant, 400.0)
    assert max(abs(h["depth_ft"] - 100.0) for h in history) < 0.01
    assert max(abs(h["speed_kn"] - 11.0) for h in history) < 0.001
    assert max(abs(h["pitch_deg"]) for h in history) < 1e-6


# -- physics ----------------------------------------------------------------------
MIRRORED = ("yaw_deg", "v_fps", "roll_deg", "y_ft", "p_deg_s", "r_deg_s")
IDENTICAL = ("depth_ft", "pitch_deg", "speed_kn", "u_fps", "w_fps", "q_deg_s", "x_ft")


def test_rudder_mirror_symmetry():
    """Rudder +d and -d: lateral states mirrored, vertical-plane states identical."""
    port = run(SixDofPlant(command_speed_kn=11.0), 120.0, [0.0, 0.0, 20.0])
    stbd = run(SixDofPlant(command_speed_kn=11.0), 120.0, [0.0, 0.0, -20.0])
    assert abs(port[-1]["yaw_deg"]) > 30.0 and abs(port[-1]["depth_ft"]) > 1.0
    for a, b in zip(port, stbd):
        for name in MIRRORED:
            assert a[name] == pytest.approx(-b[name], rel=1e-9, abs=1e-9), name
        for name in IDENTICAL:
            assert a[name] == pytest.approx(b[name], rel=1e-9, abs=1e-9), name


def test_positive_rudder_turns_to_port():
    history = run(SixDofPlant(command_speed_kn=11.0), 60.0, [0.0, 0.0, 10.0])
    yaw = [h["yaw_deg"] for h in history]
    assert all(b < a for a, b in zip(yaw[5:], yaw[6:]))
    assert history[-1]["r_deg_s"] < 0.0 and history[-1]["y_ft"] < 0.0
    assert history[-1]["speed_kn"] < 11.0          # the turn costs speed


def test_vertical_plane_motion_does_not_depend_on_Xrr_or_Zrp():
    """X'rr r^2 and Z'rp r p vanish with r = 0: with v = p = r = 0, level roll and the
    rudder at zero (every vertical-plane scenario) the derivatives, and a 120 s run
    with the planes moving, are the same bit for bit whatever the two coefficients
    are, and the lateral states stay exactly 0.  With a yaw rate they differ."""
    nominal = load_coefficients()
    variants = [dataclasses.replace(nominal, Xrr=k * nominal.Xrr, Zrp=k * nominal.Zrp)
                for k in (0.1, 10.0, -1.0, 0.0)]
    u_c = kn_to_fps(11.0)
    tanks = neutral_trim(u_c)
    models = [SixDofModel(u_c, tanks, c) for c in (nominal, *variants)]
    rng = np.random.default_rng(5)
    for _ in range(50):
        u, w, q, theta, depth = rng.uniform([10.0, -3.0, -0.02, -0.3, 0.0], [25.0, 3.0, 0.02, 0.3, 500.0])
        x = [u, 0.0, w, 0.0, q, 0.0, 0.0, theta, rng.uniform(-3.0, 3.0), rng.uniform(-1e3, 1e3), 0.0, depth]
        ds, db = rng.uniform(-0.6, 0.6, size=2)
        reference = models[0].derivatives(x, ds, db, 0.0)
        for model in models[1:]:
            assert model.derivatives(x, ds, db, 0.0) == reference
    start = [u_c, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 100.0]
    planes_deg = [(10.0, -5.0), (-10.0, 5.0), (3.0, 20.0), (0.0, 0.0)]      # stern, bow; 30 s each
    runs = []
    for model in models:
        x, states = tuple(start), []
        for ds_deg, db_deg in planes_deg:
            x = model.advance(x, 3000, 0.01, math.radians(ds_deg), math.radians(db_deg), 0.0)
            states.append(x)
        runs.append(np.array(states))
    assert abs(runs[0][0, Z0] - 100.0) > 10.0                              # the planes moved the boat
    assert not runs[0][:, [V, P, R, PHI, Y0]].any()                         # lateral states exactly 0
    for states in runs[1:]:
        assert np.array_equal(states, runs[0])
    turning = [u_c, 0.5, 0.0, 0.01, 0.0, 0.01, 0.0, 0.0, 0.0, 0.0, 0.0, 100.0]
    assert models[1].derivatives(turning, 0.0, 0.0, 0.0) != models[0].derivatives(turning, 0.0, 0.0, 0.0)


@pytest.mark.parametrize("speed_kn,initial_pitch_deg", [(9.0, 0.5), (15.0, 0.5)])
def test_linear_and_nonlinear_agree_for_small_pitch(speed_kn, initial_pitch_deg):
    """Section II.C: in trim, planes at zero, small initial pitch (z_dot(0) = -UC sin
    theta_0 in both): the linear model follows the non-linear one closely."""
    nonlinear = run(SixDofPlant(command_speed_kn=speed_kn, initial_pitch_deg=initial_pitch_deg), 100.0)
    linear = run(LinearPlant(command_speed_kn=speed_kn, initial_pitch_deg=initial_pitch_deg), 100.0)
    depth_range = max(abs(h["depth_ft"]) for h in linear)
    assert depth_range > 1.0
    for n, l in zip(nonlinear, linear):
        assert abs(n["depth_ft"] - l["depth_ft"]) < 0.002 * depth_range
        assert abs(n["pitch_deg"] - l["pitch_deg"]) < 0.002 * initial_pitch_deg


def test_heavy_boat_sinks_below_critical_speed():
    history = run(SixDofPlant(command_speed_kn=3.0, weight_error_lb=1000.0), 200.0)
    depth = [h["depth_ft"] for h in history]
    assert depth[-1] > 5.0 and all(b > a for a, b in zip(depth, depth[1:]))


def test_heavy_boat_rises_bow_up_above_critical_speed():
    """Above the critical speed sqrt(-A24/A23) = 11.6 ft/s (6.8 kn), where the Munk
    moment M'w beats the hydrostatic restoring moment, a heavy boat with fixed
    planes first sinks, pitches bow up and then rises (the linear model's DC gain
    changes sign there)."""
    c = load_coefficients()
    assert kn_to_fps(11.0) > math.sqrt(-c.A24 / c.A23)
    history = run(SixDofPlant(command_speed_kn=11.0, weight_error_lb=1000.0), 200.0)
    assert history[1]["z_dot_fps"] > 0.0
    assert history[-1]["depth_ft"] < 0.0 and history[-1]["pitch_deg"] > 0.1


def test_bow_heavy_trim_pitches_bow_down():
    history = run(SixDofPlant(command_speed_kn=11.0, forward_trim_lb=400.0), 30.0)
    assert history[-1]["pitch_deg"] < -0.05


def test_initial_depth_rate_follows_initial_pitch():
    plant = SixDofPlant(command_speed_kn=9.0, initial_pitch_deg=2.5, initial_depth_ft=50.0,
                        initial_yaw_deg=30.0)
    plant.initialize(0.0, ZERO)
    out = dict(zip(plant.OUTPUTS, plant.outputs(0.0, ZERO)))
    assert out["z_dot_fps"] == pytest.approx(-kn_to_fps(9.0) * math.sin(math.radians(2.5)))
    assert (out["depth_ft"], out["pitch_deg"], out["yaw_deg"]) == pytest.approx((50.0, 2.5, 30.0))
    assert out["speed_kn"] == pytest.approx(9.0) and out["w_fps"] == 0.0


# -- unit contract --------------------------------------------------------------
def test_declared_interface():
    assert SixDofPlant.FEEDTHROUGH == {} and LinearPlant.FEEDTHROUGH == {}
    assert SixDofPlant.INPUTS[:3] == LinearPlant.INPUTS == ("stern_plane_deg", "bow_plane_deg",
                                                            "rudder_deg")
    assert SixDofPlant.INPUTS[3:] == ("speed_command_kn", "blow_lb_s")     # optional (INPUT_DEFAULTS)
    assert set(SixDofPlant.INPUT_DEFAULTS) == {"speed_command_kn", "blow_lb_s"}
    assert len(SixDofPlant.OUTPUTS) == 14 and len(LinearPlant.OUTPUTS) == 7


@pytest.mark.parametrize("cls", [SixDofPlant, LinearPlant])
def test_state_round_trip_gives_identical_continuation(cls):
    inputs = [5.0, -3.0, 10.0]
    a = cls(command_speed_kn=9.0, initial_pitch_deg=1.0)
    a.initialize(0.0, inputs)
    for i in range(20):
        a.advance(i * 0.5, 0.5, inputs)
    saved = a.get_state()
    assert all(isinstance(v, float) for v in saved)
    b = cls(command_speed_kn=9.0)
    b.set_state(saved)
    for i in range(20, 40):
        a.advance(i * 0.5, 0.5, inputs)
        b.advance(i * 0.5, 0.5, inputs)
    assert a.get_state() == b.get_state()


def test_step_partition_does_not_change_the_result():
    inputs = [2.0, 4.0, 5.0]
    one = SixDofPlant(command_speed_kn=11.0)
    one.initialize(0.0, inputs)
    one.advance(0.0, 2.0, inputs)
    many = SixDofPlant(command_speed_kn=11.0)
    many.initialize(0.0, inputs)
    for i in range(200):
        many.advance(i * 0.01, 0.01, inputs)
    assert one.get_state() == pytest.approx(many.get_state(), rel=1e-12, abs=1e-12)


@pytest.mark.filterwarnings("ignore:invalid value:RuntimeWarning")
@pytest.mark.parametrize("index,value,what", [
    (2, float("nan"), "state .* is nan"),
    (7, math.radians(86.0), "pitch"),
    (0, -1.0, "u_fps"),
])
def test_model_error_on_bad_states(index, value, what):
    plant = SixDofPlant(command_speed_kn=11.0)
    plant.initialize(0.0, ZERO)
    state = plant.get_state()
    state[index] = value
    plant.set_state(state)
    with pytest.raises(ModelError, match=what) as err:
        plant.advance(3.0, 0.5, ZERO)
    assert "t=3.5" in str(err.value)


@pytest.mark.filterwarnings("ignore:invalid value:RuntimeWarning")
def test_linear_plant_model_error_on_non_finite_state():
    plant = LinearPlant(command_speed_kn=11.0)
    plant.set_state([float("inf"), 0.0, 0.0, 0.0])
    with pytest.raises(ModelError, match="z_dot_fps"):
        plant.advance(0.0, 0.1, ZERO)


@pytest.mark.parametrize("kwargs,name", [
    ({"command_speed_kn": 0.0}, "command_speed_kn"),
    ({"command_speed_kn": float("nan")}, "command_speed_kn"),
    ({"initial_pitch_deg": 90.0}, "initial_pitch_deg"),
    ({"initial_depth_ft": float("inf")}, "initial_depth_ft"),
    ({"max_substep_s": 0.0}, "max_substep_s"),
    ({"trim_mode": "level"}, "trim_mode"),
    ({"trim_mode": "explicit", "aux_tank_lb": 1.0, "aft_tank_lb": float("nan")}, "aft_tank_lb"),
    ({"aux_tank_lb": 100.0}, "aux_tank_lb"),
    ({"weight_error_lb": float("nan")}, "weight_error_lb"),
])
def test_value_error_on_bad_parameters(kwargs, name):
    with pytest.raises(ValueError, match=name):
        SixDofPlant(**kwargs)


@pytest.mark.parametrize("kwargs,name", [
    ({"command_speed_kn": -3.0}, "command_speed_kn"), ({"initial_pitch_deg": -85.0}, "initial_pitch_deg"),
    ({"max_substep_s": -1.0}, "max_substep_s")])
def test_linear_plant_value_error_on_bad_parameters(kwargs, name):
    with pytest.raises(ValueError, match=name):
        LinearPlant(**kwargs)


def test_explicit_trim_uses_given_tanks():
    trim = neutral_trim(kn_to_fps(11.0))
    plant = SixDofPlant(command_speed_kn=11.0, trim_mode="explicit", aux_tank_lb=trim.aux_lb,
                        forward_tank_lb=trim.forward_lb, aft_tank_lb=trim.aft_lb)
    assert plant.tanks == trim
    plant.initialize(0.0, ZERO)
    d = plant.derivatives(0.0, plant.state_vector(), ZERO)
    assert np.max(np.abs(d[:9])) < 1e-12
