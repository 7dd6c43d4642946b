"""What a sweep keeps in ``DIR``: ``sweep.csv`` (:class:`SweepTable`),
``journal.jsonl`` (:class:`Journal`), the locked folder (:class:`OutputFolder`)
and the row of a finished run (:func:`row_of`)."""
from __future__ import annotations

import csv
import io
import json
import os
import re
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

from master.outputs.files import atomic_write
from master.outputs.metrics import CLOSED_LOOP_KEYS, OPEN_LOOP_KEYS
from master.studies.sweep.design import Point, SweepError


#: the row columns after the design keys and the metrics
TAIL_COLUMNS = ("status", "message", "wall_time_s")
#: keys of metrics.json that are not metrics (the tail columns, and tables)
NON_METRIC_KEYS = TAIL_COLUMNS + ("run", "provenance", "reference")
JOURNAL, TABLE, MANIFEST, PLOT = "journal.jsonl", "sweep.csv", "sweep.json", "sweep.png"


def _one_line(text: str) -> str:
    """A message as one CSV-friendly line (a check's list of problems joined by ';')."""
    out = ""
    for line in str(text).splitlines():
        line = re.sub(r"^-\s+", "", line.strip())
        if line:
            out += ("" if not out else " " if out.endswith(":") else "; ") + line
    return out


#: the row's column of why metrics are null (``{metric: reason}``; in sweep.csv as
#: ``metric: reason; ...``)
UNDEFINED = "undefined"


def row_of(point: Point, metrics: Mapping[str, Any], undefined: Mapping[str, str] | None = None) -> dict[str, Any]:
    """A sweep row: run id, sample, design values, the scalar metrics, why some are
    undefined (:func:`master.outputs.metrics.undefined_reasons`), status, message, wall time."""
    row: dict[str, Any] = {"run_id": point.run_id}
    if point.sample is not None:
        row["sample"] = point.sample
    row.update(point.values)
    for k, v in metrics.items():
        if k not in NON_METRIC_KEYS and (v is None or isinstance(v, (int, float, str, bool))):
            row[k] = v
    if undefined:
        row[UNDEFINED] = dict(undefined)
    for k in TAIL_COLUMNS:
        row[k] = metrics.get(k)
    row["message"] = _one_line(row["message"] or "")
    return row


def csv_cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, Mapping):     # the undefined metrics: "name: reason; name: reason"
        return "; ".join(f"{k}: {v}" for k, v in value.items())
    if isinstance(value, float):
        return repr(value)  # 17 significant digits: the CSV round-trips exactly
    return str(value)


class SweepTable:
    """``sweep.csv``: rows appended (and flushed) as runs finish, the whole table
    rewritten when a row brings a new column and, sorted, at the end."""

    def __init__(self, path: Path, leading: Sequence[str]):
        self.path = path
        self.leading = list(leading)
        self.columns: list[str] = []
        self.rows: list[dict[str, Any]] = []
        self._fh = None

    def _columns_for(self, rows: Iterable[Mapping[str, Any]]) -> list[str]:
        cols = list(self.leading)
        for r in rows:
            for k in r:
                if k not in cols and k not in TAIL_COLUMNS:
                    cols.append(k)
        metric_order = {k: i for i, k in enumerate(CLOSED_LOOP_KEYS + OPEN_LOOP_KEYS)}
        known = [c for c in cols if c in metric_order]
        rest = [c for c in cols if c not in self.leading and c not in metric_order]
        cols = self.leading + sorted(set(known) | set(metric_order), key=metric_order.get) + rest
        return cols + list(TAIL_COLUMNS)

    def _lines(self, rows: Iterable[Mapping[str, Any]], header: bool) -> str:
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        if header:
            w.writerow(self.columns)
        for r in rows:
            w.writerow([csv_cell(r.get(c)) for c in self.columns])
        return buf.getvalue()

    def rewrite(self, rows: Sequence[Mapping[str, Any]]) -> None:
        self.close()
        self.rows = list(rows)
        self.columns = self._columns_for(self.rows)
        atomic_write(self.path, self._lines(self.rows, header=True))

    def append(self, row: Mapping[str, Any]) -> None:
        if any(k not in self.columns for k in row):
            self.rewrite(self.rows + [row])
            return
        self.rows.append(row)
        if self._fh is None:
            self._fh = open(self.path, "a", encoding="utf-8", newline="")
        self._fh.write(self._lines([row], header=False))
        self._fh.flush()

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None


class Journal:
    """``journal.jsonl``: one JSON line per finished run, synced to disk; the last
    line of a run id wins; a torn last line (a killed process) is ignored."""

    def __init__(self, path: Path):
        self.path = path
        self._fh = None

    def read(self) -> dict[str, dict[str, Any]]:
        done: dict[str, dict[str, Any]] = {}
        if not self.path.exists():
            return done
        with open(self.path, encoding="utf-8") as fh:
            for line in fh:
                try:
                    entry = json.loads(line)
                except json.JSONDecodeError:
                    continue
                if isinstance(entry, dict) and "run_id" in entry and "row" in entry:
                    done[entry["run_id"]] = entry["row"]
        return done

    def append(self, row: Mapping[str, Any]) -> None:
        if self._fh is None:
            torn = self.path.exists() and self.path.stat().st_size > 0 and not self.path.read_bytes().endswith(b"\n")
            self._fh = open(self.path, "a", encoding="utf-8")
            if torn:
                self._fh.write("\n")
        self._fh.write(json.dumps({"run_id": row["run_id"], "row": row}, default=str) + "\n")
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None


class OutputFolder:
    """``--out DIR``: created, locked against a second sweep writing it, and
    refused if it holds something other than a sweep."""

    def __init__(self, path: Path):
        self.path = Path(path)
        if self.path.exists() and not self.path.is_dir():
            raise SweepError(f"--out {self.path}: exists and is not a folder")
        if self.path.is_dir() and any(self.path.iterdir()) and not (self.path / JOURNAL).exists() \
                and not (self.path / TABLE).exists():
            raise SweepError(f"--out {self.path}: folder is not empty and holds no sweep")
        try:
            self.path.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise SweepError(f"--out {self.path}: cannot create: {exc}") from None
        import fcntl
        self._lock = open(self.path / ".sweep.lock", "w")
        try:
            fcntl.flock(self._lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            self._lock.close()
            raise SweepError(f"--out {self.path}: another sweep is writing this folder") from None

    def release(self) -> None:
        self._lock.close()
