"""OpenModelica's OMSimulator runs our SSP exports as exported, and each FMU alone.

OMSimulator is not on PyPI in a form that can be installed here (``pip install
omsimulator`` downloads its binaries from OpenModelica's server at install time), so
these tests find an installed one through the environment: :data:`ENV` names its
``OMSimulator`` executable, or the folder it is installed in (``bin/OMSimulator``);
``libOMSimulator.so`` is looked up in its install (``lib/``, ``lib/<multiarch>/``, one
level below) or named by :data:`LIB_ENV`.  Neither set, or not found: every test here is skipped, with that
reason.  ``docs/guide/hosts.md`` says which OMSimulator was measured and how to point
the tests at an install.

What runs, each in its own process (two at a time, ``tests/hosts/side_by_side.py``),
each of which must exit with 0:

* ``python -m master export-ssp depth_change --set stop_time_s=60`` and the same with
  ``--units native``, through OMSimulator's command line (``OMSimulator FILE.ssp
  --stopTime=60 --resultFile=...mat``: its command line sets the stop time, 1 s unless
  given; the step, 0.01 s, is the archive's ``oms:FixedStepMaster``) and through its C
  API, ``oms_importFile`` then instantiate, initialize, simulate (:data:`API_RUNNER`,
  ctypes in a Python process; the stop time the archive's ``DefaultExperiment``);
* the export of every other shipped closed-loop scenario, shortened to
  :data:`SHORT_S`, both ways;
* the depth change's export (:data:`SHORT_S`) through OMSimulator's newer Python API
  (``SSP(path).instantiate()``, :data:`PY_RUNNER`; its package found beside the library),
  which takes its own step (module doc of
  :func:`test_omsimulator_python_api_runs_the_export_at_its_own_step`);
* every FMU of the build alone in a weakly coupled system (``oms_newModel``,
  ``oms_addSystem(oms_system_wc)``, ``oms_addSubModel``), :data:`ALONE_S` (:data:`ALONE_LATE_S`) at 0.01 s,
  driven by ``oms_setReal`` on its inputs as ``tests/hosts/test_fmpy_cli.py`` drives it
  (its inputs stepped at 2 s, after ``oms_doStep`` 200 times); and through the command
  line (``OMSimulator FMU.fmu --stopTime=5 --stepSize=0.01``, a process without Python),
  at its start values (the command line sets no input).

Compared, ``|a - ref| <= 1e-9 max(1, |ref|)`` at every step on every signal our master
records (every one is in OMSimulator's result file): the archive's run with our
master's ``algorithm="jacobi", coupling="zoh", exchange="propagated"`` at the same
step.  OMSimulator's fixed-step master (``SystemWC::doStep``, solver ``oms-ma``) steps
every unit from t to t + h, then ``updateInputs`` walks the connections in the
dependency graph's order, setting an input before the outputs that depend on it are
read: a feedthrough output at t + h is y(x(t + h), u(t + h)), our propagated exchange.
Our ``exchange="direct"`` (libcosim's and Ecos's) differs from it by 4e-2 of
max(1, |ref|) in the depth change, which the test also requires (the comparison tells
the two apart).  An FMU alone is compared with the same calls made through our FMI
layer (``fmi_layer_run``, shared with the fmpy and C host tests).

Measured with OMSimulator v3.0.0.post114-gacb56d9 (``docs/guide/hosts.md``), command
line and C API alike: the depth change 2.3e-12 of max(1, |ref|) (the bow-plane
command; the depth at 60 s, 466.434 ft, 1.4e-12 ft apart), its native export 1.7e-12,
every other closed-loop scenario 2.7e-12 at most (``out_of_trim_thesis``); the FMUs
alone 8.6e-11 at most (the designed compensator; the others 1.6e-12), all printed by
the tests (``-s``).  Not bit for bit because OMSimulator accumulates its time (t += h:
3.4e-12 s off the grid after 6000 steps, then one last step of 3.4e-12 s onto the stop
time), so every FMU steps with an h a few ulps from 0.01 s; its samples are matched to
the grid (:func:`on_grid`, within :data:`TIME_TOL_S`), the last one at each point.

Also required: no "Alg. loop" at initialization (our ``InitialUnknowns`` declare
their dependencies), no error or warning in any OMSimulator log (with the SSP schema
found by OMSimulator, its validation of our ``SystemStructure.ssd`` included; an
install whose schema it cannot find says so in a warning, which is then the one
allowed), every parameter binding of the archive applied (read back through
``oms_getReal``/``oms_getInteger``/``oms_getBoolean`` after initialization), among
them the Integer ``SignalGenerator.kind`` = 1 (step): the String-free interface
reaches OMSimulator, and the boat dives (depth at 60 s 66 ft below the start).
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
import zipfile
from concurrent.futures import Future
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import pytest
import scipy.io

from master import cli
from master.cosim.fmi import Fmu2Slave
from master.scenario.document import fmu_dir, from_document
from master.scenario.loader import load_scenario
from master.scenario.simulate import run
from master.scenario.ssp import SSD_NAME, SSD_NS
from master.scenario.units import use_units
from tests.hosts.malloc_check import AS_A_SHELL
from tests.hosts.side_by_side import Ahead, selected
from tests.hosts.test_fmpy_cli import DRIVES, STEP_AT_S
from tests.hosts.test_fmpy_cli import STEP_S as ALONE_STEP_S
from tests.hosts.test_ssp_ecos import CLOSED_LOOP, bound_parameters

pytestmark = pytest.mark.hosts

#: the OMSimulator executable, or the folder it is installed in
ENV = "SUBPILOT_OMSIMULATOR"
#: ``libOMSimulator.so``, where it is not in the executable's install (``lib/`` and below)
LIB_ENV = "SUBPILOT_OMSIMULATOR_LIB"
RTOL = 1e-9              #: |a - ref| <= RTOL * max(1, |ref|)
LONG_S = 60.0            #: the depth change, as tests/hosts/test_ssp_libcosim.py runs it
SHORT_S = 3.0            #: every other closed-loop scenario (total_decoupling orders its step at 2 s)
ALONE_S = 5.0            #: an FMU alone: the first 5 s of test_fmpy_cli.py's drive (its step at 2 s) ...
#: ... or all of it, where the drive acts at 10 s (the jam, the zig-zag's first execute)
ALONE_LATE_S = {"JamRecovery": 20.0, "ZigZag": 20.0}
TIME_TOL_S = 1e-9        #: OMSimulator's accumulated time against the grid (measured 3.4e-12 s)
TIMEOUT_S = 300
#: (scenario, units, stop time): the exports run
CASES = [("depth_change", "python", LONG_S), ("depth_change", "native", LONG_S)] + [
    (name, "python", SHORT_S) for name in CLOSED_LOOP if name != "depth_change"]
WAYS = ("cli", "api")
#: the one warning allowed: an install whose SSP schema OMSimulator does not find
NO_SCHEMA = "could not load the ssd schema file"

#: OMSimulator's C API in a Python process (ctypes): an archive through
#: oms_importFile, or one FMU alone in a weakly coupled system driven through
#: oms_setReal; every requested variable read back after initialization; the result
#: file a .mat; leaves normally (the return code is part of the test)
API_RUNNER = textwrap.dedent("""
    import ctypes, json, sys
    lib, job = sys.argv[1], json.loads(open(sys.argv[2]).read())
    oms = ctypes.CDLL(lib)
    cstr, dbl = ctypes.c_char_p, ctypes.c_double
    oms.oms_getVersion.restype = cstr
    oms.oms_importFile.argtypes = [cstr, ctypes.POINTER(cstr)]
    for f, t in (("Real", dbl), ("Integer", ctypes.c_int), ("Boolean", ctypes.c_bool)):
        getattr(oms, "oms_get" + f).argtypes = [cstr, ctypes.POINTER(t)]
    oms.oms_setReal.argtypes = [cstr, dbl]
    for f in ("oms_setStopTime", "oms_setFixedStepSize"):
        getattr(oms, f).argtypes = [cstr, dbl]
    oms.oms_getStopTime.argtypes = oms.oms_getFixedStepSize.argtypes = [cstr, ctypes.POINTER(dbl)]

    def call(f, *args):
        status = getattr(oms, f)(*[a.encode() if isinstance(a, str) else a for a in args])
        if status != 0:
            sys.exit(f"{f}{args}: status {status}")

    out = {"version": oms.oms_getVersion().decode()}
    call("oms_setTempDirectory", ".")
    if job["kind"] == "ssp":
        cref = cstr()
        call("oms_importFile", job["ssp"], ctypes.byref(cref))
        model = cref.value.decode()
    else:
        model, unit = "alone", "alone.root.unit"
        call("oms_newModel", model)
        call("oms_addSystem", "alone.root", 1)              # oms_system_wc
        call("oms_addSubModel", unit, job["fmu"])
        call("oms_setStopTime", model, job["stop_s"])
        call("oms_setFixedStepSize", "alone.root", job["step_s"])
    stop, step = dbl(), dbl()
    call("oms_getStopTime", model, ctypes.byref(stop))
    call("oms_getFixedStepSize", model + "." + job.get("system", "root"), ctypes.byref(step))
    out.update(model=model, stop_s=stop.value, step_s=step.value)
    call("oms_setResultFile", model, job["result"], 1)
    call("oms_instantiate", model)
    for name, value in job.get("before", {}).items():
        call("oms_setReal", model + ".root.unit." + name, value)
    call("oms_initialize", model)
    values = {}
    for name, kind in job.get("read", {}).items():
        v = {"Real": dbl, "Integer": ctypes.c_int, "Boolean": ctypes.c_bool}[kind]()
        call("oms_get" + kind, model + "." + name, ctypes.byref(v))
        values[name] = v.value
    out["read"] = values
    if job.get("after"):
        name, value, steps = job["after"]
        for _ in range(steps):
            call("oms_doStep", model)
        call("oms_setReal", model + ".root.unit." + name, value)
    call("oms_simulate", model)
    call("oms_terminate", model)
    call("oms_delete", model)
    with open(job["out"], "w") as f:
        json.dump(out, f)
