"""A whole closed loop in one C process: ``tests/c_host/loop_host.c``, as Simulink runs it.

The host dlopens every FMU binary of a closed loop (plant, compensator, actuators
and the SignalGenerator instances that carry the time-varying inputs), runs it
with libcosim's fixed-step Jacobi (zero-order hold, direct exchange), frees every
instance, instantiates and runs it again with the libraries kept loaded, and
returns from main (``--dlclose``: after dlclosing every library).  Its plan is
written here from the SSP archive of a shipped scenario
(``python -m master export-ssp NAME --set stop_time_s=20``, read back with
:func:`master.ssp.scenario_from_ssp` keeping the generators as units, the system
from :func:`master.scenario.build_system`: units, parameter values, connections
with their unit conversion).

What is required:

* the host runs with a clean environment (no ``PYTHONHOME``, ``PYTHONPATH``,
  ``LD_PRELOAD``: the FMUs' export library, fmus/export/pyfmi2.c, finds libpython
  itself) under ``MALLOC_CHECK_=3``, for each scenario in both exit modes, three
  times each, and exits with status 0 every time;
* both runs agree with our master's run of the same archive
  (``python -m master run X.ssp --algorithm jacobi --coupling zoh --exchange direct``,
  here through the Python API with every step recorded) to
  ``|d| <= 1e-9 * max(1, |ref|)`` at every sample for every output of plant,
  compensator and actuators; run 2 equals run 1 byte for byte;
* bad input (an actuator time constant of 0 or below, a compensator gain that
  sends the boat past 85 deg of pitch) gives an FMI status above fmi2Warning, a
  logged message naming the unit, the variable and the time, and the host's own
  failure code: no crash, no signal.

About ``MALLOC_CHECK_=3``: since glibc 2.34 the variable does nothing unless
glibc's malloc debug library (``libc_malloc_debug.so.0``) is in the process
(glibc NEWS 2.34; on this Debian glibc 2.36 an overflowing write and free go
unnoticed without it).  Rather than preloading it (the environment stays clean),
the host is linked with it when the system has it, and
:func:`test_the_malloc_checker_is_active_in_the_host` proves the checker is on:
the host's ``--heap-self-test`` writes one byte past a block and frees it, which
must abort under ``MALLOC_CHECK_=3`` and pass unnoticed without it.

The host processes run two at a time (``tests/hosts/side_by_side.py``: every
scenario's, then every bad input's, submitted at once); our master's runs are made
in this process meanwhile, and only where a test compares with them.
"""
from __future__ import annotations

import functools
import os
import signal
import subprocess
import time
from concurrent.futures import Future
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract

from master import cli
from master.scenario.simulate import run
from master.scenario.document import build_system, from_document
from master.scenario.loader import load_scenario
from master.scenario.ssp import SIGNAL_GENERATOR, scenario_from_ssp
from tests.helpers import load_build_native
from tests.hosts.side_by_side import Ahead, selected

pytestmark = pytest.mark.hosts

ROOT = Path(__file__).resolve().parents[2]
HOST_SOURCE = ROOT / "tests" / "hosts" / "c_host" / "loop_host.c"
#: the shipped closed-loop scenarios run: non-linear and linear plant, both compensators,
#: and the native C actuators (three instances of one binary that dlclose really unloads;
#: the Python FMUs' library is linked -z nodelete)
SCENARIOS = ("depth_change", "turn", "linear_depth_change", "total_decoupling", "depth_change_native_actuators")
STOP_S = 20.0            #: shortened runs (the shipped ones are 400 s)
REPEATS = 3              #: host processes per scenario and exit mode
EXIT_MODES = {"return": [], "dlclose": ["--dlclose"]}
RTOL = 1e-9              #: |d| <= RTOL * max(1, |ref|)
HOST_TIMEOUT_S = 240
#: the host's exit statuses (loop_host.c)
EXIT_OK, EXIT_USAGE, EXIT_LOAD, EXIT_FMI = 0, 1, 2, 3
MALLOC_DEBUG = ("-Wl,--no-as-needed", "-l:libc_malloc_debug.so.0", "-Wl,--as-needed")


