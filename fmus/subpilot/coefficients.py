"""Loader of the coefficient data file ``coefficients.toml``.

The data file is the single copy of every number of the plant: the non-dimensional
("primed") hydrodynamic coefficients of Appendix A / the DSL PARAM lines of
Appendix D, the mass and inertia, the propulsion law, the hydrostatic BZB', the
tank positions and DSL tank contents, and the linear constants A11...B22 of
section II.B.  Each entry records its source and how sure the reading is
(coefficients.md, sections 1-3); :func:`entries` exposes that record, and
:func:`load_coefficients` the values as attributes named like the thesis
(X'_vr -> ``Xvr``, Y'_v|v| -> ``Yvav``, Z'_* -> ``Zstar``, m' -> ``m``, I'_y -> ``Iy``).

Robustness draws (:func:`perturbed_coefficients`): the hydrodynamic derivatives are
the entries whose own ``symbol`` is X', Y', Z', K', M' or N' of something (the axial,
lateral, normal, roll, pitch and yaw groups, 88 entries, Z'* and M'* included); draw
``seed`` scales each by its own factor from ``numpy.random.default_rng(seed).uniform(1 -
spread, 1 + spread)``, one number per derivative in the order of their sorted names.
Seed 0 is the nominal boat (no draw).  :class:`subpilot.plant.SixDofPlant` takes them
as its ``derivative_seed`` and ``derivative_spread`` and trims the perturbed boat.
"""
from __future__ import annotations

import dataclasses
import math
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


# -- robustness draws: the hydrodynamic derivatives scaled -------------------------------------
#: the force and moment axes of the hydrodynamic coefficients: an entry whose symbol is
#: one of these letters followed by a prime (``X'vr``, ``Y'v|v|``, ``Z'*``, ``K'p``,
#: ``M'q``, ``N'dr``) is a hydrodynamic derivative of Appendix A; mass m', inertias I',
#: BZB', the propulsion law a1..a3, the tanks and the linear constants A11...B22 are not
HYDRODYNAMIC_AXES = ("X", "Y", "Z", "K", "M", "N")


def is_hydrodynamic(entry: Mapping[str, Any]) -> bool:
    """Whether a data-file entry is a hydrodynamic derivative (its own ``symbol`` says so)."""
    symbol = str(entry.get("symbol", ""))
    return len(symbol) > 2 and symbol[0] in HYDRODYNAMIC_AXES and symbol[1] == "'"


def hydrodynamic_derivatives(path: Path = COEFFICIENT_FILE) -> tuple[str, ...]:
    """The attribute names of the hydrodynamic derivatives (:func:`is_hydrodynamic`), in
    the fixed order of the draws: sorted by name (so moving entries in the file changes
    nothing)."""
    return tuple(sorted(name for name, e in entries(path).items() if is_hydrodynamic(e)))


def check_draw(seed, spread) -> tuple[int, float]:
    """(seed, spread) of a robustness draw, or :class:`ValueError`: the seed a whole
    number 0 to 2**32 - 1 (a float that is one, as an FMU parameter arrives), the spread
    0 <= spread < 1."""
    try:
        s = float(seed)
    except (TypeError, ValueError):
        s = math.nan
    if isinstance(seed, bool) or not (math.isfinite(s) and s == int(s) and 0 <= s < 2 ** 32):
        raise ValueError(f"derivative_seed = {seed!r}: must be a whole number from 0 (nominal) to {2 ** 32 - 1}")
    try:
        w = float(spread)
    except (TypeError, ValueError):
        w = math.nan
    if isinstance(spread, bool) or not (math.isfinite(w) and 0.0 <= w < 1.0):
        raise ValueError(f"derivative_spread = {spread!r}: must be a number >= 0 and < 1 (0.2: factors 0.8 to 1.2)")
    return int(s), w


def factor_bounds(spread: float) -> tuple[float, float]:
    """The interval of a draw's factors, (1 - spread, 1 + spread) (traced into the native plant)."""
    return 1.0 - spread, 1.0 + spread


def derivative_factors(seed: int, spread: float, path: Path = COEFFICIENT_FILE) -> dict[str, float]:
    """The factor of each hydrodynamic derivative in draw ``seed``: one number per
    derivative from ``numpy.random.default_rng(seed).uniform(1 - spread, 1 + spread)``, in
    the order of :func:`hydrodynamic_derivatives`; seed 0 is the nominal boat (every
    factor 1, no draw)."""
    seed, spread = check_draw(seed, spread)
    names = hydrodynamic_derivatives(path)
    if seed == 0:
        return {name: 1.0 for name in names}
    import numpy as np
    low, high = factor_bounds(spread)
    draws = np.random.default_rng(seed).uniform(low, high, size=len(names))
    return {name: float(f) for name, f in zip(names, draws)}


@lru_cache(maxsize=64)
def _perturbed(path: Path, seed: int, spread: float):
    nominal = _load(path)
    if seed == 0:
        return nominal
    factors = derivative_factors(seed, spread, path)
    return dataclasses.replace(nominal, **{n: getattr(nominal, n) * f for n, f in factors.items()})


def perturbed_coefficients(seed: int = 0, spread: float = 0.2, path: Path = COEFFICIENT_FILE):
    """The coefficients of a robustness draw: every hydrodynamic derivative times its
    factor of :func:`derivative_factors`, everything else (mass, inertias, BZB', the
    propulsion law, tanks, linear constants) as in the file.  Seed 0: the very object of
    :func:`load_coefficients` (the nominal boat, bit for bit)."""
    seed, spread = check_draw(seed, spread)
    return _perturbed(Path(path), seed, spread)
