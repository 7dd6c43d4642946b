"""Every native twin ``<Name>Native`` of the build against its Python twin ``<Name>``: the
model description field by field but for identity, fmpy validate clean, a binary that
needs only libc, libm and the loader and holds no path of the build machine; the
actuators' step (its branches hand-written around the traced arithmetic) bit for bit the
Python's over many random cases; the linear plant to rounding; and ``--units native``:
every shipped scenario (each of whose units now has a native twin) equal to its Python run
within 1e-9 x max(1, |value|) on every recorded signal, its event times within one
communication step (fmus/native/agreement.py's comparison), the designed compensator's
saturated depth change too; and bad input refused by every twin with instance, variable,
value and time logged."""
from __future__ import annotations

import importlib.util
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from subpilot.actuator import PlaneActuator, PlaneActuators
from subpilot.plant import LinearPlant
from tests.helpers import free_instance
from tests.subpilot.test_fmus import NATIVE_FMUS
from tests.subpilot.test_native_plant import _compare, _xml, agreement

ROOT = Path(__file__).resolve().parents[2]


def _native_module(name: str):
    """A module of fmus/native (not a package), loaded once."""
    import sys
    key = f"subpilot_native_{name}"
    if key not in sys.modules:
        spec = importlib.util.spec_from_file_location(key, ROOT / "fmus/native" / f"{name}.py")
        module = importlib.util.module_from_spec(spec)
        sys.modules[key] = module
        spec.loader.exec_module(module)
    return sys.modules[key]


def _build_units():
    return _native_module("build_units")


TWINS = {name: name[:-len("Native")] for name in NATIVE_FMUS}


def test_build_makes_every_native_unit_of_build_units(build_module):
    assert list(build_module.NATIVE_FMUS) == list(_build_units().NATIVE_UNITS) == NATIVE_FMUS
    assert {u.name: u.twin for u in _build_units().NATIVE_UNITS.values()} == TWINS


@pytest.fixture(params=NATIVE_FMUS)
def pair(request, built_fmus):
    native = built_fmus / f"{request.param}.fmu"
    if not native.exists():
        pytest.skip(f"{request.param} was not built (no C compiler for build.py)")
    return native, built_fmus / f"{TWINS[request.param]}.fmu"


def test_each_model_description_is_its_twins_but_for_identity(pair):
    native, twin = (_xml(p) for p in pair)
    assert _compare(native, twin, "") == []
    assert native.find("CoSimulation").get("modelIdentifier") == pair[0].stem
    assert native.find("CoSimulation").get("needsExecutionTool") == "false"


def test_each_native_fmu_validates_clean(pair):
    assert validate_fmu(str(pair[0])) == []


def test_each_binary_needs_only_libc_libm_and_the_loader_and_holds_no_build_path(pair, tmp_path):
    name = pair[0].stem
    with zipfile.ZipFile(pair[0]) as z:
        z.extractall(tmp_path)
    out = subprocess.run(["ldd", str(tmp_path / "binaries/linux64" / f"{name}.so")], capture_output=True,
                         text=True, check=True).stdout
    libraries = {Path(line.split()[0]).name.split(".so")[0] for line in out.splitlines() if line.strip()}
    assert libraries <= {"linux-vdso", "libc", "libm", "ld-linux-x86-64"}, out
    for f in tmp_path.rglob("*"):
        if f.is_file():
            assert str(ROOT).encode() not in f.read_bytes(), f


