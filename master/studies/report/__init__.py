"""``python -m master report``: run the thesis suite and write a Markdown report.

Every run is a shipped scenario file with overrides (``--set`` values), nothing
else: Tables 11-13 and the total-decoupling runs on the linear plant, the
open-loop comparison runs of Tables 01-05, and the non-linear runs of section V,
each closed-loop one also in its ``_limited`` variant (planes clamped by the
speed schedule) to measure what the physical clamp changes.  Tables 06-10 come
from the linear model (:func:`subpilot.analysis.roots_table`).

The runs go to separate worker processes (``spawn``), each run through
:func:`master.studies.runner.run_in_worker` (one at a time per process, one
snapshot of the built FMUs for the whole suite): pythonfmu runs all FMUs of a
process in one interpreter and refuses a second build of ``subpilot``, so each
worker loads its own FMUs, and this process, which imports ``subpilot`` from the
source tree for the root tables and the plane schedule, loads none.

``DIR/report.md`` opens with the verdict (how many printed values we reproduce,
how many closed-loop runs meet the specifications), then holds the tables beside the thesis's printed ones
(:mod:`master.studies.thesis_tables`, misprints flagged), the check of every closed-loop
run against the design specifications of section III, the clamp-effect table and
links to one figure per run (``DIR/figures/``, with the specification bands of
:mod:`.bands`); ``DIR/report.html`` is the same text as one self-contained page
with the figures embedded (:mod:`.html`); ``DIR/report.json`` all numbers.

Modules: :mod:`.suite` (the runs: which scenario, which overrides), :mod:`.runs`
(the worker processes), :mod:`.checks` (section III, the statements, Tables
06-13), :mod:`.markdown` (the text); here :func:`write_report`.  The command line
is in :mod:`master.cli`.  The names below are imported from their modules on first
use: a process that needs one module of the package (``run``'s plots need
:mod:`.bands`) does not import the others (with the specification suite, the
compensators, scipy: half a second).
"""
from __future__ import annotations

import importlib
import json
import os
import sys
import time
from pathlib import Path
from typing import Any, Sequence

#: the package's names, by the module that defines them (imported on first use)
_LAZY = {"checks": ("compare_roots", "compare_runs", "spec_check", "total_decoupling_figures"),
         "html": ("markdown_to_html", "write_html"), "markdown": ("build_report", "verdict"),
         "runs": ("execute", "run_suite", "units_told"), "specs_section": ("specs_section", "specs_verdict_lines"),
         "suite": ("CLOSED_LOOP_GROUPS", "GROUPS", "QUICK_STEP_S", "RunSpec", "thesis_suite")}
_MODULE_OF = {name: module for module, names in _LAZY.items() for name in names}

__all__ = ["RunSpec", "thesis_suite", "execute", "run_suite", "units_told", "spec_check", "total_decoupling_figures",
           "compare_runs", "compare_roots", "build_report", "write_report", "write_html", "markdown_to_html",
           "verdict", "GROUPS", "CLOSED_LOOP_GROUPS", "QUICK_STEP_S"]


def __getattr__(name: str):
    if name not in _MODULE_OF:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{_MODULE_OF[name]}"), name)
    globals()[name] = value
    return value


def write_report(out: Path, specs: Sequence[RunSpec], groups: Sequence[str], *, quick: bool = False,
                 workers: int | None = None, figures: bool = True, progress: bool = False,
                 saved_specs: Sequence[dict[str, Any]] = (), units: dict[str, Any] | None = None,
                 fmi: dict[str, Any] | None = None) -> tuple[dict[str, dict[str, Any]], float]:
    """Run ``specs`` on the unit set of ``units`` and the FMI version of ``fmi`` (the two
    records of :func:`.runs.units_told`; default the Python units, FMI 2.0), recorded in
    report.json and, if not the defaults, report.md, and write ``out/report.md``, ``out/report.html`` (the same,
    self-contained: figures embedded), ``out/report.json`` and, with ``figures``,
    ``out/figures/``; ``saved_specs``: saved ``specs --json`` documents
    (:func:`.specs_section.load_specs`) shown side by side.  Returns each run's
    result and the wall time."""
    from master.studies.report.html import write_html
    from master.studies.report.markdown import build_report
    from master.studies.report.runs import run_suite
    from master.studies.report.specs_section import specs_section, specs_verdict_lines
    from master.studies.report.suite import QUICK_STEP_S
    figure_dir = out / "figures"
    figure_dir.mkdir(parents=True, exist_ok=True)
    step_s = QUICK_STEP_S if quick else None
    workers = workers or os.cpu_count() or 1
    if progress:
        print(f"report: {len(specs)} runs on {workers} worker processes"
              + (f" (QUICK: step {QUICK_STEP_S:g} s)" if quick else ""), file=sys.stderr)
    load0 = _load_average()
    wall0 = time.perf_counter()
    units = units or {"set": "python", "told": [], "models": {}}
    fmi = fmi or {"version": "2", "told": [], "models": {}}
    results = run_suite(specs, step_s, figure_dir if figures else None, workers, progress=progress,
                        units=units["set"], fmi=fmi["version"])
    wall = time.perf_counter() - wall0
    specs_md, specs_doc = specs_section(saved_specs, figure_dir if figures else None)
    text, doc = build_report(specs, results, step_s=step_s, quick=quick, wall_s=wall, workers=workers,
                             groups=groups, load_average=(load0, _load_average()),
                             saved=(specs_verdict_lines(saved_specs), specs_md))
    if saved_specs:   # the specification suite, from saved results
        doc["specification_suite"] = specs_doc
    doc["units"], doc["fmi"] = units, fmi
    said = (units["told"] if units["set"] != "python" else []) + (fmi["told"] if fmi["version"] != "2" else [])
    if said:   # said under the title
        text = text.replace("\n\n", "\n\n" + " ".join(f"{line}." for line in said) + "\n\n", 1)
    (out / "report.md").write_text(text, encoding="utf-8")
    write_html(text, out / "report.html", title="The thesis suite by co-simulation")
    (out / "report.json").write_text(json.dumps(doc, indent=1, default=_json_default), encoding="utf-8")
    return results, wall


def _load_average() -> float | None:
    try:
        return os.getloadavg()[0]
    except (OSError, AttributeError):
        return None


def _json_default(x):
    import numpy as np
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, complex):
        return [x.real, x.imag]
    if isinstance(x, Path):
        return str(x)
    return str(x)
