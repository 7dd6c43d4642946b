"""Which build of each unit a scenario runs: the Python FMUs, or their native twins.

Every native FMU of the build is the twin of a Python FMU, named ``<Name>Native``
(``fmus/native/build_units.py``): the same model description but for its identity, the
same equations traced into C, no Python at run time.  ``--units native`` (``run``,
``export-ssp``, ``specs``, ``sweep``, ``report``, ``bench``) replaces the FMU of each unit that names a model of the build folder by
that model's native twin where the build has one; a unit without a twin keeps its Python
FMU, and :func:`describe` says which.  A unit given as a path to an FMU is never swapped.

:func:`use_units` is the one place a unit is swapped: every command reaches it through
:func:`master.studies.runner.run_and_measure` (``units=``), which also records
:func:`record` in the run's ``metrics.json`` (``provenance.units``); a study records the
same for all its runs in its own files (``specs.json``, ``sweep.json``, ``report.json``).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable

#: the unit sets a scenario can run on
UNIT_SETS = ("python", "native")
NATIVE_SUFFIX = "Native"


@dataclass(frozen=True)
class UnitChoice:
    """What one unit of a scenario runs: the model it names and the one it runs (the same
    when it has no native twin, or when it already is native or a path)."""

    unit: str
    named: str
    runs: str

    @property
    def swapped(self) -> bool:
        return self.named != self.runs


def native_twin(fmu: Path, fmu_dir: Path) -> Path | None:
    """The native twin of the model FMU ``fmu`` in ``fmu_dir``, if the build has one."""
    if fmu.parent != fmu_dir or fmu.stem.endswith(NATIVE_SUFFIX):
        return None
    twin = fmu_dir / f"{fmu.stem}{NATIVE_SUFFIX}.fmu"
    return twin if twin.is_file() else None


def use_units(scenario, units: str, fmu_dir: Path) -> list[UnitChoice]:
    """Point the units of ``scenario`` at the FMUs of the set ``units`` (in place); returns
    what each unit runs."""
    if units not in UNIT_SETS:
        raise ValueError(f"units = {units!r}; allowed: {', '.join(UNIT_SETS)}")
    choices = []
    for name, spec in scenario.units.items():
        twin = native_twin(Path(spec.fmu), fmu_dir) if units == "native" else None
        named = Path(spec.fmu).stem
        if twin is not None:
            spec.fmu = twin
        choices.append(UnitChoice(name, named, Path(spec.fmu).stem))
    return choices


def describe(choices: list[UnitChoice]) -> str:
    """One line: which units run native twins and which fall back to Python."""
    native = [f"{c.unit} ({c.runs})" for c in choices if c.runs.endswith(NATIVE_SUFFIX)]
    python = [f"{c.unit} ({c.runs})" for c in choices if not c.runs.endswith(NATIVE_SUFFIX)]
    text = "units: native " + (", ".join(native) or "none")
    if python:
        text += "; Python, no native twin: " + ", ".join(python)
    return text


def told(units: str, choices: list[UnitChoice]) -> str:
    """The line a command tells for one scenario on the unit set ``units``."""
    if units == "python" and not any(c.runs.endswith(NATIVE_SUFFIX) for c in choices):
        return "units: Python (--units python)"
    return describe(choices)


def record(units: str, choice_lists: Iterable[list[UnitChoice]]) -> dict[str, Any]:
    """What the runs of one command ran, for its files: the set asked for, the distinct lines
    told (one per scenario shape), and for each unit the models it ran."""
    lines: list[str] = []
    models: dict[str, list[str]] = {}
    for choices in choice_lists:
        line = told(units, choices)
        if line not in lines:
            lines.append(line)
        for c in choices:
            if c.runs not in models.setdefault(c.unit, []):
                models[c.unit].append(c.runs)
    return {"set": units, "told": lines, "models": models}
