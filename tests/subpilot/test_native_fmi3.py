"""The FMI 3.0 build of every native unit, ``<Name>Native3``, against its FMI 2.0 build
``<Name>Native``: the same unit code (the FMU's sources but the FMI 3.0 layer and config.h's
identity lines), the same variables field by field in FMI 3.0's form (value references,
units, descriptions, start values, ranges, dependencies), the instantiation token the
binary checks; fmpy validate clean, ``fmpy simulate`` exits 0, only fmi3* exported; driven
side by side through the master's FMI layers (random inputs and step sizes) the outputs bit
for bit those of the FMI 2.0 build, the FMU state got, set and serialized; bad input
answered with fmi3Error and a message naming the instance, the variable, the value and the
time; a C host (``fmi3_host.c``, a process without Python that returns from main, the
library unloaded or not) gets our FMI layer's outputs bit for bit."""
from __future__ import annotations

import ctypes
import math
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from master.cosim.fmi import FmiError, Fmu2Slave, Fmu3Slave, open_slave, real_array, vr_array
from tests.subpilot.test_fmus import NATIVE_FMUS

#: fmpy's command line, as tests/hosts/test_fmpy_cli.py runs it
FMPY = [sys.executable, "-c", "import sys; from fmpy.cli import main; sys.exit(main())"]
#: FMI 2.0 type -> FMI 3.0 type, as fmpy names them
TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String"}


def test_build_makes_an_fmi3_build_of_every_native_unit(build_module, built_fmus, capsys):
    assert list(build_module.NATIVE3_FMUS) == [f"{name}3" for name in NATIVE_FMUS]
    assert build_module.main(["--list", "--fmi", "3"]) == 0   # --fmi chooses the version
    assert [line.split()[0] for line in capsys.readouterr().out.splitlines()] == list(build_module.NATIVE3_FMUS)
    assert build_module.main(["--list", "--fmi", "2"]) == 0
    listed = [line.split(maxsplit=1) for line in capsys.readouterr().out.splitlines()]
    assert [name for name, _ in listed] == list(build_module.PYTHON_FMUS) + NATIVE_FMUS
    assert {state for _, state in listed} == {"up to date"}   # built_fmus built them all


@pytest.fixture(params=NATIVE_FMUS)
def builds(request, built_fmus) -> tuple[Path, Path]:
    """(the FMI 2.0 build, the FMI 3.0 build) of one native unit."""
    two, three = built_fmus / f"{request.param}.fmu", built_fmus / f"{request.param}3.fmu"
    if not three.exists():
        pytest.skip(f"{three.name} was not built (no C compiler for build.py)")
    return two, three


def _sources(fmu: Path) -> dict[str, bytes]:
    with zipfile.ZipFile(fmu) as z:
        return {n[len("sources/"):]: z.read(n) for n in z.namelist() if n.startswith("sources/")}


def test_the_fmi3_build_compiles_the_same_unit_code(builds):
    two, three = (_sources(p) for p in builds)
    assert set(three) - set(two) == {"fmi3_runtime.c"} and set(two) <= set(three)
    for name in two:
        if name != "config.h":
            assert three[name] == two[name], name   # the model, the runtime, the generated equations
    differ = [(a, b) for a, b in zip(two["config.h"].decode().splitlines(), three["config.h"].decode().splitlines())
              if a != b]
    assert [a.split()[1] for a, _ in differ] == ["MODEL_IDENTIFIER", "MODEL_GUID"]
    assert differ[0][1] == f'#define MODEL_IDENTIFIER "{builds[1].stem}"'
    token = read_model_description(str(builds[1])).instantiationToken
    assert differ[1][1] == f'#define MODEL_GUID "{token}"'


