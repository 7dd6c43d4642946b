"""The time a command takes is told: ``run --reference`` counts the reference in its
wall time (it printed the co-simulation's 3.33 s for a command of 27 s) and shows its
progress; set-up says it is setting up; ``bench --quick`` judges no target (it printed
"met: yes" above "figures not meaningful")."""
from __future__ import annotations

import re

from master import load_scenario
from master.studies import bench
from master.studies.reference import run_reference


def test_run_with_the_reference_tells_the_whole_wall_time(built_fmus, tmp_path, capsys):
    from master.cli import main
    assert main(["run", "linear_depth_change", "--set", "stop_time_s=20", "--reference", "--no-plots",
                 "--quiet", "--out", str(tmp_path / "run")]) == 0
    out = capsys.readouterr().out
    m = re.search(r"wall time ([\d.]+) s in all \(co-simulation ([\d.]+) s, reference ([\d.]+) s", out)
    assert m, out
    total, cosim, reference = map(float, m.groups())
    assert total >= cosim + reference > 0


def test_the_reference_reports_its_progress_to_its_end(built_fmus):
    calls = []
    run_reference(load_scenario("linear_depth_change", ["stop_time_s=20"]),
                  progress=lambda t, t_end: calls.append((t, t_end)))
    assert len(calls) >= 50 and calls[-1] == (20.0, 20.0)
    assert [t for t, _ in calls] == sorted(t for t, _ in calls)


def test_progress_line_says_set_up_then_what_runs(capsys):
    from master.cli import _Progress
    _Progress(0.0, units=3)
    assert "setting up: loading 3 FMUs" in capsys.readouterr().err
    line = _Progress(0.0, "reference: ")
    line(0.0, 20.0)
    line(10.0, 20.0)
    err = capsys.readouterr().err
    assert "reference: t =     10.0 / 20 s   50 %  about" in err


def _result(quick: bool) -> dict:
    r = {key: 0.1 for key, _, _ in bench._ROWS}
    r.update(fmpy_loop_us_per_fmu_step=10.0, steps=100, quick=quick, stop_time_s=20.0, reference_best_method="DOP853",
             plant_backend="numba", master_step="native", libcosim_note="ran")
    return r


def test_bench_quick_judges_no_target_and_says_so_first():
    full = bench.table(_result(False))
    assert re.search(r"co-simulation, depth change .* yes$", full, re.M)
    quick = bench.table(_result(True))
    assert quick.startswith("QUICK MODE: runs of 20 s")
    rows = [line for line in quick.splitlines() if line.startswith("co-simulation, depth change")]
    assert rows and rows[0].endswith("not judged")
    assert not re.search(r" (yes|no)$", quick, re.M)
