"""Sweeps and Monte Carlo on Dask (master.sweep): the design, and whole sweeps
through ``python -m master sweep`` on local Dask workers with short runs.

The sweeps share one local cluster of two workers (``--scheduler``, the fixture
``dask_scheduler`` of ``tests/master/conftest.py``), except where the cluster a sweep
starts itself is the point: the interrupted sweeps (Ctrl-C and SIGKILL of its process
group) and one of the two Monte Carlo sweeps (the same rows from a sweep's own cluster
and from the shared one)."""
import csv
import json
import os
import signal
import subprocess
import sys
import time
from functools import partial
from pathlib import Path

import pytest

from master.studies.sweep import Design, Distribution, SweepError, parse_random, parse_range, parse_vary, scenario_digest
from tests.helpers import assert_png, side_by_side

ROOT = Path(__file__).resolve().parents[2]


def cli(*args, **kwargs):
    return subprocess.run([sys.executable, "-m", "master", *args], cwd=ROOT, capture_output=True, text=True,
                          **kwargs)


def read_rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def cell(text: str):
    return None if text == "" else float(text)


# -- the design ---------------------------------------------------------------------------
def test_range_includes_the_stop_when_it_falls_on_the_grid():
    assert parse_range("3:15:2") == [3, 5, 7, 9, 11, 13, 15]
    assert all(isinstance(v, int) for v in parse_range("3:15:2"))
    assert parse_range("0.1:0.5:0.1") == [0.1, 0.2, 0.3, 0.4, 0.5]  # decimal, not 0.30000000000000004
    assert parse_range("0:1:0.3") == [0.0, 0.3, 0.6, 0.9]           # 1 is not on the grid
    assert parse_range("15:3:-4") == [15, 11, 7, 3]
    assert parse_range("2.5:2.5:1") == [2.5]
    for bad in ("1:5:0", "5:1:1", "1:5", "a:5:1", "1:inf:1"):
        with pytest.raises(SweepError):
            parse_range(bad)


def test_vary_takes_lists_and_ranges():
    assert parse_vary("speed_kn=7,9,11") == ("speed_kn", [7, 9, 11])
    assert parse_vary("compensator.K1=1.0:2.0:0.5") == ("compensator.K1", [1.0, 1.5, 2.0])
    assert parse_vary("plane=stern,bow") == ("plane", ["stern", "bow"])
    for bad in ("speed_kn", "=1,2", "speed_kn=", "speed_kn=7,,9", "speed_kn=7,7.0"):
        with pytest.raises(SweepError):
            parse_vary(bad)


def test_random_takes_normal_and_uniform():
    assert parse_random("weight_error_lb=normal(0, 1000)") == ("weight_error_lb", Distribution("normal", 0.0, 1000.0))
    assert parse_random("forward_trim_lb=uniform(-800,800)") == ("forward_trim_lb",
                                                                 Distribution("uniform", -800.0, 800.0))
    for bad in ("x=normal(0,-1)", "x=uniform(1,1)", "x=gauss(0,1)", "x=normal(0)", "normal(0,1)"):
        with pytest.raises(SweepError):
            parse_random(bad)


def test_monte_carlo_is_reproducible_from_the_seed():
    random = {"weight_error_lb": Distribution("normal", 0.0, 1000.0),
              "forward_trim_lb": Distribution("uniform", -800.0, 800.0)}
    design = lambda samples, seed: Design("out_of_trim", {"speed_kn": 11}, {}, random, samples, seed)
    a, b = design(20, 7).points("doc"), design(20, 7).points("doc")
    assert [p.values for p in a] == [p.values for p in b] and [p.run_id for p in a] == [p.run_id for p in b]
    assert [p.values for p in design(20, 8).points("doc")] != [p.values for p in a]
    # sample-major draws: more samples with the same seed repeat the first ones
    assert [p.run_id for p in design(30, 7).points("doc")[:20]] == [p.run_id for p in a]
    assert all(-800.0 <= p.values["forward_trim_lb"] <= 800.0 for p in a)
    grid = Design("out_of_trim", {}, {"speed_kn": [9, 11]}, random, 5, 7).points("doc")
    assert len(grid) == 10 and [p.sample for p in grid] == [0, 1, 2, 3, 4] * 2


def test_run_id_is_a_hash_of_the_scenario_and_the_parameter_set():
    d = Design("linear_depth_change", {"stop_time_s": 30}, {"speed_kn": [7, 9]})
    e = Design("linear_depth_change", {"stop_time_s": 30.0}, {"speed_kn": [7.0, 9.0]})
    assert [p.run_id for p in d.points("doc")] == [p.run_id for p in e.points("doc")]
    assert len({p.run_id for p in d.points("doc")}) == 2
    assert d.points("doc")[0].run_id != d.points("other doc")[0].run_id
    assert scenario_digest({"a": 1, "b": [1, 2]}) == scenario_digest({"b": [1, 2], "a": 1})
    with pytest.raises(SweepError):
        Design("x", {"speed_kn": 9}, {"speed_kn": [7, 9]})
    with pytest.raises(SweepError):
        Design("x", {}, {}, {"speed_kn": Distribution("normal", 9, 1)}, 0)


