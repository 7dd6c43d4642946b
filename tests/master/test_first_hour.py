"""The first hour of a new user (issue 13): exact times in results.csv, progress on a
terminal, plain help text, typo hints that point to the valid name, sweep values
checked before anything runs, and the user guide's sweep example as a script."""
from __future__ import annotations

import decimal
from functools import partial

import pytest

from master.cli import main as cli_main
from master.outputs.files import time_texts
from tests.helpers import side_by_side


def _exact(k: int, interval: str) -> str:
    """The record grid point k * interval as a decimal, at least one decimal place."""
    d = decimal.Decimal(k) * decimal.Decimal(interval)
    text = format(d.normalize(), "f")
    return text if "." in text else text + ".0"


@pytest.mark.parametrize("interval,decimals", [("0.1", 1), ("0.01", 2), ("0.25", 2)])
def test_time_texts_are_the_exact_grid_points(interval, decimals):
    times = [k * float(interval) for k in range(0, 4001)]
    assert 0.7000000000000001 in [k * 0.1 for k in range(8)]  # what the binary times are
    assert time_texts(times, decimals) == [_exact(k, interval) for k in range(0, 4001)]


def test_time_texts_examples():
    assert time_texts([7 * 0.1, 123 * 0.1, 70 * 0.01, 7 * 0.01], 1)[:2] == ["0.7", "12.3"]
    assert time_texts([7 * 0.01, 70 * 0.01], 2) == ["0.07", "0.7"]


def test_results_and_reference_csv_write_exact_times(tmp_path, built_fmus):
    """results.csv (record interval 0.1 s, step 0.01 s: 0.7 is 70 * 0.01 =
    0.7000000000000001 s for the FMUs) and reference.csv (0.1 * 7) write 0.7; the
    Results' times, what the FMUs were given, are unchanged."""
    from master import load_scenario, run
    out = tmp_path / "r"
    assert cli_main(["run", "linear_depth_change", "--set", "stop_time_s=20", "--out", str(out), "--no-plots",
                     "--quiet", "--reference"]) == 0
    for name in ("results.csv", "reference.csv"):
        times = [line.split(",", 1)[0] for line in (out / name).read_text().splitlines()[1:]]
        assert times == [_exact(k, "0.1") for k in range(201)], name
    res = run(load_scenario("linear_depth_change", ["stop_time_s=20"]))
    assert res.time[7] == 70 * 0.01 == 0.7000000000000001


# -- c. help text without RST markup ---------------------------------------------------------
def _sub_commands() -> list[str]:
    import argparse
    from master.cli import build_parser
    action = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    return sorted(action.choices)


def test_help_of_every_command_is_plain_text(capsys):
    """``python -m master --help`` and ``python -m master <cmd> --help`` of every
    sub-command: no RST double backticks."""
    import subprocess
    import sys
    top = subprocess.run([sys.executable, "-m", "master", "--help"], capture_output=True, text=True, timeout=60)
    assert top.returncode == 0 and "usage:" in top.stdout
    assert "``" not in top.stdout, top.stdout
    commands = _sub_commands()
    assert {"run", "sweep", "report", "bench", "export-ssp"} <= set(commands)
    for cmd in commands:
        assert cli_main([cmd, "--help"]) == 0, cmd
        text = capsys.readouterr().out
        assert "usage:" in text and "``" not in text, f"{cmd} --help:\n{text}"


