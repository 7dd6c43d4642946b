"""Where a result came from: the resolved scenario, the coefficient file's hash,
the hash of every FMU file the run loaded, package versions."""
from __future__ import annotations

import hashlib
import platform
from importlib import metadata
from pathlib import Path


def _version(dist: str) -> str | None:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return None


def coefficients_hash() -> str | None:
    """SHA-256 of subpilot/coefficients.toml (the sources the FMUs are built from)."""
    path = Path(__file__).resolve().parent.parent.parent / "fmus" / "subpilot" / "coefficients.toml"
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError:
        return None


_FMU_HASHES: dict[tuple, str | None] = {}


def file_hash(path) -> str | None:
    """SHA-256 of a file (cached per path, size and modification time)."""
    p = Path(path)
    try:
        st = p.stat()
    except (OSError, ValueError):
        return None
    key = (str(p.resolve()), st.st_size, st.st_mtime_ns)
    if key not in _FMU_HASHES:
        h = hashlib.sha256()
        try:
            with open(p, "rb") as fh:
                for block in iter(lambda: fh.read(1 << 20), b""):
                    h.update(block)
            _FMU_HASHES[key] = h.hexdigest()
        except OSError:
            return None
    return _FMU_HASHES[key]


def provenance(scenario) -> dict:
    return {
        "scenario": scenario.resolved(),
        "fmus": {name: {"file": str(u.fmu), "sha256": file_hash(u.fmu)} for name, u in scenario.units.items()},
        "coefficients_sha256": coefficients_hash(),
        "versions": {"python": platform.python_version(),
                     **{d: _version(d) for d in ("subpilot", "fmpy", "pythonfmu", "numpy", "scipy")}},
    }
