"""Ecos (pip ``ecospy`` 0.7.2) runs our SSP exports of every closed-loop scenario.

Ecos applies the parameter bindings of an SSP only through one *named*
``ssv:ParameterSet`` per run (``ecos simulate --parameterSet NAME``,
``EcosSimulation.init(parameter_set=NAME)``) and, without one, silently none:
the export names every set of the system after the scenario
(``master.ssp.parameter_set_name``), so that one name applies them all.

Every scenario of ``scenarios/`` with a compensator is exported shortened to
:data:`STOP_S` and run, each in its own process, three ways:

* the Python API (``EcosSimulation(ssp_path=...)``, whose fixed-step algorithm
  steps the units in parallel; the API has no single-threaded switch), every
  recorded signal read with ``get_real`` after every step: equal to our master's
  matching run (``algorithm="jacobi", coupling="zoh", exchange="direct"``, same
  step) within ``|d| <= 1e-9 max(1, |ref|)`` (measured: bit-identical);
* the CLI, ``ecos simulate`` with its default parallel stepping and with
  ``--noParallel``: the two CSV files are identical, and each value is the
  Python API's printed as the CLI prints (``std::to_string``, six decimals),
  digit for digit;
* every run under ``MALLOC_CHECK_=3`` (with glibc's ``libc_malloc_debug.so.0``
  preloaded, without which glibc >= 2.34 ignores it), and it must leave with
  return code 0: heap corruption at exit is intermittent, so with the extra
  short runs of :func:`test_ecos_leaves_cleanly_under_malloc_check` Ecos runs at
  least :data:`MIN_HEAP_RUNS` times.  Measured with ecospy 0.7.2 and tbb 2023.2.0:
  the CLI always exits 0 (0 of some 170 runs); a Python API process segfaults at
  exit now and then (about 1 run in 20), after its results are written, inside
  TBB's teardown: a TBB worker thread unloads tbbbind and libhwloc
  (``governor::release_resources`` -> ``dynamic_unlink_all``) while the main
  thread's exit handlers are still destroying the hwloc topology.  It happens as
  well with only our native C FMU in Ecos (six instances: 7 of 200 runs), so it
  is not our pythonfmu FMUs' doing.

Ecos's fixed-step algorithm (``fixed_step_algorithm.cpp``, ``simulation.cpp``)
is libcosim's: every unit sets its inputs, steps from t and gets its outputs;
then the outputs are transferred and set.  Then it gets every output once more,
so that the value it holds of an output with direct feedthrough (the
compensator's plane commands) at t + h is y(x(t + h), u(t + h)), while the
value it transferred, the one the actuators run on and our master records
with ``exchange="direct"``, is y(x(t + h), u(t)).  Such an output is therefore
compared where Ecos delivered it: at the input it is connected to
(``actuators::stern_plane_command_deg``).

The Ecos CLI needs what every C host of our pythonfmu FMUs needs (README,
"Running our FMUs from a C (non-Python) host"): libpython preloaded,
``PYTHONHOME`` and ``PYTHONPATH``; both the CLI and ``ecospy`` need
``libtbb.so.12`` (pip ``tbb``, in the environment's ``lib/``) on
``LD_LIBRARY_PATH``.  The wheel installs the CLI binary without its execute bit:
the tests run a copy.  Ecos leaves its extracted archives in the temporary
folder: each run gets its own ``TMPDIR``.  Two Ecos processes run at a time
(``tests/hosts/side_by_side.py``), the extra heap-check runs right behind the
scenarios'.
"""
from __future__ import annotations

import csv
import json
import os
import shutil
import stat
import subprocess
import sys
import sysconfig
import textwrap
import time
import tomllib
import zipfile
from concurrent.futures import Future
from pathlib import Path

import numpy as np
import pytest

from master.scenario.simulate import run
from master.scenario.document import build_system, fmu_dir, from_document
from master.scenario.loader import load_scenario
from master.scenario.ssp import SSD_NS, SSV_NS, export_ssp, parameter_set_name, signal_generator_model
from master.scenario.units import is_native, use_units
from tests.hosts.side_by_side import Ahead, selected

