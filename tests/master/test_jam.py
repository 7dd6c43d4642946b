"""Issue 14, item 5: the jammed-stern-plane manoeuvre, its metrics, the safe
operating envelope (``soe``), unconnected optional inputs and ``stop_when``."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from master import load_scenario, run
from master.cli import main
from master.cosim.system import model_info
from master.outputs.manoeuvres import PLANT_LIMIT_MARKERS, jam_metrics, plant_limit_reached
from master.outputs.metrics import scenario_metrics
from master.scenario.schema import ScenarioError
from master.studies.runner import run_and_measure
from master.studies.soe import envelope
from tests.helpers import assert_png


# -- the metrics on synthetic trajectories with known answers ------------------------------
def _dive_and_rise(amplitude=120.0, period=120.0, jam=10.0, start=300.0):
    """depth = start + A (1 - cos(w (t - jam))) / 2 from the jam: sinking until half a
    period after it (the depth rate is zero there), the deepest point A below the start."""
    t = np.arange(0.0, 200.0, 0.1)
    w = 2.0 * math.pi / period
    s = np.clip(t - jam, 0.0, None)
    depth = start + amplitude * (1.0 - np.cos(w * s)) / 2.0
    rate = amplitude * w / 2.0 * np.sin(w * s)
    pitch = -25.0 * np.sin(w * s)
    return t, depth, pitch, rate


def test_jam_metrics_of_a_dive_that_is_arrested():
    t, depth, pitch, rate = _dive_and_rise()
    m, notes = jam_metrics(t, depth, pitch, rate, jam_time_s=10.0)
    assert m["max_depth_excursion_ft"] == pytest.approx(120.0, abs=1e-9)
    assert m["max_pitch_deg"] == pytest.approx(25.0, abs=1e-3)
    assert m["time_to_arrest_s"] == pytest.approx(60.0, abs=1e-6)      # half the period after the jam
    assert m["depth_at_arrest_ft"] == pytest.approx(120.0, abs=1e-6) and notes == []


def test_jam_metrics_of_a_boat_still_sinking_and_of_one_that_never_sank():
    t = np.arange(0.0, 100.0, 0.1)
    sinking = np.where(t < 10.0, 0.0, 2.0 * (t - 10.0))
    m, notes = jam_metrics(t, 50.0 + sinking, np.zeros_like(t), np.where(t < 10.0, 0.0, 2.0), jam_time_s=10.0)
    assert m["max_depth_excursion_ft"] == pytest.approx(2.0 * (t[-1] - 10.0))
    assert m["time_to_arrest_s"] is None and "still sinking" in notes[0]
    rising = -sinking
    m, notes = jam_metrics(t, 50.0 + rising, np.zeros_like(t), np.where(t < 10.0, 0.0, -2.0), jam_time_s=10.0)
    assert m["max_depth_excursion_ft"] == 0.0                           # never below the start
    assert m["time_to_arrest_s"] == 0.0 and "never sank" in notes[0]


def test_the_plants_limit_messages_are_recognised():
    from subpilot.plant import SixDofPlant
    from subpilot.unit import ModelError
    for index, value in ((7, math.radians(86.0)), (0, -1.0)):
        plant = SixDofPlant(command_speed_kn=11.0)
        plant.initialize(0.0, [0.0] * 5)
        state = plant.get_state()
        state[index] = value
        plant.set_state(state)
        with pytest.raises(ModelError) as err:
            plant.advance(1.0, 0.1, [0.0] * 5)
        assert plant_limit_reached("failed", str(err.value)), (PLANT_LIMIT_MARKERS, str(err.value))
    assert not plant_limit_reached("failed", "unit 'compensator': output is not finite")
    assert not plant_limit_reached("ok", "")


# -- the scenario end to end -----------------------------------------------------------------
def _jam(*sets):
    return run_and_measure(load_scenario("jammed_stern_plane", list(sets)))


#: the speeds of the envelope (python -m master soe's default --speeds 5:20:2.5)
ENVELOPE_SPEEDS = (5.0, 7.5, 10.0, 12.5, 15.0, 17.5, 20.0)


@pytest.fixture(scope="module")
def pairs(built_fmus):
    """With and without recovery at every speed of the envelope (90 s runs)."""
    return {speed: (_jam(f"speed_kn={speed}", "stop_time_s=90"),
                    _jam(f"speed_kn={speed}", "stop_time_s=90", "recovery=false"))
            for speed in ENVELOPE_SPEEDS}


def test_the_scenario_runs_with_and_without_recovery(pairs):
    rec, none = pairs[15.0]
    for measured in (rec, none):
        assert measured.status == "ok", measured.message
        m = measured.metrics
        for key in ("max_depth_excursion_ft", "max_pitch_deg"):
            assert m[key] is not None and m[key] > 0.0, key
    res = rec.results
    assert res["jam.stern_plane_deg"][-1] == 20.0 and res["plant.stern_plane_deg"][-1] == 20.0 \
        if "plant.stern_plane_deg" in res else res["jam.stern_plane_deg"][-1] == 20.0
    assert res["jam.phase"][-1] == 2.0 and none.results["jam.phase"][-1] == 1.0
    assert res["jam.speed_command_kn"][-1] == 0.0 and res["plant.speed_kn"][-1] < 12.0   # propulsion stopped
    assert none.results["plant.speed_kn"][-1] > res["plant.speed_kn"][-1]


def test_recovery_cuts_the_depth_excursion_at_every_speed(pairs):
    """At every speed of the envelope the jam takes the unrecovered boat below its start
    within 90 s, and the recovery cuts that excursion by more than 30 %."""
    cut = []
    for speed, (rec, none) in pairs.items():
        r, n = rec.metrics["max_depth_excursion_ft"], none.metrics["max_depth_excursion_ft"]
        assert r <= n, (speed, r, n)
        if n > 1.0:
            assert r < 0.7 * n, (speed, r, n)
            cut.append(speed)
    assert cut == list(ENVELOPE_SPEEDS), cut


def test_a_run_at_the_plants_limit_is_unrecovered_with_its_time(built_fmus, tmp_path, capsys):
    """20 kn, jammed at 30 deg, nothing done: the pitch reaches 85 deg; that is the
    manoeuvre's outcome (status ok, exit 0, unrecovered with its time)."""
    out = tmp_path / "run"
    code = main(["run", "jammed_stern_plane", "--set", "speed_kn=20", "--set", "jam_deg=30", "--set",
                 "recovery=false", "--set", "stop_time_s=150", "--out", str(out), "--no-plots", "--quiet"])
    assert code == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["status"] == "ok" and m["unrecovered"] is True and m["arrested"] is False
    assert 30.0 < m["limit_time_s"] < 150.0 and m["max_pitch_deg"] > 84.0
    assert m["message"].startswith("unrecovered") and "85" in m["message"]
    assert "unrecovered" in capsys.readouterr().out


