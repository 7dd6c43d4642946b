"""A host that is not Python: ``tests/c_host/fmu_host.c`` drives our FMUs through dlopen.

The test compiles the host with the system compiler, runs it on the native
``PlaneActuatorNative`` and on the Python FMUs, and compares its CSV with the same
run through fmpy.  The Python FMUs' export library (``fmus/export/pyfmi2.c``) finds
the libpython that built them, so the host runs them in a clean environment (no
``LD_PRELOAD``, ``PYTHONHOME`` or ``PYTHONPATH``); the old way, libpython preloaded
(:func:`pythonfmu_environment`), still works.  The host returns from ``main`` as
real hosts do, with the library loaded or after ``dlclose``: every FMU of the build,
stepped, three times each way (under ``MALLOC_CHECK_=3`` with glibc's debug allocator,
and as a user runs it: ``tests/malloc_check.py``), must exit with 0.

The host processes run two at a time (``tests/hosts/side_by_side.py``); the runs of
both actuators are made once, and read by the three tests that compare them.
"""
from __future__ import annotations

import os
import site
import subprocess
import sys
import sysconfig
from concurrent.futures import Future
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from tests.hosts.malloc_check import AS_A_SHELL, exit_env, malloc_check_env
from tests.hosts.side_by_side import Ahead, selected
from tests.helpers import free_instance, load_build_native

HOST_SOURCE = Path(__file__).resolve().parent / "c_host" / "fmu_host.c"

#: (start, stop, step) and the host's settings: parameters before initialization,
#: and input steps (r:VR=VALUE@T); value references are those of both actuators
START, STOP, STEP = 0.0, 12.0, 0.05
SETTINGS = ["r:3=0.5", "r:8=8", "b:6=1", "r:1=14", "r:0=30",
            "r:0=-45@2", "r:1=25@4", "r:0=10@6.5", "r:1=9@8", "r:0=-5@10"]
OUTPUT_VRS = [2]


@pytest.fixture(scope="module")
def fmu_host(tmp_path_factory) -> Path:
    """The C host, compiled with the system compiler against fmpy's FMI 2.0 headers."""
    build_native = load_build_native()
    try:
        compiler = build_native.find_compiler()
    except build_native.NativeBuildError as exc:
        pytest.skip(str(exc))
    exe = tmp_path_factory.mktemp("c_host") / "fmu_host"
    cmd = [compiler, "-std=c99", "-O2", "-Wall", "-Wextra", f"-I{build_native.fmi2_header_dir()}",
           str(HOST_SOURCE), "-o", str(exe), "-ldl", "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert "warning" not in proc.stderr, proc.stderr
    return exe


def pythonfmu_environment() -> dict[str, str]:
    """What a C host needs to run a pythonfmu FMU with this interpreter.

    pythonfmu's binary does not link libpython (it expects to be loaded by a Python
    process), so the host preloads this interpreter's shared libpython; the embedded
    interpreter then needs ``PYTHONHOME`` (its standard library) and ``PYTHONPATH``
    (the site-packages holding numpy and scipy, also those of a venv).
    """
    if not sysconfig.get_config_var("Py_ENABLE_SHARED"):
        pytest.skip(f"{sys.executable} has no shared libpython (built without --enable-shared): "
                    f"a C host cannot embed it to run pythonfmu FMUs")
    libpython = Path(sysconfig.get_config_var("LIBDIR")) / sysconfig.get_config_var("INSTSONAME")
    if not libpython.exists():
        pytest.skip(f"shared libpython {libpython} of {sys.executable} not found")
    env = dict(os.environ)
    env["LD_PRELOAD"] = str(libpython)
    env["PYTHONHOME"] = sys.base_prefix
    env["PYTHONPATH"] = os.pathsep.join(site.getsitepackages())
    return env


def clean_environment() -> dict[str, str]:
    """The environment without anything Python: a native FMU needs none of it."""
    return {k: v for k, v in os.environ.items() if not k.startswith("PYTHON") and k != "LD_PRELOAD"}


def host_command(host: Path, fmu: Path, workdir: Path, csv: Path, settings: list[str]) -> list[str]:
    md = read_model_description(str(fmu))
    unzipped = Path(extract(str(fmu), unzipdir=str(workdir / fmu.stem)))
    binary = unzipped / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"
    return [str(host), str(binary), md.guid, (unzipped / "resources").as_uri(), repr(START), repr(STOP),
            repr(STEP), str(csv), ",".join(map(str, OUTPUT_VRS)), *settings]


def run_host(host: Path, fmu: Path, workdir: Path, env: dict[str, str]) -> np.ndarray:
    csv = workdir / f"{fmu.stem}.csv"
    cmd = host_command(host, fmu, workdir, csv, SETTINGS)
    env = malloc_check_env(env)
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=120)
    assert proc.returncode == 0, f"fmu_host failed ({proc.returncode}):\n{proc.stderr}"
    header = csv.read_text().splitlines()[0]
    assert header == "time," + ",".join(f"vr{vr}" for vr in OUTPUT_VRS)
    return np.loadtxt(csv, delimiter=",", skiprows=1)


