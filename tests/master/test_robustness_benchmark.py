"""benchmarks/robustness.py: its scenarios stay valid as depth_change.toml changes, and
its table counts what it says."""
import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def bench():
    spec = importlib.util.spec_from_file_location("robustness_bench", ROOT / "benchmarks" / "robustness.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_total_decoupling_variant_is_depth_change_with_its_unit(bench, tmp_path):
    from master.scenario.loader import load_scenario
    path = bench.scenario_file("total_decoupling", tmp_path)
    sc = load_scenario(path, ["plant.derivative_seed=4"])
    assert sc.document["units"]["compensator"]["fmu"] == "TotalDecoupling"
    assert sc.document["units"]["plant"] == load_scenario("depth_change").document["units"]["plant"]
    assert bench.scenario_file("steady_state", tmp_path) == ROOT / "scenarios" / "depth_change.toml"


def test_summary_counts_draws_and_shows_the_nominal_apart(bench):
    def run(v, seed, ok, failing=()):
        checks = {k: {"pass": k not in failing} for k in ("time", "overshoot", "pitch", "planes")}
        return {"speed_kn": v, "seed": seed, "status": "ok", "pass": ok, "checks": checks}
    verdicts = [run(7.0, 0, False, ["overshoot"]), run(7.0, 1, True), run(7.0, 2, False, ["overshoot"]),
                run(7.0, 3, False, ["time", "overshoot"]), run(11.0, 0, True), run(11.0, 1, True)]
    lines, table = bench.summary({"steady_state": verdicts}, [7.0, 11.0])
    t7 = table["steady_state"]["7"]
    assert (t7["runs"], t7["passed"], t7["overshoot"], t7["time"], t7["nominal_pass"]) == (3, 1, 2, 1, False)
    assert table["steady_state"]["11"]["fraction"] == 1.0
    assert "FAIL" in lines[2] and "pass" in lines[2]
