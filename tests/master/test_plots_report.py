"""The thesis-style plots (:mod:`master.plots`) and ``python -m master report``."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path


import numpy as np

from master import load_scenario, run
from master.outputs.plots import LEGEND_HEADROOM_MAX, _overview, panels, plot_overview, plot_results, title_of

ROOT = Path(__file__).resolve().parents[2]
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _assert_pngs(paths, names):
    assert sorted(p.name for p in paths) == sorted(f"{n}.png" for n in names)
    for p in paths:
        data = p.read_bytes()
        assert len(data) > 1000 and data.startswith(PNG_SIGNATURE), p


def test_plot_results_writes_depth_pitch_planes_of_a_closed_loop_run(built_fmus, tmp_path):
    sc = load_scenario("linear_depth_change", ["stop_time_s=60"])
    res = run(sc, step_s=0.05)
    assert title_of(res) == "10 FT DEPTH CHANGE, 9 KN"
    # the linear plant's speed is constant: no speed plot, no track
    _assert_pngs(plot_results(res, tmp_path), ["depth", "pitch", "planes"])


def test_plot_results_of_a_turn_adds_speed_and_plan_view(built_fmus, tmp_path):
    sc = load_scenario("turn", ["stop_time_s=60"])
    res = run(sc, step_s=0.05)
    assert title_of(res) == "TURN, RUDDER 20 DEG, 11 KN"
    _assert_pngs(plot_results(res, tmp_path), ["depth", "pitch", "planes", "speed", "track"])
    _assert_pngs([plot_overview(res, tmp_path / "sheet" / "turn.png")], ["turn"])


def test_plot_results_of_an_open_loop_run_compares_the_two_plants(built_fmus, tmp_path):
    sc = load_scenario("forced_planes", ["stop_time_s=30"])
    res = run(sc, step_s=0.05)
    assert title_of(res).startswith("OPEN LOOP, STERN PLANES 15 DEG SIN(0.1 T), 9 KN")
    _assert_pngs(plot_results(res, tmp_path), ["depth", "pitch", "z_dot", "speed", "planes"])


def _assert_sheet_shows_exactly(fig, res):
    """The overview's visible axes hold the run's panels and series, nothing left over."""
    expected = panels(res)
    shown = [ax for ax in fig.axes if ax.get_visible()]
    assert len(fig.axes) == len(shown) == len(expected)     # no empty panel: an odd last one spans its row
    assert fig.get_suptitle() == title_of(res)
    assert [(ax.get_ylabel(), ax.get_xlabel()) for ax in shown] == [(p.ylabel, p.xlabel) for p in expected]
    for ax, panel in zip(shown, expected):
        assert [line.get_label() for line in ax.lines] == [s.label for s in panel.series], panel.key
        x = res.time if panel.x is None else res[panel.x]
        for line, s in zip(ax.lines, panel.series):
            np.testing.assert_array_equal(line.get_xdata(), x)
            np.testing.assert_array_equal(line.get_ydata(), res[s.name])
            assert (line.get_linestyle(), line.get_color()) == ({"-": "-", "--": "--", ":": ":", "-.": "-."}[s.style],
                                                                s.color)
        legend = ax.get_legend()
        if len(panel.series) > 1:
            assert [t.get_text() for t in legend.get_texts()] == [s.label for s in panel.series]
        else:
            assert legend is None
        assert [t.get_text() for t in ax.texts] == panel.notes
        assert ax.yaxis_inverted() == panel.invert_y and not ax.xaxis_inverted()
        assert ax.get_aspect() == (1.0 if panel.equal else "auto")
        if panel.x is None:
            assert ax.get_xlim() == (res.time[0], res.time[-1])
        room = 1.0 / (1.0 - LEGEND_HEADROOM_MAX) if ax.get_legend() is not None else 1.0  # above the lines
        ylo, yhi = sorted(ax.get_ylim())
        if panel.ylim is not None:    # its own limits, the top raised for the legend at most
            plo, phi = sorted(panel.ylim)
            assert ylo == plo and phi <= yhi <= plo + room * (phi - plo) + 1e-9, panel.key
        else:  # autoscaled to this run's series
            lo = min(float(np.min(res[s.name])) for s in panel.series)
            hi = max(float(np.max(res[s.name])) for s in panel.series)
            assert ylo <= lo and yhi >= hi and (yhi - ylo) < 1.5 * room * (hi - lo) + 1e-9, panel.key


def test_overview_sheets_reused_across_runs_show_only_their_own_run(built_fmus, tmp_path):
    """The overview reuses one figure per grid shape: a turn (3 x 2, rudder, track),
    a closed-loop depth change (2 x 2, no rudder), an open-loop run with two plants
    (3 x 2, planes where the turn had its track) and the turn again."""
    turn = run(load_scenario("turn", ["stop_time_s=60"]), step_s=0.05)
    linear = run(load_scenario("linear_depth_change", ["stop_time_s=60"]), step_s=0.05)
    forced = run(load_scenario("forced_planes", ["stop_time_s=30"]), step_s=0.05)
    assert [p.key for p in panels(turn)] == ["depth", "pitch", "planes", "speed", "track"]
    assert [p.key for p in panels(forced)] == ["depth", "pitch", "z_dot", "speed", "planes"]
    assert "RUDDER" in [s.label for s in panels(turn)[2].series]
    for k, res in enumerate([turn, linear, forced, turn, linear]):
        path, fig = _overview(res, tmp_path / f"sheet{k}.png")
        _assert_sheet_shows_exactly(fig, res)
        _assert_pngs([path], [f"sheet{k}"])


def _report(*args, cwd=ROOT):
    return subprocess.run([sys.executable, "-m", "master", "report", *args], cwd=cwd, capture_output=True,
                          text=True, timeout=600)


def test_report_quick_table11_writes_table_with_verdicts(report_quick_table11):
    proc, out = report_quick_table11     # tests/master/conftest.py: also read by test_report_html
    assert proc.returncode == 0, proc.stderr
    md = (out / "report.md").read_text()
    assert "QUICK RUN: communication step 0.05 s" in md
    assert "### Table 11: gains, 10 ft at 9 kn" in md
    assert "| agrees | spec (III) |" in md
    table11 = md.split("### Table 11")[1].split("\n\n")[1]
    rows = [line for line in table11.splitlines() if line.startswith("| ") and line[2].isdigit()]
    assert len(rows) == 6 and all(r.rstrip(" |").endswith(("pass", "**FAIL**")) for r in rows)
    assert "known misprint" in md                  # run 4 stern plane, run 6 pitch
    assert "## Design specifications of section III" in md
    assert "## What the physical clamp changes" in md
    doc = json.loads((out / "report.json").read_text())
    assert doc["quick"] is True and doc["step_s"] == 0.05
    assert len(doc["runs"]) == 12                  # six gain pairs, each also _limited
    run6 = doc["runs"]["table11_run6"]["design_specifications"]    # the thesis's chosen gains
    assert run6["pass"] is False and run6["failed"] == ["plane_limit"]    # its bow command: 859 deg at the order
    assert run6["mechanical"]["peak_deg"] > 800.0 and run6["planes"]["pass"] is True
    for key, r in doc["runs"].items():
        assert r["status"] == "ok", (key, r["message"])
        assert (out / "figures" / r["figure"]).read_bytes().startswith(PNG_SIGNATURE)


def test_report_rejects_an_unknown_group(tmp_path):
    proc = _report("--only", "table99", "--out", str(tmp_path / "r"))
    assert proc.returncode == 2
    assert "table99" in proc.stderr and "Traceback" not in proc.stderr


def test_no_function_of_studies_outputs_or_cli_is_longer_than_the_limit():
    """master.studies, master.outputs and master.cli: every function under the
    layers test's limit (the rest of master is held by test_layers' xfail)."""
    from tests.master.test_layers import MAX_FUNCTION_LINES, function_lengths
    mine = ("master.studies.", "master.outputs.", "master.cli.")
    too_long = {f: n for f, n in function_lengths().items() if f.startswith(mine) and n > MAX_FUNCTION_LINES}
    assert too_long == {}
