"""The master on FMI 3.0 units: every shipped scenario on the native units' FMI 3.0 builds
(``--units native --fmi 3``) equals its run on their FMI 2.0 builds bit for bit (the same
unit code, the same arithmetic in the same order; units without an FMI 3.0 build stay FMI
2.0 in both), under each generated step (compiled, Python, the plain loop) and the
adaptive step (FMU state get/set); a scenario mixes FMI 2.0 and 3.0 units by naming them;
``run --fmi 3`` says which units stay FMI 2.0; a failing FMI 3.0 unit's error names the
unit, the FMI 3.0 function, the variable and the time."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from master.scenario.document import fmu_dir
from master.scenario.loader import SCENARIO_DIR, load_scenario
from master.scenario.simulate import run
from master.scenario.units import describe, describe_fmi, use_fmi, use_units
from tests.hosts.test_ssp_ecos import ecos_cli, run_cli  # noqa: F401  (the Ecos CLI fixture, its runner)

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))


def _on(name: str, fmi: str, *overrides: str):
    """Scenario ``name`` on the native units, their FMI ``fmi`` builds where there are
    some; the run and what each unit ran."""
    scenario = load_scenario(name, list(overrides))
    use_units(scenario, "native", fmu_dir())
    choices = use_fmi(scenario, fmi, fmu_dir())
    return run(scenario), choices


@pytest.fixture(scope="module")
def runs(built_fmus):
    """name -> (FMI 2.0 run, FMI 3.0 run, what the FMI 3.0 run's units ran), each made once."""
    made = {}

    def get(name: str):
        if name not in made:
            two, _ = _on(name, "2")
            three, choices = _on(name, "3")
            made[name] = (two, three, choices)
        return made[name]
    return get


def _bit_for_bit(a, b) -> None:
    assert a.status == b.status == "ok", (a.message, b.message)
    assert list(a.names) == list(b.names) and a.units == b.units
    assert a.time.tobytes() == b.time.tobytes()
    differ = [n for i, n in enumerate(a.names) if a.data[:, i].tobytes() != b.data[:, i].tobytes()]
    assert not differ, differ


@pytest.mark.parametrize("name", SCENARIOS)
def test_every_shipped_scenario_on_fmi3_units_equals_its_fmi2_run_bit_for_bit(name, runs):
    from master.outputs.metrics import scenario_metrics
    two, three, choices = runs(name)
    assert any(c.runs.endswith("Native3") for c in choices), describe_fmi(choices)
    assert all(c.runs.endswith("3") or not c.runs.endswith("Native") for c in choices), describe_fmi(choices)
    _bit_for_bit(two, three)
    assert scenario_metrics(two) == scenario_metrics(three)


def test_the_shipped_scenarios_are_all_there():
    assert len(SCENARIOS) >= 19 and {"depth_change", "horizontal_zigzag", "jammed_stern_plane"} <= set(SCENARIOS)


@pytest.mark.parametrize("step", ["python", "plain"])
def test_fmi3_units_under_the_python_step_and_the_plain_loop_equal_the_compiled_step(step, runs):
    compiled = runs("depth_change")[1]
    assert compiled.info["master_step"] == "native"
    scenario = load_scenario("depth_change", [])
    use_units(scenario, "native", fmu_dir())
    use_fmi(scenario, "3", fmu_dir())
    other = run(scenario, step=step)
    assert other.info["master_step"] == step
    _bit_for_bit(compiled, other)


def test_the_adaptive_step_rolls_fmi3_units_back_as_fmi2_units(built_fmus):
    results = {}
    for fmi in "23":
        scenario = load_scenario("jammed_stern_plane", ["stop_time_s=120"])
        use_units(scenario, "native", fmu_dir())
        use_fmi(scenario, fmi, fmu_dir())
        results[fmi] = run(scenario, adaptive=True)
    _bit_for_bit(results["2"], results["3"])
    assert results["3"].info["adaptive"] and results["3"].info["rejected_steps"] == results["2"].info["rejected_steps"]
    assert results["3"].info["accepted_steps"] == results["2"].info["accepted_steps"] > 0


def test_a_scenario_mixes_fmi2_and_fmi3_units_by_naming_them(runs, tmp_path):
    text = (ROOT / "scenarios" / "depth_change.toml").read_text(encoding="utf-8")
    assert text.count('fmu = "SubmarinePlant"') == 1
    path = tmp_path / "mixed.toml"   # one line swaps the plant's FMI version
    path.write_text(text.replace('fmu = "SubmarinePlant"', 'fmu = "SubmarinePlantNative3"'), encoding="utf-8")
    scenario = load_scenario(str(path), [])
    use_units(scenario, "native", fmu_dir())   # the compensator's and the actuators' FMI 2.0 twins
    choices = use_fmi(scenario, "2", fmu_dir())
    assert describe_fmi(choices) == (
        "fmi: 3.0 plant (SubmarinePlantNative3); FMI 2.0, no FMI 3.0 build: compensator "
        "(SteadyStateDecouplingNative), actuators (PlaneActuatorsNative)")
    assert describe(choices) == ("units: native plant (SubmarinePlantNative3), compensator "
                                 "(SteadyStateDecouplingNative), actuators (PlaneActuatorsNative)")
    _bit_for_bit(runs("depth_change")[0], run(scenario))


def test_run_fmi3_says_which_units_stay_fmi2(built_fmus, tmp_path):
    out = subprocess.run([sys.executable, "-m", "master", "run", "horizontal_zigzag", "--units", "native", "--fmi",
                          "3", "--set", "stop_time_s=2", "--no-plots", "--quiet", "--out", str(tmp_path / "n")],
                         capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    scenario = load_scenario("horizontal_zigzag", [])
    use_units(scenario, "native", fmu_dir())
    told = describe_fmi(use_fmi(scenario, "3", fmu_dir()))
    assert told.startswith("fmi: 3.0 plant (SubmarinePlantNative3), compensator (SteadyStateDecouplingNative3), ")
    assert "actuators (PlaneActuatorsNative3)" in told
    assert f"{told}\n" in out.stderr
    scenario = load_scenario("depth_change", [])   # the Python units: none has an FMI 3.0 build yet
    assert describe_fmi(use_fmi(scenario, "3", fmu_dir())) == (
        "fmi: 3.0 none; FMI 2.0, no FMI 3.0 build: plant (SubmarinePlant), compensator "
        "(SteadyStateDecoupling), actuators (PlaneActuators)")


PITCH_GUARD = """\
[parameters]
stop_time_s = 10.0
step_s = 0.1
[units.plant]
fmu = "SubmarinePlantNative3"
parameters = { command_speed_kn = 20.0, initial_pitch_deg = 80.0 }
[signals."plant.stern_plane_deg"]
kind = "constant"
value = -35.0
[signals."plant.bow_plane_deg"]
kind = "constant"
value = 35.0
[signals."plant.rudder_deg"]
kind = "constant"
value = 0.0
"""


def test_a_failing_fmi3_unit_names_the_unit_the_function_the_variable_and_the_time(built_fmus, tmp_path):
    path = tmp_path / "pitch.toml"
    path.write_text(PITCH_GUARD, encoding="utf-8")
    result = run(load_scenario(str(path), []))
    assert result.status == "failed"
    message = result.message
    assert "unit 'plant': fmi3DoStep returned discard at t = 4.9 s" in message, message
    assert "SubmarinePlantNative3 instance 'plant' at t = 4.9 s" in message and "pitch_rad" in message
    assert "fmi2" not in message
    bad = run(load_scenario(str(path), ["plant.max_substep_s=0"]))
    assert bad.status == "failed"
    assert "unit 'plant': fmi3ExitInitializationMode returned error at t = 0 s" in bad.message, bad.message
    assert "invalid parameter" in bad.message and "max_substep_s" in bad.message


@pytest.mark.hosts
def test_export_ssp_of_fmi3_units_runs_in_ecos_as_in_our_master(built_fmus, ecos_cli, tmp_path):
    """SSP 1.0 takes any FMU; Ecos reads FMI 3.0 (libcosim reads FMI 2.0 only): the
    archive of depth_change on the FMI 3.0 builds, its signal generator an FMI 2.0 FMU,
    gives in Ecos's CLI our master's run with Ecos's algorithm to the six decimals it writes."""
    import zipfile
    ssp = tmp_path / "dc3.ssp"
    out = subprocess.run([sys.executable, "-m", "master", "export-ssp", "depth_change", "--units", "native", "--fmi",
                          "3", "--set", "stop_time_s=10", "--out", str(ssp)], capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    with zipfile.ZipFile(ssp) as z:
        fmus = sorted(n for n in z.namelist() if n.endswith(".fmu"))
    units = [f for f in fmus if "SignalGenerator" not in f]   # the signals' generator: FMI 2.0
    assert units == ["resources/PlaneActuatorsNative3.fmu", "resources/SteadyStateDecouplingNative3.fmu",
                     "resources/SubmarinePlantNative3.fmu"] and len(fmus) == 4
    ecos = run_cli(ecos_cli, ssp, "depth_change", 0.01, 1000, True, tmp_path / "ecos")
    assert ecos["returncode"] == 0, ecos["output"][-3000:]
    scenario = load_scenario("depth_change", ["stop_time_s=10"])
    use_units(scenario, "native", fmu_dir())
    use_fmi(scenario, "3", fmu_dir())
    ours = run(scenario, algorithm="jacobi", coupling="zoh", exchange="direct")
    assert ours.status == "ok", ours.message
    header, rows = ecos["header"], ecos["rows"]
    at = {round(float(row[1]), 6): row for row in rows}
    checked = 0
    for k in range(len(ours.time)):   # every recorded row
        row = at[round(float(ours.time[k]), 6)]
        for name in ("plant.depth_ft", "plant.pitch_deg", "actuators.bow_plane_deg"):
            ecos_value = float(row[header.index(name.replace(".", "::") + "[REAL]")])
            assert abs(ecos_value - ours[name][k]) <= 5.01e-7, (name, ours.time[k], ecos_value, ours[name][k])
            checked += 1
    assert checked >= 30

