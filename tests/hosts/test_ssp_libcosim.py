"""SSP archives: libcosim runs our export of the depth change; our master runs SSP files.

The depth change (``scenarios/depth_change.toml``) is shortened to 60 s (the order,
the overshoot region and most of the settling; the whole test then takes seconds),
fixed step 0.01 s, and run three ways:

1. libcosim 0.11.2 (pip ``libcosimpy`` 0.0.6) from the archive written by
   ``python -m master export-ssp``, in a subprocess;
2. our master, ``algorithm="jacobi", coupling="zoh"``;
3. libcosim's fixed-step algorithm re-enacted through our FMI layer
   (:func:`fixed_step_like_libcosim`), call for call as ``fixed_step_algorithm.cpp``
   and ``slave_simulator.cpp`` of libcosim make them.

Relative difference of a signal: ``max_t |a - b| / scale`` with ``scale`` the
signal's largest magnitude over the run, at least 1 in its own unit (ft, deg,
ft/s, kn): ``|a - b| <= rtol * max(|b|, scale)`` at every sample, relative to
the size of the trajectory, so that samples near zero (a rate crossing zero)
do not blow the ratio up.

Measured (all 19 outputs of plant, compensator and actuators, every step):

* libcosim vs its re-enactment: 6e-14 at most -- libcosim runs exactly our
  system with our parameters, connections and signals;
* libcosim vs our master with Jacobi, the zero-order hold and libcosim's own
  exchange (``exchange="direct"``): 7e-14 -- within the 1e-6 asked for; and
  ``max_t |a - b| / max(1, |b|)``, the agreement every SSP host is held to
  (1e-9; Ecos in tests/test_ssp_ecos.py), 5e-12.  Two things make them one
  algorithm:

  - *initialization*: libcosim propagates initial values by N rounds of
    fmi2SetReal/fmi2GetReal in Initialization Mode, then calls
    fmi2ExitInitializationMode on every unit at once.  Our FMUs compute their
    outputs when read in Initialization Mode (``subpilot.fmi_adapter``:
    a provisional unit from the parameters and inputs set so far), so the
    compensator's first bow-plane command is the step response's first value
    (-2471 deg, actuator limiter off) in both masters (before that change,
    libcosim saw the start value 0 and ended 0.96 ft apart);
  - *exchange*: after fmi2DoStep, libcosim reads every output at once and sets
    the inputs only before the next step, so a feedthrough output at t + h is
    y(x(t + h), u(t)); our default Jacobi exchange (``"propagated"``) sets the
    inputs at t + h in propagation order before reading the outputs of units
    with feedthrough, y(x(t + h), u(t + h)): one step less delay on the
    compensator path (0.14 ft of depth apart; the FMU container's parallel mode
    is libcosim's exchange too, tests/test_fmu_container.py).
* the forced-plane run (open loop, no feedthrough anywhere): libcosim vs our
  Jacobi/zoh 1.4e-14 with either exchange (1.2e-13 of max(1, |b|)).

The libcosim tests carry the pytest marker ``hosts``; the export's parameter
sets all have the scenario's name (one name for the system: Ecos applies one
named set per run, libcosim every binding).  libcosim's processes run two at a time
(``tests/hosts/side_by_side.py``): the 60 s depth change beside the 60 s forced
planes, then the two runs of every closed loop, submitted at once.
"""
from __future__ import annotations

import json
import math
import subprocess
import sys
import textwrap
import tomllib
import zipfile
from concurrent.futures import Future
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import pytest
from tests.hosts.malloc_check import AS_A_SHELL, exit_env
from tests.hosts.side_by_side import Ahead, selected

from master import cli
from master.cosim.algorithm import Bus, run_plan
from master.cosim.plan import exchange_plan
from master.cosim.execution import _set_parameters
from master.scenario.simulate import run
from master.cosim.fmi import Fmu2Slave
from master.scenario.document import build_system, from_document
from master.scenario.loader import load_scenario
from master.cosim.signals import make_signal
from master.scenario.units import is_native, use_units
from master.scenario.ssp import OMS_NS, SSC_NS, SSD_NS, SspError, export_ssp, scenario_from_ssp

ROOT = Path(__file__).resolve().parents[2]
STOP_S = 60.0            #: shortened depth change (the full run is 400 s)
STEP_S = 0.01
N_STEPS = int(round(STOP_S / STEP_S))
SCALE_FLOOR = 1.0        #: floor of a signal's scale, in its own unit
NS = {"ssd": SSD_NS, "ssc": SSC_NS}

