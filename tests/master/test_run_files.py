"""Every file ``python -m master run`` promises is written and readable: results.csv,
metrics.json, reference.csv with ``--reference``, and each plot of the run, a PNG of
the size its figure and 150 dpi give (issue: the manoeuvre figures were silently lost
to a NameError).  One short run per kind of plot, shared by the tests."""
from __future__ import annotations

import json

import pytest

from master.cli import STRICT_PLOTS_ENV, main
from master.outputs.files import read_csv
from tests.helpers import assert_png

#: the plots of a run (plot_results: 8.4 x 4.2 in, the track 7.4 x 6.0 in; the
#: manoeuvres' figure 11 x 5 in), all at 150 dpi
DPI = 150
SIZE_IN = {"depth": (8.4, 4.2), "pitch": (8.4, 4.2), "planes": (8.4, 4.2), "speed": (8.4, 4.2),
           "track": (7.4, 6.0), "manoeuvre": (11.0, 5.0)}

#: scenario -> (its options, the plots it promises): a closed-loop run with the
#: reference, and each of the three drawings of manoeuvre.png
RUNS = {
    "depth_change": (["--set", "stop_time_s=30", "--reference"], {"depth", "pitch", "planes", "speed"}),
    "turning_circle": (["--set", "stop_time_s=60"], {"depth", "pitch", "planes", "speed", "track", "manoeuvre"}),
    "vertical_zigzag": (["--set", "stop_time_s=60"], {"depth", "pitch", "planes", "speed", "manoeuvre"}),
    "jammed_stern_plane": (["--set", "stop_time_s=60"], {"depth", "pitch", "planes", "speed", "manoeuvre"}),
}


@pytest.fixture(scope="module")
def run_dirs(built_fmus, tmp_path_factory):
    """Each scenario of :data:`RUNS`, run by the command line: name -> run folder."""
    root = tmp_path_factory.mktemp("runs")
    for name, (options, _) in RUNS.items():
        assert main(["run", name, *options, "--out", str(root / name), "--quiet"]) == 0, name
    return {name: root / name for name in RUNS}


@pytest.mark.parametrize("name", RUNS)
def test_results_csv_holds_time_and_the_signals_to_the_stop_time(run_dirs, name):
    header, data = read_csv(run_dirs[name] / "results.csv")
    assert header[0] == "time [s]" and "plant.depth_ft [ft]" in header
    assert data.shape == (data.shape[0], len(header)) and data.shape[0] > 100
    assert data[0, 0] == 0.0 and data[-1, 0] == pytest.approx(60.0 if name != "depth_change" else 30.0)


@pytest.mark.parametrize("name", RUNS)
def test_metrics_json_says_ok_with_the_scenario(run_dirs, name):
    doc = json.loads((run_dirs[name] / "metrics.json").read_text(encoding="utf-8"))
    assert doc["status"] == "ok" and doc["provenance"]["scenario"]["name"] == name


def test_reference_csv_has_the_columns_of_the_run(run_dirs):
    header, data = read_csv(run_dirs["depth_change"] / "reference.csv")
    assert header[0] == "time [s]" and "plant.depth_ft [ft]" in header and data.shape[0] > 100


@pytest.mark.parametrize("name", RUNS)
def test_each_promised_plot_is_a_png_of_its_size(run_dirs, name):
    pngs = {p.stem for p in run_dirs[name].glob("*.png")}
    assert pngs == RUNS[name][1]
    for stem in sorted(pngs):
        assert_png(run_dirs[name] / f"{stem}.png", SIZE_IN[stem], DPI)


def _broken_plot(*args, **kwargs):
    raise NameError("name 'Path' is not defined")


def test_a_plot_that_fails_fails_the_run_under_the_tests_flag(built_fmus, tmp_path, monkeypatch, capsys):
    """Under STRICT_PLOTS_ENV (which tests/conftest.py sets) a broken plot is exit 3
    with its error and no run folder; a user (the flag unset) keeps the results, and
    the plots are skipped with a warning."""
    import master.cli
    monkeypatch.setattr(master.cli, "plot_results", _broken_plot)
    monkeypatch.setenv(STRICT_PLOTS_ENV, "1")
    argv = ["run", "linear_depth_change", "--set", "stop_time_s=5", "--quiet"]
    assert main(argv + ["--out", str(tmp_path / "strict")]) == 3
    assert "NameError: name 'Path' is not defined" in capsys.readouterr().err
    assert not (tmp_path / "strict").exists()
    monkeypatch.delenv(STRICT_PLOTS_ENV)
    assert main(argv + ["--out", str(tmp_path / "user")]) == 0
    assert "warning: plots skipped: NameError: name 'Path' is not defined" in capsys.readouterr().err
    assert (tmp_path / "user" / "results.csv").is_file() and not list((tmp_path / "user").glob("*.png"))
