"""``python -m master specs``: the suite's runs, the compensator swap, the exit
codes (0, 1, 2, 3), the --json shape and the --out folder, on a small subset of the
suite (--only) to stay fast."""
from __future__ import annotations

import json

import pytest

from master.cli import main
from master.studies.specs import spec_suite
from master.studies.specs.compensators import resolve_compensator
from master.studies.specs.runs import SpecJob
from master.studies.specs.suite import select
from tests.helpers import assert_png


def test_the_suite_has_its_31_runs_on_either_planes():
    for planes, suffix in (("limited", ""), ("thesis", "_thesis")):
        runs = spec_suite(planes)
        assert len(runs) == 31 and len({r.run for r in runs}) == 31
        assert all(r.scenario.endswith(suffix) and r.scenario.removesuffix(suffix) in
                   ("depth_change", "turn", "turn_depth_change", "out_of_trim") for r in runs)
        changes = [dict(r.overrides) for r in runs if r.scenario.startswith("depth_change")]
        assert sorted({(c["depth_change_ft"], c["speed_kn"]) for c in changes}) == sorted(
            [(f, float(k)) for f in (10.0, 100.0) for k in (3, 5, 7, 9, 11, 13, 15)]
            + [(300.0, float(k)) for k in (7, 11, 15)])
    assert [r.run for r in select(spec_suite(), ["turn_rudder*", "out_of_trim_trim800lb"])] == [
        "turn_rudder10", "turn_rudder20", "turn_rudder30", "out_of_trim_trim800lb"]


def test_swapping_the_compensator_replaces_its_whole_parameter_block(built_fmus):
    run = next(r for r in spec_suite() if r.run == "depth_change_100ft_11kn")
    steady = SpecJob(run, resolve_compensator("steady_state")).scenario()
    assert steady.units["compensator"].fmu.name == "SteadyStateDecoupling.fmu"
    assert steady.units["compensator"].parameters == {}          # the scenario's K1, K2 ... gone: the defaults
    td = SpecJob(run, resolve_compensator("total_decoupling")).scenario()
    assert td.units["compensator"].fmu.name == "TotalDecoupling.fmu"
    assert td.units["compensator"].parameters == {"limit_ramp_start_s": 1.5}   # the DSL's 3.5 s, 1.5 s after
    later = SpecJob(run, resolve_compensator("total_decoupling"), (("order_time_s", 20.0),)).scenario()
    assert later.units["compensator"].parameters == {"limit_ramp_start_s": 21.5}
    assert later.units["plant"].parameters == steady.units["plant"].parameters   # the rest untouched
    assert later.connections == steady.connections
    assert steady.units["actuators"].parameters["limiter_on"] is True          # --planes limited: the boat
    thesis_run = next(r for r in spec_suite("thesis") if r.run == run.run)
    thesis = SpecJob(thesis_run, resolve_compensator("total_decoupling")).scenario()
    assert thesis.units["actuators"].parameters == {"limiter_on": False}       # the thesis's: lag only
    assert thesis.units["compensator"].parameters == {"limit_ramp_start_s": 1.5}


