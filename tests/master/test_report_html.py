"""Issue 13 item 8: ``report.html`` beside ``report.md`` (self-contained, figures
embedded), the verdict first, numbers at the printed precision (no float noise)."""
from __future__ import annotations

import base64
import json
import re

from master.studies.report import markdown as md
from master.studies.report.html import markdown_to_html
from master.studies.report.suite import RunSpec
from tests.helpers import assert_png

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def test_numbers_are_rounded_to_the_printed_precision_and_noise_is_zero():
    assert md._fixed(7.105e-15, 1) == "0" and md._fixed(-6.466e-13, 1) == "0"
    assert md._fixed(-0.04, 1) == "0" and md._fixed(105.14, 1) == "105.1" and md._fixed(None, 1) == "-"
    assert md._fmt(7.105e-14) == "0" and md._fmt(-4.1843e-05, 4) == "-4.184e-05" and md._fmt(123.456) == "123"
    assert md._pct(1e-16) == "0 %" and md._pct(0.0523) == "+5.2 %"
    # our metrics: depths 0.1 ft, overshoot 0.01 ft, pitch 0.01 deg, angles 0.1 deg, times 0.1 s
    assert md._metric("max_depth_deviation_ft", 100.04) == "100.0"
    assert md._metric("overshoot_ft", 5.2949) == "5.29"
    assert md._metric("max_bow_plane_deg", 34.4049) == "34.4"
    assert md._metric("depth_reached_s", 105.06) == "105.1"
    assert md._metric("final_yaw_deg", 3.1e-13) == "0"
    assert md._metric("max_pitch_difference_deg", 0.008437) == "0.0084"


def test_specification_table_shows_a_margin_of_float_noise_as_zero():
    spec = RunSpec("table13_7kn_limited", "table13", "linear_depth_change", (), "7 kn", 7, True)
    check = {"time": {"required_s": 240.0, "value_s": 112.5, "pass": True},
             "overshoot": {"required_ft": 5.0, "value_ft": 5.2941, "pass": False},
             "pitch": {"required_deg": 2.0, "value_deg": 1.3812, "pass": True},
             "planes": {"largest_excess_deg": -7.105e-15, "pass": True, "limit_at_command_speed_deg": 34.4},
             "mechanical": {"peak_deg": 34.40001, "pass": True}, "pass": False}
    text = "\n".join(md._spec_section([spec], {spec.key: {}}, {spec.key: check}))
    row = next(line for line in text.splitlines() if line.startswith("| table13"))
    assert row == "| table13 | 7 kn | limited | 112.5 pass | 5.29 **FAIL** | 1.38 pass | 0 pass | 34.4 ok | **FAIL** |"
    assert not re.search(r"\de-\d", text)


def test_html_of_the_markdown_subset_embeds_figures(tmp_path):
    (tmp_path / "figures").mkdir()
    png = PNG_SIGNATURE + b"0" * 64
    (tmp_path / "figures" / "a.png").write_bytes(png)
    text = ("# Title\n\n## Verdict\n\n- **We reproduce 3 of 4** printed values\n\n## Tables\n\n"
            "| run | x < 1 |\n|---|---|\n| a | 0.5 pass |\n| b | 2 **FAIL** |\n\n\\* a note with `code`\n\n"
            "## Figures\n\n- [a](figures/a.png): group, label\n- [missing](figures/b.png): not there\n")
    page = markdown_to_html(text, tmp_path)
    assert page.startswith("<!DOCTYPE html>") and "<style>" in page
    assert '<a href="#verdict">Verdict</a>' in page
    assert "<strong>We reproduce 3 of 4</strong> printed values" in page
    assert "<th>x &lt; 1</th>" in page and '<td class="fail">2 <strong>FAIL</strong></td>' in page
    assert "* a note with <code>code</code>" in page
    src = re.findall(r'src="data:image/png;base64,([^"]+)"', page)
    assert [base64.b64decode(s) for s in src] == [png]       # the one figure present, embedded
    assert '<a href="figures/b.png">missing</a>' in page     # a missing one stays a link


def test_report_writes_html_with_verdict_first_and_every_figure_embedded(report_quick_table11):
    proc, out = report_quick_table11     # report --quick --only table11 (tests/master/conftest.py)
    assert proc.returncode == 0, proc.stderr
    assert "report.html" in proc.stdout
    text = (out / "report.md").read_text()
    doc = json.loads((out / "report.json").read_text())
    headings = [line for line in text.splitlines() if line.startswith("## ")]
    assert headings[0] == "## Verdict" and headings[-1] == "## Where the time goes"
    v = doc["verdict"]
    assert v["runs"] == [sum(1 for r in doc["tables_11_13"] if r["pass"]), len(doc["tables_11_13"])]
    assert v["runs"][1] == 30                       # six runs of Table 11, five columns each
    assert v["roots"][1] == len(doc["tables_06_10"]) == 0     # --only table11: Tables 06-10 not asked for
    passed = sum(1 for r in doc["runs"].values() if r["design_specifications"]["pass"])
    assert v["specifications"] == [passed, 12]
    verdict = text.split("## Verdict")[1].split("\n## ")[0]
    assert f"We reproduce {v['printed'][0]} of {v['printed'][1]} printed values" in verdict
    assert f"{passed} of 12 closed-loop runs meet the design specifications" in verdict
    assert not re.search(r"\de-1\d", text)          # no float noise like 7.105e-14
    page = (out / "report.html").read_text()
    assert "<h2 id=\"verdict\">Verdict</h2>" in page and page.index("Verdict</h2>") < page.index("Table 11")
    embedded = re.findall(r'src="data:image/png;base64,([^"]+)"', page)
    figures = sorted(p.name for p in (out / "figures").iterdir())
    assert len(embedded) == len(figures) == 12
    for f in figures:   # a sheet of three panels (depth, pitch, planes): two rows of 2.9 in, the title 0.6 in
        assert_png(out / "figures" / f, (10.0, 2 * 2.9 + 0.6), 90)
    assert sorted(base64.b64decode(s) for s in embedded) == sorted((out / "figures" / f).read_bytes()
                                                                    for f in figures)
    assert not re.search(r'(src|href)="(?!data:|#)[^"]*\.(png|css|js)"', page)   # self-contained
