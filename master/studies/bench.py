"""``python -m master bench``: what co-simulation costs, measured side by side.

In one process and one run, on this machine:

* ``cosim_wall_s``: the 400 s non-linear 100 ft depth change at 11 kn
  (``scenarios/depth_change.toml``) through our master at its default step
  (0.01 s), the best of ``--repeat`` runs after a first one; ``cosim_cold_wall_s``
  is that first run (FMU extraction, the FMUs' imports, a compiled plant's cache
  load or compilation);
* ``reference_wall_s``: the same scenario as one ODE (:mod:`master.reference`,
  the same model code, no FMI) with the method and step the plant FMU uses
  inside co-simulation (RK4, 0.01 s), so that ``cosim_to_reference`` isolates
  what co-simulation itself costs; ``reference_best_wall_s``: the reference with
  its best adaptive solver (DOP853 or LSODA, rtol 1e-6, atol 1e-8; the faster is
  reported, ``reference_best_method`` says which);
* ``libcosim_wall_s``: the same scenario run by libcosim (``libcosimpy``) from
  our SSP export (``python -m master export-ssp``), in a child process so that a
  crash of libcosim cannot take the bench with it; null (and
  ``libcosim_note`` says why) where libcosimpy or the export is missing or the
  run fails;
* ``master_overhead_us_per_fmu_step``: the whole cost per FMU and communication
  step (exchange, fmi2DoStep, recording: :func:`master.scenario.simulate.run` as a user
  calls it) with a chain of native C pass-through FMUs whose own work is
  negligible (:mod:`master.testfmus`), from the difference of two run lengths so
  that set-up cancels; ``master_overhead_pythonfmu_us_per_fmu_step`` the same
  with pythonfmu pass-throughs (their call bridge included);
  ``fmpy_loop_us_per_fmu_step`` (and ``..._pythonfmu_...``): the same FMUs
  stepped by a plain loop over fmpy's ``FMU2Slave.setReal/doStep/getReal``;
* the ratios ``cosim_to_reference`` and ``cosim_to_libcosim`` and ``steps``;
* ``master_step``: whether the master's step ran compiled (``native``,
  :mod:`master.cosim.codegen`) or in Python; ``cosim_python_step_wall_s`` and
  ``master_overhead_python_step_us_per_fmu_step`` are the same figures with the
  step in Python (the baseline), and ``cosim_python_step_to_cosim`` and
  ``master_python_step_to_master`` the ratios, in the same run;
* ``cosim_native_units_wall_s``: the same co-simulation with every unit that has a native
  twin on it (``--units native``, :mod:`master.scenario.units`; all of them for this
  scenario), the master's step as above; ``cosim_native_units_to_cosim`` its ratio to
  ``cosim_wall_s`` (the Python units), in the same run, and ``native_units`` which units ran
  native; ``cosim_native_fmi3_wall_s``: that native co-simulation on the units' FMI 3.0
  builds (``--units native --fmi 3``), in the same run, ``cosim_native_fmi3_to_fmi2`` its
  ratio to ``cosim_native_units_wall_s``, ``cosim_native_fmi3_cpu_s`` and
  ``cosim_native_fmi3_to_fmi2_cpu`` the same in least CPU time (issue 28: within 10 %),
  ``native_fmi3_units`` which units ran FMI 3.0, ``fmi3_max_difference`` the largest
  ``|FMI 3.0 - FMI 2.0| / max(1, |value|)`` over every recorded signal (0: the same C);
* ``limit_wall_s``: the limit, the same closed loop on the same native units integrated by
  one compiled C function at the same steps (:mod:`master.studies.compiled_loop`,
  ``fmus/native/whole_loop.py``: the master's generated step and loop in C calling each
  unit's ``model_step`` and outputs directly, no FMI call, no Python between steps; the
  units initialized by the master, the signals tabulated beforehand), the best of
  ``--repeat`` timings of that one call (``limit_cpu_s`` its CPU time);
  ``cosim_native_units_to_limit`` and ``cosim_to_limit`` the native and the Python
  co-simulation (their whole run: load, initialization, steps, recording) against it, in
  the same run, and ``cosim_native_units_to_limit_cpu`` the native one in CPU time (what the
  target judges: on a shared machine the wall times carry the other jobs;
  ``cosim_native_units_cpu_s`` is the native co-simulation's least CPU time (the
  co-simulation alone, not its metrics); ``cosim_native_units_setup_cpu_s`` that of a run of one step: the
  set-up, loading and initializing the FMUs; ``cosim_native_units_steps_to_limit_cpu`` the
  steps alone, the difference, against the limit); ``limit_max_difference``
  the largest ``|limit - native co-simulation| / max(1, |value|)`` over every recorded output
  (0: the same operations in the same order);
* ``cosim_fresh_process_numba_wall_s`` / ``..._python_wall_s``: one run in a new
  process from its start, with the plant compiled or in Python: whether the
  compiled path pays for itself, its start-up included (null when numba is
  missing).

``--json`` prints these as one JSON object; otherwise a table with the targets of
issue 6.  ``--quick`` runs a short stop time (a smoke test of the machinery, not
a measurement).  Timings are figures to read, never assertions in tests.
"""
from __future__ import annotations

