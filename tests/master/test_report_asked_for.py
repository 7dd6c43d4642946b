"""The report shows what it was asked for and says why a cell agrees: Tables 06-10
only with the ``roots`` group, a misprint's deviation from its corrected value, a
percentage kept on its line in ``report.html``; the overview sheets have no empty
panel, list no band that is off scale and put no legend on a line or a note."""
from __future__ import annotations

import numpy as np
import pytest

from master import load_scenario, run
from master.cli import main
from master.outputs.plots import _overview
from master.studies.report import markdown as md
from master.studies.report.bands import spec_guides
from master.studies.report.checks import compare_roots
from master.studies.report.html import markdown_to_html
from master.studies.report.suite import GROUPS


def _report_text(groups):
    return md.build_report([], {}, step_s=None, quick=False, wall_s=0.0, workers=1, groups=groups)


def test_tables_06_10_and_their_count_only_with_the_roots_group():
    text, doc = _report_text(["table11"])
    assert "Table 06" not in text and doc["tables_06_10"] == [] and doc["verdict"]["roots"] == (0, 0)
    text, doc = _report_text(["roots"])
    assert "### Table 06: characteristic roots" in text and len(doc["tables_06_10"]) == 195
    assert "We reproduce 195 of 195 printed values" in text
    assert GROUPS[0] == "roots"          # the default, every group, has them


def test_a_misprinted_cell_shows_its_deviation_from_the_corrected_value():
    text = "\n".join(md._roots_section(compare_roots()))
    row = next(line for line in text.split("### Table 09")[1].splitlines() if line.startswith("| 1 |"))
    # printed -0.007732 (a sign misprint), ours +0.007727: +199.9 % from the printed value
    assert "+199.9 %" not in row and "(-0.1 % from the corrected 0.007732)" in row
    row = next(line for line in text.split("### Table 10")[1].splitlines() if line.startswith("| 15 |"))
    assert "+896.5 %" not in row and "from the corrected 0.001728" in row      # printed 1.734e-4


def test_html_keeps_a_percentage_on_the_line_of_its_number():
    page = markdown_to_html("| run | dev. |\n|---|---|\n| 1 | -0.4 % |\n", ".")
    assert "<td>-0.4&nbsp;%</td>" in page


def test_report_help_names_report_html(capsys):
    assert main(["report", "--help"]) == 0
    out = " ".join(capsys.readouterr().out.split())
    assert "report.html" in out and "roots" in out


@pytest.fixture(scope="module")
def table11_run2(built_fmus):
    """Table 11 run 2 unlimited: the bow plane's -108 deg spike at the order, off scale."""
    return run(load_scenario("linear_depth_change_thesis", ["compensator.K1=1.5", "compensator.K2=15",
                                                            "stop_time_s=120"]), step_s=0.05)


def _inside(box, points, margin_px=2.0):
    return ((points[:, 0] > box.x0 + margin_px) & (points[:, 0] < box.x1 - margin_px)
            & (points[:, 1] > box.y0 + margin_px) & (points[:, 1] < box.y1 - margin_px))


def _assert_legends_cover_no_line_nor_note(fig):
    renderer = fig.canvas.get_renderer()
    for ax in fig.axes:
        legend = ax.get_legend()
        if legend is None:
            continue
        box = legend.get_window_extent(renderer)
        for line in ax.lines:
            xy = line.get_transform().transform(np.column_stack([line.get_xdata(), line.get_ydata()]))
            frame = ax.get_window_extent(renderer)
            xy = xy[_inside(frame, xy, 0.0)]
            assert not _inside(box, xy).any(), (ax.get_ylabel(), line.get_label())
        for text in ax.texts:
            assert not box.overlaps(text.get_window_extent(renderer)), (ax.get_ylabel(), text.get_text())


def test_sheet_of_three_panels_has_no_empty_panel_nor_off_scale_band_in_its_legend(table11_run2, tmp_path):
    _, fig = _overview(table11_run2, tmp_path / "sheet.png", guides=spec_guides(table11_run2))
    assert len(fig.axes) == 3 and all(ax.get_visible() for ax in fig.axes)
    depth, pitch, planes = fig.axes
    assert planes.get_position().width > depth.get_position().width + pitch.get_position().width
    assert [t.get_text() for t in planes.texts] == ["FAIRWATER (BOW) PEAK -108 DEG AT 0.2 S (OFF SCALE)"]
    labels = [t.get_text() for t in planes.get_legend().get_texts()]
    assert labels == ["FAIRWATER (BOW)", "STERN"]       # the schedule, +-29.6 deg, is off the +-8 deg scale
    _assert_legends_cover_no_line_nor_note(fig)


def test_sheet_legends_of_oscillating_runs_cover_no_line(built_fmus, tmp_path):
    """Open loop, bow planes 35 deg sin(0.1 t): every corner of the pitch and z-dot
    panels holds some of the lines, so the legend gets room above them."""
    res = run(load_scenario("forced_planes", ["plane=bow", "amplitude_deg=35", "speed_kn=15",
                                              "stop_time_s=200"]), step_s=0.05)
    _, fig = _overview(res, tmp_path / "sheet.png")
    _assert_legends_cover_no_line_nor_note(fig)