def test_sweep_usage_errors_are_one_line(built_fmus, tmp_path):
    cases = (["--vary", "speed_kn=1:5:0"], ["--vary", "sped_kn=7,9"], ["--vary", "compensator.K9=1,2"],
             ["--vary", "speed_kn=7,9", "--plot", "overshoot"], ["--random", "speed_kn=normal(9,1)"])
    answers = side_by_side(*(partial(cli, "sweep", "linear_depth_change", *args, "--out", str(tmp_path / f"s{k}"))
                             for k, args in enumerate(cases)))
    for args, r in zip(cases, answers):
        assert r.returncode == 2, (args, r.stderr)
        assert "Traceback" not in r.stderr and r.stderr.strip().startswith("error:"), r.stderr
    assert "did you mean 'speed_kn'" in answers[1].stderr      # --vary sped_kn=7,9


# -- whole sweeps on local Dask workers ---------------------------------------------------
def test_sweep_gives_exactly_the_metrics_of_separate_runs(built_fmus, tmp_path, dask_scheduler):
    """speed_kn = 7, 9, 11 on two Dask workers (the shared cluster): each row holds every metric of
    metrics.json of the same `run`, to the last bit (wall time aside)."""
    runs = {s: subprocess.Popen([sys.executable, "-m", "master", "run", "linear_depth_change",
                                 "--set", f"speed_kn={s}", "--set", "stop_time_s=80", "--no-plots", "--quiet",
                                 "--out", str(tmp_path / f"run{s}")], cwd=ROOT,
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
            for s in (7, 9, 11)}
    sweep = cli("sweep", "linear_depth_change", "--vary", "speed_kn=7,9,11", "--set", "stop_time_s=80",
                "--scheduler", dask_scheduler, "--out", str(tmp_path / "sweep"))
    for s, p in runs.items():
        assert p.wait(timeout=120) == 0, p.stderr.read()
    assert sweep.returncode == 0, sweep.stderr
    rows = {float(r["speed_kn"]): r for r in read_rows(tmp_path / "sweep" / "sweep.csv")}
    assert sorted(rows) == [7.0, 9.0, 11.0]
    for s in (7, 9, 11):
        metrics = json.loads((tmp_path / f"run{s}" / "metrics.json").read_text())
        row = rows[float(s)]
        assert row["status"] == metrics["status"] == "ok" and row["message"] == metrics["message"] == ""
        compared = [k for k, v in metrics.items() if k not in ("status", "message", "wall_time_s", "run", "definitions",
                                                                "provenance", "reference")]
        assert "overshoot_ft" in compared and metrics["depth_reached_s"] is not None
        for k in compared:
            assert cell(row[k]) == metrics[k], (s, k, row[k], metrics[k])


def test_failing_point_is_a_failed_row_and_the_rest_complete(built_fmus, tmp_path, dask_scheduler):
    """A point that passes every check before the run (a pole of 0 rad/s is within the
    min its FMU declares, 0) but that the compensator refuses at initialization (a
    pole must be > 0) is a failed row; the other runs complete.  (A value outside the
    envelope or the FMU's min/max is refused before anything runs: test_first_hour.)"""
    out = tmp_path / "sweep"
    vary = "compensator.depth_pole_rad_s=4,0,5"
    r = cli("sweep", "linear_depth_change", "--vary", vary, "--set", "stop_time_s=10",
            "--scheduler", dask_scheduler, "--out", str(out), "--keep-runs", "--plot", "max_pitch_deg")
    assert r.returncode == 3, r.stderr  # the sweep completes; a failed run makes the exit code 3
    rows = read_rows(out / "sweep.csv")
    assert [float(x["compensator.depth_pole_rad_s"]) for x in rows] == [4.0, 0.0, 5.0]  # design order
    assert [x["status"] for x in rows] == ["ok", "failed", "ok"]
    assert "unit 'compensator'" in rows[1]["message"] and "depth_pole_rad_s" in rows[1]["message"]
    assert rows[1]["max_pitch_deg"] == "" and float(rows[0]["max_pitch_deg"]) > 0
    for x in (rows[0], rows[2]):  # --keep-runs: the run's own results.csv and metrics.json
        kept = json.loads((out / "runs" / x["run_id"] / "metrics.json").read_text())
        assert kept["max_pitch_deg"] == float(x["max_pitch_deg"])
        assert (out / "runs" / x["run_id"] / "results.csv").stat().st_size > 0
    assert_png(out / "sweep.png", (9.0, 3.0), 150)          # 3 in of height per metric
    assert "failed" in r.stdout and "depth_pole_rad_s=0" in r.stdout
    retry = cli("sweep", "linear_depth_change", "--vary", vary, "--set", "stop_time_s=10",
                "--scheduler", dask_scheduler, "--out", str(out), "--retry-failed", "--quiet")
    assert retry.returncode == 3 and "1 to do" in retry.stderr, retry.stderr  # only the failed run again
    assert [x["status"] for x in read_rows(out / "sweep.csv")] == ["ok", "failed", "ok"]


@pytest.mark.parametrize("how", ["SIGINT", "SIGKILL"])
def test_interrupted_sweep_resumes_with_every_row_once(built_fmus, tmp_path, how, dask_scheduler):
    """Ctrl-C (SIGINT to the process group, as a terminal sends it) or SIGKILL of
    the whole sweep (its own local cluster) after two rows; the same sweep again (on
    the shared cluster) does only the missing runs, and sweep.csv has every row once."""
    out = tmp_path / "sweep"
    args = [sys.executable, "-m", "master", "sweep", "linear_depth_change", "--vary", "speed_kn=3:17:2",
            "--set", "stop_time_s=40", "--workers", "2", "--out", str(out)]
    p = subprocess.Popen(args, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         start_new_session=True)
    journal = out / "journal.jsonl"
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline and p.poll() is None:
        if journal.exists() and journal.read_text().count("\n") >= 2:
            break
        time.sleep(0.02)
    os.killpg(p.pid, getattr(signal, how))
    _, err = p.communicate(timeout=60)
    if how == "SIGINT":
        assert p.returncode == 130, err
        assert "Traceback" not in err, err
        kept = read_rows(out / "sweep.csv")  # rewritten sorted on the way out
        assert 2 <= len(kept) < 8 and len({x["run_id"] for x in kept}) == len(kept)
    else:
        assert p.returncode == -signal.SIGKILL
    done_before = journal.read_text().count("\n")
    assert done_before < 8
    resumed = [*args[:args.index("--workers")], "--scheduler", dask_scheduler, "--out", str(out)]
    again = subprocess.run(resumed, cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert again.returncode == 0, again.stderr
    assert f"{8 - done_before} to do" in again.stderr
    rows = read_rows(out / "sweep.csv")
    assert [float(x["speed_kn"]) for x in rows] == [3.0, 5.0, 7.0, 9.0, 11.0, 13.0, 15.0, 17.0]
    assert len({x["run_id"] for x in rows}) == 8 and all(x["status"] == "ok" for x in rows)
    nothing = cli(*args[3:])  # all done: no run, no cluster
    assert nothing.returncode == 0 and "0 to do" in nothing.stderr
    assert read_rows(out / "sweep.csv") == rows


def test_monte_carlo_sweep_is_reproducible_and_extends(built_fmus, tmp_path, dask_scheduler):
    mc = ["out_of_trim", "--set", "stop_time_s=3", "--seed", "5",
          "--random", "weight_error_lb=normal(0,1000)", "--random", "forward_trim_lb=uniform(-800,800)"]
    shared = ["--scheduler", dask_scheduler]
    a, b = side_by_side(  # two sweeps of the same design: on a local cluster of its own, on the shared one
        partial(cli, "sweep", *mc, "--workers", "2", "--samples", "4", "--out", str(tmp_path / "a"),
                "--plot", "max_pitch_deg,max_depth_deviation_ft"),
        partial(cli, "sweep", *mc, *shared, "--samples", "4", "--out", str(tmp_path / "b"), "--quiet"))
    assert a.returncode == 0 and b.returncode == 0, a.stderr + b.stderr
    strip = lambda rows: [{k: v for k, v in r.items() if k != "wall_time_s"} for r in rows]
    rows_a, rows_b = read_rows(tmp_path / "a" / "sweep.csv"), read_rows(tmp_path / "b" / "sweep.csv")
    assert strip(rows_a) == strip(rows_b) and [r["sample"] for r in rows_a] == ["0", "1", "2", "3"]
    assert len({r["weight_error_lb"] for r in rows_a}) == 4
    assert_png(tmp_path / "a" / "sweep.png", (9.0, 6.0), 150)     # two metrics
    assert "max_pitch_deg" in a.stdout
    more = cli("sweep", *mc, *shared, "--samples", "6", "--out", str(tmp_path / "a"), "--quiet")
    assert more.returncode == 0 and "2 to do" in more.stderr, more.stderr
    assert strip(read_rows(tmp_path / "a" / "sweep.csv"))[:4] == strip(rows_a)


def test_one_runner_measures_every_run():
    """``run``, ``sweep``, ``report`` and ``bench`` get a scenario's metrics document
    from :mod:`master.studies.runner` alone: none of them calls the simulator itself."""
    import ast
    root = Path(__file__).resolve().parents[2] / "master"
    callers = []
    for path in [root / "cli.py", *sorted((root / "studies").rglob("*.py"))]:
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and node.module == "master.scenario.simulate":
                callers.append(path.relative_to(root).as_posix())
    assert callers == ["studies/runner.py"]


def test_worker_runner_reports_a_rejected_scenario_as_a_failed_run():
    from master.scenario.schema import ScenarioError
    from master.studies.runner import run_in_worker

    def rejected():
        raise ScenarioError("bad.toml: speed_kn = 30 is above 20")

    def bug():
        raise KeyError("x")

    m = run_in_worker(rejected)
    assert (m.status, m.message, m.results) == ("failed", "bad.toml: speed_kn = 30 is above 20", None)
    assert run_in_worker(bug).message == "KeyError: 'x'"
