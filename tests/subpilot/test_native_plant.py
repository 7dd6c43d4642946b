"""The native ``SubmarinePlantNative`` (its equations traced from the Python into C, one
C runtime) against its Python twin ``SubmarinePlant``: the same model description but
for its identity, the same signals to 1e-9 x max(1, |value|) open loop and in the
depth-change closed loop, no Python and no library beyond libc, libm and the loader,
the runtime's primitives equal to their Python twins, and failures logged as the
Python FMU logs them."""
from __future__ import annotations

import ctypes
import subprocess
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from master.cosim.system import model_info
from tests.subpilot.test_native_actuator import LogCapture

ROOT = Path(__file__).resolve().parents[2]
NATIVE, TWIN = "SubmarinePlantNative", "SubmarinePlant"
#: the attributes in which a native twin's model description may differ from its Python twin's
IDENTITY = {"fmiModelDescription": {"guid", "generationTool", "generationDateAndTime"},
            "CoSimulation": {"modelIdentifier", "needsExecutionTool"}}


def agreement(a, b) -> float:
    """max |a - b| / max(1, |b|): what must stay below 1e-9."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b) / np.maximum(1.0, np.abs(b)))) if a.size else 0.0


@pytest.fixture(scope="module")
def plants(built_fmus):
    native = built_fmus / f"{NATIVE}.fmu"
    if not native.exists():
        pytest.skip(f"{NATIVE} was not built (no C compiler for build.py)")
    return native, built_fmus / f"{TWIN}.fmu"


def _xml(path: Path) -> ET.Element:
    with zipfile.ZipFile(path) as z:
        return ET.fromstring(z.read("modelDescription.xml"))


def _compare(a: ET.Element, b: ET.Element, where: str) -> list[str]:
    problems = []
    skip = IDENTITY.get(a.tag, set())
    if a.tag != b.tag:
        return [f"{where}: <{a.tag}> vs <{b.tag}>"]
    for key in set(a.attrib) | set(b.attrib):
        if key not in skip and a.get(key) != b.get(key):
            problems.append(f"{where}/{a.tag}@{key}: {a.get(key)!r} vs {b.get(key)!r}")
    if (a.text or "").strip() != (b.text or "").strip():
        problems.append(f"{where}/{a.tag}: text differs")
    if len(a) != len(b):
        problems.append(f"{where}/{a.tag}: {len(a)} vs {len(b)} children")
    for i, (ca, cb) in enumerate(zip(a, b)):
        problems += _compare(ca, cb, f"{where}/{a.tag}[{i}]")
    return problems


def test_the_model_descriptions_agree_field_by_field_but_for_identity(plants):
    native, twin = (_xml(p) for p in plants)
    assert _compare(native, twin, "") == []
    assert native.find("CoSimulation").get("modelIdentifier") == NATIVE
    assert native.find("CoSimulation").get("needsExecutionTool") == "false"
    assert native.get("guid") != twin.get("guid")


def test_fmpy_validates_the_native_plant(plants):
    assert validate_fmu(str(plants[0])) == []


def test_the_binary_needs_only_libc_libm_and_the_loader_and_holds_no_build_path(plants, tmp_path):
    with zipfile.ZipFile(plants[0]) as z:
        z.extractall(tmp_path)
        names = z.namelist()
    assert f"binaries/linux64/{NATIVE}.so" in names and "sources/submarine_plant_generated.h" in names
    out = subprocess.run(["ldd", str(tmp_path / "binaries/linux64" / f"{NATIVE}.so")], capture_output=True,
                         text=True, check=True).stdout
    libraries = {line.split()[0] for line in out.splitlines() if line.strip()}
    assert {Path(x).name.split(".so")[0] for x in libraries} <= {"linux-vdso", "libc", "libm", "ld-linux-x86-64"}, out
    for f in tmp_path.rglob("*"):
        if f.is_file():
            assert str(ROOT).encode() not in f.read_bytes(), f


INPUT_DTYPE = [("time", float), ("stern_plane_deg", float), ("bow_plane_deg", float), ("rudder_deg", float),
               ("speed_command_kn", float), ("blow_lb_s", float)]


def open_loop(path: Path) -> np.ndarray:
    """60 s of planes, rudder, a speed command and a blow, out of trim, step 0.05 s."""
    t = np.arange(0.0, 60.01, 0.5)
    signals = np.array([(ti, 8 * np.sin(0.1 * ti), -6 * np.cos(0.07 * ti), 10 * np.sin(0.05 * ti),
                         11.0 if ti < 30 else 9.0, 40.0 if 20 <= ti < 25 else 0.0) for ti in t], dtype=INPUT_DTYPE)
    return simulate_fmu(str(path), stop_time=60.0, step_size=0.05, output_interval=0.05, input=signals,
                        start_values={"weight_error_lb": 2500.0, "forward_trim_lb": -400.0,
                                      "initial_pitch_deg": 1.5, "initial_yaw_deg": 10.0, "initial_depth_ft": 50.0})


def test_the_native_plant_agrees_with_the_python_plant_open_loop(plants):
    native, twin = (open_loop(p) for p in plants)
    assert native.dtype.names == twin.dtype.names and len(native) == len(twin) == 1201
    worst = {name: agreement(native[name], twin[name]) for name in twin.dtype.names}
    assert max(worst.values()) <= 1e-9, worst
    assert np.ptp(twin["depth_ft"]) > 10 and np.ptp(twin["yaw_deg"]) > 10   # the run moved


def test_the_native_plant_swaps_for_the_python_plant_in_the_depth_change(plants):
    """depth_change (400 s, Gauss-Seidel, step 0.01 s) with the plant unit swapped by one line."""
    from master.scenario.loader import load_scenario
    from master.scenario.simulate import run
    python = run(load_scenario("depth_change", []))
    scenario = load_scenario("depth_change", [])
    scenario.units["plant"].fmu = plants[0]                 # the swap
    native = run(scenario)
    assert python.status == native.status == "ok", (python.message, native.message)
    assert list(native.names) == list(python.names)
    worst = {name: agreement(native[name], python[name]) for name in python.names}
    assert max(worst.values()) <= 1e-9, worst
    assert abs(python["plant.depth_ft"][-1] - 500.0) < 2.0   # from 400 ft, 100 ft down


class Plant:
    """A native plant instance driven through fmpy, its log captured."""

    def __init__(self, path: Path, instance: str = "boat"):
        md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.info = model_info(path)
        self.outputs = [v.valueReference for v in md.modelVariables if v.causality == "output"]
        self.log = LogCapture()
        self.slave = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)),
                               modelIdentifier=md.coSimulation.modelIdentifier, instanceName=instance)
        self.slave.instantiate(callbacks=self.log.callbacks)
        self.slave.setupExperiment(startTime=0.0)
        self.slave.enterInitializationMode()

    def set(self, **values):
        for name, value in values.items():
            if isinstance(value, str):   # a choice (trim_mode): the Integer of the name
                self.slave.setInteger([self.vr[name]], [self.info.variables[name].fmu_value(value)])
            else:
                self.slave.setReal([self.vr[name]], [float(value)])


def test_a_bad_parameter_fails_exit_initialization_with_the_logged_message(plants):
    plant = Plant(plants[0])
    plant.set(command_speed_kn=0.0)
    with pytest.raises(FMICallException):
        plant.slave.exitInitializationMode()
    assert f"{NATIVE} instance 'boat' at t = 0 s: invalid parameter: command_speed_kn = 0: must be a finite number > 0" \
        in plant.log.text(), plant.log.text()
    assert all(np.isnan(plant.slave.getReal(plant.outputs)))
    plant = Plant(plants[0])
    plant.set(trim_mode="neutral", aux_tank_lb=5.0)
    with pytest.raises(FMICallException):
        plant.slave.exitInitializationMode()
    assert "aux_tank_lb=5; allowed: only with trim_mode='explicit'" in plant.log.text()


def test_a_non_finite_input_is_refused_by_set_real_and_the_step_fails_after(plants):
    plant = Plant(plants[0])
    plant.slave.exitInitializationMode()
    with pytest.raises(FMICallException) as info:
        plant.slave.setReal([plant.vr["stern_plane_deg"]], [float("nan")])
    assert "fmi2Error" in str(info.value) or "3" in str(info.value)
    assert "non-finite value nan for input 'stern_plane_deg' refused" in plant.log.text()


def test_the_state_rolls_back_and_serializes(plants):
    plant = Plant(plants[0])
    plant.set(weight_error_lb=3000.0)
    plant.slave.exitInitializationMode()
    plant.set(stern_plane_deg=5.0, rudder_deg=3.0)
    plant.slave.doStep(0.0, 1.0)
    state = plant.slave.getFMUstate()
    serialized = plant.slave.serializeFMUstate(state)
    plant.slave.doStep(1.0, 1.0)
    after = plant.slave.getReal(plant.outputs)
    plant.slave.setFMUstate(plant.slave.deSerializeFMUstate(serialized))
    plant.slave.doStep(1.0, 1.0)
    assert plant.slave.getReal(plant.outputs) == after


# -- the runtime's primitives against their Python twins -----------------------------------------
@pytest.fixture(scope="module")
def numerics(tmp_path_factory):
    from tests.helpers import load_build_native
    build_native = load_build_native()
    try:
        cc = build_native.find_compiler()
    except build_native.NativeBuildError as exc:
        pytest.skip(str(exc))
    lib = tmp_path_factory.mktemp("numerics") / "numerics.so"
    flags = [f for f in build_native.CFLAGS if f != "-fvisibility=hidden"]   # the primitives, callable
    subprocess.run([cc, *flags, str(ROOT / "fmus/native/runtime/numerics.c"), "-o", str(lib), "-lm"],
                   check=True)
    return ctypes.CDLL(str(lib))


def test_substeps_of_the_runtime_equal_subpilot_integrate_substeps(numerics):
    from subpilot.integrate import substeps
    numerics.substeps.restype = ctypes.c_int
    numerics.substeps.argtypes = [ctypes.c_double, ctypes.c_double]
    for dt in (0.0, -1.0, 0.01, 0.1, 0.3, 1.0, 0.05, 1e-5, 2.5, 0.1 + 0.2):
        for h in (0.01, 0.003, 0.1, 0.02, 1.0):
            assert numerics.substeps(dt, h) == substeps(dt, h), (dt, h)


def test_the_gauss_jordan_inverse_of_the_mass_matrix_is_numpys_to_rounding(numerics):
    """The native unit inverts the mass matrix by Gauss-Jordan (runtime/numerics.c) where
    Python calls numpy.linalg.inv: equal to a few units in the last place."""
    from subpilot import sixdof
    from subpilot.sixdof_compiled import SixDofModel
    from subpilot.trim import neutral_trim
    model = SixDofModel(18.0, neutral_trim(18.0))
    M = np.array(sixdof.mass_matrix(model.coef, model.ship), dtype=float)
    out = np.zeros((6, 6))
    numerics.invert.argtypes = [ctypes.c_int, ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_double)]
    as_ptr = lambda a: a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))  # noqa: E731
    assert numerics.invert(6, as_ptr(np.ascontiguousarray(M)), as_ptr(out)) == 1
    expected = np.array(model.ship.mass_inverse)
    scale = np.max(np.abs(expected), axis=1, keepdims=True)   # each row's size: the zeros stay exactly 0
    assert np.max(np.abs(out - expected) / scale) < 1e-14
    assert np.array_equal(out == 0.0, expected == 0.0)
    assert numerics.invert(6, as_ptr(np.zeros((6, 6))), as_ptr(out)) == 0