""")


#: OMSimulator's newer Python API (its package ``OMSimulator``: ``SSP(path).instantiate()``),
#: the archive as exported; the kind of the depth order's signal read after initialization
PY_RUNNER = textwrap.dedent("""
    import json, sys
    from OMSimulator import CRef, SSP
    ssp, system, out = sys.argv[1], sys.argv[2], sys.argv[3]
    model = SSP(ssp).instantiate()
    model.setResultFile("py.mat")
    model.initialize()
    kind = model.getValue(CRef(system, "sig_compensator_ordered_depth_ft", "kind"))
    model.simulate()
    model.terminate()
    model.delete()
    with open(out, "w") as f:
        json.dump({"kind": kind}, f)
""")


# -- finding OMSimulator --------------------------------------------------------------------------
class OMSimulator:
    """An installed OMSimulator: its executable, its library and its version line."""

    def __init__(self, executable: Path, library: Path, version: str):
        self.executable, self.library, self.version = executable, library, version
        #: the folder holding its Python package (``OMSimulator/``, beside the library in an install)
        package = library.parent / "OMSimulator" / "__init__.py"
        self.python_path = package.parent.parent if package.is_file() else None


def find_omsimulator(environ=os.environ) -> OMSimulator | str:
    """The OMSimulator that :data:`ENV` (and :data:`LIB_ENV`) name, or why there is none."""
    given = environ.get(ENV)
    if not given:
        return f"{ENV} is not set: the path of OMSimulator's executable (or its install folder) runs these tests"
    exe = Path(given)
    if exe.is_dir():
        exe = exe / "bin" / "OMSimulator"
    if not (exe.is_file() and os.access(exe, os.X_OK)):
        return f"{ENV}={given}: no OMSimulator executable there ({exe})"
    if environ.get(LIB_ENV):
        lib = Path(environ[LIB_ENV])
        if not lib.is_file():
            return f"{LIB_ENV}={lib}: not a file"
    else:
        prefix = exe.resolve().parent.parent
        found = [lib for pattern in ("lib/", "lib/*/", "lib/*/*/")   # lib/<multiarch>/[omc/]
                 for lib in sorted(prefix.glob(pattern + "libOMSimulator.so"))]
        if not found:
            return f"{ENV}={given}: no libOMSimulator.so under {prefix / 'lib'}; name it in {LIB_ENV}"
        lib = found[0]
    proc = subprocess.run([str(exe), "--version"], capture_output=True, text=True, timeout=60)
    if proc.returncode != 0 or "OMSimulator" not in proc.stdout:
        return f"{exe} --version: return code {proc.returncode}: {(proc.stdout + proc.stderr)[-500:]}"
    return OMSimulator(exe, lib, proc.stdout.strip())


@pytest.fixture(scope="module")
def omsimulator() -> OMSimulator:
    found = find_omsimulator()
    if isinstance(found, str):
        pytest.skip(found)
    print(f"\n{found.version}: {found.executable}, {found.library}")
    return found


# -- its results ----------------------------------------------------------------------------------
def read_result(path: Path) -> dict[str, np.ndarray]:
    """An OMSimulator result file (``.mat``, the Dymola layout, ``binTrans``): signal
    name -> its values at every sample (``"time"`` included; a parameter's two values,
    at the start and at the end)."""
    m = scipy.io.loadmat(str(path), chars_as_strings=False)
    assert "".join(m["Aclass"][0]).strip() == "Atrajectory" and "".join(m["Aclass"][3]).strip() == "binTrans"
    names = ["".join(m["name"][:, j]).rstrip() for j in range(m["name"].shape[1])]
    info = m["dataInfo"]
    out = {}
    for j, name in enumerate(names):
        matrix = m["data_2"] if info[0, j] in (0, 2) else m["data_1"]   # 0: the abscissa, time
        out[name] = np.sign(info[1, j]) * matrix[abs(info[1, j]) - 1]
    return out


def grid_offset(result: dict[str, np.ndarray], t0: float, h: float) -> float:
    """How far OMSimulator's sample times are from the points t0 + k h, s."""
    t = result["time"]
    return float(np.max(np.abs(t - (t0 + np.rint((t - t0) / h) * h))))