#: run in a subprocess: libcosim loads the archive and records every real output
#: of every unit at every step (pythonfmu FMUs run in that process's interpreter;
#: it leaves normally: its return code is part of the test)
LIBCOSIM_RUNNER = textwrap.dedent("""
    import json, os, sys
    from libcosimpy.CosimEnums import CosimVariableCausality, CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    ssp, stop, step, out = sys.argv[1], float(sys.argv[2]), float(sys.argv[3]), sys.argv[4]
    n = int(round(stop / step))
    log_output_level(CosimLogLevel.WARNING)
    execution = CosimExecution.from_ssp_file(ssp, step_size=int(round(step * 1e9)))
    observer = CosimObserver.create_time_series(buffer_size=n + 10)
    execution.add_observer(observer)
    series = []
    for info in execution.slave_infos():
        for v in execution.slave_variables(info.index):
            if v.causality == CosimVariableCausality.OUTPUT.value and v.type == CosimVariableType.REAL.value:
                observer.start_time_series(info.index, v.reference, CosimVariableType.REAL)
                series.append((info.name.decode() + "." + v.name.decode(), info.index, v.reference))
    ok = execution.simulate_until(int(round(stop * 1e9)))
    result = {"ok": bool(ok), "status": execution.status().state, "data": {}}
    for name, index, ref in series:
        # libcosimpy 0.0.6 trims the samples by counting step numbers equal to 0,
        # so step 0 is read on its own (count 2 -> 1 sample), then steps 1..n
        t0, _, first = observer.time_series_real_samples(index, ref, 0, 2)
        times, _, rest = observer.time_series_real_samples(index, ref, 1, n)
        result["data"][name] = list(first) + list(rest)
        result["time"] = [x * 1e-9 for x in list(t0) + list(times)]
    with open(out, "w") as f:
        json.dump(result, f)
""")


def relative_difference(a: np.ndarray, b: np.ndarray) -> float:
    """``max_t |a - b| / scale``, ``scale = max(max_t |b|, SCALE_FLOOR)`` (module doc)."""
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))) / max(float(np.max(np.abs(b))), SCALE_FLOOR))


def pointwise_difference(a: np.ndarray, ref: np.ndarray) -> float:
    """``max_t |a - ref| / max(1, |ref|)``: the agreement every SSP host is held to
    against our master's matching run (1e-9; tests/test_ssp_ecos.py too)."""
    a, ref = np.asarray(a), np.asarray(ref)
    return float(np.max(np.abs(a - ref) / np.maximum(1.0, np.abs(ref))))


def fixed_step_like_libcosim(scenario, step_s: float, n_steps: int, init: str = "libcosim",
                             exchange: str = "libcosim") -> dict[str, np.ndarray]:
    """Every output of every unit at every step, the system run with the FMI calls
    of libcosim's ``fixed_step_algorithm`` (``init``/``exchange`` = "libcosim"), or
    with our master's initialization and Jacobi exchange ("master").

    libcosim: start values in the instantiated state; setupExperiment,
    enterInitializationMode, get all outputs; N rounds (N = number of units) of
    "set the inputs transferred last round (none in the first), get the outputs",
    then transfer; set, exitInitializationMode, get, transfer.  A step: every unit
    sets its transferred inputs, steps from t, gets its outputs; then the
    transfer.  Our master: leave initialization in the Gauss-Seidel order, then
    the exchange at t0 in propagation order (inputs set before the outputs of
    feedthrough units are read); a step: every unit steps, then that exchange
    at t + h.
    """
    system = build_system(scenario)
    t0 = scenario.start_time_s
    slaves = {}
    for name, unit in system.units.items():
        slave = Fmu2Slave(name, unit.fmu, unit.info.model_description)
        slave.instantiate()
        _set_parameters(slave, system, name)
        slave.setup_experiment(t0, t0 + n_steps * step_s)
        slave.enter_initialization_mode()
        slaves[name] = slave
    bus = Bus(system, slaves, scenario.signals, coupling="zoh")
    at_point = exchange_plan("zoh", "propagated", bus.propagation, bus.repull)
    ports = list(bus.ports.values())
    # pull() reads the outputs buffer Y: setting every unit before any get is
    # libcosim's "transfer after the round, set before the next call"
    bus.sample_signals(t0)  # the scenario's own signals, if any: set by the host at each point
    if init == "libcosim":
        for p in ports:
            bus.get_outputs(p, t0)
        for round_ in range(len(ports)):
            if round_ > 0:
                for p in ports:
                    bus.set_inputs(p, t0)
            for p in ports:
                bus.get_outputs(p, t0)
        for p in ports:
            bus.set_inputs(p, t0)
        for p in ports:
            p.slave.exit_initialization_mode()
            bus.get_outputs(p, t0)
    else:
        for p in bus.gauss_seidel:
            bus.set_inputs(p, t0)
            p.slave.exit_initialization_mode()
            bus.get_outputs(p, t0)
        run_plan(bus, at_point, t0, 0.0)   # the exchange at t0
    rows = [bus.y.copy()]
    for k in range(n_steps):
        t = t0 + k * step_s
        if exchange == "libcosim":
            bus.sample_signals(t)
            for p in ports:
                bus.set_inputs(p, t)
            for p in ports:
                assert p.do_step(p.component, t, step_s, 1) == 0
                bus.get_outputs(p, t + step_s)
        else:
            for p in bus.propagation:
                assert p.do_step(p.component, t, step_s, 1) == 0
            run_plan(bus, at_point, t + step_s, 0.0)   # the exchange at t + h
        rows.append(bus.y.copy())
    for slave in slaves.values():
        slave.terminate()
        slave.free_instance()
    data = np.array(rows)
    return {name: data[:, i] for i, name in enumerate(bus.output_names)}


