"""An FMU container of the closed loop, built by fmu_manipulation_toolbox 2.0.

One FMU (``SubmarineLoop.fmu``) embeds our three kinds of FMU as the three units of
``scenarios/depth_change_thesis.toml``: ``SubmarinePlant``, ``SteadyStateDecoupling``
and ``PlaneActuators``, wired by internal links exactly as the
scenario's connections, with the scenario's parameter values as start values.
The scenario's external signals (the depth order, the ordered pitch, the rudder
command) are the container's inputs, set by the host before each step.  It is
built with the toolbox's Python API (``AssemblyNode``), loaded and driven
through fmpy (``FMU2Slave``), 60 s at 0.01 s (the container's internal step is
the communication step), and compared with our master.

Findings (fmu_manipulation_toolbox 2.0, container runtime "V2.0"):

* ``fmpy validate`` of the container: no problem.  The container declares
  ``canGetAndSetFMUstate="false"``, so our master can run it but not roll it back
  (``--adaptive``); the embedded outputs that feed links appear as ``local``
  variables; its runtime prints "[ERROR] Solver configure...." at instantiation
  even with logging off, which is not an error.
* The container initializes its FMUs in the topological order of the links (the
  loop cut before the plant, with a warning at build time): each one gets its
  linked inputs, leaves initialization, gives its outputs.  That is what our
  master does (Gauss-Seidel order, then the exchange at t0): the compensator's
  first command is the same, where libcosim's is 0 (tests/test_ssp_libcosim.py).
* ``sequential`` mode steps the FMUs one after the other in the configuration
  order, each with the newest outputs: our master's Gauss-Seidel with the
  zero-order hold.  Over 60 s the two are identical to the last bit.
* the default (parallel, one thread) mode sets every input, steps every FMU,
  then reads every output: a Jacobi scheme in which the compensator's
  feedthrough output at t + h is computed with its inputs of t (as libcosim).
  Against our Jacobi/zoh, which re-evaluates it with the inputs of t + h, the
  depth differs by 0.14 ft (1.9e-3 of its 76 ft range); the re-enactment of
  that scheme with our initialization through our FMI layer
  (``fixed_step_like_libcosim(init="master", exchange="libcosim")``) gives the
  container's run exactly (measured difference 0).
"""
from __future__ import annotations

import logging
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from master.cosim.system import model_info
from master.scenario.simulate import run
from master.scenario.document import from_document
from master.scenario.loader import load_scenario
from tests.hosts.test_ssp_libcosim import fixed_step_like_libcosim, relative_difference  # the libcosim scheme, the metric

STOP_S = 60.0
STEP_S = 0.01
N_STEPS = int(round(STOP_S / STEP_S))


def _scenario():
    """The depth change, 60 s, every step recorded."""
    sc = load_scenario("depth_change_thesis", [f"stop_time_s={STOP_S}"])
    doc = dict(sc.document)
    doc["simulation"] = {**doc.get("simulation", {}), "record_interval_s": STEP_S}
    return from_document(doc, sc.path, sc.overrides)


def _start_text(value) -> str | bool:
    return value if isinstance(value, (bool, str)) else repr(float(value))


def build_container(scenario, fmu_dir: Path, work: Path, sequential: bool) -> tuple[Path, dict[str, str]]:
    """The container of a scenario's units (links = connections, start values =
    parameters, inputs = the signals' targets, outputs = every unit output);
    returns its path and the container port of each ``unit.variable``."""
    from fmu_manipulation_toolbox.assembly import AssemblyNode
    work.mkdir(parents=True, exist_ok=True)
    node = AssemblyNode("SubmarineLoop.fmu", step_size=STEP_S, sequential=sequential,
                        auto_link=False, auto_input=False, auto_output=False, auto_parameter=False)
    ports: dict[str, str] = {}
    for unit in scenario.units.values():
        shutil.copy(unit.fmu, work / unit.fmu.name)
        node.add_fmu(f"{unit.name}.fmu", unit.fmu.name)
        variables = model_info(unit.fmu).variables
        for name, value in {**unit.parameters, **unit.start}.items():
            text = str(variables[name].fmu_value(value)) if variables[name].type == "Integer" \
                else _start_text(value)   # a choice's name: its Integer
            node.add_start_value(f"{unit.name}.fmu", name, text)
        for var in read_model_description(str(unit.fmu)).modelVariables:
            if var.causality == "output":
                port = f"{unit.name}_{var.name}"
                node.add_output(f"{unit.name}.fmu", var.name, port)
                ports[f"{unit.name}.{var.name}"] = port
    for source, target in scenario.connections:
        (su, sv), (tu, tv) = source.split("."), target.split(".")
        node.add_link(f"{su}.fmu", sv, f"{tu}.fmu", tv)
    for target in scenario.signals:
        tu, tv = target.split(".")
        port = f"{tu}_{tv}"
        node.add_input(port, f"{tu}.fmu", tv)
        ports[target] = port
    node.make_fmu(work)
    return work / "SubmarineLoop.fmu", ports