def on_grid(result: dict[str, np.ndarray], t0: float, h: float, n: int) -> dict[str, np.ndarray]:
    """The samples of ``result`` at the points t0 + k h, k = 0..n: OMSimulator writes
    a point twice (before and after it sets the inputs) and accumulates its time;
    the last sample within :data:`TIME_TOL_S` of each point is taken, and every point
    must have one."""
    t = result["time"]
    k = np.rint((t - t0) / h).astype(int)
    off = grid_offset(result, t0, h)
    assert off <= TIME_TOL_S, f"OMSimulator's samples are {off:.2e} s off the grid of {h} s"
    last = np.r_[k[1:] != k[:-1], True]
    assert np.array_equal(k[last], np.arange(n + 1)), "OMSimulator's samples do not cover every step once"
    return {name: v[last] for name, v in result.items() if v.shape == t.shape}


def pointwise(a: np.ndarray, ref: np.ndarray) -> float:
    """``max_t |a - ref| / max(1, |ref|)``."""
    return float(np.max(np.abs(np.asarray(a) - ref) / np.maximum(1.0, np.abs(ref))))


def log_problems(text: str) -> list[str]:
    """The lines of an OMSimulator log that are errors, warnings (but :data:`NO_SCHEMA`)
    or an algebraic loop."""
    return [line for line in text.splitlines()
            if line.startswith(("error:", "warning:")) and NO_SCHEMA not in line or "Alg. loop" in line]


