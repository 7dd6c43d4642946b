"""Small things users expect of the command line: --version, list, the speed
envelope of linearize and roots, critical-speed, messages that name what the user
gave, and every problem found before a run said at once."""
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
    below, above = (b["depth_rate_fps"] for b in stern["simulated_bracket"])
    assert below < 0.0 < above
    assert found["bow"]["speed_kn"] > 10.0 and found["bow"]["simulated_speed_kn"] > 10.0


def test_critical_speed_prints_the_bracket_its_non_linear_answer_rests_on(capsys):
    """Each plane's non-linear critical speed is printed with the two speeds either
    side of it and their final depth rates, of opposite signs (they were the rates
    1 kn either side of the linear model's speed: -0.137 and -0.056 ft/s for the bow
    plane, which bracket nothing)."""
    import re
    assert main(["critical-speed"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [ln.split()[0] for ln in lines] == ["stern", "bow"]
    number = r"([-+]?\d+\.?\d*(?:e[-+]?\d+)?)"
    for line in lines:
        m = re.search(rf"; {number} kn in the non-linear plant \(.*final depth rate {number} ft/s at {number} kn, "
                      rf"{number} ft/s at {number} kn\)$", line)
        assert m, line
        answer, rate_lo, lo, rate_hi, hi = map(float, m.groups())
        assert lo < answer < hi and hi - lo <= 0.06, line
        assert rate_lo * rate_hi < 0.0, line


def test_a_failed_run_says_so_once_with_unit_variable_value_and_time(tmp_path, built_fmus):
    """Issue 13 item 5: one clear message, the variable's value in its own unit, no
    plotting warning, and a summary that says the run failed (no metrics of the
    partial results)."""
    import subprocess
    import sys
    proc = subprocess.run([sys.executable, "-W", "error::UserWarning", "-m", "master", "run", "depth_change_thesis",
                           "--set", "compensator.K1=1e6", "--out", str(tmp_path / "k1")],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 3
    assert "Warning" not in proc.stderr, proc.stderr
    assert proc.stderr.count("Euler-angle singularity") == 1, proc.stderr
    assert "unit 'plant'" in proc.stderr and "pitch_rad is" in proc.stderr and " rad (" in proc.stderr
    assert "t = 0.01 s" in proc.stderr
    assert "failed" in proc.stdout and "max_pitch_deg" not in proc.stdout, proc.stdout


def test_the_summary_shows_what_matters_for_the_kind(tmp_path, capsys, built_fmus):
    assert main(["run", "turn", "--set", "stop_time_s=30", "--out", str(tmp_path / "t"), "--no-plots", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "max_depth_deviation_ft" in out and "final_yaw_deg" in out and "depth_reached_s" not in out


def test_an_unknown_scenario_kind_is_named(tmp_path, capsys):
    text = (ROOT / "scenarios" / "turn.toml").read_text().replace('kind = "turn"', 'kind = "trun"')
    (tmp_path / "s.toml").write_text(text)
    assert main(["run", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "kind = 'trun'" in err and "did you mean 'turn'" in err


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="needs /proc (Linux), a folder nothing can be made in")
def test_an_out_that_cannot_be_created_is_named_as_the_user_gave_it(built_fmus, capsys):
    """The run is staged in .<name>.partial-XXXX beside --out: the error named that
    (/proc/.x.partial-yikfdvu6), not the user's --out /proc/x."""
    assert main(["run", "linear_depth_change", "--set", "stop_time_s=1", "--out", "/proc/x", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: --out /proc/x: cannot create: ") and err.count("\n") == 1, err
    assert ".partial" not in err and "/proc/." not in err, err


def test_compare_of_a_folder_that_does_not_exist_says_so(tmp_path, capsys):
    """It said 'no results.csv' of a folder that is not there."""
    missing, file = tmp_path / "nonexistent", tmp_path / "a.txt"
    file.write_text("not a run\n")
    assert main(["compare", str(missing)]) == 2
    assert capsys.readouterr().err == (f"error: compare: {missing}: folder does not exist "
                                       "(give folders written by python -m master run)\n")
    assert main(["compare", str(file)]) == 2
    assert f"error: compare: {file}: is not a folder" in capsys.readouterr().err


def test_a_bad_value_and_a_taken_out_are_both_reported_the_value_first(built_fmus, tmp_path, capsys):
    """Everything that needs no run is checked before anything is said: the --out that
    is taken was reported alone, and the user who fixed it met the bad --set on the
    second try."""
    taken = tmp_path / "taken"
    taken.mkdir()
    (taken / "thesis.tex").write_text("keep me\n")
    assert main(["run", "depth_change", "--out", str(taken), "--set", "compensator.K2=-60"]) == 2
    err = capsys.readouterr().err
    errors = [line for line in err.splitlines() if line.startswith("error: ")]
    assert len(errors) == 2, err
    assert "system check failed" in errors[0] and err.index("--set compensator.K2=-60: ") < err.index(errors[1])
    assert errors[1] == f"error: --out {taken}: folder exists and is not empty (use --force to overwrite)"
    assert sorted(p.name for p in taken.iterdir()) == ["thesis.tex"]
    # either alone is still its own one error
    assert main(["run", "depth_change", "--out", str(taken)]) == 2
    assert capsys.readouterr().err == errors[1] + "\n"
