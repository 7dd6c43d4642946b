"""Pure-Python pieces of the master: signals, scenario expressions and overrides,
metrics definitions (no FMUs needed)."""
import math
from pathlib import Path

import numpy as np
import pytest

from master.outputs.metrics import closed_loop_metrics, first_crossing, open_loop_metrics
from master.scenario.schema import ScenarioError
from master.scenario.expressions import evaluate, parse_overrides
from master.scenario.document import from_document
from master.scenario.loader import load_scenario
from master.cosim.signals import Piecewise, Pulse, SignalError, Sine, Step, make_signal


def test_step_takes_final_value_at_its_time():
    s = Step(2.0, 0.0, 10.0)
    assert s(1.99) == 0.0 and s(200 * 0.01) == 10.0 and s(3.0) == 10.0


def test_pulse_holds_rudder_then_resets():
    p = Pulse(20.0, 0.0, 100.0)
    assert p(0.0) == 20.0 and p(99.99) == 20.0 and p(100.0) == 0.0
    assert p.breakpoints == (0.0, 100.0)


def test_piecewise_hold_and_linear():
    h = Piecewise([0, 10], [1, 3])
    lin = Piecewise([0, 10], [1, 3], "linear")
    assert h(5) == 1 and h(10) == 3 and lin(5) == pytest.approx(2.0) and lin(-1) == 1


def test_sine_is_a_sin_bt():
    s = Sine(15.0, 0.1)
    assert s(10.0) == pytest.approx(15.0 * math.sin(1.0))


def test_signal_unknown_key_names_nearest():
    with pytest.raises(SignalError, match="omega_rad_s"):
        make_signal({"kind": "sine", "amplitude": 1.0, "omega_rad_s": 1.0, "omega_rads": 2})


def test_expressions_are_safe_and_conditional():
    assert evaluate("a if plane == 'stern' else 0.0", {"a": 5.0, "plane": "stern"}) == 5.0
    with pytest.raises(ScenarioError):
        evaluate("__import__('os')", {})
    with pytest.raises(ScenarioError, match="did you mean 'speed_kn'"):
        evaluate("speed_k + 1", {"speed_kn": 1.0})


def test_overrides_parse_toml_values_and_bare_words():
    assert parse_overrides(["speed_kn=9", "plane=bow", "compensator.error_limit_on=false"]) == \
        {"speed_kn": 9, "plane": "bow", "compensator.error_limit_on": False}


def test_override_changes_resolved_expressions():
    sc = load_scenario("depth_change", ["speed_kn=9", "compensator.K1=1.0"])
    assert sc.units["plant"].parameters["command_speed_kn"] == 9.0
    assert sc.units["compensator"].parameters["K1"] == 1.0
    assert sc.override(depth_change_ft=50.0).signals["compensator.ordered_depth_ft"](1.0) == 450.0   # from 400 ft


@pytest.mark.parametrize("overrides, match", [
    (["speed_kn=0"], "speed_kn"), (["speed_kn=nan"], "finite"), (["rudder_deg=40"], "35"),
    (["step_s=500"], "step_s"), (["spead_kn=9"], "speed_kn"), (["nounit.x=1"], "unknown unit"),
    (["speed_kn=fast"], "expected a value like"),
])
def test_bad_overrides_are_scenario_errors(overrides, match):
    with pytest.raises(ScenarioError, match=match):
        load_scenario("depth_change", overrides)


def test_unknown_top_level_key_names_nearest():
    with pytest.raises(ScenarioError, match="did you mean 'signals'"):
        from_document({"units": {"a": {"fmu": "X"}}, "signal": {}})


def test_first_crossing_interpolates():
    assert first_crossing(np.array([0, 1, 2.0]), np.array([-2, -1, 1.0])) == pytest.approx(1.5)


def test_closed_loop_metrics_on_synthetic_response():
    t = np.linspace(0, 100, 1001)
    order = np.full_like(t, 100.0)
    depth = 100.0 * (1 - np.exp(-t / 10)) + 5.0 * np.sin(np.pi * np.clip(t - 30, 0, 10) / 10) * (t > 30)
    depth = np.minimum(depth, 120)
    pitch = -2.0 * np.exp(-t / 5)
    bow = np.where(t < 5, 30.0, 10.0)
    stern = np.where(t < 5, -4.0, 2.0)
    speed = 11 - 1.5 * np.exp(-((t - 20) / 5) ** 2)
    yaw = np.linspace(0, 400, t.size) % 360 - 180
    m = closed_loop_metrics(t, depth, order, pitch, 0.0, bow, stern, speed, yaw, 11.0, 0.0)
    assert m["max_pitch_deg"] == pytest.approx(2.0)
    assert m["max_bow_plane_deg"] == 10.0 and m["peak_bow_plane_deg"] == 30.0
    assert m["max_stern_plane_deg"] == 2.0 and m["peak_stern_plane_deg"] == 4.0
    assert m["max_speed_loss_kn"] == pytest.approx(1.5, abs=1e-3)
    assert m["max_depth_deviation_ft"] == pytest.approx(100.0)
    assert m["final_yaw_deg"] == pytest.approx(400.0, abs=1.0)
    assert m["depth_reached_s"] is not None and 30 < m["depth_reached_s"] < 40
    assert m["overshoot_ft"] > 0
    assert m["final_depth_error_ft"] == pytest.approx(depth[-1] - 100.0)


def test_depth_keeping_has_no_reach_time():
    t = np.linspace(0, 10, 11)
    m = closed_loop_metrics(t, np.zeros(11), 0.0, np.zeros(11), 0.0, None, None)
    assert m["depth_reached_s"] is None and m["overshoot_ft"] is None


def test_open_loop_metrics_differences():
    a = {"pitch_deg": np.array([0, 1.0]), "depth_ft": np.array([0, 3.0]), "speed_kn": np.array([9, 8.5]),
         "z_dot_fps": np.array([0, 1.0])}
    b = {"pitch_deg": np.array([0, 0.5]), "depth_ft": np.array([0, 1.0]), "z_dot_fps": np.array([0, 0.0])}
    m = open_loop_metrics(a, b, 9.0)
    assert m == {"max_pitch_difference_deg": 0.5, "max_z_dot_difference_fps": 1.0,
                 "max_depth_difference_ft": 2.0, "max_speed_difference_kn": 0.5}


def test_a_folder_or_file_named_like_a_shipped_scenario_does_not_hide_it(tmp_path, monkeypatch):
    """Issue 13 item 2: a name that is not a .toml (or .ssp) file means the shipped
    scenario, even when ./<name> exists (``cd runs && python -m master run depth_change``)."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "depth_change").mkdir()          # a run folder of that name
    (tmp_path / "turn").write_text("not a scenario")
    assert load_scenario("depth_change").name == load_scenario(
        Path(__file__).resolve().parents[2] / "scenarios" / "depth_change.toml").name
    assert load_scenario("depth_change").path.parent.name == "scenarios"
    assert load_scenario("turn").path.parent.name == "scenarios"
    with pytest.raises(ScenarioError, match="is a folder"):
        (tmp_path / "nothing_shipped").mkdir()
        load_scenario("nothing_shipped")
