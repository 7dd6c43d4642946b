"""Every pythonfmu FMU of the build: FMI 2.0 compliance and equality with the model code.

These tests load the FMUs through fmpy, in this process (as the master does), and
compare them with the plain-Python units of :mod:`subpilot.registry`.
"""
from __future__ import annotations

import math
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi1 import FMICallException
from master.cosim.system import model_info
from fmpy.validation import validate_fmu

import subpilot
from subpilot.registry import UNITS

PYTHON_FMUS = sorted(UNITS)
#: the native twins build.py makes (its NATIVE_FMUS; tests/subpilot/test_native_units.py holds them equal)
NATIVE_FMUS = ["SubmarinePlantNative", "LinearPlantNative", "PlaneActuatorNative", "PlaneActuatorsNative",
               "SteadyStateDecouplingNative", "TotalDecouplingNative",
               "DesignedCompensatorNative", "SignalGeneratorNative", "ZigZagNative", "JamRecoveryNative"]
#: their FMI 3.0 builds (build.py's NATIVE3_FMUS)
NATIVE3_FMUS = [f"{name}3" for name in NATIVE_FMUS]
ALL_FMUS = PYTHON_FMUS + NATIVE_FMUS  #: every FMI 2.0 FMU build.py makes
BUILT_FMUS = ALL_FMUS + NATIVE3_FMUS  #: everything build.py makes


def _free(slave) -> None:
    """fmi2FreeInstance without unloading the binary: fmpy's freeInstance also
    dlcloses it, and pythonfmu leaves Python objects pointing into its code."""
    slave.fmi2FreeInstance(slave.component)


def _vr(md):
    return {v.name: v for v in md.modelVariables}


def _open(path: Path, name: str, instance: str = "u", params: dict | None = None, inputs: dict | None = None,
          unzip: str | None = None):
    md = read_model_description(str(path))
    vars_ = _vr(md)
    slave = FMU2Slave(guid=md.guid, unzipDirectory=unzip or extract(str(path)),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName=instance)
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    for key, value in (params or {}).items():
        v = vars_[key]
        if v.type == "Real":
            slave.setReal([v.valueReference], [float(value)])
        elif v.type == "Boolean":
            slave.setBoolean([v.valueReference], [bool(value)])
        elif v.type == "Integer":   # a count, or a choice given by its name
            slave.setInteger([v.valueReference], [model_info(path).variables[key].fmu_value(value)])
        else:
            slave.setString([v.valueReference], [str(value)])
    for key, value in (inputs or {}).items():
        slave.setReal([vars_[key].valueReference], [value])
    slave.exitInitializationMode()
    return md, vars_, slave


#: inputs driving each unit through a varied, deterministic sequence (t in s)
def _inputs(name: str, t: float) -> list[float]:
    cls = UNITS[name]
    if name in ("SubmarinePlant", "LinearPlant"):   # planes, rudder (and the 6-DOF plant's speed command, blow)
        return [5.0 * math.sin(0.1 * t), -3.0 * math.cos(0.07 * t), 10.0 if t < 20 else 0.0,
                11.0 if t < 15 else 4.0, 200.0 if 5 <= t < 12 else 0.0][:len(cls.INPUTS)]
    if name in ("SteadyStateDecoupling", "TotalDecoupling", "DesignedCompensator"):
        return [10.0 if t >= 1.0 else 0.0, 0.0, 0.2 * t, 0.1 * math.sin(0.3 * t), 18.58 - 0.01 * t]
    if name == "PlaneActuators":   # stern, bow, rudder commands, speed
        return [40.0 * math.sin(0.5 * t), -20.0 * math.cos(0.3 * t), 30.0 if t < 10 else -5.0, 18.58]
    return [40.0 * math.sin(0.5 * t), 18.58][:len(cls.INPUTS)]  # PlaneActuator: command, speed (SignalGenerator: none)


def test_build_makes_every_fmu(built_fmus):
    assert sorted(p.stem for p in built_fmus.glob("*.fmu")) == sorted(BUILT_FMUS)


