"""The runs of the suite in worker processes (``spawn``), each through
:func:`master.studies.runner.run_in_worker`, one snapshot of the built FMUs for
the whole suite."""
from __future__ import annotations

import multiprocessing
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any, Callable, Sequence

from master.outputs.plots import plot_overview
from master.scenario.document import fmu_dir
from master.scenario.loader import load_scenario
from master.scenario.units import record, record_fmi, use_fmi, use_units
from master.studies.report.bands import spec_guides
from master.studies.runner import remove_snapshot, run_in_worker, snapshot_fmus
from master.studies.sweep.progress import duration_text
from master.studies.report.suite import KEPT_SIGNALS, RunSpec


#: keys of the metrics document that are not the scenario's metrics
DOCUMENT_KEYS = ("status", "message", "wall_time_s", "run", "provenance")


def _worker_init() -> None:
    import matplotlib
    matplotlib.use("Agg")


def execute(spec: RunSpec, step_s: float | None = None, figure_dir: str | None = None, units: str = "python",
            fmi: str = "2", fmus: str | None = None) -> dict[str, Any]:
    """Run ``spec`` in this process (call it in a worker:
    :func:`master.studies.runner.run_in_worker`, with the FMUs of ``fmus`` if
    given, on the unit set ``units`` and FMI version ``fmi``), draw its figure; returns its scenario metrics, kept signals and
    timings.  A failure is returned as ``status`` ``failed`` with the message,
    never raised."""
    wall0 = time.perf_counter()
    out: dict[str, Any] = {"key": spec.key, "status": "failed", "message": "", "metrics": {},
                           "signals": {}, "figure": None, "run_wall_s": 0.0, "plot_wall_s": 0.0}
    measured = run_in_worker(lambda: load_scenario(spec.scenario, dict(spec.overrides)),
                             {"step_s": step_s, "units": units, "fmi": fmi}, fmus=fmus)
    res = measured.results
    out.update(status=measured.status, message=measured.message)
    if res is not None:
        out.update(run_wall_s=res.wall_time_s, info=res.info, parameters=measured.scenario.parameters,
                   step_s=res.info.get("step_s"), kind=measured.scenario.document.get("kind"))
        out["metrics"] = {k: v for k, v in measured.metrics.items() if k not in DOCUMENT_KEYS}
        out["units"] = measured.metrics["provenance"]["units"]   # what this worker loaded
        out["fmi"] = measured.metrics["provenance"]["fmi"]
        out["fmus"] = measured.metrics["provenance"]["fmus"]
        try:
            if res.time.size:
                out["signals"] = {"time": res.time, **{n: res[n] for n in KEPT_SIGNALS if n in res}}
            if figure_dir is not None and res.time.size:
                t0 = time.perf_counter()
                path = plot_overview(res, Path(figure_dir) / f"{spec.key}.png", guides=spec_guides(res))
                out["figure"] = path.name
                out["plot_wall_s"] = time.perf_counter() - t0
        except Exception as exc:  # reported in the table, the other runs go on
            out.update(status="failed", message=f"{type(exc).__name__}: {exc}")
    out["total_wall_s"] = time.perf_counter() - wall0
    return out


def run_suite(specs: Sequence[RunSpec], step_s: float | None = None, figure_dir: str | Path | None = None,
              workers: int | None = None, progress: bool = False, units: str = "python",
              fmi: str = "2") -> dict[str, dict[str, Any]]:
    """Run ``specs`` on the unit set ``units`` and FMI version ``fmi`` in ``workers`` spawned processes (default ``os.cpu_count()``),
    which load one snapshot of the built FMUs (:func:`master.studies.runner.snapshot_fmus`);
    returns :func:`execute`'s result per key."""
    # the non-linear and open-loop runs are the longest: start them first
    order = sorted(specs, key=lambda s: s.group in ("table11", "table12", "table13", "total_decoupling"))
    fig = str(figure_dir) if figure_dir is not None else None
    return map_in_workers(execute, [(s.key, (s, step_s, fig, units, fmi)) for s in order], workers, progress=progress)


def units_told(specs: Sequence[RunSpec], units: str, fmi: str = "2") -> tuple[dict[str, Any], dict[str, Any]]:
    """What the runs of ``specs`` run on the unit set ``units`` and the FMI version ``fmi``
    (:func:`master.scenario.units.record`, :func:`~master.scenario.units.record_fmi`), from
    their scenarios, before any runs."""
    choices, fmi_choices = [], []
    for s in specs:
        scenario = load_scenario(s.scenario, dict(s.overrides))
        choices.append(use_units(scenario, units, fmu_dir()))
        fmi_choices.append(use_fmi(scenario, fmi, fmu_dir()))
    return record(units, choices), record_fmi(fmi, fmi_choices)


def crashed(key: str, exc: BaseException) -> dict[str, Any]:
    """The result of a run whose worker process died."""
    return {"key": key, "status": "failed", "message": f"worker: {exc}", "metrics": {}, "signals": {},
            "figure": None, "run_wall_s": 0.0, "plot_wall_s": 0.0, "total_wall_s": 0.0}


def _progress_line(n: int, total: int, key: str, result: dict[str, Any], elapsed_s: float) -> None:
    """One line on stderr per finished run: runs done, per cent done, the wall time
    left (from the rate so far), the run's key, status and wall time."""
    left = duration_text(elapsed_s / n * (total - n))
    print(f"  [{n:3d}/{total} {100 * n / total:3.0f} %, about {left} left] {key:44s} {result['status']:6s} "
          f"{result.get('run_wall_s', 0.0):5.1f} s", file=sys.stderr, flush=True)


def map_in_workers(task: Callable[..., dict[str, Any]], jobs: Sequence[tuple[str, tuple]],
                   workers: int | None = None, *, progress: bool = False,
                   prefix: str = "subpilot-report-fmus-") -> dict[str, dict[str, Any]]:
    """``task(*args, fmus=FOLDER)`` for each ``(key, args)`` of ``jobs``, in that
    order, in ``workers`` spawned processes (default ``os.cpu_count()``) that load
    one snapshot of the built FMUs (FOLDER, :func:`master.studies.runner.snapshot_fmus`);
    ``task`` is a module-level function returning a dict with ``status`` and
    ``run_wall_s``.  A worker that dies gives :func:`crashed`.  Returns key -> result."""
    workers = max(1, int(workers or os.cpu_count() or 1))
    results: dict[str, dict[str, Any]] = {}
    snapshot = snapshot_fmus(prefix)
    fmus = snapshot and str(snapshot)
    t0 = time.perf_counter()
    try:
        ctx = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_worker_init) as pool:
            futures = {pool.submit(task, *args, fmus=fmus): key for key, args in jobs}
            for n, fut in enumerate(as_completed(futures), 1):
                key = futures[fut]
                try:
                    results[key] = fut.result()
                except Exception as exc:  # the worker died
                    results[key] = crashed(key, exc)
                if progress:
                    _progress_line(n, len(jobs), key, results[key], time.perf_counter() - t0)
    finally:
        remove_snapshot(snapshot)
    return results
