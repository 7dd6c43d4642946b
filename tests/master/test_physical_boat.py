"""The physical boat of the shipped scenarios: its actuators, and the thesis's twins left alone.

Every closed-loop scenario but the ``*_thesis`` twins runs the physical actuators
(:data:`subpilot.actuator.PHYSICAL_ACTUATOR`: the command limited to the position limit
before the lag, the slew rate at most 52.5 deg/s), and no plane or rudder of any of them
moves faster than that in its ``results.csv``; the twins keep the thesis's DSL actuator
(the lag alone).  The 0 -> 35 deg time of each actuator is in
``tests/subpilot/test_actuator.py`` and ``tests/subpilot/test_native_actuator.py``.
"""
from __future__ import annotations

import contextlib
import io
import tomllib
from pathlib import Path

import numpy as np
import pytest

from subpilot.actuator import PHYSICAL_ACTUATOR, PHYSICAL_RATE_LIMIT_DEG_S

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = {p.stem: tomllib.loads(p.read_text(encoding="utf-8")) for p in sorted((ROOT / "scenarios").glob("*.toml"))}
ACTUATOR_FMUS = ("PlaneActuators", "PlaneActuator", "PlaneActuatorNative")


def actuator_units(doc: dict) -> dict[str, dict]:
    """The scenario's actuator units: name -> its table."""
    return {name: unit for name, unit in doc.get("units", {}).items() if unit.get("fmu") in ACTUATOR_FMUS}


PHYSICAL = [name for name, doc in SCENARIOS.items() if actuator_units(doc) and not name.endswith("_thesis")]
THESIS = [name for name in SCENARIOS if name.endswith("_thesis")]


def test_every_closed_loop_scenario_is_physical_or_a_thesis_twin():
    assert len(PHYSICAL) >= 11 and len(THESIS) >= 6
    assert {t[:-len("_thesis")] for t in THESIS} <= set(PHYSICAL)
    for name, doc in SCENARIOS.items():   # the open-loop runs have no actuators
        assert actuator_units(doc) or doc.get("metrics", {}).get("kind") == "open_loop", name


@pytest.mark.parametrize("name", PHYSICAL)
def test_physical_scenarios_use_the_physical_actuators(name):
    for unit_name, unit in actuator_units(SCENARIOS[name]).items():
        expected = dict(PHYSICAL_ACTUATOR)
        if unit_name == "rudder_actuator":           # a single actuator for the rudder: no plane schedule
            expected["speed_schedule_on"] = False
        assert unit["parameters"] == expected, (name, unit_name)


@pytest.mark.parametrize("name", THESIS)
def test_thesis_twins_keep_the_dsl_actuator(name):
    """REALPL(0.667) alone: the limiter off, no command limit, no slew limit, as in the DSL."""
    assert [u["parameters"] for u in actuator_units(SCENARIOS[name]).values()] == [{"limiter_on": False}]


def test_thesis_twin_bow_plane_is_the_unclamped_lag(built_fmus):
    """depth_change_thesis: the bow plane reaches -313 deg at 0.2 s, as it always has."""
    from master.scenario.loader import load_scenario
    from master.scenario.simulate import run
    res = run(load_scenario("depth_change_thesis", ["stop_time_s=2"]))
    assert res.status == "ok", res.message
    bow = res["actuators.bow_plane_deg"]
    assert bow.min() == pytest.approx(-313.0, abs=1.0) and res.time[np.argmin(bow)] == pytest.approx(0.2, abs=0.01)


def run_to_folder(name: str, out: Path) -> Path:
    """``python -m master run NAME --out OUT --no-plots --quiet``, in this process; the results.csv."""
    from master.cli import main
    text = io.StringIO()
    with contextlib.redirect_stdout(text), contextlib.redirect_stderr(text):
        code = main(["run", name, "--out", str(out), "--force", "--no-plots", "--quiet"])
    assert code == 0, text.getvalue()
    return out / "results.csv"


@pytest.mark.parametrize("name", PHYSICAL)
def test_no_plane_or_rudder_moves_faster_than_the_slew_limit(name, built_fmus, tmp_path):
    """Every recorded plane and rudder angle of the actuators, step to step in results.csv
    (0.1 s apart: the mean rate over each recorded interval), within 52.5 deg/s; and the
    angles stay within 35 deg.  (The jammed stern plane of jammed_stern_plane is the jam
    unit's output, a casualty that bypasses the actuators: not an actuator output.)"""
    from master.outputs.files import read_csv
    columns, data = read_csv(run_to_folder(name, tmp_path / name))
    names = [c.split(" [")[0] for c in columns]
    angles = [i for i, c in enumerate(names) if c.split(".")[0] in actuator_units(SCENARIOS[name])
              and c.endswith("_deg") and "command" not in c]
    assert len(angles) == 3, names
    t = data[:, 0]
    rates = np.abs(np.diff(data[:, angles], axis=0)) / np.diff(t)[:, None]
    assert rates.max() <= PHYSICAL_RATE_LIMIT_DEG_S * (1 + 1e-9), dict(zip([names[i] for i in angles], rates.max(0)))
    assert np.abs(data[:, angles]).max() <= 35.0


# -- the submerged start -------------------------------------------------------------------
def test_physical_scenarios_start_deeply_submerged_and_the_twins_at_the_surface():
    """400 ft, about one boat length (L = 415 ft) below the surface (depth positive down), for
    every physical scenario; the thesis's twins start at 0 ft as the thesis's runs do."""
    for name in PHYSICAL:
        assert SCENARIOS[name]["parameters"]["initial_depth_ft"] == 400.0, name
    for name in THESIS:
        assert SCENARIOS[name]["parameters"]["initial_depth_ft"] == 0.0, name


@pytest.mark.parametrize("name, change_ft", [("depth_change", -50.0), ("linear_depth_change", -10.0)])
def test_a_rise_from_the_submerged_start(name, change_ft, built_fmus):
    """A rise is a scenario like any other: accepted, reached, within section III's overshoot."""
    from master.outputs.metrics import scenario_metrics
    from master.scenario.loader import load_scenario
    from master.scenario.simulate import run
    res = run(load_scenario(name, [f"depth_change_ft={change_ft}", "stop_time_s=200"]))
    assert res.status == "ok", res.message
    depth = res["plant.depth_ft"]
    assert depth[0] == 400.0 and depth[-1] == pytest.approx(400.0 + change_ft, abs=0.05 * abs(change_ft))
    assert depth.max() < 400.0 + 0.05 * abs(change_ft)       # it never sinks first by more than that
    m = scenario_metrics(res)
    assert m["depth_reached_s"] is not None and m["overshoot_ft"] <= 0.05 * abs(change_ft)


def test_a_rise_above_the_surface_is_refused():
    from master.scenario.loader import load_scenario
    from master.scenario.schema import ScenarioError
    load_scenario("depth_change", ["depth_change_ft=-400"])                   # to the surface: accepted
    with pytest.raises(ScenarioError, match="ordered depth .* = -100.0 ft"):
        load_scenario("depth_change", ["depth_change_ft=-500"])