class Driven:
    """An FMU instance driven through fmpy by variable name."""

    def __init__(self, path: Path, params: dict, inputs: dict, instance: str):
        md = read_model_description(str(path))
        self.tool = md.generationTool
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        types = {v.name: v.type for v in md.modelVariables}
        self.outputs = [v.valueReference for v in md.modelVariables if v.causality == "output"]
        self.slave = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)),
                               modelIdentifier=md.coSimulation.modelIdentifier, instanceName=instance)
        self.slave.instantiate()
        self.slave.setupExperiment(startTime=0.0)
        self.slave.enterInitializationMode()
        for name, value in params.items():
            if types[name] == "Boolean":
                self.slave.setBoolean([self.vr[name]], [bool(value)])
            elif types[name] == "String":
                self.slave.setString([self.vr[name]], [value])
            elif types[name] == "Integer":   # a named choice is the index of its name (Unit.CHOICES)
                if isinstance(value, str):
                    from subpilot.registry import UNITS
                    value = UNITS[path.stem.removesuffix("Native")].CHOICES[name].index(value)
                self.slave.setInteger([self.vr[name]], [int(value)])
            else:
                self.slave.setReal([self.vr[name]], [float(value)])
        self.set(inputs)
        self.slave.exitInitializationMode()
        self.t = 0.0

    def set(self, inputs: dict) -> None:
        self.slave.setReal([self.vr[n] for n in inputs], [float(v) for v in inputs.values()])

    def step(self, dt: float, inputs: dict) -> list[float]:
        self.set(inputs)
        self.slave.doStep(self.t, dt)
        self.t += dt
        return self.slave.getReal(self.outputs)

    def close(self) -> None:
        self.slave.terminate()
        free_instance(self.slave, self.tool)


def random_actuator_case(rng) -> tuple[dict, float]:
    params = {"limiter_on": bool(rng.random() < 0.8), "command_limit_on": bool(rng.random() < 0.5),
              "speed_schedule_on": bool(rng.random() < 0.6),
              "time_constant_s": float(rng.choice([0.667, rng.uniform(0.05, 3.0)])),
              "max_angle_deg": float(rng.choice([35.0, rng.uniform(5.0, 40.0)])),
              "schedule_gain_rad_per_ft": float(rng.choice([0.015, rng.uniform(0.005, 0.03)])),
              "rate_limit_deg_s": float(rng.choice([0.0, 52.5, rng.uniform(0.5, 120.0)]))}
    return params, float(rng.uniform(3.0, 30.0))


def _rows(rng, n: int, speed0: float):
    """(dt, command, speed) rows: held commands with jumps, dt of many sizes (0 too), the speed wandering
    below the schedule's undefined speed."""
    commands = np.repeat(rng.uniform(-1.0, 1.0, n) * rng.choice([10.0, 60.0, 2500.0], n), rng.integers(1, 40, n))[:n]
    speeds = np.clip(speed0 + np.cumsum(rng.normal(0.0, 0.3, n)), 1.0, 34.0)
    dts = rng.choice([0.0, 0.001, 0.01, 0.05, 0.1, 0.37, 1.0, 3.0], n)
    return list(zip(dts.tolist(), commands.tolist(), speeds.tolist()))


@pytest.mark.parametrize("seed", range(40))
def test_the_native_actuator_steps_bit_for_bit_as_the_python_unit(seed, built_fmus):
    """40 random parameter sets x 300 steps: PlaneActuatorNative equals PlaneActuator's
    advance exactly (the branches of actuator_step.h are the Python's)."""
    rng = np.random.default_rng(seed)
    params, speed0 = random_actuator_case(rng)
    params["initial_angle_deg"] = float(rng.uniform(-1.0, 1.0) * (params["max_angle_deg"] if params["limiter_on"]
                                                                  else 60.0))
    unit = PlaneActuator(**params)
    unit.initialize(0.0, (0.0, speed0))
    fmu = Driven(built_fmus / "PlaneActuatorNative.fmu", params, {"command_deg": 0.0, "speed_fps": speed0},
                 f"random{seed}")
    try:
        assert fmu.slave.getReal(fmu.outputs) == unit.outputs(0.0, ())
        t = 0.0
        for dt, c, u in _rows(rng, 300, speed0):
            unit.advance(t, dt, (c, u))
            t += dt
            assert fmu.step(dt, {"command_deg": c, "speed_fps": u}) == unit.outputs(t, ()), (t, dt, c, u)
    finally:
        fmu.close()