def _open_driven(path: Path, name: str):
    """The FMU of unit ``name`` initialized with the inputs of t = 0 of :func:`_inputs`:
    ``(slave, input value references, output value references)``."""
    cls = UNITS[name]
    md, vars_, slave = _open(path, name, inputs=dict(zip(cls.INPUTS, _inputs(name, 0.0))))
    return (slave, [vars_[i].valueReference for i in cls.INPUTS],
            [vars_[o].valueReference for o in cls.OUTPUTS])


@pytest.mark.parametrize("name", BUILT_FMUS)
def test_fmpy_validate_reports_no_problem(built_fmus, name):
    problems = validate_fmu(str(built_fmus / f"{name}.fmu"))
    assert problems == []


@pytest.mark.parametrize("name", PYTHON_FMUS)
def test_model_description_declares_units_descriptions_and_structure(built_fmus, name):
    md = read_model_description(str(built_fmus / f"{name}.fmu"))
    units = {u.name for u in md.unitDefinitions}
    assert {"deg"} <= units or {"ft"} <= units
    for v in md.modelVariables:
        assert v.description, f"{v.name} has no description"
        if v.type == "Real":
            assert v.unit in units, f"{v.name}: unit {v.unit!r} not declared"
            assert v.declaredType is not None
    outputs = [v for v in md.modelVariables if v.causality == "output"]
    assert [u.variable for u in md.outputs] == outputs
    assert {u.variable.name for u in md.initialUnknowns} == {v.name for v in outputs}
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    assert float(md.defaultExperiment.stepSize) == 0.01
    # feedthrough declared exactly as the unit's FEEDTHROUGH
    cls = UNITS[name]
    for unknown in md.outputs:
        declared = {d.name for d in unknown.dependencies}
        assert declared == set(cls.FEEDTHROUGH.get(unknown.variable.name, ()))
    with zipfile.ZipFile(built_fmus / f"{name}.fmu") as z:
        assert "documentation/index.html" in z.namelist()
        assert f"resources/{cls.__module__.replace('.', '/')}.py" in z.namelist()


def test_each_fmu_has_a_distinct_script_module(built_fmus):
    modules = set()
    for name in PYTHON_FMUS:
        with zipfile.ZipFile(built_fmus / f"{name}.fmu") as z:
            module = z.read("resources/slavemodule.txt").decode().strip()
            top = {n.split("/")[1] for n in z.namelist() if n.startswith("resources/") and n.count("/") >= 1}
        assert module not in modules
        modules.add(module)
        # nothing at the top of resources may shadow another FMU's script
        assert top - {f"{module}.py"} <= {"subpilot", "pythonfmu", "slavemodule.txt", "subpilot_build_stamp.txt", "pyfmi2_python.txt"}


def test_all_fmus_bundle_identical_stamped_copies_of_the_model_package(built_fmus):
    stamps = set()
    digests = set()
    for name in PYTHON_FMUS:
        with zipfile.ZipFile(built_fmus / f"{name}.fmu") as z:
            stamps.add(z.read("resources/subpilot_build_stamp.txt").decode().strip())
            files = sorted(n for n in z.namelist() if n.startswith("resources/subpilot/"))
            digests.add(tuple((n, z.read(n)) for n in files))
    assert stamps == {subpilot.build_stamp()}
    assert len(digests) == 1


@pytest.mark.parametrize("name", PYTHON_FMUS)
def test_outputs_valid_right_after_initialization(built_fmus, name):
    cls = UNITS[name]
    u0 = _inputs(name, 0.0)
    slave, _, out_vr = _open_driven(built_fmus / f"{name}.fmu", name)
    got = slave.getReal(out_vr)
    unit = cls()
    unit.initialize(0.0, u0)
    assert got == pytest.approx(unit.outputs(0.0, u0), rel=1e-12, abs=1e-12)
    slave.terminate()
    _free(slave)