# -- the processes --------------------------------------------------------------------------------
def _run(cmd: list[str], cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=TIMEOUT_S, **AS_A_SHELL)


def run_cli(oms: OMSimulator, ssp: Path, stop_s: float, work: Path) -> dict:
    """``OMSimulator FILE.ssp --stopTime=... --resultFile=cli.mat`` in ``work``."""
    proc = _run([str(oms.executable), str(ssp), f"--stopTime={stop_s!r}", "--resultFile=cli.mat"], work)
    out = {"returncode": proc.returncode, "log": proc.stdout + proc.stderr}
    if (work / "cli.mat").is_file():
        out["result"] = read_result(work / "cli.mat")
    return out


def run_api(oms: OMSimulator, job: dict, work: Path) -> dict:
    """:data:`API_RUNNER` of ``job`` in ``work`` (result ``api.mat``, answers ``api.json``)."""
    job = {**job, "result": "api.mat", "out": "api.json"}
    (work / "job.json").write_text(json.dumps(job))
    (work / "run_oms.py").write_text(API_RUNNER)
    proc = _run([sys.executable, "run_oms.py", str(oms.library), "job.json"], work)
    out = {"returncode": proc.returncode, "log": proc.stdout + proc.stderr}
    if (work / "api.json").is_file() and (work / "api.mat").is_file():
        out.update(json.loads((work / "api.json").read_text()))
        out["result"] = read_result(work / "api.mat")
    return out