@pytest.mark.parametrize("seed", range(10))
def test_the_native_actuators_step_bit_for_bit_as_the_python_unit(seed, built_fmus):
    rng = np.random.default_rng(100 + seed)
    params, speed0 = random_actuator_case(rng)
    unit = PlaneActuators(**params)
    unit.initialize(0.0, (0.0, 0.0, 0.0, speed0))
    names = PlaneActuators.INPUTS
    fmu = Driven(built_fmus / "PlaneActuatorsNative.fmu", params, dict.fromkeys(names[:3], 0.0) | {"speed_fps": speed0},
                 f"randoms{seed}")
    try:
        t = 0.0
        rows = [_rows(rng, 300, speed0) for _ in range(3)]
        for (dt, c0, u), (_, c1, _), (_, c2, _) in zip(*rows):
            inputs = (c0, c1, c2, u)
            unit.advance(t, dt, inputs)
            t += dt
            assert fmu.step(dt, dict(zip(names, inputs))) == unit.outputs(t, inputs), t
    finally:
        fmu.close()


def test_the_native_linear_plant_agrees_with_the_python_unit(built_fmus):
    params = {"command_speed_kn": 9.0, "initial_depth_ft": 40.0, "initial_pitch_deg": 2.0, "max_substep_s": 0.02}
    unit = LinearPlant(**params)
    unit.initialize(0.0, ())
    fmu = Driven(built_fmus / "LinearPlantNative.fmu", params, {}, "linear")
    rng = np.random.default_rng(7)
    worst, t = 0.0, 0.0
    try:
        for k in range(600):
            dt = float(rng.choice([0.01, 0.05, 0.1, 0.33]))
            inputs = (8.0 * np.sin(0.1 * t), -6.0 * np.cos(0.07 * t), 0.0)
            unit.advance(t, dt, inputs)
            t += dt
            worst = max(worst, agreement(fmu.step(dt, dict(zip(LinearPlant.INPUTS, inputs))), unit.outputs(t, ())))
    finally:
        fmu.close()
    assert worst <= 1e-9
    assert abs(unit.outputs(t, ())[0] - 40.0) > 3.0   # the run moved


# -- --units native: whole scenarios ------------------------------------------------------------
def _scenarios_with_every_unit_native() -> list[str]:
    """The shipped scenarios each of whose units has a native twin that build.py makes: read
    from the scenario files and build.py's table, not from build/fmus, which a fresh clone
    has only once the session's first test has built it (a list taken from it at collection
    was empty there, and the agreement tests did not run at all)."""
    from master.scenario.loader import SCENARIO_DIR, load_scenario
    from master.scenario.units import NATIVE_SUFFIX
    spec = importlib.util.spec_from_file_location("subpilot_build_table", ROOT / "build.py")
    build = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(build)
    names = []
    for path in sorted(SCENARIO_DIR.glob("*.toml")):
        units = load_scenario(path.stem, []).units.values()
        stems = [Path(u.fmu).stem for u in units]   # a model, or already its native twin
        if all(s in build.NATIVE_FMUS or s + NATIVE_SUFFIX in build.NATIVE_FMUS for s in stems):
            names.append(path.stem)
    return names


def test_every_shipped_scenario_runs_all_native(built_fmus):
    from master.scenario.loader import SCENARIO_DIR
    assert _scenarios_with_every_unit_native() == sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))


@pytest.mark.parametrize("name", _scenarios_with_every_unit_native())
def test_a_scenario_on_native_units_equals_its_python_run(name, built_fmus):
    from master.scenario.loader import load_scenario
    worst, _ = _agree_on_native_units(lambda: load_scenario(name, []))
    assert max(worst.values()) <= 1e-9, worst


def _agree_on_native_units(scenario_of) -> tuple[dict, object]:
    """A scenario (``scenario_of()`` makes a fresh one) on the Python units and all native
    (fmus/native/agreement.py's compare, which prints the figures of docs/native-fmus.md): (the
    worst agreement per signal, the Python run), both runs ok, every unit native, the events
    asserted within one communication step."""
    c = _native_module("agreement").compare(scenario_of)
    assert c.python.status == c.native.status == "ok", (c.python.message, c.native.message)
    assert all(u.endswith("Native") for u in c.native_units), c.native_units
    assert list(c.native.names) == list(c.python.names)
    assert all(d <= c.step_s for d in c.events.values()), c.events
    return c.worst, c.python


