"""``python -m master specs``: the specification suite, one command.

The 31 non-linear runs of :mod:`.suite` with one or several compensators
(:mod:`.compensators`: the scenario's compensator unit replaced, with its own
defaults), on the physical boat's planes or the thesis's, in the report's worker
processes (:func:`master.studies.report.runs.map_in_workers`), each judged against
section III by :func:`master.studies.criteria.judge` (the judgement the report's
specification table makes).  :func:`run_specs` returns one document per
compensator (``specs --json``), each depth change with the minimum time of the
shipped ``limit`` tables beside it (:mod:`.limits`); :mod:`.table` writes them side
by side.
"""
from __future__ import annotations

import time
from pathlib import Path
from typing import Any, Iterable, Sequence

from master.errors import EXIT_FAILED, UsageError
from master.scenario.document import build_system, fmu_dir
from master.scenario.units import record, record_fmi, use_fmi, use_units
from master.studies import criteria
from master.studies.report.runs import map_in_workers
from master.studies.specs.compensators import NAMED, Compensator, resolve_compensator
from master.studies.specs.runs import SpecJob, execute_job
from master.studies.specs.suite import PLANES, SpecRun, select, spec_suite
from master.studies.specs import limits, table

__all__ = ["run_specs", "spec_suite", "resolve_compensator", "judge_result", "exit_code", "PLANES",
           "EXIT_SPEC_FAILED", "REPORTED_METRICS"]

#: exit code of a suite whose runs all completed and one of which fails a criterion
EXIT_SPEC_FAILED = 1
#: the run metrics each result carries beside its verdict
REPORTED_METRICS = ("depth_reached_s", "overshoot_ft", "max_pitch_deg", "max_depth_deviation_ft",
                    "final_depth_error_ft", "final_pitch_error_deg", "max_speed_loss_kn", "peak_bow_plane_deg",
                    "peak_stern_plane_deg")


def label_of(comp: Compensator) -> str:
    """The compensator's name in tables and folders: its name, or an FMU file's stem."""
    return comp.name if comp.name in NAMED else Path(comp.fmu).stem


def run_specs(names: Sequence[str], *, planes: str = "limited", workers: int | None = None,
              overrides: Iterable[tuple[str, Any]] = (), only: Iterable[str] = (), out: Path | None = None,
              progress: bool = False, units: str = "python", fmi: str = "2") -> list[dict[str, Any]]:
    """The suite with each compensator of ``names`` (``steady_state``,
    ``total_decoupling``, ``designed`` or a path to an FMU), ``overrides`` applied to
    every run after its own, the runs of ``only`` (patterns; default all), on the unit
    set ``units`` and FMI version ``fmi`` (:mod:`master.scenario.units`; each document's
    ``units`` and ``fmi`` say what ran); with
    ``out``, each run's folder kept in ``out/<compensator>/<run>/``.  Every run is
    checked before any runs (:class:`UsageError`, ``ScenarioError``,
    ``SystemCheckError``).  Returns one document per compensator."""
    comps = [resolve_compensator(n) for n in names]
    labels = [label_of(c) for c in comps]
    if len(set(labels)) != len(labels):
        raise UsageError(f"--compensator: given twice ({', '.join(labels)})")
    runs = select(spec_suite(planes), only)
    jobs = {(label, r.run): SpecJob(r, c, tuple(overrides), units, fmi) for c, label in zip(comps, labels)
            for r in runs}
    choices, fmi_choices = {}, {}
    for key, job in jobs.items():   # a bad --set or compensator is exit 2 before anything runs
        scenario = job.scenario()
        choices[key] = use_units(scenario, units, fmu_dir())
        fmi_choices[key] = use_fmi(scenario, fmi, fmu_dir())
        build_system(scenario)
    wall0 = time.perf_counter()
    tasks = [(f"{label}/{run}", (job, None if out is None else str(out / label / run)))
             for (label, run), job in jobs.items()]
    results = map_in_workers(execute_job, tasks, workers, progress=progress, prefix="subpilot-specs-fmus-")
    wall = time.perf_counter() - wall0
    docs = []
    for comp, label in zip(comps, labels):
        rows = [judge_result(r, results[f"{label}/{r.run}"], out) for r in runs]
        docs.append({"compensator": label, "fmu": comp.fmu, "parameters": dict(comp.parameters), "planes": planes,
                     "runs": len(rows), "passed": sum(1 for x in rows if x["passed"]),
                     "failed_to_simulate": sum(1 for x in rows if x["status"] != "ok"),
                     "units": record(units, [choices[(label, r.run)] for r in runs]),
                     "fmi": record_fmi(fmi, [fmi_choices[(label, r.run)] for r in runs]),
                     "wall_time_s": wall, "results": rows})
    limits.add_minima(docs)
    return docs


def judge_result(run: SpecRun, result: dict[str, Any], out: Path | None = None) -> dict[str, Any]:
    """One row of a document: the run, its verdict (:func:`master.studies.criteria.judge`),
    its metrics and plane-command figures, its folder (relative to ``out``)."""
    par = result.get("parameters") or dict(run.overrides)
    figures = {k: result["metrics"].get(k) for k in REPORTED_METRICS}
    figures.update(criteria.command_figures_of(result["signals"], float(par.get("order_time_s", 0.0) or 0.0)))
    verdict = criteria.judge(figures, speed_kn=float(par.get("speed_kn", 0.0)),
                             depth_change_ft=float(par.get("depth_change_ft", 0.0) or 0.0),
                             kind=result.get("kind") or "depth_change", status=result["status"])
    folder = result.get("folder")
    if folder is not None and out is not None:
        folder = Path(folder).relative_to(out).as_posix()
    return {"run": run.run, "label": run.label, "scenario": run.scenario, "overrides": dict(run.overrides),
            "status": result["status"], "message": result["message"], "passed": verdict["passed"],
            "failed": verdict["failed"], **figures, "criteria": verdict["criteria"],
            "not_judged": verdict["not_judged"], "run_wall_s": result.get("run_wall_s", 0.0), "folder": folder}


def exit_code(docs: Sequence[dict[str, Any]]) -> int:
    """3 if a run failed to simulate, else 1 if one fails a criterion, else 0."""
    rows = [r for d in docs for r in d["results"]]
    if any(r["status"] != "ok" for r in rows):
        return EXIT_FAILED
    return EXIT_SPEC_FAILED if any(not r["passed"] for r in rows) else 0
