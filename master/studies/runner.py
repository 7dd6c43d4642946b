"""One run of a scenario and its metrics document, the one path from a scenario to
what ``metrics.json`` holds: ``python -m master run``, every row of a sweep, every
run of the report and the bench's co-simulation runs go through
:func:`run_and_measure`.

The worker side lives here too.  pythonfmu runs every FMU of a process in one
embedded interpreter and refuses a second build of ``subpilot``, so:

* a worker process runs one scenario at a time (:func:`run_in_worker` holds a
  process-wide lock, even on a worker started with several threads);
* a study's workers load one private copy of the built FMUs
  (:func:`snapshot_fmus`, pointed at by ``$SUBPILOT_FMU_DIR``, :func:`use_fmus`), so
  that ``python build.py`` run meanwhile neither mixes two builds nor lets a run
  read a half-written FMU.
"""
from __future__ import annotations

import os
import shutil
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping

from master.cosim.execution import deferred_sigint
from master.cosim.system import SystemCheckError
from master.outputs.manoeuvres import plant_limit_reached
from master.outputs.metrics import metrics_document
from master.scenario.document import fmu_dir
from master.scenario.schema import ScenarioError
from master.scenario.simulate import run
from master.scenario.units import record, record_fmi, use_fmi, use_units
from master.studies.reference import compare, run_reference

#: the environment variable a worker finds its FMUs by
FMU_DIR_ENV = "SUBPILOT_FMU_DIR"
#: errors of the user's making: their message alone, without the exception's name
USER_ERRORS = (ScenarioError, SystemCheckError, FileNotFoundError)

#: pythonfmu: one embedded interpreter per process, so one run at a time per process
_RUN_LOCK = threading.Lock()


@dataclass
class Measured:
    """A run and its metrics document (``metrics.json``: every metric, ``status``,
    ``message``, ``wall_time_s``, ``run``, ``provenance``).  ``results`` is None if
    the scenario was rejected before it ran (then the document holds only
    ``status``, ``message`` and ``wall_time_s``)."""
    scenario: Any
    results: Any
    metrics: dict[str, Any]
    reference: Any = None                               #: the monolithic reference's results, if run
    warnings: list[str] = field(default_factory=list)   #: one line each, for the user

    @property
    def status(self) -> str:
        return self.metrics["status"]

    @property
    def message(self) -> str:
        return self.metrics["message"]