# -- the host ----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def loop_host(tmp_path_factory) -> Path:
    """The C host, compiled with the system compiler against fmpy's FMI 2.0 headers
    (linked with glibc's malloc debug library when there is one: module doc)."""
    build_native = load_build_native()
    try:
        compiler = build_native.find_compiler()
    except build_native.NativeBuildError as exc:
        pytest.skip(str(exc))
    exe = tmp_path_factory.mktemp("loop_host") / "loop_host"
    base = [compiler, "-std=c99", "-O2", "-Wall", "-Wextra", "-pedantic",
            f"-I{build_native.fmi2_header_dir()}", str(HOST_SOURCE), "-o", str(exe), "-ldl"]
    proc = subprocess.run(base + list(MALLOC_DEBUG), capture_output=True, text=True)
    if proc.returncode != 0:  # no libc_malloc_debug.so.0 (glibc < 2.34 checks without it)
        proc = subprocess.run(base, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert "warning" not in proc.stderr, proc.stderr
    return exe


def host_environment() -> dict[str, str]:
    """This process's environment without anything Python or preloaded, and
    ``MALLOC_CHECK_=3``."""
    drop = ("PYTHON", "PYFMI2_", "LD_PRELOAD", "LD_LIBRARY_PATH", "VIRTUAL_ENV", "MALLOC_")
    env = {k: v for k, v in os.environ.items() if not k.startswith(drop)}
    env["MALLOC_CHECK_"] = "3"
    return env


def run_host(host: Path, plan: Path, outdir: Path, flags=(), timeout: float = HOST_TIMEOUT_S):
    outdir.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    proc = subprocess.run([str(host), *flags, str(plan), str(outdir)], capture_output=True, text=True,
                          env=host_environment(), timeout=timeout)
    return proc, time.perf_counter() - t0


def describe(proc) -> str:
    code = proc.returncode
    what = f"killed by {signal.Signals(-code).name}" if code < 0 else f"exit status {code}"
    return f"{what}; stderr:\n{proc.stderr[-6000:]}"


# -- the plan from an SSP export ------------------------------------------------------------
def export(name: str, out: Path) -> Path:
    """``python -m master export-ssp NAME --set stop_time_s=STOP_S --out out``."""
    assert cli.main(["export-ssp", name, "--set", f"stop_time_s={STOP_S}", "--out", str(out), "--force"]) == 0
    return out


def _escape(text: str) -> str:
    return text.replace("\\", "\\\\").replace("\t", "\\t").replace("\n", "\\n")


def write_plan(ssp: Path, workdir: Path, extra: list[tuple[str, str, object]] = ()) -> tuple[Path, list[str]]:
    """The host's plan of an SSP archive (loop_host.c's header: the format), the
    FMUs extracted under ``workdir``; ``extra``: (unit, variable, value) set after
    the archive's values.  Returns the plan and the recorded labels."""
    sc = scenario_from_ssp(ssp, generators_as_signals=False)  # the system as an FMU-only host runs it
    system = build_system(sc)
    lines = [f"# {ssp.name}: {sc.name}", f"time\t{sc.start_time_s!r}\t{sc.stop_time_s!r}\t{sc.step_s!r}"]
    extracted: dict[Path, Path] = {}
    extra_by_unit: dict[str, list[tuple[str, object]]] = {}
    for uname, var, value in extra:
        extra_by_unit.setdefault(uname, []).append((var, value))
    for name, unit in system.units.items():
        md = unit.info.model_description
        fmu = Path(unit.fmu)
        if fmu not in extracted:
            extracted[fmu] = Path(extract(str(fmu), unzipdir=str(workdir / "fmus" / fmu.stem)))
        folder = extracted[fmu]
        binary = folder / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"
        lines.append(f"unit\t{name}\t{md.guid}\t{binary}\t{(folder / 'resources').as_uri()}")
        values = list(unit.parameters.items()) + list(unit.start.items()) + extra_by_unit.get(name, [])
        for vname, value in values:
            var = unit.info.variables[vname]
            vr = var.value_reference
            if var.type == "Real":
                lines.append(f"real\t{name}\t{vr}\t{float(value)!r}")
            elif var.type == "Boolean":
                lines.append(f"boolean\t{name}\t{vr}\t{int(bool(value))}")
            elif var.type in ("Integer", "Enumeration"):
                lines.append(f"integer\t{name}\t{vr}\t{int(var.fmu_value(value))}")   # a choice: its Integer
            else:
                lines.append(f"string\t{name}\t{vr}\t{_escape(str(value))}")
    for c in system.connections:
        src = system.units[c.source_unit].info.variables[c.source_var].value_reference
        dst = system.units[c.target_unit].info.variables[c.target_var].value_reference
        lines.append(f"connect\t{c.source_unit}\t{src}\t{c.target_unit}\t{dst}\t{c.factor!r}\t{c.offset!r}")
    labels = []
    for name, unit in system.units.items():
        if unit.info.model_name == SIGNAL_GENERATOR:
            continue
        for out in unit.info.outputs:
            labels.append(f"{name}.{out}")
            lines.append(f"record\t{name}\t{unit.info.variables[out].value_reference}\t{name}.{out}")
    plan = workdir / "plan.txt"
    plan.write_text("\n".join(lines) + "\n")
    return plan, labels


def master_reference(ssp: Path):
    """Our master on the archive: ``run X.ssp --algorithm jacobi --coupling zoh
    --exchange direct``, every step recorded (the generators are the master's own
    signals again, as ``run X.ssp`` reads them)."""
    sc = load_scenario(str(ssp))
    doc = dict(sc.document)
    doc["simulation"] = {**doc.get("simulation", {}), "record_interval_s": sc.step_s}
    res = run(from_document(doc, sc.path, sc.overrides), algorithm="jacobi", coupling="zoh", exchange="direct")
    assert res.status == "ok", res.message
    return res


def read_host_csv(path: Path) -> tuple[list[str], np.ndarray]:
    header = path.read_text().split("\n", 1)[0].split(",")
    return header, np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)