def run_python_api(oms: OMSimulator, ssp: Path, system: str, work: Path) -> dict:
    """:data:`PY_RUNNER` of an archive in ``work`` (result ``py.mat``, answers ``py.json``)."""
    (work / "run_py.py").write_text(PY_RUNNER)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in (str(oms.python_path),
                                                                    os.environ.get("PYTHONPATH")) if p))
    proc = subprocess.run([sys.executable, "run_py.py", str(ssp), system, "py.json"], cwd=work, env=env,
                          capture_output=True, text=True, timeout=TIMEOUT_S, **AS_A_SHELL)
    out = {"returncode": proc.returncode, "log": proc.stdout + proc.stderr}
    if (work / "py.json").is_file() and (work / "py.mat").is_file():
        out.update(json.loads((work / "py.json").read_text()))
        out["result"] = read_result(work / "py.mat")
    return out


def run_cli_alone(oms: OMSimulator, fmu: Path, stop_s: float, step_s: float, work: Path) -> dict:
    """``OMSimulator FMU.fmu --stopTime=... --stepSize=... --resultFile=alone.mat`` in
    ``work``: the FMU alone in a weakly coupled system at its start values, in a process
    without Python (our export library loads the libpython that built the FMU)."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTHON") and k not in ("VIRTUAL_ENV", "LD_PRELOAD")}
    proc = subprocess.run([str(oms.executable), str(fmu), f"--stopTime={stop_s!r}", f"--stepSize={step_s!r}",
                           "--resultFile=alone.mat"], cwd=work, env=env, capture_output=True, text=True,
                          timeout=TIMEOUT_S, **AS_A_SHELL)
    out = {"returncode": proc.returncode, "log": proc.stdout + proc.stderr}
    if (work / "alone.mat").is_file():
        out["result"] = read_result(work / "alone.mat")
    return out


# -- our side -------------------------------------------------------------------------------------
def every_step(name: str, stop_s: float, units: str):
    """A shipped scenario ending at ``stop_s``, every step recorded, on the FMUs of
    ``units`` (``--units``)."""
    sc = load_scenario(name, [f"stop_time_s={stop_s}"])
    doc = dict(sc.document)
    doc["simulation"] = {**doc.get("simulation", {}), "record_interval_s": sc.step_s}
    sc = from_document(doc, sc.path, sc.overrides)
    use_units(sc, units, fmu_dir())
    return sc


def at_start_values(fmu: Path, stop_s: float, step_s: float) -> tuple[list[str], np.ndarray]:
    """An FMU's outputs at every step through our FMI layer (``master.cosim.fmi``), no
    input set: OMSimulator's command line with one FMU."""
    from fmpy import read_model_description
    md = read_model_description(str(fmu))
    outputs = [v for v in md.modelVariables if v.causality == "output"]
    vrs = [v.valueReference for v in outputs]
    slave = Fmu2Slave(fmu.stem, fmu, md)
    slave.instantiate()
    slave.setup_experiment(0.0, stop_s)
    slave.enter_initialization_mode()
    slave.exit_initialization_mode()
    rows = [slave.get_reals(vrs)]
    for k in range(int(round(stop_s / step_s))):
        slave.do_step(k * step_s, step_s)
        rows.append(slave.get_reals(vrs))
    slave.terminate()
    slave.free_instance()
    return [v.name for v in outputs], np.array(rows)


