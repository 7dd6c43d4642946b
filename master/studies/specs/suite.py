"""The 31 runs of the specification suite (non-linear plant), each a shipped
scenario with ``--set`` values:

* 10 ft and 100 ft depth changes at 3, 5, 7, 9, 11, 13, 15 kn (14);
* 300 ft at 7, 11, 15 kn (3);
* turns with 10, 20, 30 deg of rudder at 11 kn, with depth keeping and during a
  100 ft change (6), and the eight out-of-trim cases of Tables 17-18 at 11 kn (8):
  the report's runs of those groups (:func:`master.studies.report.suite.thesis_suite`,
  the one place that says which scenario each runs).

``planes``: ``limited`` is the physical boat (the shipped ``<name>.toml``),
``thesis`` the thesis's configuration (``<name>_thesis.toml``, actuator lag only).
"""
from __future__ import annotations

import fnmatch
from dataclasses import dataclass
from typing import Any, Iterable

from master.errors import UsageError
from master.studies.report.suite import thesis_suite

PLANES = ("limited", "thesis")
DEPTH_CHANGE_SPEEDS_KN = (3, 5, 7, 9, 11, 13, 15)
DEPTH_CHANGES_FT = (10.0, 100.0)
LARGE_CHANGE_FT, LARGE_CHANGE_SPEEDS_KN = 300.0, (7, 11, 15)
#: the report's groups the suite takes whole (11 kn)
MANOEUVRE_GROUPS = ("turn", "turn_depth_change", "out_of_trim")


@dataclass(frozen=True)
class SpecRun:
    """One run of the suite: its name, the scenario (by ``planes``) and its ``--set`` values."""
    run: str
    scenario: str
    overrides: tuple[tuple[str, Any], ...]
    label: str


def spec_suite(planes: str = "limited") -> list[SpecRun]:
    """The 31 runs, in table order, on the planes of ``planes``."""
    if planes not in PLANES:
        raise UsageError(f"--planes {planes!r}: allowed: {', '.join(PLANES)}")
    suffix = "" if planes == "limited" else "_thesis"
    runs = []
    for change in DEPTH_CHANGES_FT:
        for kn in DEPTH_CHANGE_SPEEDS_KN:
            runs.append(_depth_change(change, kn, suffix))
    for kn in LARGE_CHANGE_SPEEDS_KN:
        runs.append(_depth_change(LARGE_CHANGE_FT, kn, suffix))
    for spec in thesis_suite(MANOEUVRE_GROUPS):
        if spec.limited == (planes == "limited"):
            runs.append(SpecRun(spec.base_key, spec.scenario, spec.overrides, f"{spec.group}: {spec.label}"))
    return runs


def _depth_change(change_ft: float, kn: int, suffix: str) -> SpecRun:
    return SpecRun(f"depth_change_{change_ft:g}ft_{kn}kn", "depth_change" + suffix,
                   (("speed_kn", float(kn)), ("depth_change_ft", change_ft)), f"{change_ft:g} ft at {kn} kn")


def select(runs: list[SpecRun], patterns: Iterable[str]) -> list[SpecRun]:
    """The runs whose name matches one of ``patterns`` (shell wildcards, ``*``, ``?``;
    comma-separated allowed); all if there are none.  A pattern that matches no run
    is a :class:`UsageError`."""
    pats = [p.strip() for item in patterns for p in item.split(",") if p.strip()]
    if not pats:
        return runs
    for p in pats:
        if not any(fnmatch.fnmatchcase(r.run, p) for r in runs):
            raise UsageError(f"--only {p!r}: matches no run; runs: {', '.join(r.run for r in runs)}")
    return [r for r in runs if any(fnmatch.fnmatchcase(r.run, p) for p in pats)]