@pytest.mark.parametrize("name", PYTHON_FMUS)
def test_fmu_steps_exactly_like_the_model_code(built_fmus, name):
    """Through fmpy the FMU gives the pure model code's trajectory to 1e-9 relative."""
    cls = UNITS[name]
    slave, in_vr, out_vr = _open_driven(built_fmus / f"{name}.fmu", name)
    unit = cls()
    unit.initialize(0.0, _inputs(name, 0.0))
    h = 0.05
    for k in range(600):
        t = k * h
        u = _inputs(name, t)
        slave.setReal(in_vr, u)
        expected = unit.outputs(t, u)
        assert slave.getReal(out_vr) == pytest.approx(expected, rel=1e-9, abs=1e-9)
        slave.doStep(t, h)
        unit.advance(t, h, u)
    slave.terminate()
    _free(slave)


@pytest.mark.parametrize("name", PYTHON_FMUS)
def test_get_set_and_serialized_state_roll_back_exactly(built_fmus, name):
    slave, in_vr, out_vr = _open_driven(built_fmus / f"{name}.fmu", name)

    def run(k0, n):
        outs = []
        for k in range(k0, k0 + n):
            slave.setReal(in_vr, _inputs(name, k * 0.1))
            slave.doStep(k * 0.1, 0.1)
            outs.append(slave.getReal(out_vr))
        return outs

    run(0, 30)
    state = slave.getFMUstate()
    first = run(30, 20)
    slave.setFMUstate(state)
    again = run(30, 20)
    assert again == first
    blob = slave.serializeFMUstate(state)
    slave.setFMUstate(slave.deSerializeFMUstate(blob))
    assert run(30, 20) == first
    slave.freeFMUstate(state)


def test_two_instances_keep_independent_state(built_fmus):
    path = built_fmus / "PlaneActuator.fmu"
    unzip = extract(str(path))
    _, vars_, a = _open(path, "PlaneActuator", "stern", unzip=unzip)
    _, _, b = _open(path, "PlaneActuator", "bow", params={"time_constant_s": 2.0}, unzip=unzip)
    cmd, out = vars_["command_deg"].valueReference, vars_["angle_deg"].valueReference
    a.setReal([cmd], [10.0])
    b.setReal([cmd], [-5.0])
    for k in range(10):
        a.doStep(k * 0.1, 0.1)
        b.doStep(k * 0.1, 0.1)
    assert a.getReal([out])[0] == pytest.approx(10.0 * (1 - math.exp(-1.0 / 0.667)), rel=1e-12)
    assert b.getReal([out])[0] == pytest.approx(-5.0 * (1 - math.exp(-1.0 / 2.0)), rel=1e-12)


def _logging_slave(path: Path, instance: str, unzip: str | None = None):
    md = read_model_description(str(path))
    slave = FMU2Slave(guid=md.guid, unzipDirectory=unzip or extract(str(path)),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName=instance)
    slave.instantiate(loggingOn=True)
    return _vr(md), slave


def test_invalid_parameter_is_logged_and_refuses_to_step(built_fmus, capsys):
    vars_, slave = _logging_slave(built_fmus / "PlaneActuator.fmu", "bad")
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.setReal([vars_["time_constant_s"].valueReference], [-1.0])
    with pytest.raises(FMICallException, match="error"):  # the call that finds it fails
        slave.exitInitializationMode()
    assert math.isnan(slave.getReal([vars_["angle_deg"].valueReference])[0])
    with pytest.raises(FMICallException, match="discard"):
        slave.doStep(0.0, 0.01)
    log = capsys.readouterr().out
    assert "PlaneActuator instance 'bad'" in log and "time_constant_s" in log and "invalid parameter" in log


def test_non_finite_input_is_refused_and_logged(built_fmus, capsys):
    vars_, slave = _logging_slave(built_fmus / "PlaneActuator.fmu", "nan")
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    with pytest.raises(FMICallException, match="error"):  # refused: the call fails
        slave.setReal([vars_["command_deg"].valueReference], [float("nan")])
    with pytest.raises(FMICallException, match="discard"):
        slave.doStep(0.0, 0.01)
    log = capsys.readouterr().out
    assert "non-finite value nan for input 'command_deg'" in log and "t = 0 s" in log