# -- e. sweep values checked before anything runs ---------------------------------------------
@pytest.mark.parametrize("vary,words", [
    ("speed_kn=7:11", ("speed_kn=7:11", "start:stop:step", "'7:11'")),
    ("speed_kn=7,30", ("speed_kn=30", "speed_kn = 30 is out of range", "above 0 and at most 20 kn")),
    ("speed_kn=0:20:5", ("speed_kn=0", "above 0 and at most 20 kn")),
    ("compensator.K2=15,-60", ("compensator.K2=-60", "outside the range its FMU declares", "[0, inf)")),
    ("plant.command_speed_kn=9,25", ("command_speed_kn=25", "at most 20 kn")),
    ("depth_change_ft=10,1500", ("depth_change_ft=1500", "within +-1000 ft")),
])
def test_sweep_rejects_bad_values_before_anything_runs(tmp_path, capsys, built_fmus, vary, words):
    out = tmp_path / "sweep"
    code = cli_main(["sweep", "linear_depth_change", "--vary", vary, "--out", str(out), "--workers", "1"])
    err = capsys.readouterr().err
    assert code == 2, err
    assert len(err.strip().splitlines()) == 1 and err.startswith("error: --vary "), err
    assert all(w in err for w in words), err
    assert not out.exists()  # nothing ran, nothing written


def test_sweep_rejects_a_monte_carlo_draw_outside_the_envelope(tmp_path, capsys, built_fmus):
    code = cli_main(["sweep", "out_of_trim", "--samples", "20", "--seed", "1", "--random",
                     "weight_error_lb=normal(0,30000)", "--out", str(tmp_path / "mc")])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert "--random sample" in err and "within +-20000 lb" in err, err
    assert not (tmp_path / "mc").exists()


def test_sweep_values_inside_the_envelope_pass_the_check(built_fmus):
    from master.scenario.loader import load_scenario
    from master.studies.sweep import Design, check_values
    design = Design("linear_depth_change", grid={"speed_kn": [3, 20], "compensator.K2": [0, 60]})
    check_values(load_scenario("linear_depth_change"), design)   # raises nothing


# -- d. typo hints point from the wrong name to the valid one ---------------------------------
def _scenario_copy(tmp_path, old: str, new: str, count: int = 1):
    from master.scenario.loader import SCENARIO_DIR
    text = (SCENARIO_DIR / "depth_change.toml").read_text(encoding="utf-8")
    assert old in text
    path = tmp_path / "depth_change.toml"
    path.write_text(text.replace(old, new, count), encoding="utf-8")
    return path