def run_fmpy(fmu: Path, instance: str) -> np.ndarray:
    """The host's calls, in the host's order, through fmpy in this process."""
    md = read_model_description(str(fmu))
    slave = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(fmu)),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName=instance)
    slave.instantiate()
    timed = []
    for setting in SETTINGS:
        kind, rest = setting.split(":")
        vr, value = rest.split("=")
        value, _, at = value.partition("@")
        if at:
            timed.append([float(at), int(vr), float(value), False])
        elif kind == "b":
            slave.setBoolean([int(vr)], [float(value) != 0.0])
        else:
            slave.setReal([int(vr)], [float(value)])
    slave.setupExperiment(startTime=START, stopTime=STOP)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    rows = [[START, *slave.getReal(OUTPUT_VRS)]]
    for k in range(int(np.floor((STOP - START) / STEP + 0.5))):
        t = START + k * STEP
        for item in timed:
            if not item[3] and t >= item[0]:
                slave.setReal([item[1]], [item[2]])
                item[3] = True
        slave.doStep(t, STEP)
        rows.append([START + (k + 1) * STEP, *slave.getReal(OUTPUT_VRS)])
    slave.terminate()
    free_instance(slave, md.generationTool)
    return np.array(rows)


@pytest.fixture(scope="module")
def actuator_host_runs(fmu_host, native_fmu, built_fmus, host_pool, tmp_path_factory) -> dict[str, Future]:
    """The C host's runs of both actuators (:data:`SETTINGS`), side by side: the
    native one in a clean environment, the pythonfmu one with libpython preloaded;
    ``"native"``/``"python"`` -> the future of its CSV (run once: three tests read them)."""
    native, python = tmp_path_factory.mktemp("native_actuator"), tmp_path_factory.mktemp("python_actuator")
    return {"native": host_pool.submit(lambda: run_host(fmu_host, native_fmu, native, clean_environment())),
            "python": host_pool.submit(lambda: run_host(fmu_host, built_fmus / "PlaneActuator.fmu", python,
                                                        pythonfmu_environment()))}


def test_c_host_runs_the_native_actuator_without_python(actuator_host_runs, native_fmu):
    reference = run_fmpy(native_fmu, "fmpy_native")
    host = actuator_host_runs["native"].result()
    assert host.shape == reference.shape == (241, 2)
    assert np.ptp(host[:, 1]) > 20.0
    np.testing.assert_allclose(host, reference, rtol=0.0, atol=1e-12)


def test_c_host_runs_the_pythonfmu_actuator_with_libpython_preloaded(actuator_host_runs, built_fmus):
    reference = run_fmpy(built_fmus / "PlaneActuator.fmu", "fmpy_python")
    host = actuator_host_runs["python"].result()
    assert host.shape == reference.shape == (241, 2)
    np.testing.assert_allclose(host, reference, rtol=0.0, atol=1e-12)


def test_c_host_results_of_both_actuators_agree(actuator_host_runs):
    native, python = actuator_host_runs["native"].result(), actuator_host_runs["python"].result()
    np.testing.assert_allclose(native, python, rtol=0.0, atol=1e-9)


@pytest.mark.parametrize("which", ["native", "python"])
def test_c_host_gets_a_logged_fmi_error_for_an_invalid_parameter(which, fmu_host, native_fmu, built_fmus, tmp_path):
    fmu, env = ((native_fmu, clean_environment()) if which == "native"
                else (built_fmus / "PlaneActuator.fmu", pythonfmu_environment()))
    env["FMU_HOST_LOGGING"] = "1"  # pythonfmu logs errors only with logging on
    cmd = host_command(fmu_host, fmu, tmp_path, tmp_path / "out.csv", ["r:3=0"])
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=120)
    assert proc.returncode == 3, proc.stderr  # a failed FMI call, not a crash
    assert "invalid parameter: time_constant_s = 0" in proc.stderr
    assert "returned status" in proc.stderr  # the host names the failed call