pytestmark = pytest.mark.hosts

ROOT = Path(__file__).resolve().parents[2]
STOP_S = 3.0            #: short runs (total_decoupling orders its step at 2 s)
RTOL = 1e-9             #: |d| <= RTOL * max(1, |ref|)
MIN_HEAP_RUNS = 50      #: Ecos runs under MALLOC_CHECK_=3 in all
TIMEOUT_S = 120
CLOSED_LOOP = sorted(p.stem for p in (ROOT / "scenarios").glob("*.toml")
                     if "compensator" in tomllib.loads(p.read_text(encoding="utf-8")).get("units", {}))
#: closed loops also run on native units, as ``NAME@native``: ``export-ssp --units native``'s
#: archive (every component a native twin, the signals by SignalGeneratorNative)
NATIVE_LOOPS = ("depth_change",)
CASES = CLOSED_LOOP + [f"{n}@native" for n in NATIVE_LOOPS]
MALLOC_DEBUG = next((p for p in ("/lib/x86_64-linux-gnu/libc_malloc_debug.so.0", "/usr/lib64/libc_malloc_debug.so.0",
                                 "/lib64/libc_malloc_debug.so.0") if Path(p).is_file()), None)

#: the Python API in its own process: init with the scenario's parameter set,
#: every signal read after init and after every step; leaves normally (the
#: return code is the point)
API_RUNNER = textwrap.dedent("""
    import json, sys
    from ecospy import EcosLib, EcosSimulation

    ssp, parameter_set, step, n, ids_file, out = sys.argv[1], sys.argv[2], float(sys.argv[3]), int(sys.argv[4]), \\
        sys.argv[5], sys.argv[6]
    with open(ids_file) as f:
        wanted = json.load(f)
    ids = wanted["signals"]
    EcosLib.set_log_level("warn")
    sim = EcosSimulation(step_size=step, ssp_path=ssp)
    if not sim.init(parameter_set=parameter_set):
        sys.exit("init failed: " + EcosLib.get_last_error())
    get = {"Real": sim.get_real, "Integer": sim.get_integer, "Boolean": sim.get_bool, "String": sim.get_string}
    parameters = {i: get[kind](i) for i, kind in wanted["parameters"].items()}
    rows = [[sim.get_time()] + [sim.get_real(i) for i in ids]]
    for _ in range(n):
        sim.step()
        rows.append([sim.get_time()] + [sim.get_real(i) for i in ids])
    sim.terminate()
    with open(out, "w") as f:
        json.dump({"ids": ids, "rows": rows, "parameters": parameters}, f)
    sim.free()
""")


# -- Ecos, as a process ------------------------------------------------------------------------
def ecos_env(tmp: Path, cli: bool) -> dict[str, str]:
    """The environment of an Ecos process: ``libtbb.so.12`` on the library path,
    ``MALLOC_CHECK_=3``, its own ``TMPDIR``; for the CLI nothing of Python (no
    ``PYTHONHOME``, ``PYTHONPATH`` or preloaded libpython): our FMUs' export
    library finds the Python that built them."""
    env = {k: v for k, v in os.environ.items()
           if not (cli and (k.startswith("PYTHON") or k in ("VIRTUAL_ENV", "LD_PRELOAD")))}
    lib = str(Path(sys.prefix) / "lib")
    env["LD_LIBRARY_PATH"] = os.pathsep.join(p for p in (lib, env.get("LD_LIBRARY_PATH")) if p)
    env["MALLOC_CHECK_"] = "3"
    preload = [MALLOC_DEBUG] if MALLOC_DEBUG else []
    if preload:
        env["LD_PRELOAD"] = " ".join(preload + ([env["LD_PRELOAD"]] if env.get("LD_PRELOAD") else []))
    env["TMPDIR"] = str(tmp)
    return env