def test_a_failed_step_is_discarded_with_the_reason(built_fmus, capsys):
    """The plant refuses a state it cannot represent (here: a run into the Euler
    singularity) with fmi2Discard and a message, never a crash."""
    vars_, slave = _logging_slave(built_fmus / "SubmarinePlant.fmu", "dive")
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.setReal([vars_["initial_pitch_deg"].valueReference], [80.0])
    slave.exitInitializationMode()
    slave.setReal([vars_["stern_plane_deg"].valueReference], [-35.0])
    with pytest.raises(FMICallException, match="discard"):
        for k in range(20000):
            slave.doStep(k * 0.05, 0.05)
    log = capsys.readouterr().out
    assert "SubmarinePlant instance 'dive'" in log and "failed" in log


def test_an_fmu_refuses_a_different_copy_of_the_model_package(built_fmus, tmp_path, capsys):
    """pythonfmu imports by module name: a second build's FMU must not silently use
    the first one's model code."""
    path = built_fmus / "PlaneActuator.fmu"
    unzip = tmp_path / "unzipped"
    shutil.unpack_archive(str(path), unzip, "zip")
    (unzip / "resources" / "subpilot_build_stamp.txt").write_text("0.0.0+another-build\n")
    vars_, slave = _logging_slave(path, "other", unzip=str(unzip))
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    with pytest.raises(FMICallException, match="discard"):
        slave.doStep(0.0, 0.01)
    log = capsys.readouterr().out
    assert "built with subpilot 0.0.0+another-build" in log and subpilot.build_stamp() in log


@pytest.mark.parametrize("name", PYTHON_FMUS)
def test_repeated_instantiation_in_one_process_is_safe(built_fmus, name):
    """pythonfmu 0.7.0's loader drops a reference to the script's namespace on every
    instantiation; the scripts compensate (subpilot.fmi_adapter.hold_namespace)."""
    path = built_fmus / f"{name}.fmu"
    md = read_model_description(str(path))
    unzip = extract(str(path))
    out_vr = md.outputs[0].variable.valueReference
    for k in range(25):
        slave = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier=name, instanceName=f"i{k}")
        slave.instantiate()
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        slave.exitInitializationMode()
        slave.doStep(0.0, 0.01)
        assert math.isfinite(slave.getReal([out_vr])[0])
        slave.terminate()
        _free(slave)


def test_a_defect_of_the_model_code_is_a_logged_error_not_an_exception():
    """pythonfmu 0.7.0 cannot survive a Python exception in an FMI call, so the
    adapter catches any exception of the model code (not only ModelError): the
    step is refused (fmi2Discard) and the log names the defect, the instance, the
    time; outputs that fail to compute become NaN with the same kind of message."""
    from pythonfmu.enums import Fmi2Status
    from subpilot.fmi_adapter import Parameter, UnitSlave
    from subpilot.unit import Unit

    class Faulty(Unit):
        INPUTS, OUTPUTS, FEEDTHROUGH = ("u",), ("y",), {"y": ("u",)}

        def __init__(self, *, bad_outputs: bool = False):
            self.bad_outputs = bad_outputs

        def initialize(self, t0, inputs):
            pass

        def outputs(self, t, inputs):
            if self.bad_outputs and t > 0.0:
                return [None + 1.0]          # a TypeError: a defect, not a ModelError
            return [inputs[0]]

        def advance(self, t, dt, inputs):
            if t >= 0.02:
                raise ZeroDivisionError("division by zero")

        def get_state(self):
            return []

        def set_state(self, state):
            pass

        def state_vector(self):
            return np.zeros(0)

        def derivatives(self, t, x, inputs):
            return np.zeros(0)

        def outputs_at(self, t, x, inputs):
            return self.outputs(t, inputs)

    for bad_outputs in (False, True):
        class FaultySlave(UnitSlave):
            UNIT = Faulty
            VARIABLE_DOCS = {"u": "in", "y": "out"}
            PARAMETERS = (Parameter("bad_outputs", bad_outputs, "outputs fail"),)

        logged = []
        slave = FaultySlave(instance_name="faulty", resources=None)
        slave.log = lambda msg, status=Fmi2Status.ok, *a, **k: logged.append((status, msg))
        slave.setup_experiment(0.0)
        slave.enter_initialization_mode()
        slave.exit_initialization_mode()
        slave.set_real([0], [1.5])
        if bad_outputs:
            assert slave.do_step(0.0, 0.01) is True
            assert math.isnan(slave.get_real([1])[0])
            assert "internal error in the model code: TypeError" in logged[-1][1]
        else:
            assert slave.do_step(0.0, 0.01) and slave.do_step(0.01, 0.01)
            assert slave.do_step(0.02, 0.01) is False
            status, msg = logged[-1]
            assert status == Fmi2Status.error
            assert "FaultySlave instance 'faulty' at t = 0.02 s" in msg
            assert "internal error in the model code: ZeroDivisionError: division by zero" in msg
            assert slave.do_step(0.03, 0.01) is False          # and every later step