def _usage_error(capsys, *args) -> str:
    assert cli_main(["run", *args, "--no-plots", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    return err


def test_renamed_parameter_is_named_and_the_used_name_suggested(tmp_path, capsys):
    """speed_kn renamed sped_kn in [parameters]: the expressions still use speed_kn,
    so sped_kn is the wrong one and speed_kn the suggestion (it used to be the
    other way round: unknown name 'speed_kn' (did you mean 'sped_kn'?))."""
    path = _scenario_copy(tmp_path, "\nspeed_kn = 11.0", "\nsped_kn = 11.0")
    for extra in ([], ["--set", "speed_kn=9"]):
        err = _usage_error(capsys, str(path), "--out", str(tmp_path / "o"), *extra)
        assert "[parameters] 'sped_kn'" in err and "did you mean 'speed_kn'?" in err, err
        assert "did you mean 'sped_kn'" not in err and "command_speed_kn" in err, err


def test_misspelt_reference_and_set_get_the_defined_name(tmp_path, capsys):
    path = _scenario_copy(tmp_path, 'command_speed_kn = "= speed_kn"', 'command_speed_kn = "= sped_kn"')
    err = _usage_error(capsys, str(path), "--out", str(tmp_path / "o"))
    assert "unknown name 'sped_kn'" in err and "did you mean 'speed_kn'?" in err, err
    err = _usage_error(capsys, "depth_change", "--set", "sped_kn=9", "--out", str(tmp_path / "o"))
    assert "--set sped_kn: no such parameter" in err and "did you mean 'speed_kn'?" in err, err


def test_unused_parameter_is_a_warning_only(tmp_path):
    from master.scenario.loader import SCENARIO_DIR, load_scenario
    path = _scenario_copy(tmp_path, "\nspeed_kn = 11.0", "\nspeed_kn = 11.0\nextra_gain = 2.0")
    sc = load_scenario(str(path))
    assert sc.warnings == [f"{path}: [parameters] extra_gain is defined but no expression uses it "
                           "(a --set extra_gain changes nothing)"]
    assert all(not load_scenario(p.stem).warnings for p in SCENARIO_DIR.glob("*.toml"))


# -- b. progress with per cent and time left, on a terminal only ------------------------------
def _on_a_terminal(args: list[str], timeout: float = 120) -> tuple[int, str]:
    """Run ``python -m master ARGS`` with stderr on a pseudo-terminal; its stderr."""
    import os
    import pty
    import subprocess
    import sys
    from tests.helpers import read_terminal
    master_fd, slave_fd = pty.openpty()
    p = subprocess.Popen([sys.executable, "-m", "master", *args], stdout=subprocess.DEVNULL, stderr=slave_fd)
    os.close(slave_fd)
    try:
        seen, _ = read_terminal(p, master_fd, timeout)
    finally:
        os.close(master_fd)
    return p.wait(timeout=30), seen.decode(errors="replace")


def test_run_progress_shows_per_cent_and_time_left_on_a_terminal_only(tmp_path, built_fmus):
    import re
    import subprocess
    import sys
    args = ["run", "linear_depth_change", "--set", "stop_time_s=200", "--no-plots", "--force"]
    (code, err), plain = side_by_side(    # the same run on a terminal and into a pipe
        partial(_on_a_terminal, args + ["--out", str(tmp_path / "tty")]),
        partial(subprocess.run, [sys.executable, "-m", "master", *args, "--out", str(tmp_path / "pipe")],
                capture_output=True, text=True, timeout=120))
    assert code == 0, err
    lines = re.findall(r"t = +([\d.]+) / 200 s +(\d+) %  about (\d+):(\d\d):(\d\d) left", err)
    assert len(lines) >= 50, err
    t, pct = float(lines[-1][0]), int(lines[-1][1])
    assert t == pytest.approx(200.0, abs=2.1) and pct == pytest.approx(100 * t / 200, abs=1)
    assert int(lines[-1][2]) == 0 and int(lines[-1][3]) == 0   # a 200 s linear run takes seconds
    assert plain.returncode == 0 and plain.stderr == "", plain.stderr


#: the cheapest specs and report: one run (steady_state fails it: exit 1); 14 short
#: open-loop runs at the quick step, no figures
SPECS_ONE_RUN = ["specs", "--only", "depth_change_10ft_9kn", "--workers", "1"]
REPORT_QUICK = ["report", "--only", "initial_pitch", "--quick", "--no-figures", "--workers", "1", "--force"]


def test_specs_and_report_progress_on_a_terminal_only(tmp_path, built_fmus, capsys):
    """A line per finished run on stderr on a terminal, as run and sweep; nothing when
    stderr is not one (they printed it into a pipe or a log as well)."""
    (specs_code, specs_err), (report_code, report_err) = side_by_side(
        partial(_on_a_terminal, SPECS_ONE_RUN),
        partial(_on_a_terminal, REPORT_QUICK + ["--out", str(tmp_path / "tty")]))
    assert specs_code == 1 and "[  1/1 100 %, about 0:00:00 left] steady_state/depth_change_10ft_9kn" in specs_err, \
        specs_err
    assert report_code == 0 and "report: 14 runs on 1 worker processes (QUICK" in report_err \
        and "[ 14/14 100 %" in report_err, report_err
    assert cli_main(SPECS_ONE_RUN) == 1
    assert capsys.readouterr().err == ""
    assert cli_main(REPORT_QUICK + ["--out", str(tmp_path / "pipe")]) == 0
    assert capsys.readouterr().err == ""


class _Stream:
    def __init__(self, tty: bool):
        self.tty, self.text = tty, ""

    def isatty(self) -> bool:
        return self.tty

    def write(self, text: str) -> None:
        self.text += text

    def flush(self) -> None:
        pass


def test_sweep_progress_shows_per_cent_and_time_left_on_a_terminal_only():
    from master.studies.sweep import Progress
    for tty in (True, False):
        stream = _Stream(tty)
        bar = Progress(8, 2, 0, stream=stream)
        bar.t0 -= 4.0                   # 2 runs in 4 s: 0.5 runs/s, 4 to go: 8 s
        bar.update(failed=False)
        bar.update(failed=True)
        bar.show(final=True)
        if tty:
            last = stream.text.split("\r")[-1]
            assert last.startswith("sweep: 4/8 runs done (50 %), 1 failed, 0.50 runs/s, about 0:00:08 left"), last
        else:
            assert stream.text == ""


# -- f. the user guide's sweep example runs as a script, as written -------------------------------
def _readme_block(marker: str) -> str:
    from pathlib import Path
    text = (Path(__file__).resolve().parents[2] / "docs" / "guide" / "sweeps.md").read_text(encoding="utf-8")
    blocks = text.split("```python\n")[1:]
    found = [b.split("```", 1)[0] for b in blocks if b.startswith(marker)]
    assert len(found) == 1, f"docs/guide/sweeps.md: one ```python block starting with {marker!r}"
    return found[0]


def test_readme_sweep_example_runs_as_a_script(tmp_path, built_fmus):
    """The user guide's sweep_speeds.py (docs/guide/sweeps.md), written to a file and run as ``python
    sweep_speeds.py``: its top-level run_sweep (no ``if __name__ == "__main__":``)
    starts its worker processes without their importing the script again."""
    import re
    import subprocess
    import sys
    code = _readme_block("# sweep_speeds.py")
    assert "__main__" not in code
    (tmp_path / "sweep_speeds.py").write_text(code, encoding="utf-8")
    proc = subprocess.run([sys.executable, "sweep_speeds.py"], cwd=tmp_path, capture_output=True, text=True,
                          timeout=600)
    # (not asserted: no stderr; Dask's workers now and then log a heartbeat that found the scheduler
    # closed at the cluster's shutdown, before this change too)
    assert proc.returncode == 0, proc.stderr[-3000:]
    lines = proc.stdout.splitlines()
    assert lines[0] == "3 of 3 runs ok; table in runs/speeds/sweep.csv", proc.stdout
    rows = [re.fullmatch(r" *(\d+) kn: depth reached at +([\d.]+) s, overshoot ([\d.]+) ft", x) for x in lines[1:]]
    assert all(rows) and [int(r.group(1)) for r in rows] == [7, 9, 11], proc.stdout
    reached = [float(r.group(2)) for r in rows]
    assert reached[0] > reached[1] > reached[2] > 0   # faster boats reach the ordered depth sooner
    assert (tmp_path / "runs" / "speeds" / "sweep.csv").read_text().count("\n") == 4


def test_sweep_checks_its_set_values_against_the_fmus_before_anything_runs(tmp_path, capsys, built_fmus):
    out = tmp_path / "sweep"
    code = cli_main(["sweep", "linear_depth_change", "--set", "compensator.K2=-60", "--vary", "speed_kn=7,9",
                     "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("error: --set compensator.K2=-60: ") and "[0, inf)" in err, err
    assert not out.exists()


def test_the_report_progress_line_gives_the_per_cent_done_and_the_time_left(capsys):
    from master.studies.report.runs import _progress_line
    _progress_line(34, 136, "table12_7kn", {"status": "ok", "run_wall_s": 1.25}, elapsed_s=10.0)
    line = capsys.readouterr().err
    assert "[ 34/136  25 %, about 0:00:30 left]" in line  # 10 s for 34 runs: 30 s for the 102 left
    assert "table12_7kn" in line and "ok" in line and "1.2 s" in line