def test_a_host_without_numpy_gets_an_fmi_error_naming_the_package(fmu_host, built_fmus, tmp_path):
    """The embedded interpreter finds no numpy (a package on PYTHONPATH that
    refuses to import stands in for it): the FMU still instantiates, logs a fatal
    error naming numpy, and refuses to step -- a clear FMI error, not a crash."""
    blocker = tmp_path / "no_numpy" / "numpy"
    blocker.mkdir(parents=True)
    (blocker / "__init__.py").write_text(
        "raise ModuleNotFoundError(\"No module named 'numpy' (hidden by the test)\", name='numpy')\n")
    env = pythonfmu_environment()
    env["PYTHONPATH"] = os.pathsep.join([str(blocker.parent), env["PYTHONPATH"]])
    env["FMU_HOST_LOGGING"] = "1"  # pythonfmu logs errors only with logging on
    cmd = host_command(fmu_host, built_fmus / "PlaneActuator.fmu", tmp_path, tmp_path / "out.csv", [])
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=120)
    assert proc.returncode == 3, proc.stderr  # a failed FMI call, not a crash (a signal gives < 0)
    assert "needs the Python package 'numpy'" in proc.stderr, proc.stderr
    assert "returned status" in proc.stderr


# -- every FMU, both exits, repeated ----------------------------------------------------
def _drive_settings(fmu: Path) -> tuple[list[str], list[int]]:
    """The host's settings for the stepped input of tests/test_fmpy_cli.py's DRIVES."""
    from tests.hosts.test_fmpy_cli import DRIVES, STEP_AT_S
    md = read_model_description(str(fmu))
    by_name = {v.name: v.valueReference for v in md.modelVariables}
    base, stepped, after = DRIVES[fmu.stem]
    settings = [f"r:{by_name[n]}={v!r}" for n, v in base.items()]
    if stepped is not None:
        settings.append(f"r:{by_name[stepped]}={after!r}@{STEP_AT_S!r}")
    outputs = [v.valueReference for v in md.modelVariables if v.causality == "output"]
    return settings, outputs


def _host_run(host: Path, fmu: Path, workdir: Path, exit_mode: str, stop: float, i: int,
              hide_python: bool = False) -> subprocess.CompletedProcess:
    settings, outputs = _drive_settings(fmu)
    md = read_model_description(str(fmu))
    unzipped = Path(extract(str(fmu), unzipdir=str(workdir / fmu.stem)))
    binary = unzipped / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"
    cmd = [str(host), str(binary), md.guid, (unzipped / "resources").as_uri(), "0.0", repr(stop), "0.01",
           str(workdir / "out.csv"), ",".join(map(str, outputs)), *settings]
    if hide_python:
        empty = workdir / "empty"
        empty.mkdir(exist_ok=True)
        cmd = python_hidden(cmd, empty)
    env = dict(exit_env(i, clean_environment()), FMU_HOST_EXIT=exit_mode)
    return subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300, **AS_A_SHELL)


def _all_models() -> list[str]:
    from tests.hosts.test_fmpy_cli import DRIVES
    return list(DRIVES)


# -- this machine's Python hidden -----------------------------------------------------------
def python_installations() -> list[Path]:
    """The folders that hold this machine's Python for the FMUs: the interpreter's installation
    (libpython, the standard library) and the virtual environment (numpy, scipy, subpilot)."""
    return sorted({Path(sys.base_prefix).resolve(), Path(sys.prefix).resolve()})


def python_hidden(cmd: list[str], empty: Path) -> list[str]:
    """``cmd`` in a mount namespace of its own (``unshare -rm``) in which the empty folder ``empty``
    is bound over every folder of :func:`python_installations`: as on a machine without them."""
    mounts = " && ".join(f"mount --bind '{empty}' '{p}'" for p in python_installations())
    probe = " && ".join(f"! test -e '{p}/bin'" for p in python_installations())   # they are hidden
    return ["unshare", "-rm", "sh", "-c", f'{mounts} && {probe} && exec "$@"', "hidden", *cmd]


