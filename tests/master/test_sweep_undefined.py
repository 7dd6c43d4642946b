"""A sweep whose runs are too short for a metric says which metric is undefined for
which runs and why, in sweep.csv, on the console and in sweep.png (it wrote blank
cells, an axis of -0.04...0.04 kn reading "no values of ...", "4 ok" and no warning;
with a longer run the one point without a value vanished from the plot)."""
from __future__ import annotations

import csv

from master import load_scenario, run
from master.outputs.metrics import scenario_metrics, undefined_reasons
from master.studies.sweep.design import Design
from master.studies.sweep.plot import sweep_figure, undefined_lines

NEVER = "the ordered depth was never reached in the run (20 s)"
GRID = Design("linear_depth_change", {"stop_time_s": 20}, {"speed_kn": [5, 7, 9, 11]})


def test_a_short_run_says_why_its_depth_metrics_are_null(built_fmus):
    res = run(load_scenario("linear_depth_change", ["stop_time_s=20"]), step_s=0.05)
    metrics = scenario_metrics(res)
    assert metrics["depth_reached_s"] is None and metrics["overshoot_ft"] is None
    why = undefined_reasons(res, metrics)
    assert why["depth_reached_s"] == why["overshoot_ft"] == NEVER
    assert "max_pitch_deg" not in why and "final_yaw_deg" not in why      # defined, or not a depth metric
    turn = run(load_scenario("turn", ["stop_time_s=10"]), step_s=0.05)
    assert undefined_reasons(turn, scenario_metrics(turn))["depth_reached_s"] == "no depth change was ordered"


def _rows(undefined_at):
    return [{"run_id": f"r{kn}", "speed_kn": kn, "status": "ok",
             "depth_reached_s": None if kn in undefined_at else 60.0 - kn,
             **({"undefined": {"depth_reached_s": NEVER}} if kn in undefined_at else {})} for kn in (5, 7, 9, 11)]


def test_sweep_plot_keeps_the_grid_and_marks_the_runs_without_a_value():
    import matplotlib.pyplot as plt
    fig = sweep_figure(_rows({5, 7, 9, 11}), GRID, ["depth_reached_s"])
    ax = fig.axes[0]
    lo, hi = ax.get_xlim()
    assert lo < 5 and hi > 11                           # not -0.04...0.04
    text = " ".join(t.get_text() for t in ax.texts)
    assert "no values of depth_reached_s" in text and "(speed_kn = 5, 7, 9, 11): " + NEVER in text
    crosses = [line for line in ax.lines if line.get_marker() == "x"]
    assert [list(c.get_xdata()) for c in crosses] == [[5, 7, 9, 11]]
    plt.close(fig)
    fig = sweep_figure(_rows({5}), GRID, ["depth_reached_s"])
    ax = fig.axes[0]
    assert ax.get_xlim()[0] < 5                         # the point without a value is still on the axis
    assert [list(c.get_xdata()) for c in ax.lines if c.get_marker() == "x"] == [[5]]
    assert "(speed_kn = 5): " + NEVER in ax.get_title(loc="left")
    plt.close(fig)
    assert undefined_lines(_rows({5}), GRID, ["depth_reached_s"]) == [
        f"depth_reached_s undefined for 1 of 4 runs (speed_kn = 5): {NEVER}"]


def test_sweep_of_too_short_runs_warns_and_writes_why(built_fmus, tmp_path, capsys):
    from master.cli import main
    out = tmp_path / "sweep"
    assert main(["sweep", "linear_depth_change", "--vary", "speed_kn=5,11", "--set", "stop_time_s=20",
                 "--plot", "depth_reached_s,overshoot_ft", "--workers", "1", "--out", str(out), "--quiet"]) == 0
    err = capsys.readouterr().err
    assert f"warning: depth_reached_s undefined for 2 of 2 runs (speed_kn = 5, 11): {NEVER}" in err
    assert f"warning: overshoot_ft undefined for 2 of 2 runs (speed_kn = 5, 11): {NEVER}" in err
    with open(out / "sweep.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["depth_reached_s"] for r in rows] == ["", ""]
    assert all(f"depth_reached_s: {NEVER}" in r["undefined"] for r in rows)