import contextlib
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Callable

from master.cosim import codegen as native_step
from master.cosim.fmi import extracted_dir
from master.scenario.document import ROOT, from_document
from master.scenario.loader import load_scenario
from master.scenario.ssp import export_ssp
from master.studies.reference import run_reference
from master.studies.runner import run_and_measure

#: the keys ``--json`` always has (more may follow)
KEYS = ("cosim_wall_s", "reference_wall_s", "reference_best_wall_s", "libcosim_wall_s",
        "master_overhead_us_per_fmu_step", "fmpy_loop_us_per_fmu_step",
        "cosim_to_reference", "cosim_to_libcosim", "steps")

#: issue 6's targets: key -> (text, test)
TARGETS: dict[str, tuple[str, Callable[[dict], bool]]] = {
    "cosim_wall_s": ("< 1.5 s", lambda r: r["cosim_wall_s"] < 1.5),
    "cosim_to_reference": ("<= 2.0", lambda r: r["cosim_to_reference"] <= 2.0),
    "master_overhead_us_per_fmu_step": (
        "<= 3 us and <= fmpy loop / 3",
        lambda r: r["master_overhead_us_per_fmu_step"] <= 3.0
        and 3.0 * r["master_overhead_us_per_fmu_step"] <= r["fmpy_loop_us_per_fmu_step"]),
    "cosim_to_libcosim": ("< 0.5", lambda r: r["cosim_to_libcosim"] < 0.5),
    "cosim_native_units_to_limit_cpu": ("<= 5 (issue 23)", lambda r: r["cosim_native_units_to_limit_cpu"] <= 5.0),
    "cosim_native_fmi3_to_fmi2_cpu": ("<= 1.1 (issue 28)", lambda r: r["cosim_native_fmi3_to_fmi2_cpu"] <= 1.1),
}

SCENARIO = "depth_change_thesis"  #: the thesis configuration: smooth, so every reference solver runs it
N_PASSTHROUGH = 5           # as many units as the depth change has
BEST_METHODS = ("DOP853", "LSODA")
BEST_RTOL, BEST_ATOL = 1e-6, 1e-8


def test_fmu_dir() -> Path:
    """Where the bench keeps its pass-through FMUs (built once)."""
    return ROOT / "build" / "testfmus"


def passthrough_fmus() -> dict[str, Path]:
    """``{"native": MasterPassThrough.fmu, "pythonfmu": MasterPassThroughPython.fmu}``,
    built (once) in a child process: pythonfmu's builder takes its binaries from
    the ``pythonfmu`` package imported, which in a process that has loaded a
    pythonfmu FMU is the FMU's resource copy, without binaries."""
    folder = test_fmu_dir()
    paths = {"native": folder / "MasterPassThrough.fmu", "pythonfmu": folder / "MasterPassThroughPython.fmu"}
    code = ("import sys; from master.testfmus import build_native_passthrough, build_test_fmus; "
            "build_native_passthrough(sys.argv[1]); build_test_fmus(sys.argv[1])")
    proc = subprocess.run([sys.executable, "-c", code, str(folder)], capture_output=True, text=True)
    if proc.returncode != 0 or not all(p.exists() for p in paths.values()):
        raise RuntimeError(f"bench: building the pass-through FMUs failed: {proc.stderr.strip()}")
    return paths


