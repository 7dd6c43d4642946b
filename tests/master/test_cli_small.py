"""Small things users expect of the command line: --version, list, the speed
envelope of linearize and roots, critical-speed."""
from __future__ import annotations

from pathlib import Path

import pytest

from master.cli import main

ROOT = Path(__file__).resolve().parents[2]


def test_version(capsys):
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.startswith("subpilot ")


def test_list_names_every_shipped_scenario_one_line_each(capsys):
    assert main(["list"]) == 0
    lines = capsys.readouterr().out.splitlines()
    names = sorted(p.stem for p in (ROOT / "scenarios").glob("*.toml"))
    assert [ln.split()[0] for ln in lines] == names
    assert all(len(ln.split()) > 1 for ln in lines)        # each with its description


@pytest.mark.parametrize("argv", [["linearize", "--speed-kn", "0"], ["linearize", "--speed-kn", "-5"],
                                  ["linearize", "--speed-kn", "30"], ["roots", "--speed-kn", "0"],
                                  ["roots", "--speed-kn", "9", "--speed-kn", "25"]])
def test_speeds_outside_the_envelope_are_a_usage_error(argv, capsys):
    assert main(argv) == 2
    out = capsys.readouterr()
    assert out.out == ""                                      # nothing computed, no NaN JSON
    lines = out.err.strip().splitlines()
    assert len(lines) == 1 and "--speed-kn" in lines[0] and "at most 20 kn" in lines[0], lines


def test_critical_speed_prints_both_planes_and_both_figures(capsys):
    """The linear model's critical speed and the non-linear plant's (a plane held at
    5 deg for 300 s, the sign of the final depth rate); the stern planes' agree
    within 0.5 kn, the depth rate changes sign across it."""
    import json
    assert main(["critical-speed", "--json"]) == 0
    found = {f["plane"]: f for f in json.loads(capsys.readouterr().out)}
    stern = found["stern"]
    assert abs(stern["simulated_speed_kn"] - stern["speed_kn"]) < 0.5
    below, above = stern["depth_rate_fps_at"].values()
    assert below < 0.0 < above
    assert found["bow"]["speed_kn"] > 10.0 and found["bow"]["simulated_speed_kn"] > 10.0