def violations(path: Path, ref) -> dict[str, float]:
    """max over the run of |d| / max(1, |ref|), per recorded signal."""
    header, data = read_host_csv(path)
    assert header[0] == "time"
    assert data.shape == (ref.time.size, len(header)), (data.shape, ref.time.size)
    np.testing.assert_array_equal(data[:, 0], ref.time)  # both: start + k * step
    out = {}
    for j, name in enumerate(header[1:], start=1):
        r = ref[name]
        out[name] = float(np.max(np.abs(data[:, j] - r) / np.maximum(1.0, np.abs(r))))
    return out


# -- fixtures per scenario -----------------------------------------------------------------
@dataclass
class Prepared:
    """A scenario exported (STOP_S), its plan and recorded labels; our master's run of
    the archive when first asked for (a bad-input test needs none)."""
    work: Path
    ssp: Path
    plan: Path
    labels: list[str]

    @functools.cached_property
    def reference(self):
        return master_reference(self.ssp)


@pytest.fixture(scope="module")
def prepared(built_fmus, tmp_path_factory):
    """Per scenario (lazily): its :class:`Prepared`."""
    cache: dict[str, Prepared] = {}

    def get(name: str) -> Prepared:
        if name not in cache:
            work = tmp_path_factory.mktemp(f"loop_{name}")
            ssp = export(name, work / f"{name}.ssp")
            cache[name] = Prepared(work, ssp, *write_plan(ssp, work))
        return cache[name]
    return get


@pytest.fixture(scope="module")
def loop_runs(request, loop_host, prepared, host_pool) -> Ahead:
    """``scenario -> [((exit mode, k), process and wall time)]``: the REPEATS host
    processes per exit mode of each selected scenario, all submitted to the session's
    pool at once."""
    def submit(scenario: str) -> list[tuple[tuple[str, int], Future]]:
        p = prepared(scenario)
        return [((mode, k), host_pool.submit(run_host, loop_host, p.plan, p.work / f"{mode}_{k}", EXIT_MODES[mode]))
                for k in range(REPEATS) for mode in EXIT_MODES]
    return Ahead(submit, selected(request, "test_loop_host_runs_the_closed_loop_twice_and_returns_normally",
                                  "scenario"))


