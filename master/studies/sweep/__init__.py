"""Parameter sweeps and Monte Carlo studies of a scenario, run on Dask.

The thesis's own method is parameter study: the gains of Table 11, the speeds of
Tables 12-14, the trim errors of Tables 17-18.  ``python -m master sweep`` runs one
scenario at every point of a design, each point as one co-simulation run that
gives exactly the metrics ``python -m master run`` writes to ``metrics.json``::

    python -m master sweep linear_depth_change --vary compensator.K1=1.0,1.5,2.0 \\
        --vary compensator.K2=15,40,60 --out runs/gains --plot overshoot_ft

The design
    ``--vary KEY=V1,V2,...`` or ``KEY=start:stop:step`` (the stop is included when
    it falls on the grid, in exact decimal arithmetic) for each varied key, the full
    grid of them; ``--samples N --seed S --random KEY=normal(MEAN,SD)`` or
    ``uniform(LO,HI)`` for Monte Carlo: N draws from ``numpy.random.default_rng(S)``,
    sample by sample, key by key in the order given (so ``--samples 400`` repeats
    the 200 runs of ``--samples 200`` with the same seed and adds 200), crossed
    with the grid.  ``--set`` fixes other keys for every run.  A key is a scenario
    parameter (``speed_kn``) or an FMU variable (``compensator.K1``).

Where the runs go
    A local Dask cluster (``LocalCluster``, one worker *process* per core or
    ``--workers N``, one thread each) or a running cluster (``--scheduler
    tcp://host:8786``).  pythonfmu runs every FMU of a process in one embedded
    interpreter, so each run loads its FMUs inside the worker process that runs it,
    one run at a time per process (a lock keeps it so even on a worker started with
    several threads).  The worker finds the FMUs as the master always does
    (``$SUBPILOT_FMU_DIR`` or ``build/fmus`` of the installed project); with
    ``--ship-fmus`` the client uploads its own built FMUs to every worker
    (``Client.upload_file``) and the runs use those.  A script may call
    :func:`run_sweep` at its top level, without ``if __name__ == "__main__":``: the
    local cluster's processes are started without importing the script again
    (:func:`.cluster.open_client`).

Nothing lost
    ``DIR/journal.jsonl`` gets one line per finished run, flushed and synced before
    anything else happens; ``DIR/sweep.csv`` gets the same row appended, and is
    rewritten sorted (in design order, atomically) at the end, after Ctrl-C too.  A
    row is keyed by a run id, a hash of the scenario file and the run's full
    parameter set, so the same command run again does only the runs missing from
    the journal.  A point that fails (a simulation failure, a unit that refuses its
    parameters, a worker that died) is a row with ``status = failed`` and its
    message; the sweep goes on.  ``--retry-failed`` runs the failed rows again.

Checked before anything runs
    Every value of the design (:func:`.design.check_values`), as ``run --set``
    checks one: against the scenario's envelope (``speed_kn`` above 0 and at most
    20 kn, ...) and the min/max the FMUs declare for every variable it ends up in;
    a value outside is a usage error (exit code 2), one line naming the value and
    what is allowed, and no worker starts.  So is a range without a step.

Files in ``DIR``: ``sweep.csv`` (``run_id``, ``sample`` for Monte Carlo, the design
keys, every metric of ``metrics.json``, ``undefined``: why a metric is null,
``status``, ``message``, ``wall_time_s``);
``journal.jsonl``; ``sweep.json`` (the design; ``units``, ``fmi``: what the runs ran on, ``--units``, ``--fmi``); ``sweep.png`` with ``--plot``
(metrics against the first varied key, one line per value of the others; for
Monte Carlo, histograms); ``runs/<run_id>/`` with ``--keep-runs`` (``results.csv``,
``metrics.json`` of each run done in that invocation).

Each row's metrics come from :func:`master.studies.runner.run_and_measure`, the
one code path from a scenario to its metrics document, the same for a sweep row,
``metrics.json`` and the report.

Modules: :mod:`.design` (the design and run ids), :mod:`.store` (``sweep.csv``,
the journal, the folder), :mod:`.cluster` (Dask, the worker side), :mod:`.progress`,
:mod:`.plot` (``sweep.png``, summaries); here :func:`run_sweep`.  The command line
is in :mod:`master.cli`.
"""
from __future__ import annotations

import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from master.outputs.files import write_json
from master.scenario.document import fmu_dir
from master.scenario.loader import find_scenario, load_scenario
from master.scenario.units import describe_fmi, record, record_fmi, told, use_fmi, use_units
from master.studies.sweep.cluster import (close_client, default_workers, open_client, run_point, ship_fmus,
                                          submit_and_record)
