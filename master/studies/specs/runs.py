"""One run of the specification suite, in a worker process (through
:func:`master.studies.runner.run_in_worker`): the scenario with the compensator
swapped, its metrics, the signals the plane-command figures need (judged in the
calling process, which imports ``subpilot`` from the source tree and loads no
FMU), and, with an output folder, ``results.csv`` and ``metrics.json``."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from master.outputs.files import write_csv, write_json
from master.scenario.loader import load_scenario
from master.studies import criteria
from master.studies.report.runs import DOCUMENT_KEYS
from master.studies.runner import run_in_worker
from master.studies.specs.compensators import Compensator, swap_compensator
from master.studies.specs.suite import SpecRun

#: the recorded signals sent back: what the plane-command figures read
SIGNALS = (criteria.SPEED_SIGNAL, *criteria.COMMAND_SIGNALS.values())


@dataclass(frozen=True)
class SpecJob:
    """A run of the suite with one compensator and the user's ``--set`` values
    (applied after the run's own), on the unit set ``units`` (``--units``) and the FMI
    version ``fmi`` (``--fmi``)."""
    run: SpecRun
    compensator: Compensator
    overrides: tuple[tuple[str, Any], ...] = ()
    units: str = "python"
    fmi: str = "2"

    def scenario(self):
        """The scenario as it runs (the compensator swapped); raises the loader's errors."""
        sc = load_scenario(self.run.scenario, {**dict(self.run.overrides), **dict(self.overrides)})
        return swap_compensator(sc, self.compensator)


def execute_job(job: SpecJob, folder: str | None = None, *, fmus: str | None = None) -> dict[str, Any]:
    """Run ``job`` in this (worker) process; ``folder``: where to write the run's
    ``results.csv`` and ``metrics.json``.  Never raises for a failed run."""
    measured = run_in_worker(job.scenario, {"units": job.units, "fmi": job.fmi}, fmus=fmus)
    res = measured.results
    out: dict[str, Any] = {"run": job.run.run, "status": measured.status, "message": measured.message,
                           "metrics": {k: v for k, v in measured.metrics.items() if k not in DOCUMENT_KEYS},
                           "signals": {}, "run_wall_s": 0.0, "folder": None}
    if measured.scenario is not None:
        out["parameters"] = measured.scenario.parameters
        out["kind"] = measured.scenario.document.get("kind")
    if res is None:
        return out
    out["run_wall_s"] = res.wall_time_s
    if res.time.size:
        out["signals"] = {"time": res.time, **{n: res[n] for n in SIGNALS if n in res}}
    if folder is not None:
        path = Path(folder)
        path.mkdir(parents=True, exist_ok=True)
        write_csv(path / "results.csv", res)
        write_json(path / "metrics.json", measured.metrics)
        out["folder"] = str(path)
    return out
