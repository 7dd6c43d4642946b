"""Loading a scenario: a shipped name, a TOML file or an SSP archive (``.ssp``).

This module is where the two formats meet (:mod:`master.scenario.document` reads
TOML documents, :mod:`master.scenario.ssp_import` SSP archives), so neither
imports the other.
"""
from __future__ import annotations

import os
import tomllib
from pathlib import Path
from typing import Any, Iterable, Mapping

from master.errors import nearest
from master.scenario.document import ROOT, Scenario, from_document
from master.scenario.expressions import parse_overrides
from master.scenario.schema import ScenarioError
from master.scenario.ssp import scenario_from_ssp

SCENARIO_DIR = ROOT / "scenarios"


def find_scenario(name: str | os.PathLike) -> Path:
    """A ``.toml`` file, else a scenario name looked up in ``scenarios/`` (a folder
    or a file of that name here does not hide a shipped scenario), else a file."""
    try:
        p = Path(name)
        if p.suffix.lower() == ".toml" and p.is_file():
            return p
        for cand in (SCENARIO_DIR / p, SCENARIO_DIR / f"{p}.toml"):
            if cand.is_file():
                return cand
        if p.is_file():
            return p
        is_dir = p.is_dir()
    except (ValueError, OSError) as exc:  # an embedded NUL, a name too long ...
        raise ScenarioError(f"scenario {str(name)!r}: not a usable path ({exc})") from None
    if is_dir:
        raise ScenarioError(f"scenario {str(name)!r} is a folder, not a scenario file (.toml)")
    known = sorted(x.stem for x in SCENARIO_DIR.glob("*.toml"))
    raise ScenarioError(f"scenario {str(name)!r} not found" + nearest(p.stem, known)
                        + (f"; shipped scenarios: {', '.join(known)}" if known else ""))


def load_scenario(path: str | os.PathLike, overrides: Iterable[str] | Mapping[str, Any] | None = None
                  ) -> Scenario:
    """Read, validate and resolve a scenario file (a path or a shipped name such as
    ``"depth_change"``), with ``overrides`` (``["speed_kn=9", "compensator.K1=1"]``
    or a mapping).  Raises :class:`ScenarioError` with the file and key."""
    if str(path).lower().endswith(".ssp"):  # an SSP archive
        return scenario_from_ssp(path, overrides)
    p = find_scenario(path)
    try:
        doc = tomllib.loads(p.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{p}: malformed TOML: {exc}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"{p}: cannot read: {exc}") from None
    except (RecursionError, MemoryError):
        raise ScenarioError(f"{p}: malformed TOML: nested too deeply") from None
    return from_document(doc, p, parse_overrides(overrides))
