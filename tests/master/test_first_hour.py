"""The first hour of a new user (issue 13): exact times in results.csv, progress on a
terminal, plain help text, typo hints that point to the valid name, sweep values
checked before anything runs, and the README's sweep example as a script."""
from __future__ import annotations

import decimal

import pytest

from master.cli import main as cli_main
from master.outputs.files import time_texts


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