@pytest.fixture(scope="module")
def ecos_cli(tmp_path_factory) -> Path:
    """An executable copy of the ``ecos`` CLI of the ecospy wheel (installed
    without its execute bit)."""
    import importlib.util
    spec = importlib.util.find_spec("ecospy")  # not imported here: Ecos runs in its own processes only
    if spec is None or not spec.submodule_search_locations:
        pytest.skip("Ecos: pip install ecospy tbb")
    if not (Path(sys.prefix) / "lib" / "libtbb.so.12").is_file():
        pytest.skip("Ecos needs libtbb.so.12: pip install tbb")
    if not sysconfig.get_config_var("Py_ENABLE_SHARED"):
        pytest.skip("the Ecos CLI runs pythonfmu FMUs only with a shared libpython")
    binary = Path(spec.submodule_search_locations[0]) / "binaries" / "ecos"
    copy = tmp_path_factory.mktemp("ecos_bin") / "ecos"
    shutil.copy(binary, copy)
    copy.chmod(copy.stat().st_mode | stat.S_IXUSR)
    return copy


def _run(cmd: list[str], cwd: Path, env: dict[str, str]) -> subprocess.CompletedProcess:
    """A process to its end, or killed after TIMEOUT_S (return code "timeout")."""
    try:
        return subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=TIMEOUT_S)
    except subprocess.TimeoutExpired as exc:
        def text(b):
            return b.decode(errors="replace") if isinstance(b, bytes) else (b or "")
        return subprocess.CompletedProcess(cmd, "timeout", text(exc.stdout), text(exc.stderr) + "\n(killed: timeout)")


def run_cli(ecos: Path, ssp: Path, name: str, step: float, n: int, parallel: bool, tmp: Path) -> dict:
    """``ecos simulate`` of an archive for ``n`` steps in ``tmp``; the CSV it
    writes (``<stem>.csv``), as header and rows of strings, and the process."""
    tmp.mkdir(parents=True, exist_ok=True)
    cmd = [str(ecos), "simulate", "--path", str(ssp), "--stepSize", repr(step),
           "--stopTime", repr((n + 0.5) * step), "--parameterSet", name, "--logLevel", "warn"]
    if not parallel:
        cmd.append("--noParallel")
    t0 = time.perf_counter()
    proc = _run(cmd, cwd=tmp, env=ecos_env(tmp, cli=True))
    result = {"kind": "cli" if parallel else "cli-noParallel", "ssp": ssp.name, "returncode": proc.returncode,
              "output": proc.stdout + proc.stderr, "wall_s": time.perf_counter() - t0}
    out = tmp / f"{ssp.stem}.csv"
    if out.is_file():
        result["text"] = out.read_text()
        with out.open(newline="") as f:
            rows = list(csv.reader(f, skipinitialspace=True))
        result["header"], result["rows"] = [h.strip() for h in rows[0]], rows[1:]
    return result


def run_api(ssp: Path, name: str, step: float, n: int, ids: list[str], parameters: dict[str, str],
            tmp: Path) -> dict:
    """The ecospy Python API runs an archive for ``n`` steps (:data:`API_RUNNER`,
    in a subprocess): the signals ``ids`` at every step (``"time"``, ``"data"``:
    arrays), the values of ``parameters`` (id -> SSP type) after init, and the
    process."""
    tmp.mkdir(parents=True, exist_ok=True)
    script, ids_file, out = tmp / "run_ecos.py", tmp / "ids.json", tmp / "out.json"
    script.write_text(API_RUNNER)
    ids_file.write_text(json.dumps({"signals": ids, "parameters": parameters}))
    t0 = time.perf_counter()
    proc = _run([sys.executable, str(script), str(ssp), name, repr(step), str(n), str(ids_file), str(out)],
                cwd=tmp, env=ecos_env(tmp, cli=False))
    result = {"kind": "api", "ssp": ssp.name, "returncode": proc.returncode, "output": proc.stdout + proc.stderr,
              "wall_s": time.perf_counter() - t0}
    if out.is_file():
        data = json.loads(out.read_text())
        rows = np.array(data["rows"], dtype=float)
        result["time"] = rows[:, 0]
        result["data"] = {i: rows[:, k + 1] for k, i in enumerate(data["ids"])}
        result["parameters"] = data["parameters"]
    return result