# -- tests -------------------------------------------------------------------------------------
def test_the_malloc_checker_is_active_in_the_host(loop_host):
    """Under MALLOC_CHECK_=3 the host's deliberate one-byte overflow aborts it
    (so every other run here is checked); without the variable it goes unnoticed."""
    checked = subprocess.run([str(loop_host), "--heap-self-test"], capture_output=True, text=True,
                             env=host_environment(), timeout=30)
    env = {k: v for k, v in host_environment().items() if k != "MALLOC_CHECK_"}
    unchecked = subprocess.run([str(loop_host), "--heap-self-test"], capture_output=True, text=True, env=env,
                               timeout=30)
    assert unchecked.returncode == 0, describe(unchecked)
    if checked.returncode == 0:
        pytest.fail("MALLOC_CHECK_=3 is not in effect in the host (glibc >= 2.34 needs libc_malloc_debug.so.0 "
                    "in the process; the host could not be linked with it): heap corruption would go unnoticed")
    assert checked.returncode == -signal.SIGABRT, describe(checked)


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_loop_host_runs_the_closed_loop_twice_and_returns_normally(scenario, loop_runs, prepared):
    """REPEATS host processes per exit mode (return; dlclose then return), each with
    two runs of the loop: status 0 every time, both runs as our master's to 1e-9,
    run 2 byte-identical to run 1 (and every process identical to the others)."""
    p = prepared(scenario)
    work, plan, labels, ref = p.work, p.plan, p.labels, p.reference  # our master's run, while the hosts run
    text = plan.read_text()
    unit_lines = [line.split("\t") for line in text.splitlines() if line.startswith("unit\t")]
    assert all(Path(fields[3]).is_file() for fields in unit_lines)  # the extracted binaries
    units = [fields[1] for fields in unit_lines]
    assert {"plant", "compensator"} <= set(units) and any("actuator" in u for u in units)
    assert any(u.startswith("sig_") for u in units)  # the time-varying inputs come from SignalGenerator FMUs
    assert set(labels) <= set(ref.names)

    results = [(job, *process.result()) for job, process in loop_runs[scenario]]
    assert len(results) == REPEATS * len(EXIT_MODES)
    first_csv = None
    worst = 0.0
    walls = []
    for (mode, k), proc, wall in results:
        walls.append(wall)
        where = f"{scenario}, exit mode {mode!r}, process {k + 1}/{REPEATS}"
        assert proc.returncode == EXIT_OK, f"{where}: {describe(proc)}"
        assert "[Error]" not in proc.stderr and "[Fatal]" not in proc.stderr, f"{where}:\n{proc.stderr}"
        out = work / f"{mode}_{k}"
        run1, run2 = (out / "run1.csv").read_bytes(), (out / "run2.csv").read_bytes()
        assert run2 == run1, f"{where}: run 2 differs from run 1"
        if first_csv is None:
            first_csv = run1
            v = violations(out / "run1.csv", ref)
            assert len(v) == len(labels) and max(v.values()) <= RTOL, f"{where}: {v}"
            worst = max(v.values())
        assert run1 == first_csv, f"{where}: differs from the first process"
    print(f"\n{scenario}: {len(results)} host processes x 2 runs of {STOP_S:g} s, {len(labels)} signals; "
          f"max |d| / max(1, |ref|) vs master = {worst:.3g}; host wall {min(walls):.2f}-{max(walls):.2f} s")


BAD_INPUTS = {
    # (unit, variable, value) -> what the unit's log must say
    "zero actuator time constant": (("actuators", "time_constant_s", 0.0),
                                    ["PlaneActuators instance 'actuators' at t = 0 s",
                                     "invalid parameter: time_constant_s = 0.0"]),
    "negative actuator time constant": (("actuators", "time_constant_s", -0.667),
                                        ["PlaneActuators instance 'actuators' at t = 0 s",
                                         "invalid parameter: time_constant_s = -0.667"]),
    "runaway compensator gain": (("compensator", "K1", 1e4),
                                 ["SubmarinePlant instance 'plant' at t = 0.01 s", "pitch_rad",
                                  "|pitch| >= 85.0 deg"]),
}


@pytest.fixture(scope="module")
def bad_input_runs(request, loop_host, prepared, host_pool, tmp_path_factory) -> Ahead:
    """``(case, exit mode) -> (output folder, process)``: each selected bad input's
    host process, all submitted to the session's pool at once; the plan of a case
    (the archive's with the bad value) serves both exit modes."""
    @functools.cache
    def plan_of(case: str) -> Path:
        ssp = prepared("depth_change_thesis" if case == "runaway compensator gain" else "depth_change").ssp
        return write_plan(ssp, tmp_path_factory.mktemp("bad_input"), extra=[BAD_INPUTS[case][0]])[0]

    def submit(key: tuple[str, str]) -> tuple[Path, Future]:
        case, mode = key
        plan = plan_of(case)
        out = plan.parent / f"out_{mode}"
        return out, host_pool.submit(run_host, loop_host, plan, out, EXIT_MODES[mode], timeout=120)
    return Ahead(submit, selected(request, "test_bad_input_is_an_fmi_failure_with_a_logged_message_not_a_crash",
                                  ("case", "mode")))