def test_the_fmi3_model_description_is_the_fmi2_ones_in_fmi3_form(builds):
    two, three = (read_model_description(str(p)) for p in builds)
    assert (two.fmiVersion, three.fmiVersion) == ("2.0", "3.0")
    assert three.coSimulation.modelIdentifier == builds[1].stem
    for flag in ("canGetAndSetFMUstate", "canSerializeFMUstate", "canHandleVariableCommunicationStepSize"):
        assert getattr(three.coSimulation, flag) is True, flag
    assert three.coSimulation.needsExecutionTool is False
    (time,) = [v for v in three.modelVariables if v.causality == "independent"]
    assert (time.name, time.type, time.variability, time.unit, time.valueReference) == \
        ("time", "Float64", "continuous", "s", len(two.modelVariables))
    variables3 = {v.name: v for v in three.modelVariables if v is not time}
    assert list(variables3) == [v.name for v in two.modelVariables]
    for v in two.modelVariables:
        w = variables3[v.name]
        assert w.type == TYPES[v.type], v.name
        for attr in ("valueReference", "causality", "variability", "initial", "description", "unit", "start",
                     "min", "max"):
            assert getattr(w, attr) == getattr(v, attr), (v.name, attr)
        assert (w.declaredType and w.declaredType.name) == (v.declaredType and v.declaredType.name), v.name
        assert (w.declaredType and w.declaredType.unit) == (v.declaredType and v.declaredType.unit), v.name

    def structure(unknowns):
        return [(u.variable.name, sorted(d.name for d in u.dependencies or ())) for u in unknowns]

    assert structure(three.outputs) == structure(two.outputs)
    assert structure(three.initialUnknowns) == structure(two.initialUnknowns)

    def units(md):
        return {u.name: {k: getattr(u.baseUnit, k) for k in ("kg", "m", "s", "A", "K", "mol", "cd", "rad",
                                                               "factor", "offset")} for u in md.unitDefinitions}

    assert units(three) == {**units(two), **({"s": units(three)["s"]} if "s" not in units(two) else {})}
    assert units(three)["s"]["s"] == 1
    assert (three.defaultExperiment.stopTime, three.defaultExperiment.stepSize) == \
        (two.defaultExperiment.stopTime, two.defaultExperiment.stepSize)


def test_each_fmi3_build_validates_clean(builds):
    assert validate_fmu(str(builds[1])) == []


def test_each_fmi3_binary_exports_the_fmi3_functions_alone(builds, tmp_path):
    with zipfile.ZipFile(builds[1]) as z:
        z.extractall(tmp_path)
    binary = tmp_path / "binaries" / "x86_64-linux" / f"{builds[1].stem}.so"
    out = subprocess.run(["nm", "-D", "--defined-only", str(binary)], capture_output=True, text=True,
                         check=True).stdout
    exported = {line.split()[-1] for line in out.splitlines() if line.split()[1] in "TDB"}
    assert len(exported) == 75 and all(name.startswith("fmi3") for name in exported), sorted(exported)
    assert {"fmi3InstantiateCoSimulation", "fmi3DoStep", "fmi3GetFloat64", "fmi3SerializeFMUState"} <= exported


