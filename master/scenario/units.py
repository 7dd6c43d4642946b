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


# ``--fmi 3`` (``run``, ``export-ssp``, ``specs``, ``sweep``, ``report``) then replaces the FMU
# of each unit by its FMI 3.0 build, ``<Name>3`` of the build folder, where the build has one
# (:func:`use_fmi`; today the native twins' ``<Name>Native3``, so with ``--units native``); a
# unit without one stays FMI 2.0, and :func:`describe_fmi` says which (:func:`record_fmi`, in
# ``provenance.fmi`` beside ``provenance.units``).  A scenario may name FMI 2.0 and 3.0 units
# side by side.
#: the FMI versions a scenario's units can be swapped to (``--fmi``), and the suffix of an
#: FMI 3.0 build's model name (``SubmarinePlantNative`` -> ``SubmarinePlantNative3``)
FMI_VERSIONS, FMI3_SUFFIX = ("2", "3"), "3"


def is_native(model: str) -> bool:
    """Whether the model ``model`` is a native twin, FMI 2.0 or 3.0 (``XNative``, ``XNative3``)."""
    return model.endswith(NATIVE_SUFFIX) or model.endswith(NATIVE_SUFFIX + FMI3_SUFFIX)


def fmi3_build(fmu: Path, fmu_dir: Path) -> Path | None:
    """The FMI 3.0 build of the model FMU ``fmu`` in ``fmu_dir``, if the build has one."""
    return _build_of(fmu, fmu_dir, FMI3_SUFFIX)


def use_fmi(scenario, fmi: str, fmu_dir: Path) -> list[UnitChoice]:
    """Point the units of ``scenario`` at their FMI 3.0 builds where the build has them
    (``fmi == "3"``; in place); returns what each unit runs."""
    if fmi not in FMI_VERSIONS:
        raise ValueError(f"fmi = {fmi!r}; allowed: {', '.join(FMI_VERSIONS)}")
    return _swap(scenario, lambda fmu: fmi3_build(fmu, fmu_dir) if fmi == "3" else None)


def describe_fmi(choices: list[UnitChoice]) -> str:
    """One line: which units run FMI 3.0 builds and which stay FMI 2.0 (no FMI 3.0 build), in
    :func:`describe`'s form."""
    return _said(choices, FMI3_SUFFIX, "fmi: 3.0", "FMI 2.0, no FMI 3.0 build")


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
    return _build_of(fmu, fmu_dir, NATIVE_SUFFIX)


def _build_of(fmu: Path, fmu_dir: Path, suffix: str) -> Path | None:
    """``fmu_dir/<stem><suffix>.fmu`` for the model FMU ``fmu`` of ``fmu_dir`` (not itself
    one such), if the build has it."""
    if fmu.parent != fmu_dir or fmu.stem.endswith(suffix):
        return None
    build = fmu_dir / f"{fmu.stem}{suffix}.fmu"
    return build if build.is_file() else None


def _swap(scenario, find) -> list[UnitChoice]:
    """Point each unit of ``scenario`` at ``find(its FMU)`` where that is not None (in place)."""
    choices = []
    for name, spec in scenario.units.items():
        named = Path(spec.fmu).stem
        build = find(Path(spec.fmu))
        if build is not None:
            spec.fmu = build
        choices.append(UnitChoice(name, named, Path(spec.fmu).stem))
    return choices


def _said(choices: list[UnitChoice], suffix: str, head: str, others: str) -> str:
    """``head`` and the units whose FMU's name ends with ``suffix``, then ``others`` and the rest."""
    chosen = [f"{c.unit} ({c.runs})" for c in choices if c.runs.endswith(suffix)]
    rest = [f"{c.unit} ({c.runs})" for c in choices if not c.runs.endswith(suffix)]
    return f"{head} " + (", ".join(chosen) or "none") + (f"; {others}: " + ", ".join(rest) if rest else "")


def use_units(scenario, units: str, fmu_dir: Path) -> list[UnitChoice]:
    """Point the units of ``scenario`` at the FMUs of the set ``units`` (in place); returns
    what each unit runs."""
    if units not in UNIT_SETS:
        raise ValueError(f"units = {units!r}; allowed: {', '.join(UNIT_SETS)}")
    return _swap(scenario, lambda fmu: native_twin(fmu, fmu_dir) if units == "native" else None)


def describe(choices: list[UnitChoice]) -> str:
    """One line: which units run native twins and which fall back to Python."""
    native = [f"{c.unit} ({c.runs})" for c in choices if is_native(c.runs)]
    python = [f"{c.unit} ({c.runs})" for c in choices if not is_native(c.runs)]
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
    return {"set": units, **_recorded(lambda choices: told(units, choices), choice_lists)}


def record_fmi(fmi: str, choice_lists: Iterable[list[UnitChoice]]) -> dict[str, Any]:
    """:func:`record` of ``--fmi`` (``provenance.fmi`` beside ``provenance.units``): the
    version asked for, the distinct :func:`describe_fmi` lines, each unit's models."""
    return {"version": fmi, **_recorded(describe_fmi, choice_lists)}


def _recorded(line_of, choice_lists: Iterable[list[UnitChoice]]) -> dict[str, Any]:
    lines: list[str] = []
    models: dict[str, list[str]] = {}
    for choices in choice_lists:
        line = line_of(choices)
        if line not in lines:
            lines.append(line)
        for c in choices:
            if c.runs not in models.setdefault(c.unit, []):
                models[c.unit].append(c.runs)
    return {"told": lines, "models": models}