def run_container(path: Path, scenario, ports: dict[str, str]) -> dict[str, np.ndarray]:
    """The container through fmpy: the signals set at t before each step from t
    (the zero-order hold), every output read after each step."""
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    slave = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)), modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName="loop")
    slave.instantiate(loggingOn=False)
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    in_vr = [vr[ports[t]] for t in scenario.signals]
    outputs = [n for n in ports if n not in scenario.signals]
    out_vr = [vr[ports[n]] for n in outputs]
    signals = list(scenario.signals.values())
    slave.setReal(in_vr, [s.value(0.0) for s in signals])
    slave.exitInitializationMode()
    rows = [slave.getReal(out_vr)]
    for k in range(N_STEPS):
        t = k * STEP_S
        slave.setReal(in_vr, [s.value(t) for s in signals])
        slave.doStep(t, STEP_S)
        rows.append(slave.getReal(out_vr))
    slave.terminate()
    slave.fmi2FreeInstance(slave.component)  # not fmpy's freeInstance: no dlclose of the binary
    data = np.array(rows)
    return {n: data[:, i] for i, n in enumerate(outputs)}


@pytest.fixture(scope="module")
def containers(built_fmus, tmp_path_factory) -> dict[str, tuple[Path, dict[str, str]]]:
    pytest.importorskip("fmu_manipulation_toolbox")
    logging.getLogger("fmu_manipulation_toolbox").setLevel(logging.ERROR)  # "output not connected" warnings
    sc = _scenario()
    root = tmp_path_factory.mktemp("container")
    return {mode: build_container(sc, built_fmus, root / mode, sequential=mode == "sequential")
            for mode in ("parallel", "sequential")}


@pytest.fixture(scope="module")
def container_runs(containers) -> dict[str, dict[str, np.ndarray]]:
    sc = _scenario()
    return {mode: run_container(path, sc, ports) for mode, (path, ports) in containers.items()}


def test_container_of_the_closed_loop_passes_fmpy_validate(containers):
    sc = _scenario()
    for mode, (path, ports) in containers.items():
        assert validate_fmu(str(path)) == [], mode
        md = read_model_description(str(path))
        causality = {v.name: v.causality for v in md.modelVariables}
        assert {n for n, c in causality.items() if c == "input"} == {ports[t] for t in sc.signals}
        assert sum(c == "output" for c in causality.values()) == 19  # plant 14, compensator 2, actuators 3
        assert md.coSimulation.canGetAndSetFMUstate is False  # no rollback through the container


def test_sequential_container_is_our_gauss_seidel_with_zero_order_hold(container_runs):
    res = run(_scenario(), algorithm="gauss-seidel", coupling="zoh")
    got = container_runs["sequential"]
    assert res.status == "ok" and res.time.size == N_STEPS + 1
    worst = {n: relative_difference(got[n], res[n]) for n in got}
    assert max(worst.values()) <= 1e-12, worst  # measured: 0 (identical)


def test_parallel_container_is_jacobi_reading_outputs_right_after_the_step(container_runs):
    got = container_runs["parallel"]
    res = run(_scenario(), algorithm="jacobi", coupling="zoh")
    assert res.status == "ok"
    # the same initialization as ours: the compensator's first command
    assert got["compensator.bow_plane_command_deg"][0] == res["compensator.bow_plane_command_deg"][0] < -1000.0
    # then one step more delay on the feedthrough path than our Jacobi
    depth_difference = np.max(np.abs(got["plant.depth_ft"] - res["plant.depth_ft"]))
    assert 0.01 < depth_difference < 0.3  # measured 0.144 ft
    assert relative_difference(got["plant.depth_ft"], res["plant.depth_ft"]) < 5e-3
    # exactly the scheme described: our initialization, libcosim's exchange
    scheme = fixed_step_like_libcosim(_scenario(), STEP_S, N_STEPS, init="master", exchange="libcosim")
    worst = {n: relative_difference(got[n], scheme[n]) for n in got}
    assert max(worst.values()) <= 1e-9, worst


def test_container_depth_trajectory_is_the_thesis_depth_change(container_runs):
    """Whatever the mode, the container flies the 100 ft depth change: 76 ft at
    60 s, no non-finite value."""
    for mode, got in container_runs.items():
        depth = got["plant.depth_ft"]
        assert all(math.isfinite(x) for x in depth), mode
        assert 75.0 < depth[-1] < 78.0, mode