def system_name(ssp: Path) -> str:
    with zipfile.ZipFile(ssp) as z:
        return ET.fromstring(z.read(SSD_NAME)).find(f"{{{SSD_NS}}}System").get("name")


class Case:
    """One export: the archive (``python -m master export-ssp``), its bindings, its
    OMSimulator runs (futures) and our master's runs."""

    def __init__(self, name: str, units: str, stop_s: float, work: Path):
        self.name, self.units, self.stop_s = name, units, stop_s
        self.ssp = work / f"{name}.ssp"
        assert cli.main(["export-ssp", name, "--set", f"stop_time_s={stop_s}", "--units", units,
                         "--out", str(self.ssp)]) == 0
        self.system = system_name(self.ssp)
        self.bound = {k.replace("::", "."): v for k, v in bound_parameters(self.ssp).items()}
        self.runs: dict[str, Future] = {}

    def reference(self, exchange: str = "propagated"):
        sc = every_step(self.name, self.stop_s, self.units)
        res = run(sc, algorithm="jacobi", coupling="zoh", exchange=exchange)
        assert res.status == "ok", res.message
        return sc, res


@pytest.fixture(scope="module")
def exports(request, built_fmus, omsimulator, host_pool, tmp_path_factory) -> Ahead:
    """``(name, units, stop) -> Case``, its two OMSimulator runs submitted to the
    session's pool as soon as it is exported."""
    root = tmp_path_factory.mktemp("omsimulator")

    def submit(key) -> Case:
        name, units, stop_s = key
        work = root / f"{name}-{units}"
        work.mkdir()
        c = Case(name, units, stop_s, work)
        for way in WAYS:
            (work / way).mkdir()
        c.runs["cli"] = host_pool.submit(run_cli, omsimulator, c.ssp, stop_s, work / "cli")
        read = {f"{c.system}.{k}": kind for k, (kind, _) in c.bound.items()}
        c.runs["api"] = host_pool.submit(run_api, omsimulator, {"kind": "ssp", "ssp": str(c.ssp), "system": c.system,
                                                                "read": read}, work / "api")
        return c
    return Ahead(submit, selected(request, "test_omsimulator_runs_the_export_as_our_master_propagated",
                                  ("name", "units", "stop_s")))


@pytest.fixture(scope="module")
def alone_runs(request, built_fmus, omsimulator, host_pool, tmp_path_factory) -> Ahead:
    """``model -> future``: each FMU alone in a weakly coupled system through the C API."""
    root = tmp_path_factory.mktemp("omsimulator_alone")

    def submit(model: str) -> Future:
        base, stepped, after = DRIVES[model]
        work = root / model
        work.mkdir()
        job = {"kind": "fmu", "fmu": str(built_fmus / f"{model}.fmu"), "stop_s": ALONE_LATE_S.get(model, ALONE_S),
               "step_s": ALONE_STEP_S, "before": base,
               # oms_doStep, one step at a time (oms_stepUntil steps past its target: its time
               # accumulates, 2 s is 1.99999... s, short of 2 s)
               "after": [stepped, after, int(round(STEP_AT_S / ALONE_STEP_S))] if stepped else None}
        return host_pool.submit(run_api, omsimulator, job, work)
    return Ahead(submit, selected(request, "test_omsimulator_runs_each_fmu_alone", "model"))


@pytest.fixture(scope="module")
def cli_alone_runs(request, built_fmus, omsimulator, host_pool, tmp_path_factory) -> Ahead:
    """``model -> future``: each FMU alone through OMSimulator's command line, ALONE_S."""
    root = tmp_path_factory.mktemp("omsimulator_cli_alone")

    def submit(model: str) -> Future:
        work = root / model
        work.mkdir()
        return host_pool.submit(run_cli_alone, omsimulator, built_fmus / f"{model}.fmu", ALONE_S, ALONE_STEP_S, work)
    return Ahead(submit, selected(request, "test_omsimulator_command_line_runs_each_fmu_alone", "model"))


# -- the tests -------------------------------------------------------------------------------------
def test_a_missing_omsimulator_is_a_reason_to_skip(tmp_path):
    """Unset, or a path without OMSimulator: the reason names the variable and the path."""
    assert ENV in find_omsimulator({})
    why = find_omsimulator({ENV: str(tmp_path)})
    assert isinstance(why, str) and str(tmp_path) in why and "OMSimulator" in why