def passthrough_scenario(fmu: Path, stop_time_s: float, n: int = N_PASSTHROUGH, step_s: float = 0.01):
    """A chain of ``n`` pass-throughs, the first driven by a sine, recorded every
    0.1 s as the depth change is."""
    doc = {
        "name": "bench_passthrough",
        "parameters": {"stop_time_s": float(stop_time_s), "step_s": float(step_s)},
        "simulation": {"algorithm": "gauss-seidel", "record_interval_s": 0.1},
        "units": {f"p{i}": {"fmu": str(fmu)} for i in range(n)},
        "connections": {f"p{i}.u": f"p{i - 1}.y" for i in range(1, n)},
        "signals": {"p0.u": {"kind": "sine", "amplitude": 1.0, "omega_rad_s": 0.5}},
    }
    return from_document(doc)


# -- measurements ---------------------------------------------------------------------
def _best(times: list[float]) -> float:
    return min(times)


def measure_cosim(repeat: int, stop_time_s: float | None, units: str = "python",
                  fmi: str = "2") -> tuple[float, float, int, Any]:
    """(cold wall s, best warm wall s, steps, last results) of the depth change on the unit set
    ``units`` and FMI version ``fmi`` (``"native"``: each unit's native twin where it has one,
    ``"3"``: its FMI 3.0 build; ``results.info["units"]`` and ``["fmi"]`` then say which, ``results.info["best_cpu_s"]`` the least CPU time of the co-simulation of the
    warm runs, :func:`master.studies.runner.run_and_measure`'s ``cpu_time_s``)."""
    sc = load_scenario(SCENARIO, [] if stop_time_s is None else [f"stop_time_s={stop_time_s}"])
    runs, cpus = [], []
    res = None
    for _ in range(1 + repeat):
        measured = run_and_measure(sc, units=units, fmi=fmi)
        if measured.status != "ok":
            raise RuntimeError(f"bench: co-simulation of {SCENARIO} failed: {measured.message}")
        res = measured.results
        runs.append(res.wall_time_s)
        cpus.append(res.info["cpu_time_s"])
    res.info["units"] = measured.metrics["provenance"]["units"]["told"][0]
    res.info["fmi"] = measured.metrics["provenance"]["fmi"]["told"][0]
    res.info["best_cpu_s"] = _best(cpus[1:])
    return runs[0], _best(runs[1:]), int(res.info["steps"]), res


def measure_limit(repeat: int, stop_time_s: float | None, native: Any) -> tuple[float, float, float]:
    """(best wall s, least CPU s, largest relative difference from the native co-simulation
    ``native``'s recorded outputs) of the depth change by the limit (:mod:`master.studies.compiled_loop`)."""
    from master.studies.compiled_loop import limit_run, max_relative_difference
    wall = cpu = math.inf
    difference = math.nan
    for _ in range(max(1, repeat)):
        lim = limit_run(load_scenario(SCENARIO, [] if stop_time_s is None else [f"stop_time_s={stop_time_s}"]))
        wall, cpu = min(wall, lim.wall_s), min(cpu, lim.cpu_s)
        columns = [native.names.index(n) for n in lim.names]
        difference = max_relative_difference(lim.data, native.data[:, columns])
    return wall, cpu, difference


def measure_reference(repeat: int, stop_time_s: float | None, method: str = "rk4") -> float:
    sc = load_scenario(SCENARIO, [] if stop_time_s is None else [f"stop_time_s={stop_time_s}"])
    kwargs = {} if method == "rk4" else {"method": method, "rtol": BEST_RTOL, "atol": BEST_ATOL}
    times = []
    for _ in range(max(1, repeat)):
        ref = run_reference(sc, **kwargs)
        if ref.status != "ok":
            raise RuntimeError(f"bench: reference ({method}) failed: {ref.message}")
        times.append(ref.wall_time_s)
    return _best(times)


def master_overhead_us(fmu: Path, short_s: float, long_s: float, repeat: int) -> float:
    """Microseconds per FMU and step of :func:`master.scenario.simulate.run` on a chain of
    pass-throughs: (wall(long) - wall(short)) / (extra steps x units), each wall
    the best of ``repeat`` runs."""
    return overhead_from(*master_walls(fmu, short_s, long_s, repeat))


def master_walls(fmu: Path, short_s: float, long_s: float, repeat: int) -> tuple[float, float, int]:
    """(best wall of the short run, best wall of the long run, extra steps)."""
    short, long_ = passthrough_scenario(fmu, short_s), passthrough_scenario(fmu, long_s)
    best_a = best_b = math.inf
    extra = 0
    for _ in range(max(1, repeat)):
        a, b = run_and_measure(short).results, run_and_measure(long_).results
        if a.status != "ok" or b.status != "ok":
            raise RuntimeError(f"bench: pass-through run failed: {a.message or b.message}")
        extra = b.info["steps"] - a.info["steps"]
        best_a, best_b = min(best_a, a.wall_time_s), min(best_b, b.wall_time_s)
    return best_a, best_b, extra


