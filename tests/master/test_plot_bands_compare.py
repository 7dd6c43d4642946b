"""Issue 13 item 9: the plots at 150 dpi, the section III bands on closed-loop
plots, the monolithic reference overlaid (and its one-line comparison),
``python -m master compare`` and the sweep plot's labels."""
from __future__ import annotations

import json
import re
import subprocess
import sys
from functools import partial
from pathlib import Path

import numpy as np
import pytest

from master import load_scenario, run
from master.outputs.plots import GUIDE_COLOR, _draw, _overview, panels, plot_results, with_guides, with_reference
from tests.helpers import assert_png, side_by_side

ROOT = Path(__file__).resolve().parents[2]


def _png_dpi(path: Path) -> float:
    from PIL import Image
    with Image.open(path) as im:
        return float(im.info["dpi"][0])


@pytest.fixture(scope="module")
def depth_change_9kn(built_fmus):
    return run(load_scenario("depth_change", ["speed_kn=9", "stop_time_s=150"]), step_s=0.05)


def test_closed_loop_bands_are_the_section_iii_limits(depth_change_9kn):
    from master.studies.report.bands import spec_guides
    res = depth_change_9kn
    g = {x.panel: x for x in spec_guides(res)}
    assert sorted(g) == ["depth", "pitch", "planes"]
    # overshoot: 5 % of the 100 ft change beyond the ordered depth (depth grows downwards)
    assert "5.0 FT" in g["depth"].label
    np.testing.assert_allclose(g["depth"].upper - g["depth"].lower, 5.0)
    assert g["depth"].lower[-1] == pytest.approx(res["compensator.ordered_depth_ft"][-1])
    # pitch within 2 deg of the order (0 here)
    np.testing.assert_allclose(g["pitch"].upper, 2.0)
    np.testing.assert_allclose(g["pitch"].lower, -2.0)
    # the plane schedule 0.015 rad/ft x LIM(u) at the measured speed: 29.6 deg at 9 kn
    # (coefficients.md, section 6), wider as the boat slows in the dive, dashed
    planes = g["planes"]
    assert planes.dashed and planes.upper[0] == pytest.approx(29.6, abs=0.1)
    np.testing.assert_allclose(planes.lower, -planes.upper)
    assert planes.upper.max() > planes.upper[0] + 1.0 and planes.upper.max() <= 35.0


def test_open_loop_runs_get_no_bands(built_fmus):
    from master.studies.report.bands import spec_guides
    res = run(load_scenario("forced_planes", ["stop_time_s=20"]), step_s=0.05)
    assert spec_guides(res) == []


def test_run_plots_are_150_dpi_with_bands_and_the_legend_off_the_axes(depth_change_9kn, tmp_path):
    from master.studies.report.bands import spec_guides
    res = depth_change_9kn
    paths = plot_results(res, tmp_path, guides=spec_guides(res))
    assert {p.name for p in paths} >= {"depth.png", "pitch.png", "planes.png"}
    for p in paths:
        assert _png_dpi(p) == pytest.approx(150.0, abs=0.5), p
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    planes = with_guides(panels(res), spec_guides(res))[2]
    fig, ax = plt.subplots(figsize=(8.4, 4.2))
    _draw(ax, res, planes, outside=True)
    fig.tight_layout()
    fig.canvas.draw()
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == ["PLANE SCHEDULE", "FAIRWATER (BOW)", "STERN"]
    assert ax.get_legend().get_window_extent().x0 >= ax.get_window_extent().x1  # right of the data
    dashed = [line for line in ax.lines if line.get_linestyle() == "--" and line.get_color() == GUIDE_COLOR]
    assert len(dashed) == 2                                                    # + and - schedule
    plt.close(fig)


def test_report_sheet_shows_the_bands(depth_change_9kn, tmp_path):
    from master.studies.report.bands import spec_guides
    res = depth_change_9kn
    _, fig = _overview(res, tmp_path / "sheet.png", guides=spec_guides(res))
    depth, pitch, planes = fig.axes[:3]
    assert len(depth.collections) == 1 and len(pitch.collections) == 1      # shaded bands
    assert "ORDER +-2 DEG" in [t.get_text() for t in pitch.get_legend().get_texts()]
    assert "PLANE SCHEDULE" in [line.get_label() for line in planes.lines]
    # the next run on the same sheet starts clean (no band left over)
    _, fig = _overview(res, tmp_path / "sheet2.png")
    assert all(len(ax.collections) == 0 for ax in fig.axes)


def test_reference_is_overlaid_on_each_time_panel(depth_change_9kn):
    from master.studies.reference import run_reference
    res = depth_change_9kn
    ref = run_reference(res.scenario, step_s=0.05)
    ps = with_reference(panels(res), ref)
    depth = ps[0]
    assert [s.label for s in depth.series] == ["DEPTH", "ORDERED", "DEPTH (REFERENCE)"]
    x, y = depth.series[-1].data
    np.testing.assert_array_equal(y, ref["plant.depth_ft"])
    assert float(np.max(np.abs(np.interp(x, res.time, res["plant.depth_ft"]) - y))) < 0.5   # ft