def run_and_measure(scenario, *, algorithm: str | None = None, step_s: float | None = None,
                    adaptive: bool = False, coupling: str | None = None, exchange: str = "propagated",
                    progress: Callable[[float, float], None] | None = None, system=None,
                    step: str | None = None, reference: bool = False, debug: bool = False,
                    reference_progress: Callable[[float, float], None] | None = None,
                    units: str = "python", fmi: str = "2") -> Measured:
    """Run ``scenario`` by co-simulation and measure it, on the unit set ``units``
    (:func:`master.scenario.units.use_units`: ``"native"`` swaps each unit to its native
    twin where the build has one; what ran is ``metrics["provenance"]["units"]``), then on
    the FMI version ``fmi`` (:func:`master.scenario.units.use_fmi`: ``"3"`` swaps each unit to
    its FMI 3.0 build where the build has one; ``metrics["provenance"]["fmi"]``).  With ``reference``, a
    completed run is also run as the monolithic reference and compared (its failure
    is a warning and ``reference_error``, never the run's).  A Ctrl-C after the
    co-simulation (under :func:`master.cosim.execution.deferred_sigint`) makes the
    status ``interrupted``; the results stay complete.  ``reference_progress``: the
    reference's ``progress(t, t_end)``."""
    choices = use_units(scenario, units, fmu_dir())
    fmi_choices = use_fmi(scenario, fmi, fmu_dir())
    if system is not None and any(c.swapped for c in choices + fmi_choices):
        raise ValueError("run_and_measure: system was built before the units were swapped (swap first)")
    with deferred_sigint() as interrupted:
        cpu0 = time.process_time()
        res = run(scenario, algorithm=algorithm, step_s=step_s, adaptive=adaptive, coupling=coupling,
                  exchange=exchange, progress=progress, system=system, step=step)
        res.info["cpu_time_s"] = time.process_time() - cpu0    # this process's, the co-simulation alone
        status, message = res.status, res.message
        extra: dict[str, Any] = {}
        warnings: list[str] = []
        ref = None
        if reference and status == "ok" and not interrupted.requested:
            try:
                ref = run_reference(scenario, step_s=step_s, progress=reference_progress)
                extra["reference"] = compare(res, ref)
            except KeyboardInterrupt:
                interrupted.requested, ref = True, None
            except Exception as exc:  # the reference is extra: the run's results stand regardless
                if debug:
                    import traceback
                    traceback.print_exc()
                ref = None
                extra["reference_error"] = f"{type(exc).__name__}: {exc}"
                warnings.append(f"reference run failed: {type(exc).__name__}: {exc}")
        if scenario.metrics.get("kind") == "jammed_stern_plane" and plant_limit_reached(status, message):
            # the boat at the plant's limits is the manoeuvre's outcome (unrecovered), not a failure
            status, message = "ok", f"unrecovered: the plant's limit reached at t = {res.time[-1]:g} s: {message}"
        if interrupted.requested and status == "ok":
            status = "interrupted"
            message = "interrupted by the user (Ctrl-C) after the run; the co-simulation results are complete"
        metrics = metrics_document(res, scenario, status=status, message=message, extra=extra, debug=debug)
        metrics["provenance"]["units"] = record(units, [choices])
        metrics["provenance"]["fmi"] = record_fmi(fmi, [fmi_choices])
    return Measured(scenario, res, metrics, ref, warnings)


def failure_message(exc: BaseException) -> str:
    """One line for a rejected point or a bug: a user error's own message, else the
    exception's name and message."""
    return str(exc) if isinstance(exc, USER_ERRORS) else f"{type(exc).__name__}: {exc}"


def run_in_worker(make_scenario: Callable[[], Any], options: Mapping[str, Any] | None = None, *,
                  fmus: str | os.PathLike | None = None) -> Measured:
    """In a worker process: one run at a time, with the FMUs of ``fmus`` if given
    (:func:`use_fmus`), of the scenario ``make_scenario()`` builds, measured by
    :func:`run_and_measure` with ``options``.  Never raises for a bad scenario or
    a failed run: a rejected one is ``status`` ``failed`` with its message."""
    with _RUN_LOCK:
        wall0 = time.perf_counter()
        if fmus is not None:
            use_fmus(fmus)
        scenario = None
        try:
            scenario = make_scenario()
            return run_and_measure(scenario, **dict(options or {}))
        except Exception as exc:  # a rejected point (ScenarioError, SystemCheckError ...) or a bug
            metrics = {"status": "failed", "message": failure_message(exc),
                       "wall_time_s": time.perf_counter() - wall0}
            return Measured(scenario, None, metrics)


def use_fmus(directory: str | os.PathLike) -> None:
    """Make this process load its FMUs from ``directory`` (``$SUBPILOT_FMU_DIR``)."""
    os.environ[FMU_DIR_ENV] = str(directory)


def snapshot_fmus(prefix: str = "subpilot-fmus-") -> Path | None:
    """A private copy of the built FMUs (``$SUBPILOT_FMU_DIR`` or ``build/fmus``) in
    a new temporary folder, or None if there are none; remove it with
    :func:`remove_snapshot`."""
    src = fmu_dir()
    fmus = sorted(src.glob("*.fmu")) if src.is_dir() else []
    if not fmus:
        return None
    snapshot = Path(tempfile.mkdtemp(prefix=prefix))
    for f in fmus:
        shutil.copy2(f, snapshot / f.name)
    return snapshot


def remove_snapshot(folder: str | os.PathLike | None) -> None:
    if folder is not None:
        shutil.rmtree(folder, ignore_errors=True)