def overhead_from(short_wall: float, long_wall: float, extra_steps: int) -> float:
    return (long_wall - short_wall) / (extra_steps * N_PASSTHROUGH) * 1e6


def fmpy_loop_us(fmu: Path, stop_time_s: float, repeat: int, step_s: float = 0.01) -> float:
    """Microseconds per FMU and step of a plain loop over fmpy's ``FMU2Slave``
    methods (``setReal``, ``doStep``, ``getReal``) on the same chain."""
    from fmpy import read_model_description
    from fmpy.fmi2 import FMU2Slave
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    u_vr, y_vr = [vr["u"]], [vr["y"]]
    fmus = []
    for i in range(N_PASSTHROUGH):
        f = FMU2Slave(guid=md.guid, unzipDirectory=extracted_dir(fmu),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName=f"fmpy{i}")
        f.instantiate()
        f.setupExperiment(startTime=0.0)
        f.enterInitializationMode()
        f.exitInitializationMode()
        fmus.append(f)
    n = max(1, int(round(stop_time_s / step_s)))
    best = math.inf
    try:
        for _ in range(max(1, repeat)):
            t0 = time.perf_counter()
            for k in range(n):
                t = k * step_s
                value = math.sin(0.5 * t)
                for f in fmus:
                    f.setReal(u_vr, [value])
                    f.doStep(t, step_s)
                    value = f.getReal(y_vr)[0]
            best = min(best, (time.perf_counter() - t0) / (n * N_PASSTHROUGH) * 1e6)
    finally:
        for f in fmus:
            f.terminate()
            # fmi2FreeInstance without fmpy's freeLibrary: a pythonfmu binary must
            # stay loaded (README, pythonfmu notes)
            f.fmi2FreeInstance(f.component)
    return best


def libcosim_wall_s(stop_time_s: float | None, step_s: float) -> tuple[float | None, str]:
    """(wall s, note) of libcosim running our SSP export of the depth change."""
    import importlib.util
    if importlib.util.find_spec("libcosimpy") is None:
        return None, "libcosimpy is not installed"
    with tempfile.TemporaryDirectory(prefix="bench_ssp_") as tmp:
        ssp = Path(tmp) / f"{SCENARIO}.ssp"
        try:
            export_ssp(load_scenario(SCENARIO, [] if stop_time_s is None else [f"stop_time_s={stop_time_s}"]), ssp)
        except Exception as exc:
            return None, f"export-ssp failed: {type(exc).__name__}: {exc}"
        stop = 400.0 if stop_time_s is None else float(stop_time_s)
        cmd = [sys.executable, "-c", "import sys; from master.studies.bench import _libcosim_child; "
               "_libcosim_child(sys.argv[1], float(sys.argv[2]), float(sys.argv[3]))",
               str(ssp), repr(stop), repr(step_s)]
        try:
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
        except subprocess.TimeoutExpired:
            return None, "libcosim did not finish within 600 s"
        for line in reversed(proc.stdout.splitlines()):
            if line.startswith("{"):
                out = json.loads(line)
                if out.get("ok"):
                    return float(out["wall_s"]), ("libcosim's fixed-step algorithm on our SSP export (the "
                                                  "signals as 3 more SignalGenerator FMUs), in a child process")
                return None, f"libcosim: {out.get('error')}"
        return None, (f"libcosim exited with code {proc.returncode}"
                      + (" (crashed)" if proc.returncode < 0 else "")
                      + (f": {proc.stderr.strip().splitlines()[-1]}" if proc.stderr.strip() else ""))


def _libcosim_child(ssp: str, stop_time_s: float, step_s: float) -> None:
    """Run in a child process: load the SSP in libcosim, simulate, print JSON."""
    out: dict[str, Any]
    try:
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
        log_output_level(CosimLogLevel.ERROR)
        # libcosimpy takes times in nanoseconds
        execution = CosimExecution.from_ssp_file(ssp, step_size=int(round(step_s * 1e9)))
        t0 = time.perf_counter()
        ok = execution.simulate_until(int(round(stop_time_s * 1e9)))
        out = {"ok": bool(ok), "wall_s": time.perf_counter() - t0}
        if not ok:
            out["error"] = "simulate_until returned false"
    except Exception as exc:  # reported, not raised: the parent prints null
        out = {"ok": False, "error": f"{type(exc).__name__}: {exc}"}
    print(json.dumps(out), flush=True)
    sys.stdout.flush()