@pytest.mark.parametrize("mode", list(EXIT_MODES))
@pytest.mark.parametrize("case", list(BAD_INPUTS))
def test_bad_input_is_an_fmi_failure_with_a_logged_message_not_a_crash(case, mode, bad_input_runs):
    """The depth change with one bad value: the host sees a status above
    fmi2Warning, the unit logs what and when, the host names unit, function,
    status and time, frees every instance and returns its failure code (3).

    What the FMUs answer: an invalid parameter is logged at error status by
    fmi2ExitInitializationMode, which returns fmi2Error (the export library returns
    the worst status logged during a call); a runaway gain makes the plant refuse a
    step (fmi2Discard).  The runaway case runs the thesis's configuration: with the
    planes clamped, the boat survives any gain."""
    _, expected = BAD_INPUTS[case]
    out, process = bad_input_runs[case, mode]
    proc, _ = process.result()
    assert proc.returncode == EXIT_FMI, describe(proc)  # the host's failure code, not a signal
    errors = [line for line in proc.stderr.splitlines() if line.startswith("[Error]")]
    assert errors, proc.stderr
    for text in expected:
        assert text in errors[0], proc.stderr  # the first error names the unit, the variable, the time
    failed = [line for line in proc.stderr.splitlines() if line.startswith("loop_host: run 1: unit '")]
    assert len(failed) == 1, proc.stderr
    assert "returned status" in failed[0] and " at t = " in failed[0], failed[0]
    status = int(failed[0].split("returned status ")[1].split()[0])
    assert status > 1, failed[0]  # above fmi2Warning
    assert not (out / "run2.csv").exists()  # no second run after a failure


def test_a_unit_conversion_on_a_connection_is_applied_as_our_master_applies_it(loop_host, built_fmus, host_pool,
                                                                                 tmp_path):
    """No shipped loop converts units on a connection, so one is made: the linear
    depth change with the compensator's speed taken from the plant's knots
    (kn -> ft/s, factor 6080/3600, an ssc:LinearTransformation in the archive)."""
    from master.scenario.ssp import export_ssp
    doc = load_scenario("linear_depth_change", [f"stop_time_s={STOP_S}"]).document
    doc = {**doc, "connections": {**doc["connections"], "compensator.speed_fps": "plant.speed_kn"}}
    sc = from_document(doc, ROOT / "scenarios" / "linear_depth_change.toml")
    ssp = export_ssp(sc, tmp_path / "kn.ssp")
    plan, labels = write_plan(ssp, tmp_path)
    factors = [float(line.split("\t")[5]) for line in plan.read_text().splitlines() if line.startswith("connect\t")]
    assert sorted(set(factors)) == [1.0, pytest.approx(6080.0 / 3600.0, rel=1e-15)]
    process = host_pool.submit(run_host, loop_host, plan, tmp_path / "out")
    ref = master_reference(ssp)  # in this process, while the host runs
    proc, _ = process.result()
    assert proc.returncode == EXIT_OK, describe(proc)
    assert (tmp_path / "out" / "run2.csv").read_bytes() == (tmp_path / "out" / "run1.csv").read_bytes()
    v = violations(tmp_path / "out" / "run1.csv", ref)
    assert len(v) == len(labels) and max(v.values()) <= RTOL, v


def test_a_missing_binary_is_a_load_failure(loop_host, prepared, tmp_path):
    """A binary that is not there: the host's load failure code (2) and the path, no crash."""
    lines = prepared("depth_change").plan.read_text().splitlines()
    broken = [line.replace("/PlaneActuators.so", "/Missing.so") if line.startswith("unit\tactuators\t") else line
              for line in lines]
    bad = tmp_path / "plan.txt"
    bad.write_text("\n".join(broken) + "\n")
    proc, _ = run_host(loop_host, bad, tmp_path / "out", timeout=60)
    assert proc.returncode == EXIT_LOAD, describe(proc)
    assert "Missing.so" in proc.stderr
