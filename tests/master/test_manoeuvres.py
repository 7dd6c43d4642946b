"""The standard manoeuvres end to end: scenario files, the non-linear plant with its
physical limits, the metrics of master.outputs.manoeuvres, and the physics they show."""
from __future__ import annotations

import numpy as np
import pytest

from master import load_scenario, run
from master.outputs.metrics import scenario_metrics


def _run(name: str, *sets: str):
    res = run(load_scenario(name, list(sets)))
    assert res.status == "ok", res.message
    return res, scenario_metrics(res)


@pytest.fixture(scope="module")
def circles(built_fmus):
    return {r: _run("turning_circle", f"rudder_deg={r}", "stop_time_s=700") for r in (10.0, 20.0, 30.0)}


def test_turning_circle_runs_and_reports_every_figure(circles):
    _, m = circles[20.0]
    for key in ("advance_ft", "transfer_ft", "tactical_diameter_ft", "time_to_90_deg_s", "time_to_180_deg_s",
                "steady_turning_diameter_ft", "steady_speed_kn", "steady_yaw_rate_deg_s", "steady_roll_deg",
                "max_roll_deg", "max_pitch_deg", "max_depth_deviation_ft"):
        assert m[key] is not None and np.isfinite(m[key]), key
    assert m["turn_direction"] == "port"          # + rudder turns to port (yaw decreasing)
    assert m["advance_ft"] > m["transfer_ft"] > 0.0
    assert m["time_to_180_deg_s"] > m["time_to_90_deg_s"]
    # the steady circle and the tactical diameter are figures of one turn
    assert m["steady_turning_diameter_ft"] == pytest.approx(m["tactical_diameter_ft"], rel=0.15)


def test_more_rudder_turns_tighter_and_slower(circles):
    d = [circles[r][1]["tactical_diameter_ft"] for r in (10.0, 20.0, 30.0)]
    v = [circles[r][1]["steady_speed_kn"] for r in (10.0, 20.0, 30.0)]
    assert d[0] > d[1] > d[2]
    assert v[0] > v[1] > v[2]


def test_the_mirror_run_mirrors_the_track(circles, built_fmus):
    res, m = circles[20.0]
    mirror, mm = _run("turning_circle", "rudder_deg=-20", "stop_time_s=700")
    assert mm["turn_direction"] == "starboard"
    np.testing.assert_allclose(mirror["plant.y_ft"], -res["plant.y_ft"], atol=1e-6 * np.max(np.abs(res["plant.y_ft"])))
    np.testing.assert_allclose(mirror["plant.x_ft"], res["plant.x_ft"], atol=1e-6 * np.max(np.abs(res["plant.x_ft"])))
    for key in ("advance_ft", "transfer_ft", "tactical_diameter_ft"):
        assert mm[key] == pytest.approx(m[key], rel=1e-6)


@pytest.fixture(scope="module")
def short_circle(built_fmus):
    """A turning circle stopped at 60 s, before the heading has turned 180 deg."""
    return _run("turning_circle", "stop_time_s=60")


def test_a_manoeuvre_run_draws_its_figure(short_circle, tmp_path):
    """plot_results writes manoeuvre.png beside the run's other plots (it raised a
    NameError instead, and the command line skipped every plot of the run)."""
    from master.outputs.plots import plot_results
    res, _ = short_circle
    paths = plot_results(res, tmp_path)
    assert tmp_path / "manoeuvre.png" in paths
    assert (tmp_path / "manoeuvre.png").read_bytes().startswith(b"\x89PNG")


def test_a_heading_change_never_reached_is_null_with_its_reason(short_circle):
    _, m = short_circle
    assert m["tactical_diameter_ft"] is None and m["steady_turning_diameter_ft"] is None
    assert any("180" in note for note in m["metric_notes"])


@pytest.mark.parametrize("name, key", [("horizontal_zigzag", "yaw_deg"), ("vertical_zigzag", "pitch_deg")])
def test_zigzag_runs_with_four_reversals(name, key, built_fmus):
    res, m = _run(name)
    assert len(m["reversal_times_s"]) == 4
    assert m["time_to_first_reversal_s"] > 0 and m["period_s"] > m["time_to_first_reversal_s"]
    assert m[f"first_overshoot_{key}"] > 0 and m[f"second_overshoot_{key}"] > 0
    assert res["zigzag.finished"][-1] == 1.0       # the manoeuvre completed within the run


def test_zigzag_overshoots_grow_with_speed(built_fmus):
    slow = _run("horizontal_zigzag", "speed_kn=7")[1]
    fast = _run("horizontal_zigzag", "speed_kn=15")[1]
    assert fast["first_overshoot_yaw_deg"] > slow["first_overshoot_yaw_deg"]
    vslow = _run("vertical_zigzag", "speed_kn=7")[1]
    vfast = _run("vertical_zigzag", "speed_kn=15")[1]
    assert vfast["first_overshoot_pitch_deg"] > vslow["first_overshoot_pitch_deg"]


@pytest.mark.parametrize("name, stop", [("vertical_zigzag", "stop_time_s=60"),
                                        ("jammed_stern_plane", "stop_time_s=30")])
def test_manoeuvre_plot_is_written(name, stop, built_fmus, tmp_path):
    """``python -m master run`` leaves manoeuvre.png (plot_manoeuvre and plot_jam), no plot skipped."""
    import contextlib
    import io

    from master.cli import main
    text = io.StringIO()
    with contextlib.redirect_stdout(text), contextlib.redirect_stderr(text):
        code = main(["run", name, "--set", stop, "--out", str(tmp_path / name), "--quiet"])
    assert code == 0 and "plots skipped" not in text.getvalue(), text.getvalue()
    assert (tmp_path / name / "manoeuvre.png").stat().st_size > 10_000