def test_a_state_the_unit_cannot_take_is_refused_not_raised():
    """fmi2SetFMUstate with a state the unit refuses (here: an actuator state
    that is not finite): logged as an error, outputs NaN, the next step discarded."""
    from pythonfmu.enums import Fmi2Status
    from subpilot.registry import fmu_class
    logged = []
    slave = fmu_class("PlaneActuator")(instance_name="state", resources=None)
    slave.log = lambda msg, status=Fmi2Status.ok, *a, **k: logged.append((status, msg))
    slave.setup_experiment(0.0)
    slave.enter_initialization_mode()
    slave.exit_initialization_mode()
    assert slave.do_step(0.0, 0.01)
    state = slave._get_fmu_state()
    state["unit"] = [math.nan]
    slave._set_fmu_state(state)
    assert logged and logged[-1][0] == Fmi2Status.error and "cannot restore the FMU state" in logged[-1][1]
    assert math.isnan(slave.get_real([2])[0])
    assert slave.do_step(0.01, 0.01) is False


def test_a_rate_in_lb_per_second_is_declared_lb_per_s_not_seconds(built_fmus):
    """``blow_lb_s`` (the plant's input, JamRecovery's output) is a mass flow in lb/s:
    its suffix ``_lb_s`` is read before ``_s`` (it was declared "s", a time)."""
    from subpilot.fmi_adapter import declared_unit
    assert declared_unit(UNITS["SubmarinePlant"], "blow_lb_s") == "lb/s"
    assert declared_unit(UNITS["JamRecovery"], "blow_lb_s") == "lb/s"
    for model in ("SubmarinePlant", "JamRecovery"):
        md = read_model_description(str(built_fmus / f"{model}.fmu"))
        (var,) = [v for v in md.modelVariables if v.name == "blow_lb_s"]
        assert var.unit == "lb/s" and "lb/s" in [u.name for u in md.unitDefinitions]


@pytest.mark.parametrize("name", PYTHON_FMUS)
def test_every_unit_variable_and_parameter_is_described_and_every_real_has_a_unit(name):
    """Each unit class declares its variables and constructor parameters next to it:
    exactly its inputs and outputs in VARIABLES, exactly its constructor keywords in
    PARAMETERS, each with a description, and each real one with a unit (its name's
    suffix or UNITS_OF): nothing falls back on an undeclared "1"."""
    import inspect
    from subpilot.fmi_adapter import UNITS as UNIT_DEFINITIONS, declared_unit, parameters_of
    cls = UNITS[name]
    assert set(cls.VARIABLES) == set(cls.INPUTS + cls.OUTPUTS)
    keywords = [k for k in inspect.signature(cls.__init__).parameters if k != "self"]
    assert set(cls.PARAMETERS) == set(keywords)
    assert set(cls.UNITS_OF) <= set(cls.VARIABLES) | set(cls.PARAMETERS)
    for var in cls.INPUTS + cls.OUTPUTS:
        assert cls.VARIABLES[var].strip(), f"{name}.{var} has no description"
        assert declared_unit(cls, var) in UNIT_DEFINITIONS, f"{name}.{var}: no unit"
    for p in parameters_of(cls):
        assert p.description.strip(), f"{name}.{p.name} has no description"
        if p.kind == "Real":
            assert declared_unit(cls, p.name) in UNIT_DEFINITIONS, f"{name}.{p.name}: no unit"