def _master(*args, cwd=ROOT):
    return subprocess.run([sys.executable, "-m", "master", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=600)


def test_run_reference_prints_one_line_comparison(built_fmus, tmp_path):
    out = tmp_path / "run"
    proc = _master("run", "depth_change", "--set", "stop_time_s=60", "--reference", "--out", str(out), "--quiet")
    assert proc.returncode == 0, proc.stderr
    line = next(x for x in proc.stdout.splitlines() if "reference:" in x)
    m = re.search(r"max \|depth difference\| (\S+) ft, max \|pitch difference\| (\S+) deg", line)
    assert m, line
    diff = json.loads((out / "metrics.json").read_text())["reference"]["max_abs_difference"]
    assert float(m.group(1)) == pytest.approx(diff["plant.depth_ft"], rel=0.05)
    assert float(m.group(2)) == pytest.approx(diff["plant.pitch_deg"], rel=0.05)
    assert (out / "reference.csv").is_file() and _png_dpi(out / "depth.png") == pytest.approx(150.0, abs=0.5)


def test_compare_overlays_runs_with_legend_from_scenario_and_parameters(built_fmus, tmp_path, capsys):
    """Three run folders (made in this process: ``compare`` is the command under
    test, in processes of its own) overlaid."""
    from master.cli import main
    from master.outputs.compare import labels, load_run
    dirs = [str(tmp_path / f"dc{kn}") for kn in (7, 11, 15)]
    for kn, d in zip((7, 11, 15), dirs):
        assert main(["run", "depth_change", "--set", f"speed_kn={kn}", "--set", "stop_time_s=40", "--no-plots",
                     "--quiet", "--out", d]) == 0, capsys.readouterr().err
    runs = [load_run(d) for d in dirs]
    assert labels(runs) == ["depth_change, speed_kn = 7", "depth_change, speed_kn = 11",
                            "depth_change, speed_kn = 15"]
    out = tmp_path / "depth.png"
    (tmp_path / "empty").mkdir()
    every, depth, misspelt, empty = side_by_side(    # four compares of the same runs, each its own file
        partial(_master, "compare", *dirs, cwd=tmp_path),
        partial(_master, "compare", *dirs, "--signal", "plant.depth_ft", "--out", str(out)),
        partial(_master, "compare", *dirs, "--signal", "plant.depth"),
        partial(_master, "compare", str(tmp_path / "empty")))
    assert every.returncode == 0, every.stderr
    assert _png_dpi(tmp_path / "compare.png") == pytest.approx(150, abs=0.5)
    assert_png(tmp_path / "compare.png", (10.0, 0.6 + 2.4 * 4), 150)     # four signals: 2.4 in each
    assert "depth_change, speed_kn = 11" in every.stdout
    assert depth.returncode == 0, depth.stderr
    assert_png(out, (10.0, 0.6 + 2.4), 150)
    assert misspelt.returncode == 2 and "plant.depth_ft" in misspelt.stderr and "Traceback" not in misspelt.stderr
    assert empty.returncode == 2 and "empty: no results.csv" in empty.stderr


def test_sweep_plot_axes_name_metric_and_unit_and_count_whole_runs():
    import matplotlib.pyplot as plt
    from master.studies.sweep.design import Design, Distribution
    from master.studies.sweep.plot import axis_label, sweep_figure
    assert axis_label("overshoot_ft") == "overshoot_ft (ft)"
    assert axis_label("speed_kn") == "speed_kn (kn)"
    assert axis_label("iae_depth_ft_s") == "iae_depth_ft_s (ft s)"
    assert axis_label("compensator.K1") == "compensator.K1"
    grid = Design("depth_change", {}, {"speed_kn": [7, 9], "compensator.K1": [1.0, 1.5]})
    rows = [{"status": "ok", "speed_kn": kn, "compensator.K1": k, "overshoot_ft": kn * k}
            for kn in (7, 9) for k in (1.0, 1.5)]
    fig = sweep_figure(rows, grid, ["overshoot_ft"])
    ax = fig.axes[0]
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("speed_kn (kn)", "overshoot_ft (ft)")
    fig.canvas.draw()
    assert ax.get_legend().get_window_extent().x0 >= ax.get_window_extent().x1
    plt.close(fig)
    mc = Design("out_of_trim", {}, {}, {"weight_error_lb": Distribution("uniform", -2000, 2000)}, 7, 1)
    rows = [{"status": "ok", "overshoot_ft": 1.0 + 0.1 * i} for i in range(7)]
    fig = sweep_figure(rows, mc, ["overshoot_ft"])
    ax = fig.axes[0]
    assert ax.get_xlabel() == "overshoot_ft (ft)" and "runs" in ax.get_ylabel()
    ticks = [t for t in ax.get_yticks() if ax.get_ylim()[0] <= t <= ax.get_ylim()[1]]
    assert ticks and all(float(t).is_integer() for t in ticks)
    plt.close(fig)


def test_sheet_legends_take_a_corner_the_lines_leave_free(depth_change_9kn, tmp_path):
    """The depth of a dive starts at the top left and settles along the bottom (depth
    grows downwards): its legend goes upper right or lower left, never on the line."""
    from master.outputs.plots import CORNERS, legend_corner
    from master.studies.report.bands import spec_guides
    res = depth_change_9kn
    _, fig = _overview(res, tmp_path / "sheet.png", guides=spec_guides(res))
    depth = fig.axes[0]
    codes = {"upper right": 1, "upper left": 2, "lower left": 3, "lower right": 4}
    assert depth.get_legend()._loc in (codes["upper right"], codes["lower left"])
    ps = with_guides(panels(res), spec_guides(res))
    for ax, panel in zip(fig.axes, ps):
        if ax.get_legend() is not None:
            assert ax.get_legend()._loc == codes[legend_corner(ax, res, panel)]
    assert len(CORNERS) == 4