@pytest.mark.parametrize(("name", "units", "stop_s"), CASES)
def test_omsimulator_runs_the_export_as_our_master_propagated(exports, name, units, stop_s):
    """The export, unedited, through OMSimulator's command line and ``oms_importFile``:
    exit 0, a clean log, every binding applied, and every signal our master records
    equal to its propagated-exchange run (module doc)."""
    c = exports[(name, units, stop_s)]
    sc, ref = c.reference()          # in this process, while OMSimulator runs
    n = int(round((sc.stop_time_s - sc.start_time_s) / sc.step_s))
    worst = {}
    for way in WAYS:
        r = c.runs[way].result()
        assert r["returncode"] == 0 and "result" in r, f"OMSimulator ({way}) of {c.ssp.name}: " + r["log"][-3000:]
        assert not log_problems(r["log"]), log_problems(r["log"])
        got = on_grid(r["result"], sc.start_time_s, sc.step_s, n)
        prefix = f"{c.name}.{c.system}."   # OMSimulator's model is named after the archive's system
        missing = [s for s in ref.names if prefix + s not in got]
        assert not missing, f"not in OMSimulator's results: {missing}"
        diffs = {s: pointwise(got[prefix + s], ref[s]) for s in ref.names}
        worst[way] = max(diffs.values())
        print(f"\n{name} ({units} FMUs, {stop_s:g} s), OMSimulator {way} vs master (jacobi, zoh, propagated): "
              f"max |d|/max(1,|ref|) {worst[way]:.2e} over {len(diffs)} signals, {n + 1} samples "
              f"(worst {max(diffs, key=diffs.get)})")
        assert worst[way] <= RTOL, {s: d for s, d in diffs.items() if d > RTOL}
        if way == "api":
            assert r["stop_s"] == sc.stop_time_s and r["step_s"] == sc.step_s   # read from the archive
            assert len(c.bound) > len(sc.units)
            applied = {k[len(c.system) + 1:]: v for k, v in r["read"].items()}
            assert applied == {k: v for k, (_, v) in c.bound.items()}
    if name == "depth_change":
        kinds = {k: v for k, (_, v) in c.bound.items() if k.startswith("sig_") and k.endswith(".kind")}
        assert kinds["sig_compensator_ordered_depth_ft.kind"] == 1     # step: an Integer, not a String
        result = c.runs["cli"].result()["result"]
        depth = on_grid(result, sc.start_time_s, sc.step_s, n)[f"{c.name}.{c.system}.plant.depth_ft"]
        print(f"  OMSimulator's time off the grid: {grid_offset(result, sc.start_time_s, sc.step_s):.1e} s at most")
        assert depth[-1] - depth[0] > 60.0, "the boat did not dive"
        print(f"  depth at {stop_s:g} s: OMSimulator {depth[-1]:.6f} ft, master {ref['plant.depth_ft'][-1]:.6f} ft, "
              f"{abs(depth[-1] - ref['plant.depth_ft'][-1]):.1e} ft apart")
        # the comparison tells the exchanges apart: libcosim's (direct) is 1e-2 away
        _, direct = c.reference("direct")
        apart = max(pointwise(direct[s], ref[s]) for s in ref.names)
        print(f"  master direct vs propagated: {apart:.2e}")
        assert apart > 1e3 * RTOL


@pytest.mark.parametrize("model", list(DRIVES))
def test_omsimulator_runs_each_fmu_alone(alone_runs, fmi_layer_run, model):
    """Each FMU alone in a weakly coupled system, driven through ``oms_setReal``:
    exit 0, a clean log, its outputs at every step our FMI layer's (same calls)."""
    names, ours = fmi_layer_run(model)
    r = alone_runs[model].result()
    assert r["returncode"] == 0 and "result" in r, f"OMSimulator, {model} alone: " + r["log"][-3000:]
    assert not log_problems(r["log"]), log_problems(r["log"])
    steps = int(round(ALONE_LATE_S.get(model, ALONE_S) / ALONE_STEP_S))
    got = on_grid(r["result"], 0.0, ALONE_STEP_S, steps)
    assert ours.shape[0] > steps
    ours = ours[:steps + 1]      # its first seconds: the same calls
    worst = max(pointwise(got[f"alone.root.unit.{name}"], ours[:, i + 1]) for i, name in enumerate(names))
    print(f"\n{model} alone in OMSimulator vs master.fmi: max |d|/max(1,|ref|) {worst:.2e} over {len(names)} outputs")
    assert worst <= RTOL
    if DRIVES[model][1] is not None:
        assert np.ptp(ours[:, 1:], axis=0).max() > 1e-3   # the step moved something: not constants compared