from master.studies.sweep.design import (MAX_RUNS, Design, Distribution, Point, SweepError, check_keys, check_values,
                                         parse_random, parse_range, parse_vary, scenario_digest)
from master.studies.sweep.plot import metric_names, parse_plot, plot_sweep, summary_lines, undefined_lines
from master.studies.sweep.progress import Progress
from master.studies.sweep.store import (JOURNAL, MANIFEST, PLOT, TABLE, UNDEFINED, Journal, OutputFolder, SweepTable,
                                        csv_cell, row_of)

__all__ = ["Design", "Distribution", "Point", "SweepError", "SweepOutcome", "run_sweep", "run_point", "parse_range",
           "parse_vary", "parse_random", "parse_plot", "plot_sweep", "summary_lines", "undefined_lines", "metric_names",
           "scenario_digest", "UNDEFINED",
           "check_keys", "check_values", "open_client", "close_client", "ship_fmus", "default_workers", "row_of", "csv_cell",
           "Journal", "SweepTable", "OutputFolder", "Progress", "MAX_RUNS", "JOURNAL", "TABLE", "MANIFEST", "PLOT"]


@dataclass
class SweepOutcome:
    total: int
    ok: int
    failed: int
    done_before: int
    interrupted: bool
    rows: list[dict[str, Any]]
    table: Path


def run_sweep(design: Design, out: str | os.PathLike, *, workers: int | None = None,
              scheduler: str | None = None, client=None, keep_runs: bool = False,
              retry_failed: bool = False, ship: bool = False, progress: bool = True,
              log: Callable[[str], None] | None = None) -> SweepOutcome:
    """Run (or resume) a sweep into ``out``; returns when every run is done or on
    Ctrl-C (``interrupted``), with ``sweep.csv`` written in design order either way.
    ``client``: an existing Dask client (then ``workers``/``scheduler`` are unused)."""
    log = log or (lambda text: print(text, file=sys.stderr, flush=True))
    base = load_scenario(design.scenario, design.fixed)  # the scenario and --set must be valid
    units = design.options.get("units", "python")     # each run swaps in run_and_measure, as here
    choices = use_units(base, units, fmu_dir())
    if units != "python":
        log(told(units, choices))
    fmi = design.options.get("fmi", "2")
    fmi_choices = use_fmi(base, fmi, fmu_dir())
    if fmi != "2":
        log(describe_fmi(fmi_choices))
    check_keys(base, design.keys)
    check_values(base, design)  # every value against the envelope and the FMUs' min/max, before any worker
    document, path = base.document, find_scenario(design.scenario).resolve()
    points = design.points(scenario_digest(document))
    folder = OutputFolder(Path(out))
    journal, table = Journal(folder.path / JOURNAL), None
    interrupted = False
    try:
        write_json(folder.path / MANIFEST, {**design.describe(), "file": str(path), "runs": len(points),
                                            "units": record(units, [choices]), "fmi": record_fmi(fmi, [fmi_choices]),
                                            "command": sys.argv})
        done = journal.read()
        if retry_failed:
            done = {k: r for k, r in done.items() if r.get("status") != "failed"}
        leading = ["run_id"] + (["sample"] if design.random else []) + design.keys
        table = SweepTable(folder.path / TABLE, leading)
        finished = {p.run_id: done[p.run_id] for p in points if p.run_id in done}
        in_order = lambda: [finished[p.run_id] for p in points if p.run_id in finished]
        table.rewrite(in_order())
        todo = [p for p in points if p.run_id not in finished]
        n_failed_before = sum(r.get("status") == "failed" for r in finished.values())
        if finished:
            log(f"sweep: {len(finished)} of {len(points)} runs already in {folder.path / JOURNAL}, "
                f"{len(todo)} to do")
        bar = Progress(len(points), len(finished), n_failed_before, enabled=progress)
        if todo:
            own = client is None
            cluster = None
            if own:
                client, cluster = open_client(workers, scheduler)
            try:
                if ship:
                    ship_fmus(client)
                bar.t0 = time.perf_counter()
                interrupted = submit_and_record(client, todo, document, path, design, keep_runs, ship,
                                       folder.path, journal, table, finished, bar)
                # sorted before the cluster closes: a second Ctrl-C meanwhile loses nothing
                table.rewrite(in_order())
            finally:
                if own:
                    close_client(client, cluster)
        bar.show(final=True)
        rows = in_order()
        table.rewrite(rows)
        ok = sum(r.get("status") == "ok" for r in rows)
        return SweepOutcome(len(points), ok, len(rows) - ok, len(points) - len(todo), interrupted, rows,
                            table.path)
    finally:
        if table is not None:
            table.close()
        journal.close()
        folder.release()