# -- our side -------------------------------------------------------------------------------------
def shortened(name: str):
    """A shipped scenario shortened to STOP_S, every step recorded."""
    sc = load_scenario(name, [f"stop_time_s={STOP_S}"])
    doc = dict(sc.document)
    doc["simulation"] = {**doc.get("simulation", {}), "record_interval_s": sc.step_s}
    return from_document(doc, sc.path, sc.overrides)


def ecos_identifiers(sc, names: list[str]) -> dict[str, str]:
    """Our master's recorded signal -> the Ecos variable (``instance::variable``)
    holding it: itself, except an output with direct feedthrough, read at an input
    it feeds unconverted (the value Ecos transferred; module doc)."""
    system = build_system(sc)
    ids = {}
    for name in names:
        unit, var = name.split(".", 1)
        info = system.units[unit].info
        ident = f"{unit}::{var}"
        if var in info.outputs and info.feedthrough.get(var):
            targets = [c for c in system.connections if (c.source_unit, c.source_var) == (unit, var)]
            plain = [c for c in targets if (c.factor, c.offset) == (1.0, 0.0)]
            assert plain or not targets, f"{name}: only converted connections; compare it another way"
            if plain:
                ident = f"{plain[0].target_unit}::{plain[0].target_var}"
        ids[name] = ident
    return ids


def bound_parameters(ssp: Path) -> dict[str, tuple[str, object]]:
    """Every parameter binding of an archive: ``instance::name`` -> (SSP type, value)."""
    from xml.etree import ElementTree as ET
    with zipfile.ZipFile(ssp) as z:
        root = ET.fromstring(z.read("SystemStructure.ssd"))
    out = {}
    for comp in root.iter(f"{{{SSD_NS}}}Component"):
        for p in comp.iter(f"{{{SSV_NS}}}Parameter"):
            typed = next(iter(p))
            kind, text = typed.tag.rpartition("}")[2], typed.get("value")
            value = {"Real": float, "Integer": int, "Boolean": lambda v: v in ("true", "1"), "String": str}[kind](text)
            out[f"{comp.get('name')}::{p.get('name')}"] = (kind, value)
    return out


def worst(a: np.ndarray, ref: np.ndarray) -> float:
    """``max |a - ref| / max(1, |ref|)``."""
    return float(np.max(np.abs(a - ref) / np.maximum(1.0, np.abs(ref))))


class Case:
    """One closed-loop scenario: its export, our master's matching run, and the
    Ecos runs (filled in by the ``ecos_runs`` fixture)."""

    def __init__(self, case: str, tmp: Path):
        self.name, _, units = case.partition("@")
        self.scenario = shortened(self.name)
        self.step = self.scenario.step_s
        self.n = int(round((self.scenario.stop_time_s - self.scenario.start_time_s) / self.step))
        if units:   # the scenario's units swapped to their native twins (as export-ssp --units native)
            assert all(is_native(c.runs) for c in use_units(self.scenario, units, fmu_dir()))
        self.ssp = export_ssp(self.scenario, tmp / f"{case.replace('@', '_')}.ssp",
                              generator=signal_generator_model(units or "python"))
        if units:
            with zipfile.ZipFile(self.ssp) as z:
                fmus = [n for n in z.namelist() if n.endswith(".fmu")]
            assert fmus and all(is_native(Path(n).stem) for n in fmus), fmus
        self.parameter_set = parameter_set_name(self.scenario)
        self.reference = run(self.scenario, algorithm="jacobi", coupling="zoh", step_s=self.step, exchange="direct")
        assert self.reference.status == "ok", self.reference.message
        self.ids = ecos_identifiers(self.scenario, self.reference.names)
        self.bound = bound_parameters(self.ssp)
        self.runs: dict[str, dict] = {}


