"""Every FMU of the build under ``fmpy simulate``: a Python host that unloads the
library (``dlclose``) before the process exits normally.

Each FMU gets a stepped input (or, with no inputs, its parameters' defaults) and
its outputs are compared with the same calls made through our own FMI layer
(:mod:`master.fmi`) in this process.  The process must exit with status 0 every
time, every other run under ``MALLOC_CHECK_=3`` with glibc's debug allocator preloaded
(it aborts at the first heap corruption it sees), the others as a user runs it
(``tests/malloc_check.py``: the two lay the heap out differently): with pythonfmu 0.7.0's binary, ``SubmarinePlant`` aborted at exit in 7 of 8
runs ("corrupted double-linked list"); the FMUs now carry the project's own export
library (``fmus/export/pyfmi2.c``).  Heap corruption is intermittent, so the runs
repeat: the plant 20 times, every other FMU 3 times, all of them two at a time
(``tests/hosts/side_by_side.py``); the run through our FMI layer is made once per
session (``tests/hosts/conftest.py``: the C host's runs are compared with it too).
"""
from __future__ import annotations

import csv
import os
import subprocess
import sys
from concurrent.futures import Future
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description

from tests.hosts.malloc_check import AS_A_SHELL, exit_env
from tests.hosts.side_by_side import Ahead, selected
from master.cosim.fmi import Fmu2Slave, real_array, vr_array

pytestmark = pytest.mark.hosts

STOP_S, STEP_S, STEP_AT_S = 20.0, 0.01, 2.0

#: model -> (input values before the step, the input that steps, its value after it)
DRIVES = {
    "SubmarinePlant": ({"stern_plane_deg": 0.0, "bow_plane_deg": 0.0, "rudder_deg": 0.0}, "stern_plane_deg", 10.0),
    "LinearPlant": ({"stern_plane_deg": 0.0, "bow_plane_deg": 0.0, "rudder_deg": 0.0}, "bow_plane_deg", 5.0),
    "SteadyStateDecoupling": ({"ordered_depth_ft": 100.0, "ordered_pitch_deg": 0.0, "depth_ft": 100.0,
                               "pitch_deg": 0.0, "speed_fps": 18.5778}, "ordered_depth_ft", 110.0),
    "TotalDecoupling": ({"ordered_depth_ft": 100.0, "ordered_pitch_deg": 0.0, "depth_ft": 100.0,
                         "pitch_deg": 0.0, "speed_fps": 15.2}, "ordered_depth_ft", 110.0),
    "DesignedCompensator": ({"ordered_depth_ft": 100.0, "ordered_pitch_deg": 0.0, "depth_ft": 100.0,
                             "pitch_deg": 0.0, "speed_fps": 18.5778}, "ordered_depth_ft", 110.0),
    "PlaneActuator": ({"command_deg": 0.0, "speed_fps": 18.5778}, "command_deg", 20.0),
    "PlaneActuators": ({"stern_plane_command_deg": 0.0, "bow_plane_command_deg": 0.0, "rudder_command_deg": 0.0,
                        "speed_fps": 18.5778}, "rudder_command_deg", -20.0),
    "SignalGenerator": ({}, None, None),
    # before the jam (at 10 s) the stern plane angle passes through
    "JamRecovery": ({"stern_plane_in_deg": 0.0, "bow_plane_command_in_deg": 0.0}, "stern_plane_in_deg", 5.0),
    # a response ramping past the trigger: the first execute at 10 s, a reversal after it
    "ZigZag": ({"response_deg": 0.0}, "response_deg", -15.0),
}
#: a native twin (``<Name>Native``, fmus/native/) is driven as its Python twin
DRIVES.update({f"{name}Native": DRIVES[name] for name in ("SubmarinePlant", "LinearPlant", "PlaneActuator",
                                                          "PlaneActuators", "SteadyStateDecoupling", "TotalDecoupling",
                                                          "DesignedCompensator", "SignalGenerator", "ZigZag",
                                                          "JamRecovery")})
REPEATS = {"SubmarinePlant": 20}

#: the ``fmpy`` command of this environment, as a user runs it
_SCRIPT = Path(sys.executable).with_name("fmpy")
FMPY = [str(_SCRIPT)] if _SCRIPT.exists() else [sys.executable, "-c", "import sys; from fmpy.cli import main; sys.exit(main())"]


def _all_models(build_module) -> list[str]:
    return list(build_module.PYTHON_FMUS) + list(build_module.NATIVE_FMUS)


def test_every_built_fmu_has_a_drive(build_module):
    assert sorted(DRIVES) == sorted(_all_models(build_module))


def _write_input(path: Path, model: str) -> None:
    base, stepped, after = DRIVES[model]
    names = list(base)
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["time", *names])
        before = [base[n] for n in names]
        later = [after if n == stepped else base[n] for n in names]
        w.writerow([0.0, *before])
        w.writerow([STEP_AT_S, *before])   # two rows at one time: a step
        w.writerow([STEP_AT_S, *later])
        w.writerow([STOP_S, *later])