@pytest.mark.parametrize("argv, words", [
    (["--compensator", "nope"], ["'nope'", "steady_state", "total_decoupling", "designed"]),
    (["--only", "no_such_run*"], ["no_such_run*", "matches no run"]),
    (["--workers", "0"], ["--workers 0"]),
    (["--compensator", "total_decoupling", "--set", "compensator.K1=2", "--only", "turn_rudder10"],
     ["system check failed", "(TotalDecoupling) has no variable 'K1'"]),
    (["--compensator", "steady_state", "--compensator", "steady_state"], ["given twice"]),
])
def test_usage_errors_are_exit_2_with_one_line(argv, words, built_fmus, capsys):
    assert main(["specs", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and "Traceback" not in err
    assert len(err.splitlines()) == (1 if "system check failed" not in words else 2)   # the check lists problems
    assert all(w in err for w in words), err


def test_designed_runs_its_own_fmu_with_its_own_defaults_and_passes_a_fast_run(built_fmus, capsys):
    assert main(["specs", "--compensator", "designed", "--only", "depth_change_10ft_9kn", "--json", "--quiet"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["compensator"] == "designed" and doc["fmu"] == "DesignedCompensator"
    assert doc["parameters"] == {} and doc["runs"] == 1 and doc["passed"] == 1
    (row,) = doc["results"]
    assert row["passed"] and row["failed"] == [] and row["depth_reached_s"] <= 60.0   # 10 ft at 9 kn: 60 s


def test_an_fmu_without_the_compensator_interface_is_exit_2_naming_what_is_missing(
        built_fmus, master_test_fmus, capsys):
    gain = master_test_fmus["MasterGain"]
    assert main(["specs", "--compensator", str(gain)]) == 2
    err = capsys.readouterr().err
    for name in ("input depth_ft", "input ordered_depth_ft", "output bow_plane_command_deg",
                 "output stern_plane_command_deg"):
        assert name in err


def test_an_fmu_path_with_the_interface_runs(built_fmus, tmp_path, capsys):
    """The built TotalDecoupling FMU by path: the same results as by name."""
    code = main(["specs", "--compensator", str(built_fmus / "TotalDecoupling.fmu"), "--only", "turn_rudder10",
                 "--json", "--workers", "1"])
    doc = json.loads(capsys.readouterr().out)
    assert code == 1 and doc["compensator"] == "TotalDecoupling" and doc["parameters"] == {}
    assert doc["results"][0]["failed"] == ["depth_kept"]


def test_json_shape_and_exit_0_when_every_run_passes(built_fmus, capsys):
    """steady_state keeps depth through the 10 deg turn: pitch 1.4 deg, commands within."""
    assert main(["specs", "--only", "turn_rudder10", "--json", "--workers", "1"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert {"compensator", "planes", "runs", "passed", "results"} <= set(doc)
    assert (doc["compensator"], doc["planes"], doc["runs"], doc["passed"]) == ("steady_state", "limited", 1, 1)
    r = doc["results"][0]
    assert r["run"] == "turn_rudder10" and r["passed"] is True and r["failed"] == []
    assert 1.0 < r["max_pitch_deg"] < 2.0 and r["peak_stern_plane_command_deg"] < 35.0
    assert set(r["criteria"]) == {"depth_kept", "pitch", "plane_schedule", "plane_limit"}


def test_two_compensators_side_by_side_exit_1_and_the_out_folder(built_fmus, tmp_path, capsys):
    """10 ft at 9 kn (the fast class: 60 s): the steady-state decoupling takes 61.6 s
    on the physical boat and commands 859 deg at the order; the out folder keeps
    each run's results."""
    out = tmp_path / "specs"
    code = main(["specs", "--compensator", "steady_state", "--compensator", "total_decoupling", "--only",
                 "depth_change_10ft_9kn", "--out", str(out), "--workers", "2", "--quiet"])
    text = capsys.readouterr().out
    assert code == 1
    assert "steady_state" in text.splitlines()[0] and "total_decoupling" in text.splitlines()[0]
    docs = json.loads((out / "specs.json").read_text())
    assert [d["compensator"] for d in docs] == ["steady_state", "total_decoupling"]
    steady = docs[0]["results"][0]
    assert steady["failed"] == ["time", "plane_limit"] and 60.0 < steady["depth_reached_s"] < 63.0
    assert steady["peak_bow_plane_command_deg"] > 800.0 and steady["peak_bow_plane_deg"] <= 35.0 + 1e-9
    for d in docs:
        folder = out / d["results"][0]["folder"]
        assert (folder / "results.csv").is_file() and (folder / "metrics.json").is_file()
    md = (out / "specs.md").read_text()
    assert "| depth_change_10ft_9kn |" in md and "0/1" in md


def test_a_run_that_fails_to_simulate_is_exit_3(built_fmus, capsys):
    code = main(["specs", "--only", "turn_rudder10", "--set", "plant.max_substep_s=0", "--workers", "1",
                 "--quiet"])
    captured = capsys.readouterr()
    assert code == 3
    assert "FAIL SIM" in captured.out and "max_substep_s" in captured.err


def test_the_report_shows_saved_specs_side_by_side_without_rerunning(built_fmus, tmp_path, capsys):
    out = tmp_path / "specs"
    assert main(["specs", "--compensator", "steady_state", "--compensator", "total_decoupling", "--only",
                 "turn_rudder10", "--out", str(out), "--workers", "2", "--quiet"]) == 1
    capsys.readouterr()
    report = tmp_path / "report"
    assert main(["report", "--specs", str(out / "specs.json"), "--only", "specs", "--out", str(report),
                 "--quiet"]) == 0
    assert "report: 0 runs" in capsys.readouterr().out              # nothing rerun
    md = (report / "report.md").read_text()
    assert "## Specification suite: the compensators side by side" in md
    verdict = md.index("## Verdict")   # the saved suite's counts open the report; no empty timing table
    assert verdict < md.index("**steady_state: 1 of 1 runs of the specification suite pass**") < md.index("## Specification")
    assert "## Where the time goes" not in md and "0 runs (0 failed)" not in md
    assert "steady_state: 1/1 runs pass" in md and "total_decoupling: 0/1 runs pass" in md
    assert "| turn_rudder10 |" in md and "FAIL depth" in md
    figure = report / "figures" / "specs_turn_rudder10.png"
    assert_png(figure, (10.0, 6.5), 90)
    assert "no depth change of these runs has a minimum in the shipped tables" in md   # a turn has none
    assert "figures/specs_turn_rudder10.png" in md
    doc = json.loads((report / "report.json").read_text())
    assert [d["compensator"] for d in doc["specification_suite"]["documents"]] == ["steady_state", "total_decoupling"]


def test_the_report_draws_each_compensators_time_beside_the_minimum(built_fmus, tmp_path, capsys):
    """report --specs: a depth change the shipped limit tables hold gets the figure of time to
    depth against speed, each compensator beside the minimum time and section III's required
    time (issue 29, item 3); its figures are the saved specs results' and the table's."""
    from master.studies.limit.figure import DPI, FIGSIZE_IN
    from master.studies.specs.limits import shipped_minima
    out = tmp_path / "specs"
    assert main(["specs", "--compensator", "designed", "--compensator", "steady_state", "--only",
                 "depth_change_10ft_11kn", "--out", str(out), "--workers", "2", "--quiet"]) in (0, 1)
    capsys.readouterr()
    report = tmp_path / "report"
    assert main(["report", "--specs", str(out / "specs.json"), "--only", "specs", "--out", str(report),
                 "--quiet"]) == 0
    md = (report / "report.md").read_text()
    assert "figures/specs_time_against_minimum.png" in md
    assert_png(report / "figures" / "specs_time_against_minimum.png", FIGSIZE_IN, DPI)
    saved = json.loads((out / "specs.json").read_text())
    minimum = shipped_minima()[0][(11.0, 10.0)][0]
    for d in saved:
        r = d["results"][0]
        assert r["minimum_time_s"] == minimum and r["time_over_minimum"] == r["depth_reached_s"] / minimum
        assert r["depth_reached_s"] > minimum      # no compensator beats the proven minimum
    doc = json.loads((report / "report.json").read_text())
    assert doc["specification_suite"]["figures"]["time_against_minimum"] == "specs_time_against_minimum.png"


def test_report_specs_rejects_a_file_that_is_not_specs_output(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text('{"runs": 3}')
    assert main(["report", "--specs", str(bad), "--only", "specs", "--out", str(tmp_path / "r")]) == 2
    assert "not the output of python -m master specs --json" in capsys.readouterr().err
    assert main(["report", "--only", "specs", "--out", str(tmp_path / "r")]) == 2