@pytest.fixture(scope="module")
def can_hide_python(tmp_path_factory) -> None:
    empty = tmp_path_factory.mktemp("empty")
    probe = subprocess.run(python_hidden(["true"], empty), capture_output=True, text=True)
    if probe.returncode != 0:
        pytest.skip(f"no mount namespace here (unshare -rm): {probe.stderr.strip()}")


def _native_models() -> list[str]:
    return [m for m in _all_models() if m.endswith("Native")]


@pytest.mark.hosts
@pytest.mark.parametrize("model", _native_models())
def test_c_host_runs_every_native_fmu_with_this_machines_python_hidden(model, can_hide_python, fmu_host, built_fmus,
                                                                        fmi_layer_run, tmp_path):
    """Each native FMU in a process that cannot see this machine's Python (nor the venv's numpy):
    it runs, returns from main with and without dlclose, and equals master.fmi's run."""
    _, ours = fmi_layer_run(model)
    for mode in ("return", "dlclose"):
        d = tmp_path / mode
        d.mkdir()
        proc = _host_run(fmu_host, built_fmus / f"{model}.fmu", d, mode, _stop_s(), 1, hide_python=True)
        assert proc.returncode == 0, (model, mode, proc.returncode, proc.stderr[-2000:])
        theirs = np.loadtxt(d / "out.csv", delimiter=",", skiprows=1, ndmin=2)
        assert theirs.shape == ours.shape
        assert np.all(np.abs(theirs - ours) <= 1e-9 * np.maximum(1.0, np.abs(ours))), model


@pytest.mark.hosts
def test_with_python_hidden_a_python_fmu_cannot_run(can_hide_python, fmu_host, built_fmus, tmp_path):
    """The hiding works: the pythonfmu plant finds no libpython there (an FMI error, not a crash)."""
    proc = _host_run(fmu_host, built_fmus / "SubmarinePlant.fmu", tmp_path, "return", 1.0, 1, hide_python=True)
    assert proc.returncode == 3, (proc.returncode, proc.stderr[-2000:])
    assert "libpython" in proc.stderr, proc.stderr[-2000:]


def _stop_s() -> float:
    from tests.hosts.test_fmpy_cli import STOP_S
    return STOP_S


@pytest.fixture(scope="module")
def every_fmu_runs(request, fmu_host, built_fmus, host_pool, tmp_path_factory) -> Ahead:
    """``model -> [((exit mode, i), folder, process)]``: the host's six runs of each
    selected model (:func:`test_c_host_runs_every_fmu_and_exits_normally`), all
    submitted to the session's pool at once."""
    from tests.hosts.test_fmpy_cli import STOP_S
    root = tmp_path_factory.mktemp("every_fmu")

    def submit(model: str) -> list[tuple[tuple[str, int], Path, Future]]:
        runs = []
        for mode, i in [(mode, i) for mode in ("return", "dlclose") for i in range(3)]:
            d = root / model / f"{mode}{i}"
            d.mkdir(parents=True)
            runs.append(((mode, i), d, host_pool.submit(_host_run, fmu_host, built_fmus / f"{model}.fmu", d, mode,
                                                        STOP_S, i)))
        return runs
    return Ahead(submit, selected(request, "test_c_host_runs_every_fmu_and_exits_normally", "model"))


@pytest.mark.hosts
@pytest.mark.parametrize("model", _all_models())
def test_c_host_runs_every_fmu_and_exits_normally(model, every_fmu_runs, fmi_layer_run):
    """No environment, main returns (with and without dlclose), three times each;
    the results equal master.fmi driving the same FMU (tests/test_fmpy_cli.py)."""
    _, ours = fmi_layer_run(model)  # in this process, while the runs go on
    runs = every_fmu_runs[model]
    jobs = [job for job, _, _ in runs]
    procs = [p.result() for _, _, p in runs]
    codes = {f"{m}{i}": p.returncode for (m, i), p in zip(jobs, procs)}
    assert all(c == 0 for c in codes.values()), (
        f"fmu_host {model}: exit codes {codes} (-6 = SIGABRT): "
        + next((p.stderr[-2000:] for p in procs if p.returncode), ""))
    for _, d, _ in runs:
        theirs = np.loadtxt(d / "out.csv", delimiter=",", skiprows=1, ndmin=2)
        assert theirs.shape == ours.shape
        assert np.all(np.abs(theirs - ours) <= 1e-9 * np.maximum(1.0, np.abs(ours))), model