def fmpy_cli(fmu: Path, workdir: Path, extra: list[str] = (), i: int = 0) -> subprocess.CompletedProcess:
    """``fmpy simulate`` in ``workdir``; the ``i``-th repetition's environment (:func:`exit_env`)."""
    model = fmu.stem
    out = workdir / f"{model}.out.csv"
    cmd = [*FMPY, "simulate", str(fmu), "--stop-time", repr(STOP_S),
           "--step-size", repr(STEP_S), "--output-interval", repr(STEP_S), "--output-file", str(out), *extra]
    if DRIVES[model][0]:
        inp = workdir / f"{model}.in.csv"
        _write_input(inp, model)
        cmd += ["--input-file", str(inp)]
    env = exit_env(i)
    return subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300, cwd=workdir, **AS_A_SHELL)


def our_fmi_layer(fmu: Path) -> tuple[list[str], np.ndarray]:
    """The calls fmpy's fixed-step loop makes, through master.fmi."""
    md = read_model_description(str(fmu))
    by_name = {v.name: v for v in md.modelVariables}
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    base, stepped, after = DRIVES[fmu.stem]
    in_vrs = [by_name[n].valueReference for n in base]
    out_vrs = [by_name[n].valueReference for n in outputs]
    slave = Fmu2Slave(fmu.stem, fmu, md)
    slave.instantiate()
    slave.setup_experiment(0.0, None)
    slave.enter_initialization_mode()

    def inputs(t: float) -> None:
        if in_vrs:
            values = [after if (n == stepped and t >= STEP_AT_S) else base[n] for n in base]
            slave.set_real(vr_array(in_vrs), len(in_vrs), real_array(len(in_vrs), values))

    inputs(0.0)
    slave.exit_initialization_mode()
    rows = [[0.0, *slave.get_reals(out_vrs)]]
    n = int(round(STOP_S / STEP_S))
    for k in range(n):
        t = k * STEP_S
        inputs(t)
        slave.do_step(t, STEP_S)
        rows.append([(k + 1) * STEP_S, *slave.get_reals(out_vrs)])
    slave.terminate()
    return outputs, np.array(rows)


def _read_output(path: Path, names: list[str]) -> np.ndarray:
    with path.open() as f:
        header = next(csv.reader(f))
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    cols = [0] + [header.index(n) for n in names]
    return data[:, cols]


@pytest.fixture(scope="module")
def fmpy_runs(request, built_fmus, host_pool, tmp_path_factory) -> Ahead:
    """``model -> [(folder, process)]``: the ``fmpy simulate`` runs of each selected
    model (the plant 20, every other FMU 3), all submitted to the session's pool at
    once, so that two run at every moment, from one model's into the next's."""
    root = tmp_path_factory.mktemp("fmpy_cli")

    def submit(model: str) -> list[tuple[Path, Future]]:
        runs = []
        for i in range(REPEATS.get(model, 3)):
            d = root / model / f"run{i}"
            d.mkdir(parents=True)
            runs.append((d, host_pool.submit(fmpy_cli, built_fmus / f"{model}.fmu", d, (), i)))
        return runs
    return Ahead(submit, selected(request, "test_fmpy_simulate_exits_cleanly_every_time_and_agrees", "model"))


@pytest.mark.parametrize("model", list(DRIVES))
def test_fmpy_simulate_exits_cleanly_every_time_and_agrees(model, fmpy_runs, fmi_layer_run):
    repeats = REPEATS.get(model, 3)
    names, ours = fmi_layer_run(model)  # in this process, while the runs go on
    dirs = [d for d, _ in fmpy_runs[model]]
    procs = [job.result() for _, job in fmpy_runs[model]]
    assert len(procs) == repeats
    codes = [p.returncode for p in procs]
    assert codes == [0] * repeats, (
        f"fmpy simulate {model}.fmu exit codes {codes} (134 = SIGABRT): "
        + next((p.stderr[-2000:] for p in procs if p.returncode), ""))
    for d in dirs:
        theirs = _read_output(d / f"{model}.out.csv", names)
        assert theirs.shape == ours.shape
        tol = 1e-9 * np.maximum(1.0, np.abs(ours))
        worst = np.max(np.abs(theirs - ours) - tol)
        assert worst <= 0.0, f"{model}: fmpy simulate and master.fmi differ by more than 1e-9 max(1, |ref|)"
    if DRIVES[model][1] is not None:
        # the step moved something: the comparison is not of constants
        assert np.ptp(ours[:, 1:], axis=0).max() > 1e-3


def test_fmpy_simulate_reports_a_refused_parameter_and_exits(built_fmus, tmp_path):
    """Bad input is an FMI error status with the FMU's message, not a crash."""
    proc = fmpy_cli(built_fmus / "PlaneActuator.fmu", tmp_path, ["--start-values", "time_constant_s", "0"])
    assert proc.returncode == 1, (proc.returncode, proc.stderr[-2000:])  # fmpy's own error exit, no signal
    text = proc.stdout + proc.stderr
    assert "time_constant_s" in text and "PlaneActuator instance" in text and "t = 0 s" in text, text[-2000:]