@pytest.mark.hosts
def test_fmpy_simulate_runs_each_fmi3_build(builds, tmp_path):
    out = tmp_path / "out.csv"
    proc = subprocess.run([*FMPY, "simulate", str(builds[1]), "--stop-time", "5", "--output-file", str(out)],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    header = out.read_text().splitlines()[0]
    md = read_model_description(str(builds[1]))
    assert header.split(",")[0] == '"time"' and len(out.read_text().splitlines()) > 100
    assert {f'"{v.name}"' for v in md.modelVariables if v.causality == "output"} <= set(header.split(","))


# -- side by side through the master's FMI layers -------------------------------------------------

#: an input's random values by its unit: (centre, spread); the boat near 11 kn at 400 ft
AROUND = {"deg": (0.0, 12.0), "ft": (400.0, 40.0), "ft/s": (18.58, 2.0), "kn": (11.0, 1.0), "lb/s": (0.0, 0.0)}


class Pair:
    """The FMI 2.0 and FMI 3.0 builds of a unit instantiated, initialized, stepped alike."""

    def __init__(self, builds, name: str = "unit"):
        self.slaves = [open_slave(name, p) for p in builds]
        self.slaves[0].messages(clear=True)   # the log is per instance name: an earlier test's
        assert [type(s) for s in self.slaves] == [Fmu2Slave, Fmu3Slave]
        md = self.slaves[0].model_description
        self.inputs = [v for v in md.modelVariables if v.causality == "input"]
        self.outputs = [v for v in md.modelVariables if v.causality == "output"]
        self.in_vr, self.out_vr = vr_array([v.valueReference for v in self.inputs]), \
            vr_array([v.valueReference for v in self.outputs])
        for s in self.slaves:
            s.instantiate()
            s.setup_experiment(0.0, 1000.0)
            s.enter_initialization_mode()

    def each(self, method: str, *args):
        return [getattr(s, method)(*args) for s in self.slaves]

    def outputs_now(self) -> list[list[float]]:
        got = []
        for s in self.slaves:
            buf = real_array(len(self.outputs))
            s.get_real(self.out_vr, len(self.outputs), buf)
            got.append(list(buf))
        return got

    def set_inputs(self, values) -> None:
        if self.inputs:
            self.each("set_real", self.in_vr, len(self.inputs), real_array(len(values), values))

    def random_inputs(self, rng) -> list[float]:
        return [AROUND[v.unit or v.declaredType.unit][0] + AROUND[v.unit or v.declaredType.unit][1] * rng.normal()
                for v in self.inputs]

    def free(self) -> None:
        self.each("free_instance")


def _same(a: list[float], b: list[float]) -> bool:
    """Bit for bit (NaN equal to NaN)."""
    return np.array(a, float).tobytes() == np.array(b, float).tobytes()


@pytest.mark.parametrize("seed", [1, 2])
def test_each_fmi3_build_steps_bit_for_bit_as_the_fmi2_build(builds, seed):
    rng = np.random.default_rng(seed)
    pair = Pair(builds)
    try:
        pair.set_inputs(pair.random_inputs(rng))
        first = pair.outputs_now()   # initialization mode: what exit will compute
        pair.each("exit_initialization_mode")
        assert _same(*first) and _same(*pair.outputs_now())
        t = 0.0
        for k in range(300):
            if k % 7 == 0:
                pair.set_inputs(pair.random_inputs(rng))
            h = float(rng.choice([0.0, 0.01, 0.05, 0.2, 1.0]))
            pair.each("do_step", t, h)
            t += h
            a, b = pair.outputs_now()
            assert _same(a, b), (k, t)
        assert all(math.isfinite(x) for x in a)
        assert pair.slaves[1]._get("fmi3GetFloat64", ctypes.c_double, [len(pair.slaves[0].model_description
                                                                            .modelVariables)]) == [t]   # time
    finally:
        pair.free()


def test_the_fmu_state_of_each_fmi3_build_is_got_set_and_serialized(builds):
    rng = np.random.default_rng(7)
    pair = Pair(builds)
    s3 = pair.slaves[1]
    try:
        pair.each("exit_initialization_mode")
        inputs = [pair.random_inputs(rng) for _ in range(20)]
        for k in range(10):
            pair.set_inputs(inputs[k])
            pair.each("do_step", 0.1 * k, 0.1)
        state = s3.get_fmu_state()
        size = ctypes.c_size_t()
        assert s3._f["fmi3SerializedFMUStateSize"](s3.component, state, ctypes.byref(size)) == 0
        blob = (ctypes.c_uint8 * size.value)()
        assert s3._f["fmi3SerializeFMUState"](s3.component, state, blob, size) == 0
        for k in range(10, 20):   # both go on
            pair.set_inputs(inputs[k])
            pair.each("do_step", 0.1 * k, 0.1)
        ahead = pair.outputs_now()
        assert _same(*ahead)
        restored = ctypes.c_void_p()
        assert s3._f["fmi3DeserializeFMUState"](s3.component, blob, size, ctypes.byref(restored)) == 0
        s3.set_fmu_state(restored)   # the FMI 3.0 build back at step 10 (from the bytes), again to 20
        for k in range(10, 20):
            buf = real_array(len(pair.inputs), inputs[k])
            s3.set_real(pair.in_vr, len(pair.inputs), buf)
            s3.do_step(0.1 * k, 0.1)
        buf = real_array(len(pair.outputs))
        s3.get_real(pair.out_vr, len(pair.outputs), buf)
        assert _same(list(buf), ahead[1])
        assert s3._f["fmi3DeserializeFMUState"](s3.component, blob, ctypes.c_size_t(size.value - 1),
                                                ctypes.byref(restored)) == 3
        s3.free_fmu_state(restored)
        s3.free_fmu_state(state)
    finally:
        pair.free()


def _first_real_parameter(md):
    return next(v for v in md.modelVariables if v.causality == "parameter" and v.type == "Float64")


@pytest.fixture
def boat(builds):
    """The unit's FMI 3.0 build as instance 'boat', in initialization mode (freed after)."""
    pair = Pair(builds, name="boat")
    yield pair, pair.slaves[1]
    pair.free()


def test_a_non_finite_input_is_fmi3error_naming_instance_variable_value_and_time(boat):
    pair, s3 = boat
    if pair.inputs:   # an input, while stepping
        s3.exit_initialization_mode()
        s3.do_step(0.0, 0.5)
        first, when = pair.inputs[0], "0.5"
    else:             # a unit without inputs (the signal generator): a parameter, in initialization
        first, when = _first_real_parameter(s3.model_description), "0"
    with pytest.raises(FmiError) as err:
        s3.set_real(vr_array([first.valueReference]), 1, real_array(1, [math.nan]))
    e = err.value
    assert (e.unit, e.function, e.status, e.variables) == ("boat", "fmi3SetFloat64", 3, (first.name,))
    message = e.messages[-1]
    assert f"instance 'boat' at t = {when} s" in message and f"'{first.name}'" in message and "nan" in message
    assert "fmi2" not in str(e)


def test_a_parameter_out_of_range_fails_fmi3_initialization_naming_it(boat, builds):
    pair, s3 = boat
    bounded = [v for v in s3.model_description.modelVariables if v.causality == "parameter"
               and v.type == "Float64" and v.min is not None]
    if not bounded:
        pytest.skip(f"{builds[1].stem} has no Float64 parameter with a min")
    v = bounded[0]
    bad = float(v.min) - 1.0
    s3.set_real(vr_array([v.valueReference]), 1, real_array(1, [bad]))
    with pytest.raises(FmiError) as err:
        s3.exit_initialization_mode()
    e = err.value
    assert (e.function, e.status) == ("fmi3ExitInitializationMode", 3)
    assert f"invalid parameter: {v.name} = {bad:.17g}: must be a finite number" in e.messages[-1]
    assert "instance 'boat' at t = 0 s" in e.messages[-1]


def test_a_wrong_instantiation_token_is_refused_with_a_message(builds):
    s3 = Fmu3Slave("boat", builds[1])
    token = s3.model_description.instantiationToken
    s3.model_description.instantiationToken = "{00000000-0000-0000-0000-000000000000}"
    try:
        with pytest.raises(FmiError) as err:
            s3.instantiate()
        assert err.value.function == "fmi3InstantiateCoSimulation"
        assert "instantiation token '{00000000-0000-0000-0000-000000000000}' does not match" in err.value.messages[-1]
        assert token in err.value.messages[-1] and "instance 'boat'" in err.value.messages[-1]
    finally:
        s3.model_description.instantiationToken = token


# -- a host that is not Python --------------------------------------------------------------------
HOST_SOURCE = Path(__file__).resolve().parent / "fmi3_host.c"
#: the host's run: steps of HOST_STEP_S s
HOST_STEPS, HOST_STEP_S = 200, 0.05


def host_input(md) -> tuple[int, float]:
    """(value reference, value) the host sets before initialization ends: the first input,
    half a spread off its centre (AROUND), or, for a unit without inputs, its first real
    parameter at its start value."""
    inputs = [v for v in md.modelVariables if v.causality == "input"]
    if inputs:
        centre, spread = AROUND[inputs[0].unit or inputs[0].declaredType.unit]
        return inputs[0].valueReference, centre + 0.5 * spread
    parameter = _first_real_parameter(md)
    return parameter.valueReference, float(parameter.start)


def host_arguments(md) -> list[str]:
    """fmi3_host's arguments for the FMI 3.0 build of ``md`` but the library and UNLOAD:
    TOKEN STEPS STEP_S, then IN_VR IN_VALUE OUT_VR..."""
    in_vr, value = host_input(md)
    outputs = [str(v.valueReference) for v in md.modelVariables if v.causality == "output"]
    return [md.instantiationToken, str(HOST_STEPS), repr(HOST_STEP_S), str(in_vr), repr(value), *outputs]


def hosted_outputs(stdout: str) -> list[list[float]]:
    """fmi3_host's printed outputs, one list a step."""
    return [[float(x) for x in line.split(",")] for line in stdout.splitlines()]


@pytest.fixture(scope="module")
def fmi3_host(tmp_path_factory) -> Path:
    """``fmi3_host.c`` compiled with the system compiler and fmpy's FMI 3.0 headers."""
    from tests.helpers import compile_c_host
    return compile_c_host(HOST_SOURCE, tmp_path_factory.mktemp("fmi3_host") / "fmi3_host")


@pytest.mark.hosts
@pytest.mark.parametrize("unload", [0, 1])
def test_a_c_host_without_python_runs_each_fmi3_build_as_our_fmi_layer(builds, fmi3_host, unload, tmp_path):
    md = read_model_description(str(builds[1]))
    with zipfile.ZipFile(builds[1]) as z:
        z.extractall(tmp_path)
    library = tmp_path / "binaries" / "x86_64-linux" / f"{builds[1].stem}.so"
    args = host_arguments(md)
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTHON") and k not in ("LD_PRELOAD", "VIRTUAL_ENV")}
    proc = subprocess.run([str(fmi3_host), str(library), *args[:3], str(unload), *args[3:]],
                          capture_output=True, text=True, env=env)
    assert proc.returncode == 0, proc.stderr   # returned from main, the library unloaded or not
    hosted = hosted_outputs(proc.stdout)
    (in_vr, value), outputs = host_input(md), [v.valueReference for v in md.modelVariables if v.causality == "output"]
    steps, h = HOST_STEPS, HOST_STEP_S
    slave = Fmu3Slave("host", builds[1], md)
    slave.instantiate()
    slave.setup_experiment(0.0)
    slave.enter_initialization_mode()
    slave.set_real(vr_array([in_vr]), 1, real_array(1, [value]))
    slave.exit_initialization_mode()
    ours = []
    for k in range(steps):
        slave.do_step(k * h, h)
        ours.append(slave.get_reals(outputs))
    slave.free_instance()
    assert len(hosted) == steps and _same(hosted, ours)