@pytest.fixture(scope="module")
def ecos_submitted(request, built_fmus, ecos_cli, host_pool, tmp_path_factory):
    """Every closed-loop scenario exported and run by our master, its three Ecos
    runs (Python API; CLI parallel and ``--noParallel``) submitted to the session's
    pool as soon as it is exported (the next one is exported while they run), and,
    when :func:`test_ecos_leaves_cleanly_under_malloc_check` runs, its extra short
    CLI runs of the depth change behind them, so that two Ecos processes run at every
    moment: ``(cases, {(name, kind): future}, extra)``, ``extra[()]`` the futures of
    the extra runs (submitted when first asked for where they were not at once)."""
    tmp = tmp_path_factory.mktemp("ecos")
    cases, jobs = {}, {}
    for name in CASES:
        c = cases[name] = Case(name, tmp)
        ids = sorted(set(c.ids.values()))
        parameters = {i: kind for i, (kind, _) in c.bound.items()}
        jobs[(name, "api")] = host_pool.submit(run_api, c.ssp, c.parameter_set, c.step, c.n, ids, parameters,
                                               tmp / name / "api")
        for kind, parallel in (("cli", True), ("cli-noParallel", False)):
            jobs[(name, kind)] = host_pool.submit(run_cli, ecos_cli, c.ssp, c.parameter_set, c.step, c.n, parallel,
                                                  tmp / name / kind)

    def submit_extra(_) -> list[Future]:
        n_cli = sum(kind != "api" for _, kind in jobs)
        c = cases["depth_change"]
        return [host_pool.submit(run_cli, ecos_cli, c.ssp, c.parameter_set, c.step, c.n, k % 2 == 0,
                                 tmp / "extra" / f"run{k}")
                for k in range(-(-max(0, MIN_HEAP_RUNS - n_cli) // 2) * 2)]  # CLI runs, as many of each way
    return cases, jobs, Ahead(submit_extra, selected(request, "test_ecos_leaves_cleanly_under_malloc_check"))


@pytest.fixture(scope="module")
def ecos_runs(ecos_submitted) -> dict[str, Case]:
    """Every closed-loop scenario's :class:`Case`, its three Ecos runs done."""
    cases, jobs, _ = ecos_submitted
    for (name, kind), job in jobs.items():
        cases[name].runs[kind] = job.result()
    return cases


# -- the export ------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", CLOSED_LOOP)
def test_export_is_ssp_1_0_with_one_parameter_set_name_for_the_system(built_fmus, tmp_path, name):
    """Every binding of the export is in a ParameterSet named after the scenario,
    and the archive validates against the normative SSP 1.0 schema (fmpy)."""
    from xml.etree import ElementTree as ET
    from fmpy.ssp.ssd import read_ssd  # validates against the SSP 1.0 schema
    sc = load_scenario(name, [f"stop_time_s={STOP_S}"])
    path = export_ssp(sc, tmp_path / f"{name}.ssp")
    read_ssd(str(path))
    with zipfile.ZipFile(path) as z:
        root = ET.fromstring(z.read("SystemStructure.ssd"))
    sets = list(root.iter(f"{{{SSV_NS}}}ParameterSet"))
    assert {s.get("name") for s in sets} == {sc.name} == {parameter_set_name(sc)}
    assert len(sets) == len(sc.units) + len(sc.signals)  # every unit and generator has parameters


# -- Ecos --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", CASES)
def test_ecos_python_api_runs_the_export_as_our_master_direct_exchange(ecos_runs, name):
    """The Python API (parallel stepping) gives our master's run (jacobi, zoh,
    direct exchange, same step) on every recorded signal; every parameter binding
    of the archive was applied (read back after init)."""
    c = ecos_runs[name]
    api, ref = c.runs["api"], c.reference
    assert "data" in api, api["output"][-3000:]
    assert len(c.bound) > len(c.scenario.units)
    assert api["parameters"] == {i: value for i, (_, value) in c.bound.items()}
    assert api["time"].shape == ref.time.shape and np.max(np.abs(api["time"] - ref.time)) <= 1e-9
    diffs = {n: worst(api["data"][c.ids[n]], ref[n]) for n in ref.names}
    print(f"\n{name}: Ecos Python API vs master (jacobi, zoh, direct), max |d|/max(1,|ref|) "
          f"{max(diffs.values()):.2e} over {len(diffs)} signals, {ref.time.size} samples")
    assert max(diffs.values()) <= RTOL, {n: d for n, d in diffs.items() if d > RTOL}


@pytest.mark.parametrize("name", CASES)
def test_ecos_cli_parallel_and_single_threaded_give_the_python_api_run(ecos_runs, name):
    """``ecos simulate --parameterSet NAME`` with parallel stepping and with
    ``--noParallel`` write the same CSV, and every compared signal in it is the
    Python API's value printed with six decimals (``std::to_string``), digit for
    digit."""
    c = ecos_runs[name]
    par, single, api = c.runs["cli"], c.runs["cli-noParallel"], c.runs["api"]
    for r in (par, single):
        assert "rows" in r, r["output"][-3000:]
    assert par["text"] == single["text"]
    assert "data" in api
    assert len(par["rows"]) == c.n + 1
    header = par["header"]
    mismatched = {}
    for ident in sorted(set(c.ids.values())):
        col = header.index(f"{ident}[REAL]")
        printed = [row[col] for row in par["rows"]]
        expected = [f"{v:f}" for v in api["data"][ident]]
        if printed != expected:
            k = next(i for i, (a, b) in enumerate(zip(printed, expected)) if a != b)
            mismatched[ident] = (k, printed[k], expected[k])
    assert not mismatched, mismatched
    # the CLI's values are also our master's, to its printed resolution
    for n in c.reference.names:
        col = header.index(f"{c.ids[n]}[REAL]")
        values = np.array([float(row[col]) for row in par["rows"]])
        assert np.max(np.abs(values - c.reference[n])) <= 5e-7 + RTOL * np.max(np.maximum(1, np.abs(c.reference[n])))


def test_ecos_leaves_cleanly_under_malloc_check(ecos_runs, ecos_submitted):
    """Every Ecos CLI process (parallel and ``--noParallel``) exits with return
    code 0 under ``MALLOC_CHECK_=3``: the runs of every scenario above, and as many
    more short runs of the depth change, parallel and ``--noParallel`` in turn, as make
    at least MIN_HEAP_RUNS CLI runs.  A Python API process never aborts and always
    writes its results (its one known failure, a segfault in oneTBB's teardown
    after the results, is Ecos's: see the module docstring)."""
    runs = [(f"{name} {kind}", r) for name, c in ecos_runs.items() for kind, r in c.runs.items()]
    extra = ecos_submitted[2][()]  # submitted behind the scenarios' runs, or now
    runs += [(f"depth_change {j.result()['kind']} (extra {k})", j.result()) for k, j in enumerate(extra)]
    failed = [(what, r["returncode"], "results written" if "data" in r or "rows" in r else "no results",
               r["output"].strip().splitlines()[-3:]) for what, r in runs if r["returncode"] != 0]
    by_kind = {}
    for _, r in runs:
        by_kind.setdefault(r["kind"], [0, 0])
        by_kind[r["kind"]][0] += 1
        by_kind[r["kind"]][1] += r["returncode"] != 0
    print(f"\nEcos runs under MALLOC_CHECK_=3: {len(runs)} ({np.mean([r['wall_s'] for _, r in runs]):.1f} s each), "
          f"not exiting 0: {len(failed)} ({', '.join(f'{k}: {bad}/{n}' for k, (n, bad) in sorted(by_kind.items()))})")
    for what, code, written, tail in failed:
        print(f"  {what}: return code {code}, {written}: {' | '.join(tail)}")
    cli = [(what, r) for what, r in runs if r["kind"] != "api"]
    assert len(cli) >= MIN_HEAP_RUNS
    bad_cli = [f for f in failed if not f[0].split(" (")[0].endswith(" api")]
    assert not bad_cli, f"{len(bad_cli)} of {len(cli)} Ecos CLI runs did not exit with 0: {bad_cli}"
    # A Python API process may still segfault in oneTBB's teardown after its
    # results are written (see the module docstring: it does so with only our
    # native C FMU too).  What would be ours, heap corruption, is SIGABRT under
    # MALLOC_CHECK_=3, or results missing: neither may happen.
    bad_api = [f for f in failed if f not in bad_cli and (f[1] != -11 or f[2] != "results written")]
    assert not bad_api, f"Ecos Python API runs that failed other than by oneTBB's exit race: {bad_api}"