def fresh_process_wall_s(backend: str, stop_time_s: float | None) -> float | None:
    """Wall time of one depth change run in a new process with the plant on
    ``backend`` ("numba" or "python"), from the start of the process (imports,
    FMU extraction, the compiled plant's cache load included): what one
    ``python -m master run`` costs, and whether the compiled path pays for
    itself in a single run."""
    code = ("import json, os, sys, time; t0 = time.perf_counter(); "
            "from master import load_scenario, run; "
            "sc = load_scenario(sys.argv[1], sys.argv[2:]); r = run(sc); "
            "print(json.dumps({'ok': r.status == 'ok', 'wall_s': time.perf_counter() - t0, "
            "'backend': __import__('subpilot.compiled').compiled.backend()}), flush=True)")
    args = [SCENARIO] + ([] if stop_time_s is None else [f"stop_time_s={stop_time_s}"])
    env = dict(os.environ, SUBPILOT_BACKEND=backend)
    try:
        proc = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True,
                              timeout=900, env=env)
    except subprocess.TimeoutExpired:
        return None
    for line in reversed(proc.stdout.splitlines()):
        if line.startswith("{"):
            out = json.loads(line)
            return float(out["wall_s"]) if out["ok"] and out["backend"] == backend else None
    return None


def fast_path() -> str:
    """Which plant right-hand side the FMUs and the reference use ("numba" or
    "python"; the FMUs' copy of subpilot, loaded by then, decides)."""
    from subpilot import compiled
    return compiled.backend()


@contextlib.contextmanager
def python_master_step():
    """Within: runs use the master's generated step in Python, not compiled
    (:mod:`master.cosim.codegen`), the baseline of the compiled step's figures."""
    before = os.environ.get(native_step.ENV)
    os.environ[native_step.ENV] = "python"
    try:
        yield
    finally:
        if before is None:
            os.environ.pop(native_step.ENV, None)
        else:
            os.environ[native_step.ENV] = before


def native_figures(repeat: int, stop_time_s: float | None, cosim: float) -> dict[str, Any]:
    """The rows of the native units: their co-simulation and the limit, against ``cosim``
    (the Python units' co-simulation, wall s)."""
    _, native, _, res = measure_cosim(repeat, stop_time_s, "native")
    limit, limit_cpu, difference = measure_limit(repeat, stop_time_s, res)
    cpu = res.info["best_cpu_s"]
    setup = measure_cosim(repeat, load_scenario(SCENARIO).step_s, "native")[3].info["best_cpu_s"]   # one step
    return {"cosim_native_units_wall_s": native, "cosim_native_units_to_cosim": native / cosim,
            "native_units": res.info["units"], "limit_wall_s": limit, "limit_cpu_s": limit_cpu,
            "cosim_native_units_to_limit": native / limit, "cosim_to_limit": cosim / limit,
            "cosim_native_units_cpu_s": cpu, "cosim_native_units_to_limit_cpu": cpu / limit_cpu,
            "cosim_native_units_setup_cpu_s": setup, "cosim_native_units_steps_to_limit_cpu": (cpu - setup) / limit_cpu,
            "limit_max_difference": difference, **fmi3_figures(repeat, stop_time_s, native, res)}


def fmi3_figures(repeat: int, stop_time_s: float | None, native: float, res: Any) -> dict[str, Any]:
    """The native co-simulation on the FMI 3.0 builds (``--units native --fmi 3``) against the
    FMI 2.0 one measured just before (``native`` its best wall s, ``res`` its results)."""
    from master.studies.compiled_loop import max_relative_difference
    _, wall, _, res3 = measure_cosim(repeat, stop_time_s, "native", "3")
    cpu, cpu2 = res3.info["best_cpu_s"], res.info["best_cpu_s"]
    return {"cosim_native_fmi3_wall_s": wall, "cosim_native_fmi3_to_fmi2": wall / native,
            "cosim_native_fmi3_cpu_s": cpu, "cosim_native_fmi3_to_fmi2_cpu": cpu / cpu2,
            "native_fmi3_units": res3.info["fmi"],
            "fmi3_max_difference": max_relative_difference(res3.data, res.data)}