def test_each_fmu_bundles_the_script_build_py_writes_from_its_one_template(build_module, built_fmus):
    """No FMU script in the source tree: build.py writes each from one template into
    the FMU, under the FMU's own module name."""
    root = Path(__file__).resolve().parents[2]
    assert not list((root / "fmus").glob("*_fmu.py"))
    for name in PYTHON_FMUS:
        module = build_module.script_module(name)
        with zipfile.ZipFile(built_fmus / f"{name}.fmu") as z:
            assert z.read("resources/slavemodule.txt").decode().strip() == module
            assert z.read(f"resources/{module}.py").decode() == build_module.script_source(name)


# -- declared ranges ------------------------------------------------------------------
def _ranged_units():
    from subpilot.registry import UNITS
    return [(model, cls, name, allowed) for model, cls in UNITS.items()
            for name, allowed in getattr(cls, "RANGES", {}).items()]


@pytest.mark.parametrize("model,cls,name,allowed", _ranged_units(),
                         ids=[f"{m}.{n}" for m, _, n, _ in _ranged_units()])
def test_declared_ranges_are_what_the_unit_refuses(model, cls, name, allowed):
    """Each entry of a unit's RANGES is the constructor's own check: just outside a
    bound is refused, the bound itself accepted unless the minimum is exclusive."""
    if allowed.minimum is not None:
        below = allowed.minimum - max(1e-3, abs(allowed.minimum) * 1e-3)
        with pytest.raises(ValueError, match=name):
            cls(**{name: below})
        if allowed.exclusive_minimum:
            with pytest.raises(ValueError, match=name):
                cls(**{name: allowed.minimum})
        else:
            cls(**{name: allowed.minimum})
    if allowed.maximum is not None:
        with pytest.raises(ValueError, match=name):
            cls(**{name: allowed.maximum + max(1e-3, abs(allowed.maximum) * 1e-3)})


@pytest.mark.parametrize("model", ["SteadyStateDecoupling", "TotalDecoupling", "PlaneActuators", "SubmarinePlant"])
def test_model_description_declares_the_ranges(model, built_fmus):
    """An FMU's model description carries its unit's RANGES as min/max, so a host
    (our master's --set among them) can refuse a value before anything runs."""
    from subpilot.registry import UNITS
    md = read_model_description(str(built_fmus / f"{model}.fmu"))
    by_name = {v.name: v for v in md.modelVariables}
    ranges = UNITS[model].RANGES
    assert ranges
    for name, allowed in ranges.items():
        v = by_name[name]
        assert (float(v.min) if v.min is not None else None) == allowed.minimum, name
        assert (float(v.max) if v.max is not None else None) == allowed.maximum, name


def test_signal_generator_integers_and_breakpoints_round_trip_through_fmpy(built_fmus):
    """kind and interpolation as their Integers, the piecewise table as the count and
    Reals: fmpy's simulate_fmu sets them and gets the unit's own signal."""
    from fmpy import simulate_fmu
    from subpilot.signal_generator import INTERPOLATIONS, KINDS, SignalGenerator, breakpoint_parameters
    table = breakpoint_parameters([0.5, 1.0, 1.0, 4.0], [1.0, 2.0, 5.0, -3.0])
    start = {"kind": KINDS.index("piecewise"), "interpolation": INTERPOLATIONS.index("linear"), **table}
    result = simulate_fmu(str(built_fmus / "SignalGenerator.fmu"), start_values=start, stop_time=5.0,
                          output_interval=0.25, output=["y"])
    unit = SignalGenerator(kind="piecewise", interpolation="linear", **table)
    assert [float(y) for y in result["y"]] == [unit.value_at(float(t)) for t in result["time"]]
    assert len(set(result["y"])) > 4
