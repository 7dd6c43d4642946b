"""Loader of the coefficient data file ``coefficients.toml``.

The data file is the single copy of every number of the plant: the non-dimensional
("primed") hydrodynamic coefficients of Appendix A / the DSL PARAM lines of
Appendix D, the mass and inertia, the propulsion law, the hydrostatic BZB', the
tank positions and DSL tank contents, and the linear constants A11...B22 of
section II.B.  Each entry records its source and how sure the reading is
(coefficients.md, sections 1-3); :func:`entries` exposes that record, and
:func:`load_coefficients` the values as attributes named like the thesis
(X'_vr -> ``Xvr``, Y'_v|v| -> ``Yvav``, Z'_* -> ``Zstar``, m' -> ``m``, I'_y -> ``Iy``).
"""
from __future__ import annotations

import dataclasses
import hashlib
import tomllib
from functools import lru_cache
from pathlib import Path
from typing import Any, Mapping

COEFFICIENT_FILE = Path(__file__).resolve().parent / "coefficients.toml"

#: statuses an entry may carry ("zero: <why>" for terms the thesis does not print)
STATUSES = ("verified", "read", "reconstructed")


def coefficient_file_sha256(path: Path = COEFFICIENT_FILE) -> str:
    """SHA-256 (hex) of the coefficient data file, to record which data a run used."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


@lru_cache(maxsize=None)
def _read(path: Path) -> dict[str, dict[str, Any]]:
    with open(path, "rb") as f:
        groups = tomllib.load(f)
    flat: dict[str, dict[str, Any]] = {}
    for group, table in groups.items():
        for name, entry in table.items():
            if name in flat:
                raise ValueError(f"{path}: coefficient {name!r} appears twice")
            status = entry.get("status", "")
            if not (status in STATUSES or status.startswith("zero:")):
                raise ValueError(f"{path}: {name} has status {status!r}; allowed: "
                                 f"{STATUSES} or 'zero: <reason>'")
            if status == "reconstructed" and ("ocr_value" not in entry or "reason" not in entry):
                raise ValueError(f"{path}: reconstructed {name} needs ocr_value and reason")
            flat[name] = dict(entry, group=group)
    return flat


def entries(path: Path = COEFFICIENT_FILE) -> Mapping[str, Mapping[str, Any]]:
    """Every entry of the data file by attribute name: value, symbol, source, status
    (and ocr_value, reason where given), plus the group it sits in."""
    return _read(Path(path))


@lru_cache(maxsize=None)
def _coefficient_class(names: tuple[str, ...]) -> type:
    return dataclasses.make_dataclass(
        "Coefficients", [(n, float) for n in names], frozen=True, slots=True,
        namespace={"__doc__": "Values of coefficients.toml as attributes (thesis names)."})


@lru_cache(maxsize=None)
def _load(path: Path):
    flat = _read(path)
    cls = _coefficient_class(tuple(flat))
    return cls(**{name: float(e["value"]) for name, e in flat.items()})


def load_coefficients(path: Path = COEFFICIENT_FILE):
    """The coefficient values as a frozen object with thesis attribute names
    (``c.Xvr``, ``c.Zw``, ``c.Mq``, ``c.L``, ``c.rho``, ``c.A11`` ...).  Cached."""
    return _load(Path(path))