def bench(quick: bool = False, repeat: int | None = None) -> dict[str, Any]:
    """Every figure, as :data:`KEYS` (and more)."""
    repeat = (1 if quick else 2) if repeat is None else repeat
    stop = 2.0 if quick else None
    pass_short, pass_long = (1.0, 5.0) if quick else (20.0, 100.0)
    fmus = passthrough_fmus()
    cold, cosim, steps, res = measure_cosim(repeat, stop)
    with python_master_step():    # the same, with the master's step in Python (the baseline)
        _, cosim_py_step, _, _ = measure_cosim(repeat, stop)
    native = native_figures(repeat, stop, cosim)
    step_s = float(res.info["step_s"])
    reference = measure_reference(repeat, stop)
    best_method, best = None, math.inf
    for method in BEST_METHODS:
        w = measure_reference(repeat, stop, method)
        if w < best:
            best_method, best = method, w
    # master and plain loop in turns, the best of each: the machine's load then
    # weighs on both alike (they are cheap: a few tenths of a second each)
    turns = max(3, 2 * repeat)
    walls = {"native": [math.inf, math.inf, 0], "pythonfmu": [math.inf, math.inf, 0]}
    loops = {"native": math.inf, "pythonfmu": math.inf}
    for _ in range(turns):
        for kind in ("native", "pythonfmu"):
            a, b, extra = master_walls(fmus[kind], pass_short, pass_long, 1)
            w = walls[kind]
            w[0], w[1], w[2] = min(w[0], a), min(w[1], b), extra
            loops[kind] = min(loops[kind], fmpy_loop_us(fmus[kind], pass_long, 1))
    overhead, overhead_py = overhead_from(*walls["native"]), overhead_from(*walls["pythonfmu"])
    with python_master_step():
        walls_py_step = [math.inf, math.inf, 0]
        for _ in range(turns):
            a, b, extra = master_walls(fmus["native"], pass_short, pass_long, 1)
            walls_py_step = [min(walls_py_step[0], a), min(walls_py_step[1], b), extra]
    overhead_py_step = overhead_from(*walls_py_step)
    fmpy_loop, fmpy_loop_py = loops["native"], loops["pythonfmu"]
    libcosim, note = libcosim_wall_s(stop, step_s)
    fresh: dict[str, float | None] = {"numba": None, "python": None}
    for _ in range(repeat):              # in turns, the best of each
        for b in fresh:
            w = fresh_process_wall_s(b, stop)
            if w is not None:
                fresh[b] = w if fresh[b] is None else min(fresh[b], w)
    return {
        "cosim_wall_s": cosim,
        "reference_wall_s": reference,
        "reference_best_wall_s": best,
        "libcosim_wall_s": libcosim,
        "master_overhead_us_per_fmu_step": overhead,
        "fmpy_loop_us_per_fmu_step": fmpy_loop,
        "cosim_to_reference": cosim / reference,
        "cosim_to_libcosim": None if libcosim is None else cosim / libcosim,
        "steps": steps,
        "cosim_cold_wall_s": cold,
        "reference_best_method": best_method,
        "master_overhead_pythonfmu_us_per_fmu_step": overhead_py,
        "fmpy_loop_pythonfmu_us_per_fmu_step": fmpy_loop_py,
        "libcosim_note": note,
        "cosim_fresh_process_numba_wall_s": fresh["numba"],
        "cosim_fresh_process_python_wall_s": fresh["python"],
        "plant_backend": fast_path(),
        "master_step": res.info.get("master_step"),
        "cosim_python_step_wall_s": cosim_py_step,
        "cosim_python_step_to_cosim": cosim_py_step / cosim,
        "master_overhead_python_step_us_per_fmu_step": overhead_py_step,
        "master_python_step_to_master": overhead_py_step / overhead,
        **native,
        "scenario": SCENARIO,
        "stop_time_s": float(res.time[-1]),
        "step_s": step_s,
        "passthrough_fmus": N_PASSTHROUGH,
        "repeat": repeat,
        "quick": quick,
    }