# -- the envelope -----------------------------------------------------------------------------
def test_envelope_marks_safe_unrecovered_and_sinking_points():
    rows = [{"speed_kn": 10, "jam_deg": 20, "status": "ok", "max_depth_excursion_ft": 100.0, "arrested": True,
             "unrecovered": False},
            {"speed_kn": 15, "jam_deg": 20, "status": "ok", "max_depth_excursion_ft": 600.0, "arrested": True,
             "unrecovered": False},
            {"speed_kn": 20, "jam_deg": 20, "status": "ok", "max_depth_excursion_ft": 900.0, "arrested": False,
             "unrecovered": True, "limit_time_s": 70.0},
            {"speed_kn": 12.5, "jam_deg": 20, "status": "ok", "max_depth_excursion_ft": 200.0, "arrested": False,
             "unrecovered": False}]
    env = envelope(rows, 500.0)
    (curve,) = env["curves"]
    assert [p["speed_kn"] for p in curve["points"]] == [10.0, 12.5, 15.0, 20.0]
    assert curve["safe_speeds_kn"] == [10.0]
    assert curve["points"][-1]["unrecovered"] and curve["points"][-1]["limit_time_s"] == 70.0


def test_soe_command_on_a_small_grid(built_fmus, tmp_path, capsys):
    out = tmp_path / "soe"
    code = main(["soe", "--speeds", "10:15:5", "--jam-deg", "20", "--set", "stop_time_s=60", "--workers", "1",
                 "--out", str(out), "--quiet"])
    assert code == 0
    env = json.loads((out / "soe.json").read_text())
    (curve,) = env["curves"]
    assert curve["jam_deg"] == 20.0 and [p["speed_kn"] for p in curve["points"]] == [10.0, 15.0]
    slow, fast = (p["max_depth_excursion_ft"] for p in curve["points"])
    assert fast > slow                                  # the faster boat dives further before it is stopped
    assert_png(out / "soe.png", (7.5, 5.0), 150)
    assert (out / "sweep.csv").is_file()
    assert "jam 20 deg" in capsys.readouterr().out


