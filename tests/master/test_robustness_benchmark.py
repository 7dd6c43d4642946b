"""benchmarks/robustness.py: each compensator's run is the specification suite's run (the
same FMU, parameter block and scenario, the derivative draw added), judged by the suite's
criteria on the compensator's plane commands, and its table counts what it says."""
import importlib.util
from pathlib import Path

import numpy as np
import pytest

from master.scenario.loader import load_scenario
from master.studies.specs.compensators import resolve_compensator
from master.studies.specs.runs import SIGNALS, SpecJob
from master.studies.specs.suite import spec_suite
from subpilot.registry import COMPENSATORS

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def bench():
    spec = importlib.util.spec_from_file_location("robustness_bench", ROOT / "benchmarks" / "robustness.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("name", list(COMPENSATORS))
def test_each_compensators_run_is_what_specs_runs(bench, name, built_fmus):
    """At 7, 11 and 15 kn the benchmark's scenario is the suite's depth_change_100ft_<v>kn
    with the compensator specs swaps in (the unit and its whole block: total decoupling's
    ramp 1.5 s after the order, the scenario's K1, K2 gone), the plant's draw added."""
    for v in (7, 11, 15):
        run = next(r for r in spec_suite() if r.run == f"depth_change_100ft_{v}kn")
        ours = bench.job(name, v, 4, 0.2).scenario()
        theirs = SpecJob(run, resolve_compensator(name)).scenario()
        assert ours.units["compensator"].fmu == theirs.units["compensator"].fmu
        assert ours.units["compensator"].fmu.name == f"{COMPENSATORS[name]}.fmu"
        assert ours.units["compensator"].parameters == theirs.units["compensator"].parameters
        assert ours.parameters == theirs.parameters and ours.parameters["speed_kn"] == v
        assert ours.units["plant"].parameters == {**theirs.units["plant"].parameters,
                                                  "derivative_seed": 4, "derivative_spread": 0.2}
        assert set(ours.units) == set(theirs.units)
        for unit in set(ours.units) - {"plant"}:
            assert ours.units[unit].fmu == theirs.units[unit].fmu
            assert ours.units[unit].parameters == theirs.units[unit].parameters
        assert ours.connections == theirs.connections
        assert ours.document["signals"] == theirs.document["signals"]
    block = bench.job(name, 11, 1, 0.2).scenario().units["compensator"].parameters
    assert block == ({"limit_ramp_start_s": 1.5} if name == "total_decoupling" else {})
    shipped = load_scenario("depth_change").units["plant"].parameters
    assert bench.job(name, 11, 0, 0.2).scenario().units["plant"].parameters == {
        **shipped, "derivative_seed": 0, "derivative_spread": 0.2}


def test_a_speed_outside_the_suite_is_one_line_exit_2(bench, tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        bench.main(["--out", str(tmp_path / "out"), "--speeds", "8", "--draws", "1"])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--speeds 8" in err[0] and "3, 5, 7, 9, 11, 13, 15" in err[0]
    assert not (tmp_path / "out").exists()     # nothing written before the check


def _result(bow_cmd_deg: float, speed_kn: float = 11.0, reached_s: float = 80.0) -> dict:
    t = np.arange(0.0, 100.0, 0.1)
    u = np.full_like(t, speed_kn * 1.6878)
    return {"status": "ok", "message": "", "kind": "depth_change",
            "parameters": {"speed_kn": speed_kn, "depth_change_ft": 100.0, "order_time_s": 0.0},
            "metrics": {"depth_reached_s": reached_s, "overshoot_ft": 1.0, "max_pitch_deg": 1.0},
            "signals": {"time": t, "plant.u_fps": u, "compensator.stern_plane_command_deg": np.zeros_like(t),
                        "compensator.bow_plane_command_deg": np.full_like(t, bow_cmd_deg)}}


def test_runs_are_judged_on_the_compensators_commands(bench):
    """The verdict is master.studies.criteria.judge's on the recorded commands: a bow
    command of 30 deg at 11 kn is beyond the schedule (0.015 rad/ft x LIM(U)), 5 deg is
    within it; 110 s for 100 ft at 11 kn fails time (100 s from 9 kn on), at 7 kn passes
    (240 s)."""
    from master.studies.criteria import COMMAND_SIGNALS, plane_schedule_deg
    assert set(COMMAND_SIGNALS.values()) <= set(SIGNALS)   # what execute_job sends back is what is judged
    assert 5.0 < plane_schedule_deg([11.0 * 1.6878])[0] < 30.0
    job = bench.job("designed", 11, 1, 0.2)
    ok = bench.verdict("designed", 11, 1, job, _result(5.0))
    assert ok["pass"] and ok["failed"] == [] and set(ok["checks"]) == set(bench.CRITERIA)
    bad = bench.verdict("designed", 11, 1, job, _result(30.0))
    assert not bad["pass"] and bad["failed"] == ["plane_schedule"]
    assert bad["checks"]["plane_schedule"]["value"] == pytest.approx(30.0 - plane_schedule_deg([11.0 * 1.6878])[0])
    slow = bench.verdict("designed", 11, 1, job, _result(5.0, reached_s=110.0))
    assert slow["failed"] == ["time"]
    slow7 = bench.verdict("designed", 7, 1, bench.job("designed", 7, 1, 0.2), _result(2.0, 7.0, reached_s=110.0))
    assert slow7["pass"]


def test_summary_counts_draws_and_shows_the_nominal_apart(bench):
    def run(v, seed, ok, failing=()):
        checks = {k: {"pass": k not in failing} for k in bench.CRITERIA}
        return {"speed_kn": v, "seed": seed, "status": "ok", "pass": ok, "checks": checks}
    verdicts = [run(7.0, 0, False, ["overshoot"]), run(7.0, 1, True), run(7.0, 2, False, ["overshoot"]),
                run(7.0, 3, False, ["time", "overshoot", "plane_limit"]), run(11.0, 0, True), run(11.0, 1, True)]
    lines, table = bench.summary({"steady_state": verdicts}, [7.0, 11.0])
    t7 = table["steady_state"]["7"]
    assert (t7["runs"], t7["passed"], t7["overshoot"], t7["time"], t7["plane_limit"], t7["nominal_pass"]) == \
        (3, 1, 2, 1, 1, False)
    assert table["steady_state"]["11"]["fraction"] == 1.0
    assert "1/3" in lines[1] and "1/2/0/0/1/0" in lines[1]
    assert t7["response_passed"] == 1 and "1/3" in lines[2]
    assert table["steady_state"]["11"]["response_passed"] == 1
    assert "FAIL" in lines[3] and "pass" in lines[3]