# -- fixtures ------------------------------------------------------------------------------
def export(name: str, stop_s: float, out: Path, units: str = "python") -> Path:
    """``python -m master export-ssp NAME --set stop_time_s=STOP_S --units UNITS --out OUT``."""
    assert cli.main(["export-ssp", name, "--set", f"stop_time_s={stop_s}", "--units", units, "--out", str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def depth_change_ssp(built_fmus, tmp_path_factory) -> Path:
    """``python -m master export-ssp depth_change --set stop_time_s=60 --out ...``."""
    return export("depth_change", STOP_S, tmp_path_factory.mktemp("ssp") / "depth_change.ssp")


def run_libcosim(ssp: Path, tmp: Path, stop_s: float = STOP_S, env: dict[str, str] | None = None) -> dict:
    """libcosim runs an archive for ``stop_s`` at STEP_S in a subprocess, which must
    exit with 0: ``{"time": array, "data": {"unit.output": array}}`` at every step."""
    pytest.importorskip("libcosimpy")
    script, out = tmp / "run_libcosim.py", tmp / f"{ssp.stem}.json"
    script.write_text(LIBCOSIM_RUNNER)
    proc = subprocess.run([sys.executable, str(script), str(ssp), str(stop_s), str(STEP_S), str(out)],
                          cwd=ROOT, capture_output=True, text=True, timeout=300, env=env, **AS_A_SHELL)
    assert proc.returncode == 0 and out.is_file(), proc.stdout + proc.stderr
    result = json.loads(out.read_text())
    assert result["ok"], proc.stderr
    result["time"] = np.array(result["time"])
    result["data"] = {k: np.array(v) for k, v in result["data"].items()}
    return result


@pytest.fixture(scope="module")
def libcosim_runs(request, depth_change_ssp, host_pool, tmp_path_factory) -> Ahead:
    """``name -> (archive, future of its run_libcosim)``: the runs of STOP_S, side by
    side: the depth change, and the forced planes when their test runs."""
    root = tmp_path_factory.mktemp("libcosim")

    def submit(name: str) -> tuple[Path, Future]:
        work = root / name
        work.mkdir()
        ssp = depth_change_ssp if name == "depth_change" else export(name, STOP_S, work / f"{name}.ssp")
        return ssp, host_pool.submit(run_libcosim, ssp, work)
    forced = selected(request, "test_libcosim_matches_our_jacobi_zoh_where_no_output_has_feedthrough")
    return Ahead(submit, ["depth_change"] + ["forced_planes"] * len(forced))


@pytest.fixture(scope="module")
def libcosim_result(libcosim_runs) -> dict:
    """libcosim's run of the depth change (STOP_S)."""
    return libcosim_runs["depth_change"][1].result()


def master_run(name: str, algorithm: str = "jacobi", coupling: str = "zoh", exchange: str = "propagated"):
    """Our master: a shipped scenario shortened to STOP_S, every step recorded."""
    sc = load_scenario(name, [f"stop_time_s={STOP_S}"])
    doc = dict(sc.document)
    doc["simulation"] = {**doc.get("simulation", {}), "record_interval_s": STEP_S}
    return run(from_document(doc, sc.path, sc.overrides), algorithm=algorithm, coupling=coupling, step_s=STEP_S,
               exchange=exchange)


@pytest.fixture(scope="module")
def master_jacobi_zoh(built_fmus):
    """Our master: the depth change, Jacobi, zero-order hold, every step recorded."""
    return master_run("depth_change")


def _compared(result) -> list[str]:
    """The outputs of plant, compensator and actuators (not the signal generators)."""
    return sorted(n for n in result["data"] if not n.startswith("sig_"))


# -- the export ------------------------------------------------------------------------------
def test_export_is_a_schema_valid_ssp_archive_with_the_scenario(depth_change_ssp):
    from fmpy.ssp.ssd import read_ssd  # validates against the normative SSP 1.0 schema
    ssd = read_ssd(str(depth_change_ssp))
    sc = load_scenario("depth_change", [f"stop_time_s={STOP_S}"])
    generators = {f"sig_{t.replace('.', '_')}" for t in sc.signals}
    assert {e.name for e in ssd.system.elements} == set(sc.units) | generators
    with zipfile.ZipFile(depth_change_ssp) as z:
        assert sorted(z.namelist()) == ["SystemStructure.ssd", "resources/PlaneActuators.fmu",
                                        "resources/SignalGenerator.fmu", "resources/SteadyStateDecoupling.fmu",
                                        "resources/SubmarinePlant.fmu"]
        root = ET.fromstring(z.read("SystemStructure.ssd"))
    conns = {(c.get("endElement"), c.get("endConnector")): (c.get("startElement"), c.get("startConnector"))
             for c in root.iterfind(".//ssd:Connection", NS)}
    for source, target in sc.connections:
        assert conns[tuple(target.split("."))] == tuple(source.split("."))
    assert conns[("compensator", "ordered_depth_ft")] == ("sig_compensator_ordered_depth_ft", "y_ft")
    assert conns[("actuators", "rudder_command_deg")] == ("sig_actuators_rudder_command_deg", "y_deg")
    assert len(conns) == len(sc.connections) + len(sc.signals)
    assert root.find(".//ssd:Connection/ssc:LinearTransformation", NS) is None  # no unit differs here

    def bound(component):
        el = root.find(f".//ssd:Component[@name='{component}']", NS)
        return {p.get("name"): next(iter(p)).get("value")
                for p in el.iterfind(".//{http://ssp-standard.org/SSP1/SystemStructureParameterValues}Parameter")}
    # the physical boat starts submerged at 400 ft (scenarios/depth_change.toml)
    # kind step = 1, trim_mode neutral = 0: no String anywhere (OMSimulator imports none)
    assert bound("sig_compensator_ordered_depth_ft") == {"kind": "1", "time_s": "0.0", "initial": "400.0",
                                                         "final": "500.0"}
    assert bound("plant")["command_speed_kn"] == "11.0" and bound("plant")["trim_mode"] == "0"
    assert bound("compensator")["limit_speed_source"] == "0"
    assert not [el for el in root.iter() if el.tag.endswith("}String")]
    assert bound("actuators") == {"limiter_on": "true", "speed_schedule_on": "true", "max_angle_deg": "35.0",
                                  "command_limit_on": "true", "rate_limit_deg_s": "52.5"}   # the physical actuator
    # one parameter-set name for the whole system, the scenario's: Ecos applies one
    # named set per run (tests/test_ssp_ecos.py), libcosim every binding
    sets = list(root.iter("{http://ssp-standard.org/SSP1/SystemStructureParameterValues}ParameterSet"))
    assert len(sets) == len(sc.units) + len(sc.signals) and {s.get("name") for s in sets} == {"depth_change"}
    experiment = root.find("ssd:DefaultExperiment", NS)
    assert float(experiment.get("stopTime")) == STOP_S
    fixed = experiment.find(".//{http://opensimulationplatform.com/SSP/OSPAnnotations}FixedStepAlgorithm")
    assert float(fixed.get("baseStepSize")) == STEP_S
    # OMSimulator: the system's first annotation says weakly coupled, fixed step (Model::getSystemType
    # reads the first ssc:Annotation only); nothing at the root but the system, units and experiment
    first = root.find("ssd:System/ssd:Annotations/ssc:Annotation", NS)
    assert first.get("type") == "org.openmodelica"
    master = first.find(f"{{{OMS_NS}}}Annotations/{{{OMS_NS}}}SimulationInformation/{{{OMS_NS}}}FixedStepMaster")
    assert master.get("description") == "oms-ma" and float(master.get("stepSize")) == STEP_S
    assert [child.tag.rpartition("}")[2] for child in root] == ["System", "Units", "DefaultExperiment"]
    types = [a.get("type") for a in root.iterfind("ssd:System/ssd:Annotations/ssc:Annotation", NS)]
    assert types == ["org.openmodelica", "org.subpilot.scenario"]
    with zipfile.ZipFile(depth_change_ssp) as z:
        prefixes = z.read("SystemStructure.ssd").decode()
    assert "<oms:FixedStepMaster" in prefixes and "<ssc:Annotation" in prefixes   # pugixml: literal prefixes


def test_an_archive_with_our_annotation_at_the_root_still_reads(depth_change_ssp, tmp_path):
    """Exports before the annotation moved onto the system carried it at the SSD's root."""
    with zipfile.ZipFile(depth_change_ssp) as z:
        files = {n: z.read(n) for n in z.namelist()}
    root = ET.fromstring(files["SystemStructure.ssd"])
    system_annotations = root.find("ssd:System/ssd:Annotations", NS)
    ours = system_annotations.find("ssc:Annotation[@type='org.subpilot.scenario']", NS)
    system_annotations.remove(ours)
    ET.SubElement(root, f"{{{SSD_NS}}}Annotations").append(ours)
    old = tmp_path / "old.ssp"
    with zipfile.ZipFile(old, "w") as z:
        for name, data in files.items():
            z.writestr(name, ET.tostring(root, encoding="UTF-8", xml_declaration=True)
                       if name == "SystemStructure.ssd" else data)
    new, back = scenario_from_ssp(depth_change_ssp), scenario_from_ssp(old)
    assert (back.name, back.algorithm, back.coupling, back.record_interval_s, back.metrics) == \
        (new.name, new.algorithm, new.coupling, new.record_interval_s, new.metrics)
    assert back.signal_specs == new.signal_specs


def test_signal_generator_is_the_master_signal_for_every_kind():
    """subpilot.signal_generator (inside the FMU) and master.signals (the master's
    own signals) agree exactly, jumps within 1e-9 s of their time included."""
    from subpilot.signal_generator import SignalGenerator, breakpoint_parameters
    specs = [
        {"kind": "constant", "value": -3.5},
        {"kind": "step", "time_s": 2.0, "initial": 1.0, "final": 101.0},
        {"kind": "pulse", "value": 20.0, "start_s": 1.0, "duration_s": 3.3, "base": -1.0},
        {"kind": "piecewise", "times_s": [0.5, 1.0, 1.0, 4.0], "values": [1.0, 2.0, 5.0, -3.0]},
        {"kind": "piecewise", "times_s": [0.5, 1.0, 1.0, 4.0], "values": [1.0, 2.0, 5.0, -3.0],
         "interpolation": "linear"},
        {"kind": "sine", "amplitude": 15.0, "omega_rad_s": 0.1, "phase_rad": 0.3, "offset": 2.0, "start_s": 1.5},
    ]
    times = sorted({k * 0.01 for k in range(600)} | {b + d for b in (0.5, 1.0, 1.5, 2.0, 4.0, 4.3)
                                                     for d in (-2e-9, -5e-10, 0.0, 5e-10, 2e-9)})
    for spec in specs:
        signal = make_signal(spec)
        kwargs = {k: v for k, v in spec.items() if k not in ("times_s", "values")}
        if "times_s" in spec:
            kwargs.update(breakpoint_parameters(spec["times_s"], spec["values"]))
        unit = SignalGenerator(**kwargs)
        for t in times:
            assert unit.outputs(t, []) == [signal.value(t)] * len(SignalGenerator.OUTPUTS), (spec, t)
        assert unit.breakpoints == signal.breakpoints
    for bad in ({"kind": "ramp"}, {"kind": "pulse", "duration_s": -1.0}, {"kind": "piecewise", "breakpoints": 0},
                {"kind": "piecewise", "breakpoints": 2, "time_1_s": 1.0, "time_2_s": 0.0},
                {"breakpoints": 17}, {"breakpoints": 1.5}, {"time_1_s": math.inf},
                {"value": math.nan}, {"interpolation": "cubic"}):
        with pytest.raises(ValueError):
            SignalGenerator(**bad)
    with pytest.raises(ValueError):
        breakpoint_parameters([0.0] * 17, [0.0] * 17)


def _all_kinds_doc() -> dict:
    """The depth change, 10 s, with a piecewise-linear depth order, a sine pitch
    order and a rudder pulse (its own signals are the step and the constant)."""
    doc = json.loads(json.dumps(load_scenario("depth_change").document))
    doc["parameters"]["stop_time_s"] = 10.0
    doc["signals"] = {
        "compensator.ordered_depth_ft": {"kind": "piecewise", "times_s": [0.0, 2.0, 8.0],
                                         "values": [0.0, 5.0, 10.0], "interpolation": "linear"},
        "compensator.ordered_pitch_deg": {"kind": "sine", "amplitude": 1.0, "omega_rad_s": 0.5, "start_s": 3.0},
        "actuators.rudder_command_deg": {"kind": "pulse", "value": 5.0, "start_s": 1.0, "duration_s": 4.0},
    }
    return doc


def test_every_signal_kind_travels_as_a_signal_generator_and_back(built_fmus, tmp_path):
    sc = from_document(_all_kinds_doc(), ROOT / "scenarios" / "depth_change.toml")
    path = export_ssp(sc, tmp_path / "kinds.ssp")
    back = scenario_from_ssp(path)
    assert back.signal_specs == {t: {"kind": s["kind"], **_full_spec(s)} for t, s in sc.signal_specs.items()}
    assert sorted(back.connections) == sorted(sc.connections)
    assert {n: (u.fmu.name, u.parameters, u.start) for n, u in back.units.items()} == \
        {n: (u.fmu.name, u.parameters, u.start) for n, u in sc.units.items()}
    # the SignalGenerator FMU itself, as units of our master, gives the same run
    as_units = scenario_from_ssp(path, generators_as_signals=False)
    assert sum(u.fmu.name == "SignalGenerator.fmu" for u in as_units.units.values()) == len(sc.signals)
    a = run(sc, algorithm="jacobi", coupling="zoh")
    b = run(as_units, algorithm="jacobi", coupling="zoh")
    assert a.status == b.status == "ok"
    for name in a.names:
        if name in b:
            assert np.array_equal(a[name], b[name]), name


def _full_spec(spec: dict) -> dict:
    """A signal table with every key of its kind (the defaults filled in), as the
    archive carries it."""
    from master.cosim.signals import signal_keys
    defaults = {"base": 0.0, "interpolation": "hold", "phase_rad": 0.0, "offset": 0.0, "start_s": 0.0}
    return {k: spec.get(k, defaults.get(k)) for k in signal_keys(spec["kind"])[1:]}


def test_unit_conversions_travel_as_linear_transformations(built_fmus, tmp_path):
    """Where the master converts (kn -> ft/s here), the connection carries the same
    factor with suppressUnitConversion (SSP 1.0: instead of, not in addition to,
    the tool's own conversion); reading it back accepts only that conversion."""
    doc = json.loads(json.dumps(load_scenario("depth_change").document))
    doc["parameters"]["stop_time_s"] = 10.0
    doc["connections"]["compensator.speed_fps"] = "plant.speed_kn"
    sc = from_document(doc, ROOT / "scenarios" / "depth_change.toml")
    factor = next(c.factor for c in build_system(sc).connections if c.target == "compensator.speed_fps")
    assert factor == pytest.approx(6080.0 / 3600.0, rel=1e-12)
    path = export_ssp(sc, tmp_path / "kn.ssp")
    with zipfile.ZipFile(path) as z:
        root = ET.fromstring(z.read("SystemStructure.ssd"))
    conn = root.find(".//ssd:Connection[@endConnector='speed_fps'][@endElement='compensator']", NS)
    assert conn.get("suppressUnitConversion") == "true"
    assert float(conn.find("ssc:LinearTransformation", NS).get("factor")) == factor
    assert sorted(scenario_from_ssp(path).connections) == sorted(sc.connections)
    units = {u.get("name"): u.find("ssc:BaseUnit", NS).attrib for u in root.iterfind("ssd:Units/ssc:Unit", NS)}
    assert units["ft"] == {"m": "1", "factor": "0.3048"} and units["kn"]["s"] == "-1"
    # another factor is not the master's conversion: refused
    conn.find("ssc:LinearTransformation", NS).set("factor", "2.0")
    tampered = tmp_path / "tampered.ssp"
    with zipfile.ZipFile(path) as src, zipfile.ZipFile(tampered, "w") as dst:
        for item in src.namelist():
            data = ET.tostring(root, encoding="UTF-8", xml_declaration=True) if item.endswith(".ssd") \
                else src.read(item)
            dst.writestr(item, data)
    with pytest.raises(SspError, match="not the unit conversion"):
        scenario_from_ssp(tampered)


# -- our master runs SSP files ----------------------------------------------------------------
def test_run_accepts_an_ssp_file_and_reproduces_the_scenario(depth_change_ssp, tmp_path):
    """``python -m master run FILE.ssp``: our own export runs exactly as its TOML
    scenario, in the scenario's own algorithm (Gauss-Seidel, midpoint hold), the
    signals being sampled by the master again."""
    from master.outputs.files import read_csv, time_decimals, time_texts
    out = tmp_path / "run"
    assert cli.main(["run", str(depth_change_ssp), "--out", str(out), "--no-plots", "--quiet"]) == 0
    names, data = read_csv(out / "results.csv")
    sc = load_scenario("depth_change", [f"stop_time_s={STOP_S}"])
    ref = run(sc)
    assert ref.status == "ok" and data.shape == (ref.time.size, len(ref.names) + 1)
    # results.csv writes each time as the exact decimal of its grid point (0.7, not 70 * 0.01)
    assert np.array_equal(data[:, 0], [float(t) for t in time_texts(ref.time.tolist(), time_decimals(ref))])
    assert np.allclose(data[:, 0], ref.time, rtol=0, atol=1e-9)
    assert np.array_equal(data[:, 1:], ref.data)
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "ok" and metrics["max_bow_plane_deg"] is not None
    # overrides work on archives too
    short = load_scenario(str(depth_change_ssp), ["stop_time_s=5", "compensator.K1=1.0"])
    assert short.stop_time_s == 5.0 and short.units["compensator"].parameters["K1"] == 1.0


def _write_ssp(path: Path, ssd: str, files: dict[str, bytes | Path]) -> Path:
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("SystemStructure.ssd", ssd)
        for name, content in files.items():
            z.writestr(name, content.read_bytes() if isinstance(content, Path) else content)
    return path


FOREIGN_SSD = """<?xml version="1.0" encoding="UTF-8"?>
<SystemStructureDescription xmlns="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:c="http://ssp-standard.org/SSP1/SystemStructureCommon" version="1.0" name="forced_actuator">
  <System name="forced_actuator">
    <Elements>
      <Component name="source" source="resources/SignalGenerator.fmu">
        <Connectors><Connector name="y_deg" kind="output"><c:Real unit="deg"/></Connector></Connectors>
        <ParameterBindings><ParameterBinding source="resources/forcing.ssv"/></ParameterBindings>
      </Component>
      <Component name="actuator" source="resources/PlaneActuator.fmu">
        <Connectors>
          <Connector name="command_deg" kind="input"><c:Real unit="deg"/></Connector>
          <Connector name="speed_fps" kind="input"><c:Real unit="ft/s"/></Connector>
          <Connector name="angle_deg" kind="output"><c:Real unit="deg"/></Connector>
        </Connectors>
        <ParameterBindings><ParameterBinding><ParameterValues>
          <v:ParameterSet xmlns:v="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0"
              name="actuator"><v:Parameters>
            <v:Parameter name="limiter_on"><v:Boolean value="true"/></v:Parameter>
            <v:Parameter name="max_angle_deg"><v:Real value="10" unit="deg"/></v:Parameter>
          </v:Parameters></v:ParameterSet>
        </ParameterValues></ParameterBinding></ParameterBindings>
      </Component>
    </Elements>
    <Connections>
      <Connection startElement="source" startConnector="y_deg" endElement="actuator" endConnector="command_deg"/>
    </Connections>
  </System>
  <DefaultExperiment startTime="0" stopTime="30"/>
</SystemStructureDescription>
"""

FOREIGN_SSV = """<?xml version="1.0" encoding="UTF-8"?>
<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0"
    name="forcing"><ssv:Parameters>
  <ssv:Parameter name="kind"><ssv:String value="sine"/></ssv:Parameter>
  <ssv:Parameter name="amplitude"><ssv:Real value="15"/></ssv:Parameter>
  <ssv:Parameter name="omega_rad_s"><ssv:Real value="0.5"/></ssv:Parameter>
</ssv:Parameters></ssv:ParameterSet>
"""


def test_an_ssp_system_made_elsewhere_runs_in_our_master(built_fmus, tmp_path):
    """Another tool's archive: default namespace, parameters inline and in an .ssv
    file, an input without connection (it keeps the FMU's start value, explicitly),
    no step given (0.01 s)."""
    from fmpy.ssp.ssd import read_ssd
    files = {"resources/SignalGenerator.fmu": built_fmus / "SignalGenerator.fmu",
             "resources/PlaneActuator.fmu": built_fmus / "PlaneActuator.fmu", "resources/forcing.ssv": FOREIGN_SSV}
    path = _write_ssp(tmp_path / "foreign.ssp", FOREIGN_SSD, files)
    read_ssd(str(path))  # schema-valid
    sc = load_scenario(str(path))
    assert sc.name == "forced_actuator" and sc.stop_time_s == 30.0 and sc.step_s == 0.01
    assert sc.signal_specs == {"actuator.command_deg": {"kind": "sine", "amplitude": 15.0, "omega_rad_s": 0.5,
                                                        "phase_rad": 0.0, "offset": 0.0, "start_s": 0.0}}
    actuator = sc.units["actuator"]
    assert actuator.parameters == {"limiter_on": True, "max_angle_deg": 10.0}
    assert actuator.start == {"speed_fps": 0.0}  # the FMU's start value, made explicit
    res = run(sc)
    assert res.status == "ok"
    angle = res["actuator.angle_deg"]
    assert np.max(np.abs(angle)) == pytest.approx(10.0)  # clamped at max_angle_deg
    assert np.max(angle) > 9.9 and np.min(angle) < -9.9

    # what the master does not run is refused, saying what
    bad = {
        "nested system": FOREIGN_SSD.replace("<Elements>", "<Elements><System name='sub'/>"),
        "system-level connector": FOREIGN_SSD.replace(
            "<Elements>", "<Connectors><Connector name='u' kind='input'><c:Real/></Connector></Connectors><Elements>"),
        "unknown connector": FOREIGN_SSD.replace('startConnector="y_deg"', 'startConnector="y_rad"'),
        "transformation": FOREIGN_SSD.replace(
            'endConnector="command_deg"/>',
            'endConnector="command_deg"><c:LinearTransformation factor="2"/></Connection>'),
    }
    for what, text in bad.items():
        with pytest.raises(SspError):
            load_scenario(str(_write_ssp(tmp_path / f"bad_{what.replace(' ', '_')}.ssp", text, files)))


# -- libcosim -------------------------------------------------------------------------------
@pytest.mark.hosts
def test_libcosim_runs_the_export_exactly_as_its_fixed_step_algorithm_prescribes(depth_change_ssp, libcosim_result):
    """libcosim gives, to 1e-9 relative (measured 6e-14), what its documented
    fixed-step algorithm does with our FMUs, parameters, connections and signals."""
    assert np.allclose(libcosim_result["time"], np.arange(N_STEPS + 1) * STEP_S, rtol=0, atol=1e-12)
    sc = scenario_from_ssp(depth_change_ssp, generators_as_signals=False)
    ours = fixed_step_like_libcosim(sc, STEP_S, N_STEPS)
    compared = _compared(libcosim_result)
    assert len(compared) == 19
    worst = {n: relative_difference(libcosim_result["data"][n], ours[n]) for n in compared}
    assert max(worst.values()) <= 1e-9, worst


@pytest.mark.hosts
def test_libcosim_against_our_jacobi_zoh_differs_only_by_its_documented_algorithm(
        depth_change_ssp, libcosim_result, master_jacobi_zoh):
    """libcosim vs our Jacobi with the zero-order hold and our default
    ("propagated") exchange: not 1e-6, by the one step of delay of libcosim's
    exchange on the feedthrough path (module doc).  Re-enacted with our
    initialization and exchange, the same calls reproduce our master to 1e-12."""
    res = master_jacobi_zoh
    assert res.status == "ok" and res.time.size == N_STEPS + 1
    lc = libcosim_result["data"]
    compared = _compared(libcosim_result)
    versus_master = {n: relative_difference(lc[n], res[n]) for n in compared}
    print("\nlibcosim vs master (jacobi, zoh), max relative difference:")
    for n in compared:
        print(f"  {n:40s} {versus_master[n]:.2e}   max |diff| {np.max(np.abs(lc[n] - res[n])):.3g}")
    # the size of the difference: the exchange's delay alone (0.14 ft measured)
    assert 0.01 < np.max(np.abs(lc["plant.depth_ft"] - res["plant.depth_ft"])) < 0.3

    sc = scenario_from_ssp(depth_change_ssp, generators_as_signals=False)
    ours = fixed_step_like_libcosim(sc, STEP_S, N_STEPS, init="master", exchange="master")
    assert max(relative_difference(ours[n], res[n]) for n in compared) <= 1e-12
    # with our initialization but libcosim's exchange, what remains is the one
    # step of delay on the feedthrough path (0.14 ft measured)
    mixed = fixed_step_like_libcosim(sc, STEP_S, N_STEPS, init="master", exchange="libcosim")
    remaining = np.max(np.abs(mixed["plant.depth_ft"] - res["plant.depth_ft"]))
    assert 0.01 < remaining < 0.3
    print(f"  depth, our initialization + libcosim's exchange: max |diff| {remaining:.3g} ft")


@pytest.mark.hosts
def test_libcosim_matches_our_master_in_its_own_jacobi_exchange(libcosim_result, built_fmus):
    """The depth change (the compensator has direct feedthrough) run by libcosim
    from our SSP export and by our master with Jacobi, the zero-order hold and
    libcosim's exchange (``exchange="direct"``: outputs read straight after
    fmi2DoStep, inputs set before the next step), same step: 1e-6 relative
    required.  Both initialize alike because our FMUs compute their outputs when
    read in Initialization Mode, as libcosim does to propagate start values."""
    res = master_run("depth_change", exchange="direct")
    assert res.status == "ok" and res.time.size == N_STEPS + 1
    lc = libcosim_result["data"]
    compared = _compared(libcosim_result)
    worst = {n: relative_difference(lc[n], res[n]) for n in compared}
    pointwise = {n: pointwise_difference(lc[n], res[n]) for n in compared}
    print("\nlibcosim vs master (jacobi, zoh, direct exchange), max relative difference:",
          f"{max(worst.values()):.2e}; max |d| / max(1, |ref|): {max(pointwise.values()):.2e}")
    assert max(worst.values()) <= 1e-6, worst
    assert max(pointwise.values()) <= 1e-9, pointwise


@pytest.mark.hosts
def test_libcosim_matches_our_jacobi_zoh_where_no_output_has_feedthrough(libcosim_runs):
    """The open-loop forced-plane run (Tables 03-05: the stern plane at
    15 deg sin(0.1 t) on the non-linear and the linear plant, four sine
    generators) has no unit with direct feedthrough, so libcosim's fixed-step
    algorithm and our Jacobi with the zero-order hold are the same algorithm:
    1e-6 relative required, 1.4e-14 measured."""
    res = master_run("forced_planes")
    direct = master_run("forced_planes", exchange="direct")  # the same run: no feedthrough anywhere
    lc = libcosim_runs["forced_planes"][1].result()
    assert res.status == "ok" and lc["time"].size == res.time.size
    compared = _compared(lc)
    assert {n.split(".")[0] for n in compared} == {"plant", "linear_plant"}
    worst = {n: relative_difference(lc["data"][n], res[n]) for n in compared}
    assert max(worst.values()) <= 1e-6, worst
    assert np.array_equal(direct.data, res.data)
    pointwise = {n: pointwise_difference(lc["data"][n], res[n]) for n in compared}
    print(f"\nforced planes, libcosim vs master (jacobi, zoh, direct): max |d| / max(1, |ref|) "
          f"{max(pointwise.values()):.2e}")
    assert max(pointwise.values()) <= 1e-9, pointwise


CLOSED_LOOP = sorted(p.stem for p in (ROOT / "scenarios").glob("*.toml")
                     if "compensator" in tomllib.loads(p.read_text(encoding="utf-8")).get("units", {}))
SHORT_S = 5.0   #: each closed-loop scenario in libcosim: long enough to step every unit through the order
#: the closed loops run on native units too (``export-ssp NAME --units native``: every unit
#: and the signals by native twins, no Python in libcosim's process), as ``NAME@native``
NATIVE_LOOPS = ("depth_change", "jammed_stern_plane")


@pytest.fixture(scope="module")
def closed_loop_runs(request, built_fmus, host_pool, tmp_path_factory) -> Ahead:
    """``name -> (archive, [future of run_libcosim])``: each selected closed-loop scenario
    exported at SHORT_S and run by libcosim twice (``exit_env(0)``: under glibc's heap
    checks, ``exit_env(1)``: as a user runs it), every run submitted to the session's
    pool at once."""
    root = tmp_path_factory.mktemp("closed_loops")

    def submit(case: str) -> tuple[Path, list[Future]]:
        name, _, units = case.partition("@")
        work = root / case.replace("@", "_")
        work.mkdir()
        ssp = export(name, SHORT_S, work / f"{name}.ssp", units or "python")
        runs = []
        for i in range(2):
            where = work / f"run{i}"
            where.mkdir()
            runs.append(host_pool.submit(run_libcosim, ssp, where, SHORT_S, exit_env(i)))
        return ssp, runs
    return Ahead(submit, selected(request, "test_libcosim_runs_every_closed_loop_export_and_exits_normally", "name"))


@pytest.mark.hosts
@pytest.mark.parametrize("name", CLOSED_LOOP + [f"{n}@native" for n in NATIVE_LOOPS])
def test_libcosim_runs_every_closed_loop_export_and_exits_normally(name, closed_loop_runs, built_fmus):
    """Every shipped closed-loop scenario, exported and run by libcosim in a process
    that exits normally (twice, side by side: once under glibc's heap checks, once as
    a user runs it), equals our master's Jacobi, zero-order-hold, direct-exchange run
    to |d| <= 1e-9 max(1, |ref|); ``NAME@native``: the export of ``--units native``
    (every component a native twin, SignalGeneratorNative included) against our master's
    run on the same native units."""
    scenario, _, units = name.partition("@")
    sc = load_scenario(scenario, [f"stop_time_s={SHORT_S}"])
    doc = dict(sc.document)
    doc["simulation"] = {**doc.get("simulation", {}), "record_interval_s": STEP_S}
    resolved = from_document(doc, sc.path, sc.overrides)
    if units:
        choices = use_units(resolved, units, built_fmus)
        assert all(is_native(c.runs) for c in choices), choices
        with zipfile.ZipFile(closed_loop_runs[name][0]) as z:
            fmus = sorted(n for n in z.namelist() if n.endswith(".fmu"))
        assert fmus and all(is_native(Path(n).stem) for n in fmus), fmus
    ref = run(resolved, algorithm="jacobi", coupling="zoh", step_s=STEP_S, exchange="direct")
    assert ref.status == "ok"
    for job in closed_loop_runs[name][1]:
        lc = job.result()
        compared = [n for n in _compared(lc) if n in ref.names]
        assert len(compared) >= 5, compared
        worst = max(pointwise_difference(lc["data"][n], ref[n]) for n in compared)
        assert worst <= 1e-9, (name, worst)