def test_soe_marks_a_run_at_the_plants_limit_unrecovered_not_failed(built_fmus, tmp_path, capsys):
    out = tmp_path / "soe"
    code = main(["soe", "--speeds", "20", "--jam-deg", "30", "--set", "recovery=false", "--set", "stop_time_s=150",
                 "--workers", "1", "--out", str(out), "--quiet"])
    assert code == 0
    (point,) = json.loads((out / "soe.json").read_text())["curves"][0]["points"]
    assert point["unrecovered"] and not point["failed"] and not point["safe"]
    assert 30.0 < point["limit_time_s"] < 150.0
    out = capsys.readouterr().out
    assert "ftU" in out
    (line,) = [x for x in out.splitlines() if x.startswith("  jam 30 deg: 20 kn: ")]
    assert line.endswith("ftU; no speed was safe") and "none kn" not in out, out      # was "safe at none kn"


@pytest.mark.parametrize("argv, text", [(["--speeds", "a:b"], "--speeds"), (["--depth-limit-ft", "-5"], "depth"),
                                        (["--set", "speed_kn=5"], "speed_kn")])
def test_soe_usage_errors(argv, text, tmp_path, capsys):
    assert main(["soe", "--out", str(tmp_path / "x")] + argv) == 2
    assert text in capsys.readouterr().err


# -- optional inputs, stop_when ----------------------------------------------------------------
def test_the_plants_recovery_inputs_are_optional_in_its_model_description(built_fmus):
    info = model_info(built_fmus / "SubmarinePlant.fmu")
    assert info.optional_inputs == {"speed_command_kn", "blow_lb_s"}
    assert float(info.variables["speed_command_kn"].start) == 11.0        # the parameter's default
    assert model_info(built_fmus / "SteadyStateDecoupling.fmu").optional_inputs == frozenset()


def test_an_unconnected_command_speed_follows_the_parameter(built_fmus):
    """depth_change at 9 kn leaves the plant's speed_command_kn unconnected: the FMU
    takes the parameter (9 kn), so the boat keeps 9 kn, and connecting 9 kn by a
    signal gives the same run bit for bit."""
    sc = load_scenario("depth_change", ["speed_kn=9", "stop_time_s=30"])
    free = run(sc)
    driven = sc.override()
    from master.cosim.signals import make_signal
    driven.signals["plant.speed_command_kn"] = make_signal({"kind": "constant", "value": 9.0}, "test")
    fixed = run(driven)
    assert free.status == fixed.status == "ok"
    np.testing.assert_array_equal(free["plant.depth_ft"], fixed["plant.depth_ft"])
    faster = sc.override()
    faster.signals["plant.speed_command_kn"] = make_signal({"kind": "constant", "value": 12.0}, "test")
    assert run(faster)["plant.speed_kn"][-1] > free["plant.speed_kn"][-1] + 1.0   # the input drives it


def test_stop_when_ends_the_zigzag_once_it_is_finished(built_fmus):
    sc = load_scenario("vertical_zigzag")
    assert sc.stop_when == "zigzag.finished"
    res = run(sc)
    assert res.status == "ok" and res.info["stopped_by_stop_when"] is True
    end = res.info["end_time_s"]
    assert end < sc.stop_time_s and res.time[-1] == pytest.approx(end)
    finished = res["zigzag.finished"]
    assert finished[-1] == 1.0 and np.all(finished[:-1] == 0.0)     # the first record with it set is the last
    assert len(scenario_metrics(res)["reversal_times_s"]) == 4
    adaptive = run(sc, adaptive=True)          # adaptive: it ends at the record point it is seen at
    assert adaptive.info["stopped_by_stop_when"] and adaptive["zigzag.finished"][-1] == 1.0
    assert end <= adaptive.info["end_time_s"] <= end + sc.record_interval_s + 1e-9


def test_stop_when_that_is_not_an_output_is_refused_before_the_run(built_fmus, tmp_path):
    from master.cosim.system import SystemCheckError
    from master.scenario.document import build_system
    text = (load_scenario("vertical_zigzag").path.read_text()
            .replace('stop_when = "zigzag.finished"', 'stop_when = "zigzag.finishd"'))
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(SystemCheckError, match="finishd.*did you mean|no output 'finishd'"):
        build_system(load_scenario(str(path)))
    path.write_text(text.replace('stop_when = "zigzag.finishd"', "stop_when = 3"))
    with pytest.raises(ScenarioError, match="stop_when"):
        load_scenario(str(path))