@pytest.mark.parametrize("model", list(DRIVES))
def test_omsimulator_command_line_runs_each_fmu_alone(cli_alone_runs, built_fmus, model):
    """``OMSimulator FMU.fmu`` (no Python in the process): exit 0, a clean log, the
    outputs at every step those of our FMI layer at the FMU's start values."""
    r = cli_alone_runs[model].result()
    assert r["returncode"] == 0 and "result" in r, f"OMSimulator {model}.fmu: " + r["log"][-3000:]
    assert not log_problems(r["log"]), log_problems(r["log"])
    names, ours = at_start_values(built_fmus / f"{model}.fmu", ALONE_S, ALONE_STEP_S)
    steps = int(round(ALONE_S / ALONE_STEP_S))
    got = on_grid(r["result"], 0.0, ALONE_STEP_S, steps)
    # one FMU: OMSimulator names its signals without the model's and system's prefix
    worst = max(pointwise(got[name], ours[:, i]) for i, name in enumerate(names))
    print(f"\n{model}.fmu alone, OMSimulator's command line vs master.fmi at start values: "
          f"max |d|/max(1,|ref|) {worst:.2e} over {len(names)} outputs")
    assert worst <= RTOL


def test_omsimulator_python_api_runs_the_export_at_its_own_step(built_fmus, omsimulator, tmp_path):
    """OMSimulator's newer Python API, ``SSP(path).instantiate()``, runs the export of the
    depth change (:data:`SHORT_S`) as exported: exit 0, a clean log, the Integer kind
    (1, step) applied, and every signal our master records equal to its propagated run
    at the step the API took.  That step is not the archive's: this API reads solvers
    from ``oms:SimulationInformation`` attributes assigned to components by name (a form
    ``oms_importFile`` does not read) and otherwise steps at OMSimulator's default,
    1e-3 s (measured; printed)."""
    if omsimulator.python_path is None:
        pytest.skip(f"no OMSimulator Python package beside {omsimulator.library}")
    c = Case("depth_change", "python", SHORT_S, tmp_path)
    r = run_python_api(omsimulator, c.ssp, c.system, tmp_path)
    assert r["returncode"] == 0 and "result" in r, "OMSimulator's Python API: " + r["log"][-3000:]
    assert not log_problems(r["log"]), log_problems(r["log"])
    assert r["kind"] == c.bound["sig_compensator_ordered_depth_ft.kind"][1] == 1
    t = r["result"]["time"]
    step = float(f"{np.median(np.diff(np.unique(t))):.6g}")    # its time accumulates: a few ulps off
    sc = every_step(c.name, c.stop_s, c.units)
    ref = run(sc, algorithm="jacobi", coupling="zoh", exchange="propagated", step_s=step)
    assert ref.status == "ok", ref.message
    n = int(round((sc.stop_time_s - sc.start_time_s) / step))
    got = on_grid(r["result"], sc.start_time_s, step, n)
    every = int(round(sc.record_interval_s / step))
    diffs = {s: pointwise(got[f"{c.system}.{s}"][::every], ref[s]) for s in ref.names}   # no model prefix here
    print(f"\nOMSimulator's Python API: step {step:g} s (the archive's {sc.step_s:g} s); vs master (jacobi, zoh, "
          f"propagated, that step): max |d|/max(1,|ref|) {max(diffs.values()):.2e} over {len(diffs)} signals")
    assert max(diffs.values()) <= RTOL, {s: d for s, d in diffs.items() if d > RTOL}