def test_the_designed_compensator_closed_loop_on_native_units_equals_its_python_run(built_fmus):
    """No shipped scenario has the designed compensator: the 300 ft depth change at 11 kn with it
    (its commands clamped at the schedule for over 20 s, the governor following the boat) on native
    units equals the Python run within 1e-9 x max(1, |value|)."""
    import copy
    from master.scenario.document import from_document
    from master.scenario.loader import load_scenario

    def scenario_of():
        sc = load_scenario("depth_change", {"speed_kn": 11.0, "depth_change_ft": 300.0})
        doc = copy.deepcopy(sc.document)
        doc["units"]["compensator"] = {"fmu": "DesignedCompensator", "parameters": {}}
        return from_document(doc, sc.path, sc.overrides)
    worst, python = _agree_on_native_units(scenario_of)
    assert max(worst.values()) <= 1e-9, worst
    assert np.ptp(python["plant.depth_ft"]) > 290.0


def test_run_units_native_says_which_units_stay_python(built_fmus, tmp_path):
    """depth_change runs all native; a unit given as a path to an FMU outside the build is never
    swapped, and stderr says so."""
    import shutil
    import sys
    base = ["-m", "master", "run", "--units", "native", "--set", "stop_time_s=2", "--no-plots", "--quiet"]
    out = subprocess.run([sys.executable, *base, "depth_change", "--out", str(tmp_path / "r")],
                         capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    assert ("units: native plant (SubmarinePlantNative), compensator (SteadyStateDecouplingNative), "
            "actuators (PlaneActuatorsNative)\n") in out.stderr
    scenario = tmp_path / "pinned.toml"
    text = (ROOT / "scenarios/depth_change.toml").read_text()
    assert 'fmu = "SteadyStateDecoupling"' in text
    pinned = shutil.copy(built_fmus / "SteadyStateDecoupling.fmu", tmp_path)
    scenario.write_text(text.replace('fmu = "SteadyStateDecoupling"', f'fmu = "{pinned}"'))
    out = subprocess.run([sys.executable, *base, str(scenario), "--out", str(tmp_path / "p")],
                         capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    assert "Python, no native twin: compensator (SteadyStateDecoupling)" in out.stderr


# -- bad input, every native twin ---------------------------------------------------------------
def _instance(path: Path, name: str):
    """A native FMU instantiated with a captured log, in initialization mode: (slave, variables, log)."""
    from tests.subpilot.test_native_actuator import LogCapture
    md = read_model_description(str(path))
    log = LogCapture()
    slave = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    slave.instantiate(callbacks=log.callbacks)
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    return slave, {v.name: v for v in md.modelVariables}, log


def _out_of_range(twin: str) -> tuple[str, float, str]:
    """A parameter of ``twin`` with a declared range, a value outside it and the range's words."""
    from subpilot.registry import UNITS
    name, allowed = next(iter(UNITS[twin].RANGES.items()))
    low = allowed.minimum
    words = (f"> {low:g}" if allowed.exclusive_minimum else f">= {low:g}") + (
        f" and <= {allowed.maximum:g}" if allowed.maximum is not None else "")
    return name, (low if allowed.exclusive_minimum else low - 1.0), words


def test_a_parameter_outside_its_range_fails_initialization_naming_instance_variable_value_and_range(pair):
    """Every native twin: its first ranged parameter below its minimum; fmi2ExitInitializationMode
    fails, the log names the instance, the variable, the value and the range, the outputs are NaN."""
    from fmpy.fmi1 import FMICallException
    native = pair[0].stem
    name, value, words = _out_of_range(TWINS[native])
    slave, variables, log = _instance(pair[0], "bad")
    try:
        if variables[name].type == "Integer":
            slave.setInteger([variables[name].valueReference], [int(value)])
        else:
            slave.setReal([variables[name].valueReference], [value])
        with pytest.raises(FMICallException):
            slave.exitInitializationMode()
        assert (f"{native} instance 'bad' at t = 0 s: invalid parameter: {name} = {value:g}: must be a finite "
                f"number {words}") in log.text(), log.text()
        outputs = [v.valueReference for v in variables.values() if v.causality == "output"]
        assert all(np.isnan(slave.getReal(outputs)))
    finally:
        slave.freeInstance()


def test_a_non_finite_input_fails_set_real_naming_instance_variable_value_and_time(pair):
    """Every native twin with inputs: NaN refused by fmi2SetReal after initialization, logged."""
    from fmpy.fmi1 import FMICallException
    native = pair[0].stem
    slave, variables, log = _instance(pair[0], "nan")
    inputs = [v for v in variables.values() if v.causality == "input"]
    if not inputs:
        slave.freeInstance()
        pytest.skip(f"{native} has no inputs")
    try:
        slave.setReal([v.valueReference for v in inputs], [float(v.start or 0.0) for v in inputs])
        if native == "DesignedCompensatorNative":
            slave.setReal([variables["speed_fps"].valueReference], [15.0])
        slave.exitInitializationMode()
        slave.doStep(0.0, 0.5)
        with pytest.raises(FMICallException):
            slave.setReal([inputs[-1].valueReference], [float("nan")])
        assert (f"{native} instance 'nan' at t = 0.5 s: non-finite value nan for input '{inputs[-1].name}' "
                f"refused") in log.text(), log.text()
    finally:
        slave.freeInstance()


@pytest.mark.parametrize("state, words", [
    ({"initial_pitch_deg": 84.0, "stern_plane_deg": -30.0},
     "state pitch_rad is 1.48422 rad (85.0393 deg), |pitch| >= 85 deg (Euler-angle singularity)"),
])
def test_a_state_the_plant_cannot_represent_fails_do_step_with_the_variable_and_time(state, words, built_fmus):
    """Pitch reaching 85 deg (full rise from 84 deg): fmi2DoStep is discarded, the log names the state
    and the time, and every later step is refused.  (The forward speed's check, u <= 0, is the same
    branch of model.c's check; no input drives the boat there.)"""
    from fmpy.fmi1 import FMICallException
    slave, variables, log = _instance(built_fmus / "SubmarinePlantNative.fmu", "boat")
    try:
        for name, value in state.items():
            if variables[name].causality == "parameter":
                slave.setReal([variables[name].valueReference], [value])
        slave.exitInitializationMode()
        for name, value in state.items():
            if variables[name].causality == "input":
                slave.setReal([variables[name].valueReference], [value])
        t, failed = 0.0, False
        while t < 600.0 and not failed:
            try:
                slave.doStep(t, 1.0)
                t += 1.0
            except FMICallException:
                failed = True
        assert failed, "the state stayed representable"
        assert f"SubmarinePlantNative instance 'boat' at t = {t:g} s: step of 1 s failed: SixDofPlant at t={t + 1:g} s: " \
            in log.text(), log.text()
        assert words in log.text(), log.text()
        with pytest.raises(FMICallException):
            slave.doStep(t, 1.0)
    finally:
        slave.freeInstance()


def test_every_native_twin_rolls_back_to_a_serialized_state(pair):
    """Driven as fmpy simulate drives it (tests/hosts/test_fmpy_cli.py's DRIVES, the input stepped
    at 2 s): the state at 8 s serialized, 8 s more stepped (the zig-zag's first execute and the jam
    at 10 s among them), the state restored from its bytes and the 8 s stepped again give the same
    outputs bit for bit (all of a unit's state is in the FMU state)."""
    from tests.hosts.test_fmpy_cli import DRIVES
    native = pair[0].stem
    base, stepped, after = DRIVES[native]
    slave, variables, _ = _instance(pair[0], "state")
    try:
        vr = {n: variables[n].valueReference for n in base}
        outputs = [v.valueReference for v in variables.values() if v.causality == "output"]
        if base:
            slave.setReal(list(vr.values()), list(base.values()))
        slave.exitInitializationMode()

        def steps(k0: int, n: int) -> list[list[float]]:
            rows = []
            for k in range(k0, k0 + n):
                if stepped is not None and k * 0.01 >= 2.0:
                    slave.setReal([vr[stepped]], [after])
                slave.doStep(k * 0.01, 0.01)
                rows.append(slave.getReal(outputs))
            return rows
        steps(0, 800)
        saved = slave.serializeFMUstate(slave.getFMUstate())
        first = steps(800, 800)
        slave.setFMUstate(slave.deSerializeFMUstate(saved))
        assert steps(800, 800) == first
        if stepped is not None:   # the outputs moved in the window
            assert np.ptp(np.array(first), axis=0).max() > 0.0
    finally:
        slave.freeInstance()
