"""Result files that a person (and a spreadsheet) can read.

* :func:`write_csv` writes ``results.csv``: a ``time [s]`` column and one column per
  signal, named ``unit.variable [unit]``; the signals with 17 significant digits
  (``repr``), so the file round-trips and two runs compare byte for byte; the times
  as the exact decimals of their grid points (``0.7``, not the ``0.7000000000000001``
  that ``70 * 0.01`` is in binary floating point: :func:`time_texts`);
* :func:`write_json` writes ``metrics.json``.

Every file is written to a temporary name, synced and renamed: a file that exists
is complete.  :class:`RunFolder` does the same for a run's whole output folder.
"""
from __future__ import annotations

import decimal
import json
import math
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from master.errors import UsageError


def column_names(names, units) -> list[str]:
    return ["time [s]"] + [f"{n} [{u}]" if u else n for n, u in zip(names, units)]


def atomic_write(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` to ``path`` via a temporary file in the same folder, synced
    and then renamed: ``path`` is either the old file or the complete new one."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="\n") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes it private; give it a normal file's mode
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


class OutputError(ValueError):
    """An output folder cannot be used (exit code 2)."""


class RunFolder:
    """The output folder of one run, written whole or not at all.

    Everything is written into a staging folder beside ``path``
    (``.<name>.partial-XXXX``); :meth:`commit` then moves it into place (renames;
    with ``force``, the previous run folder is renamed away first and deleted
    after).  A folder is only replaced if it is empty or holds a previous run (a
    ``metrics.json``): ``--force`` never deletes a folder that is not a run.
    :meth:`discard` (or leaving the ``with`` block by an exception) removes the
    staging folder and leaves ``path`` as it was.
    """

    def __init__(self, path: str | os.PathLike, force: bool = False):
        self.given = Path(path)                # as the user wrote it, for messages
        self.target = self.given.absolute()    # immune to a chdir during the run
        self.force = force
        self.check()
        self.path: Path | None = None

    def check(self) -> None:
        """Raise :class:`OutputError` unless the run may be written to ``target``."""
        out = self.target
        if out.exists() and not out.is_dir():
            raise OutputError(f"--out {self.given}: exists and is not a folder")
        if out.is_dir():
            try:
                entries = list(out.iterdir())
            except OSError as exc:
                raise OutputError(f"--out {self.given}: cannot read: {exc}") from None
            if entries and not self.force:
                raise OutputError(f"--out {self.given}: folder exists and is not empty (use --force to overwrite)")
            if entries and not (out / "metrics.json").is_file():
                raise OutputError(f"--out {self.given}: folder is not empty and holds no previous run (no "
                                  "metrics.json); --force replaces only a run folder: choose another --out")
            if out.resolve() in (Path.cwd().resolve(), *Path.cwd().resolve().parents):
                raise OutputError(f"--out {self.given}: is the current folder or one of its parents")

    def __enter__(self) -> Path:
        parent = self.target.parent
        try:
            parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:   # names the folder on the way that is in the way
            raise OutputError(f"--out {self.given}: cannot create: {exc}") from None
        try:
            self.path = Path(tempfile.mkdtemp(prefix=f".{self.target.name}.partial-", dir=parent))
            os.chmod(self.path, 0o777 & ~_umask())
        except OSError as exc:   # its text names the staging folder, which the user never gave
            raise OutputError(f"--out {self.given}: cannot create: {exc.strerror or exc}") from None
        return self.path

    def __exit__(self, exc_type, exc, tb) -> None:
        if self.path is not None:
            self.discard()

    def commit(self) -> Path:
        """Move the staged run into place; returns the output folder."""
        staged, out = self.path, self.target
        if staged is None:
            raise RuntimeError("RunFolder.commit outside its with block")
        self.check()  # again: the folder may have changed during the run
        old = None
        if out.is_dir():
            if any(out.iterdir()):
                old = Path(tempfile.mkdtemp(prefix=f".{out.name}.old-", dir=out.parent))
                os.rmdir(old)
                os.replace(out, old)
            else:
                os.rmdir(out)
        os.replace(staged, out)
        self.path = None
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
        return out

    def discard(self) -> None:
        if self.path is not None:
            shutil.rmtree(self.path, ignore_errors=True)
            self.path = None


def _decimals(x: Any) -> int | None:
    """Decimal places of a number as written (``repr``): 0.01 -> 2, 400.0 -> 1."""
    try:
        exponent = decimal.Decimal(repr(float(x))).as_tuple().exponent
    except (TypeError, ValueError, decimal.InvalidOperation):
        return None
    return max(0, -exponent) if isinstance(exponent, int) else None


def time_decimals(results) -> int | None:
    """The decimal places of the grid a run's times lie on: those of its start and
    stop times, its record interval and its communication step (every recorded time
    is the start plus a whole number of steps, or a record grid point); None if the
    run does not say (then the times are written as they are)."""
    scenario = getattr(results, "scenario", None)
    grid = [getattr(scenario, a, None) for a in ("start_time_s", "stop_time_s", "record_interval_s")]
    grid.append((getattr(results, "info", None) or {}).get("step_s"))
    places = [d for d in (_decimals(x) for x in grid if x is not None) if d is not None]
    return max(places) if places else None


def time_texts(times, decimals: int | None) -> list[str]:
    """Each time as the shortest decimal of its grid point: rounded to ``decimals``
    places (``70 * 0.01`` -> ``0.7``, ``123 * 0.1`` -> ``12.3``).  The times the FMUs
    were given are unchanged; only their text is exact."""
    if decimals is None or decimals > 15:
        return [repr(t) for t in times]
    return [repr(round(t, decimals) + 0.0) for t in times]  # + 0.0: -0.0 is written 0.0


def write_csv(path: str | os.PathLike, results) -> None:
    """``results.csv`` of a :class:`master.execution.Results` (and ``reference.csv``
    of the monolithic reference's): the times by :func:`time_texts`."""
    lines = [",".join(column_names(results.names, results.units))]
    data = results.data
    times = time_texts(results.time.tolist(), time_decimals(results))
    for i, t in enumerate(times):
        lines.append(",".join([t] + [repr(v) for v in data[i].tolist()]))
    atomic_write(path, "\n".join(lines) + "\n")


def read_csv(path: str | os.PathLike) -> tuple[list[str], np.ndarray]:
    """Header and data of a ``results.csv``."""
    with open(path, encoding="utf-8") as fh:
        header = fh.readline().rstrip("\n").split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return header, data


def write_json(path: str | os.PathLike, obj: Any) -> None:
    """Strict JSON: a non-finite number (NaN, inf) is written as null."""
    atomic_write(path, json.dumps(_finite_or_null(obj), indent=2, sort_keys=False, default=_jsonable,
                                  allow_nan=False) + "\n")


def _finite_or_null(x):
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, np.floating):
        return _finite_or_null(float(x))
    if isinstance(x, np.ndarray):
        return _finite_or_null(x.tolist())
    if isinstance(x, dict):
        return {k: _finite_or_null(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_finite_or_null(v) for v in x]
    return x


def _jsonable(x):
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, Path):
        return str(x)
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")


def checked_out_folder(out: str | None, force: bool) -> Path | None:
    """A study's ``--out`` folder (None without one): a folder, empty unless ``force``."""
    if not out:
        return None
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out}: exists and is not a folder")
    if out.is_dir() and any(out.iterdir()) and not force:
        raise UsageError(f"--out {out}: folder exists and is not empty (use --force to overwrite)")
    return out