# -- output -----------------------------------------------------------------------------
_ROWS = (
    ("cosim_wall_s", "co-simulation, depth change", "s"),
    ("cosim_cold_wall_s", "  first run in the process", "s"),
    ("cosim_python_step_wall_s", "  master step in Python (baseline)", "s"),
    ("cosim_python_step_to_cosim", "  Python step / compiled step", ""),
    ("cosim_native_units_wall_s", "  units native (--units native)", "s"),
    ("cosim_native_units_to_cosim", "  native twins / Python units", ""),
    ("cosim_native_fmi3_wall_s", "  native, FMI 3.0 builds (--fmi 3)", "s"),
    ("cosim_native_fmi3_to_fmi2", "  FMI 3.0 / FMI 2.0", ""),
    ("cosim_native_fmi3_cpu_s", "  FMI 3.0 builds, CPU time", "s"),
    ("cosim_native_fmi3_to_fmi2_cpu", "  FMI 3.0 / FMI 2.0, CPU time", ""),
    ("fmi3_max_difference", "  FMI 3.0 - FMI 2.0, relative, largest", ""),
    ("limit_wall_s", "the limit: one C loop, native units", "s"),
    ("limit_cpu_s", "  its CPU time", "s"),
    ("cosim_native_units_to_limit", "  native co-simulation / the limit", ""),
    ("cosim_native_units_cpu_s", "  native co-simulation, CPU time", "s"),
    ("cosim_native_units_to_limit_cpu", "  the same, CPU time / CPU time", ""),
    ("cosim_native_units_setup_cpu_s", "  its set-up (a run of one step), CPU", "s"),
    ("cosim_native_units_steps_to_limit_cpu", "  its steps alone / the limit, CPU", ""),
    ("cosim_to_limit", "  Python units / the limit", ""),
    ("limit_max_difference", "  limit - native, relative, largest", ""),
    ("reference_wall_s", "reference, RK4 at the plant's step", "s"),
    ("reference_best_wall_s", "reference, best adaptive solver", "s"),
    ("libcosim_wall_s", "libcosim, from the SSP export", "s"),
    ("cosim_to_reference", "co-simulation / reference", ""),
    ("cosim_to_libcosim", "co-simulation / libcosim", ""),
    ("master_overhead_us_per_fmu_step", "master per FMU step, native", "us"),
    ("master_overhead_python_step_us_per_fmu_step", "  master step in Python (baseline)", "us"),
    ("master_python_step_to_master", "  Python step / compiled step", ""),
    ("fmpy_loop_us_per_fmu_step", "fmpy loop per FMU step, native", "us"),
    ("master_overhead_pythonfmu_us_per_fmu_step", "master per FMU step, pythonfmu", "us"),
    ("fmpy_loop_pythonfmu_us_per_fmu_step", "fmpy loop per FMU step, pythonfmu", "us"),
    ("cosim_fresh_process_numba_wall_s", "one run in a new process, numba plant", "s"),
    ("cosim_fresh_process_python_wall_s", "one run in a new process, Python plant", "s"),
    ("steps", "communication steps", ""),
)


def table(r: dict[str, Any]) -> str:
    """The figures beside their targets; with ``quick`` (short runs) no target is
    judged (the column says ``not judged``) and the table says so first."""
    quick = bool(r.get("quick"))
    lines = [f"QUICK MODE: runs of {r.get('stop_time_s', 0):g} s check the machinery; the figures are not "
             "measurements and no target is judged (run without --quick)", ""] if quick else []
    lines.append(f"{'quantity':36s} {'value':>10s} {'unit':4s}  {'target':30s} met")
    for key, label, unit in _ROWS:
        v = r.get(key)
        text = "null" if v is None else (f"{v:d}" if isinstance(v, int) else f"{v:.4g}")
        target, met = "", ""
        if key in TARGETS:
            target = TARGETS[key][0]
            try:
                met = "not judged" if quick else "yes" if TARGETS[key][1](r) else "no"
            except TypeError:   # a null figure
                met = "n/a"
        lines.append(f"{label:36s} {text:>10s} {unit:4s}  {target:30s} {met}")
    extra = [f"reference best method: {r['reference_best_method']} (rtol {BEST_RTOL:g}, atol {BEST_ATOL:g})",
             f"plant right-hand side: {r['plant_backend']}; master step: {r['master_step']}",
             f"--units native row: {r.get('native_units')}",
             f"--fmi 3 row: {r.get('native_fmi3_units')}",
             f"libcosim: {r['libcosim_note']}"]
    return "\n".join(lines + [""] + extra)
