"""Parameter sweeps and Monte Carlo studies of a scenario, run on Dask.

The thesis's own method is parameter study: the gains of Table 11, the speeds of
Tables 12-14, the trim errors of Tables 17-18.  ``python -m master sweep`` runs one
scenario at every point of a design, each point as one co-simulation run that
gives exactly the metrics ``python -m master run`` writes to ``metrics.json``::

    python -m master sweep linear_depth_change --vary compensator.K1=1.0,1.5,2.0 \\
        --vary compensator.K2=15,40,60 --out runs/gains --plot overshoot_ft

The design
    ``--vary KEY=V1,V2,...`` or ``KEY=start:stop:step`` (the stop is included when
    it falls on the grid, in exact decimal arithmetic) for each varied key, the full
    grid of them; ``--samples N --seed S --random KEY=normal(MEAN,SD)`` or
    ``uniform(LO,HI)`` for Monte Carlo: N draws from ``numpy.random.default_rng(S)``,
    sample by sample, key by key in the order given (so ``--samples 400`` repeats
    the 200 runs of ``--samples 200`` with the same seed and adds 200), crossed
    with the grid.  ``--set`` fixes other keys for every run.  A key is a scenario
    parameter (``speed_kn``) or an FMU variable (``compensator.K1``).

Where the runs go
    A local Dask cluster (``LocalCluster``, one worker *process* per core or
    ``--workers N``, one thread each) or a running cluster (``--scheduler
    tcp://host:8786``).  pythonfmu runs every FMU of a process in one embedded
    interpreter, so each run loads its FMUs inside the worker process that runs it,
    one run at a time per process (a lock keeps it so even on a worker started with
    several threads).  The worker finds the FMUs as the master always does
    (``$SUBPILOT_FMU_DIR`` or ``build/fmus`` of the installed project); with
    ``--ship-fmus`` the client uploads its own built FMUs to every worker
    (``Client.upload_file``) and the runs use those.

Nothing lost
    ``DIR/journal.jsonl`` gets one line per finished run, flushed and synced before
    anything else happens; ``DIR/sweep.csv`` gets the same row appended, and is
    rewritten sorted (in design order, atomically) at the end, after Ctrl-C too.  A
    row is keyed by a run id, a hash of the scenario file and the run's full
    parameter set, so the same command run again does only the runs missing from
    the journal.  A point that fails (rejected by validation, a simulation failure,
    a worker that died) is a row with ``status = failed`` and its message; the
    sweep goes on.  ``--retry-failed`` runs the failed rows again.

Files in ``DIR``: ``sweep.csv`` (``run_id``, ``sample`` for Monte Carlo, the design
keys, every metric of ``metrics.json``, ``status``, ``message``, ``wall_time_s``);
``journal.jsonl``; ``sweep.json`` (the design); ``sweep.png`` with ``--plot``
(metrics against the first varied key, one line per value of the others; for
Monte Carlo, histograms); ``runs/<run_id>/`` with ``--keep-runs`` (``results.csv``,
``metrics.json`` of each run done in that invocation).

Each row's metrics come from :func:`master.studies.runner.run_and_measure`, the
one code path from a scenario to its metrics document, the same for a sweep row,
``metrics.json`` and the report.
"""
from __future__ import annotations

import csv
import decimal
import hashlib
import io
import json
import math
import os
import re
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Sequence

from master.cosim.system import model_info
from master.errors import EXIT_FAILED, EXIT_INTERRUPTED, EXIT_OK, UsageError, nearest
from master.outputs.files import atomic_write, write_csv, write_json
from master.outputs.metrics import CLOSED_LOOP_KEYS, OPEN_LOOP_KEYS
from master.scenario.document import fmu_dir, from_document
from master.scenario.expressions import parse_overrides, parse_value
from master.scenario.loader import find_scenario, load_scenario
from master.studies.runner import FMU_DIR_ENV, remove_snapshot, run_in_worker, snapshot_fmus

#: the row columns after the design keys and the metrics
TAIL_COLUMNS = ("status", "message", "wall_time_s")
#: keys of metrics.json that are not metrics (the tail columns, and tables)
NON_METRIC_KEYS = TAIL_COLUMNS + ("run", "provenance", "reference")
MAX_RUNS = 1_000_000
JOURNAL, TABLE, MANIFEST, PLOT = "journal.jsonl", "sweep.csv", "sweep.json", "sweep.png"


class SweepError(ValueError):
    """A malformed ``--vary``/``--random``/``--plot`` or an unusable ``--out`` (exit code 2)."""


# -- the design ----------------------------------------------------------------------------
def _number(text: str, where: str) -> decimal.Decimal:
    try:
        d = decimal.Decimal(text.strip())
    except decimal.InvalidOperation:
        raise SweepError(f"{where}: {text.strip()!r} is not a number") from None
    if not d.is_finite():
        raise SweepError(f"{where}: {text.strip()!r} must be finite")
    return d


def parse_range(text: str, where: str = "range") -> list[int | float]:
    """``start:stop:step`` -> the values start, start + step, ... up to stop,
    stop included when it falls on the grid (decimal arithmetic: ``0.1:0.5:0.1``
    has five values).  Integers stay integers when all three are integers."""
    parts = text.split(":")
    if len(parts) != 3:
        raise SweepError(f"{where}: a range is start:stop:step, got {text!r}")
    start, stop, step = (_number(p, where) for p in parts)
    if step == 0:
        raise SweepError(f"{where}: the step of {text!r} must not be 0")
    if (stop - start) * step < 0:
        raise SweepError(f"{where}: {text!r} is empty (the step goes away from the stop)")
    n = int((stop - start) / step) + 1  # Decimal division is exact for such values; int() truncates
    if n > MAX_RUNS:
        raise SweepError(f"{where}: {text!r} has {n} values (at most {MAX_RUNS})")
    integral = all(re.fullmatch(r"\s*[+-]?\d+\s*", p) for p in parts)
    values = [start + i * step for i in range(n)]
    return [int(v) for v in values] if integral else [float(v) for v in values]


def parse_vary(text: str) -> tuple[str, list[Any]]:
    """``KEY=V1,V2,...`` or ``KEY=start:stop:step`` -> (key, values)."""
    key, sep, spec = text.partition("=")
    key, where = key.strip(), f"--vary {text}"
    if not sep or not key or not spec.strip():
        raise SweepError(f"{where}: expected KEY=V1,V2,... or KEY=start:stop:step")
    if spec.count(":") == 2 and "," not in spec:
        values = parse_range(spec, where)
    else:
        values = [parse_value(v) for v in spec.split(",")]
        if any(v == "" for v in values):
            raise SweepError(f"{where}: empty value in {spec!r}")
    seen = set()
    for v in values:
        c = json.dumps(_canonical(v), sort_keys=True, default=str)
        if c in seen:
            raise SweepError(f"{where}: value {v!r} given twice")
        seen.add(c)
    return key, values


@dataclass(frozen=True)
class Distribution:
    """A Monte Carlo distribution: ``normal(mean, sd)`` or ``uniform(lo, hi)``."""
    kind: str
    a: float
    b: float

    def draw(self, rng) -> float:
        if self.kind == "normal":
            return float(rng.normal(self.a, self.b))
        return float(rng.uniform(self.a, self.b))

    def __str__(self) -> str:
        return f"{self.kind}({self.a!r},{self.b!r})"


_DISTRIBUTION = re.compile(r"\s*(normal|uniform)\s*\(\s*([^,()]+?)\s*,\s*([^,()]+?)\s*\)\s*")


def parse_random(text: str) -> tuple[str, Distribution]:
    """``KEY=normal(MEAN,SD)`` or ``KEY=uniform(LO,HI)`` -> (key, distribution)."""
    key, sep, spec = text.partition("=")
    key, where = key.strip(), f"--random {text}"
    m = _DISTRIBUTION.fullmatch(spec) if sep and key else None
    if m is None:
        raise SweepError(f"{where}: expected KEY=normal(MEAN,SD) or KEY=uniform(LO,HI)")
    kind, a, b = m.group(1), float(_number(m.group(2), where)), float(_number(m.group(3), where))
    if kind == "normal" and b < 0:
        raise SweepError(f"{where}: the standard deviation must be >= 0")
    if kind == "uniform" and not a < b:
        raise SweepError(f"{where}: uniform(LO,HI) needs LO < HI")
    return key, Distribution(kind, a, b)


def _canonical(value: Any) -> Any:
    """The value as it enters a run id: numbers as floats (7 and 7.0 are one run)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return value
    return float(value)


@dataclass
class Point:
    """One run of a design: its position, its keys and values, and its id."""
    index: int
    values: dict[str, Any]  #: the design keys' values (grid, then random)
    run_id: str
    sample: int | None = None


@dataclass
class Design:
    """A scenario, fixed overrides, a grid and Monte Carlo draws: the runs of a sweep."""
    scenario: str  #: as given: a path or a shipped name
    fixed: dict[str, Any] = field(default_factory=dict)  #: ``--set``
    grid: dict[str, list[Any]] = field(default_factory=dict)  #: ``--vary``
    random: dict[str, Distribution] = field(default_factory=dict)  #: ``--random``
    samples: int = 0
    seed: int = 0
    options: dict[str, Any] = field(default_factory=dict)  #: run options: algorithm, step_s ...

    def __post_init__(self):
        keys = list(self.grid) + list(self.random)
        if len(set(keys)) != len(keys):
            raise SweepError("a key is both varied (--vary) and random (--random)")
        for k in keys:
            if k in self.fixed:
                raise SweepError(f"{k} is given by --set and varied: give it one way")
        if self.random and self.samples < 1:
            raise SweepError("--random needs --samples N (N >= 1)")
        if self.samples and not self.random:
            raise SweepError("--samples needs at least one --random KEY=distribution")
        n = math.prod(len(v) for v in self.grid.values()) * max(1, self.samples)
        if n > MAX_RUNS:
            raise SweepError(f"the design has {n} runs (at most {MAX_RUNS})")

    @property
    def keys(self) -> list[str]:
        return list(self.grid) + list(self.random)

    def draws(self) -> list[dict[str, float]]:
        """The Monte Carlo draws: sample-major, keys in the order given."""
        import numpy as np
        rng = np.random.default_rng(self.seed)
        return [{k: d.draw(rng) for k, d in self.random.items()} for _ in range(self.samples)]

    def points(self, scenario_digest: str) -> list[Point]:
        """Every run, in design order (the grid's last key varies fastest, then the samples)."""
        import itertools
        combos = [dict(zip(self.grid, vals)) for vals in itertools.product(*self.grid.values())]
        draws = self.draws() if self.random else [None]
        out: list[Point] = []
        for combo in combos:
            for s, draw in enumerate(draws):
                values = dict(combo, **(draw or {}))
                sample = s if draw is not None else None
                out.append(Point(len(out), values, self.run_id(scenario_digest, values, sample), sample))
        if len({p.run_id for p in out}) != len(out):
            raise SweepError("two runs of the design have the same parameters")
        return out

    def run_id(self, scenario_digest: str, values: Mapping[str, Any], sample: int | None = None) -> str:
        """A hash of the scenario file, the run's full parameter set (and options)
        and, for Monte Carlo, the sample number (a distribution of zero width
        still gives N runs)."""
        params = {k: _canonical(v) for k, v in {**self.fixed, **values}.items()}
        options = {k: _canonical(v) for k, v in self.options.items() if v not in (None, False)}
        identity = {"scenario": scenario_digest, "parameters": params, "options": options}
        if sample is not None:
            identity["sample"] = sample
        text = json.dumps(identity, sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def describe(self) -> dict[str, Any]:
        return {"scenario": self.scenario, "set": self.fixed, "vary": self.grid,
                "random": {k: str(d) for k, d in self.random.items()}, "samples": self.samples,
                "seed": self.seed, "options": self.options}


def scenario_digest(document: Mapping[str, Any]) -> str:
    """SHA-256 of a scenario document (edits to the file change every run id)."""
    return hashlib.sha256(json.dumps(document, sort_keys=True, default=str).encode()).hexdigest()


def check_keys(scenario, keys: Iterable[str]) -> None:
    """Each key names a parameter of the scenario or a unit instance's variable; FMU
    variables are checked against the model description when the FMU is at hand
    (else the runs report it)."""
    for key in keys:
        if "." not in key:
            if key not in scenario.parameters:
                raise SweepError(f"{key}: no such parameter of {scenario.name}" + nearest(key, scenario.parameters)
                                 + f"; parameters: {', '.join(scenario.parameters)}")
            continue
        unit, _, var = key.partition(".")
        if unit not in scenario.units:
            raise SweepError(f"{key}: unknown unit instance {unit!r}" + nearest(unit, scenario.units)
                             + f"; units: {', '.join(scenario.units)}")
        fmu = scenario.units[unit].fmu
        if fmu.is_file():
            variables = model_info(fmu).variables
            if var not in variables:
                raise SweepError(f"{key}: {fmu.stem} has no variable {var!r}" + nearest(var, variables))


# -- the worker side -----------------------------------------------------------------------
def _one_line(text: str) -> str:
    """A message as one CSV-friendly line (a check's list of problems joined by ';')."""
    out = ""
    for line in str(text).splitlines():
        line = re.sub(r"^-\s+", "", line.strip())
        if line:
            out += ("" if not out else " " if out.endswith(":") else "; ") + line
    return out


def run_point(document: Mapping[str, Any], path: str | None, parameters: Mapping[str, Any],
              options: Mapping[str, Any], keep_files: bool = False, shipped_fmus: bool = False
              ) -> dict[str, Any]:
    """Run one point (in a Dask worker process, :func:`master.studies.runner.run_in_worker`):
    the scenario document with the run's parameters.  Never raises for a bad point
    or a failed run: returns ``{"metrics": {...}, "files": {name: text}}``, with
    status and message in the metrics (those of ``metrics.json``)."""
    fmus = None
    if shipped_fmus:
        from distributed import get_worker
        fmus = get_worker().local_directory
    measured = run_in_worker(lambda: from_document(document, Path(path) if path else None, dict(parameters)),
                             options, fmus=fmus)
    files: dict[str, str] = {}
    if keep_files and measured.results is not None:
        import tempfile
        with tempfile.TemporaryDirectory(prefix="subpilot_run_") as tmp:
            write_csv(Path(tmp) / "results.csv", measured.results)
            write_json(Path(tmp) / "metrics.json", measured.metrics)
            files = {n: (Path(tmp) / n).read_text(encoding="utf-8") for n in ("results.csv", "metrics.json")}
    return {"metrics": measured.metrics, "files": files}


# -- the table -----------------------------------------------------------------------------
def row_of(point: Point, metrics: Mapping[str, Any]) -> dict[str, Any]:
    """A sweep row: run id, sample, design values, the scalar metrics, status, message, wall time."""
    row: dict[str, Any] = {"run_id": point.run_id}
    if point.sample is not None:
        row["sample"] = point.sample
    row.update(point.values)
    for k, v in metrics.items():
        if k not in NON_METRIC_KEYS and (v is None or isinstance(v, (int, float, str, bool))):
            row[k] = v
    for k in TAIL_COLUMNS:
        row[k] = metrics.get(k)
    row["message"] = _one_line(row["message"] or "")
    return row


def _cell(value: Any) -> str:
    if value is None:
        return ""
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
            w.writerow([_cell(r.get(c)) for c in self.columns])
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


# -- progress ------------------------------------------------------------------------------
class Progress:
    """One line on stderr: runs done of the total, failed, rate, estimated time left
    (redrawn in place on a terminal; otherwise a line every few seconds)."""

    def __init__(self, total: int, done: int, failed: int, enabled: bool = True, stream=None):
        self.total, self.done, self.failed = total, done, failed
        self.done_before = done
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self.tty = self.stream.isatty()
        self.t0 = time.perf_counter()
        self._last = -math.inf
        self._done_shown = -1

    def update(self, failed: bool) -> None:
        self.done += 1
        self.failed += int(failed)
        self.show()

    def line(self) -> str:
        elapsed = time.perf_counter() - self.t0
        new = self.done - self.done_before
        text = f"sweep: {self.done}/{self.total} runs done, {self.failed} failed"
        if new and elapsed > 0:
            rate = new / elapsed
            left = (self.total - self.done) / rate
            text += f", {rate:.2f} runs/s, about {_duration(left)} left"
        return text

    def show(self, final: bool = False) -> None:
        if not self.enabled:
            return
        now, text = time.perf_counter(), self.line()
        if self.tty:
            print("\r" + text.ljust(78), end="\n" if final else "", file=self.stream, flush=True)
            return
        if self.done != self._done_shown and (final or self.done == self.total or now - self._last >= 5.0):
            print(text, file=self.stream, flush=True)
            self._last, self._done_shown = now, self.done


def _duration(seconds: float) -> str:
    seconds = int(round(seconds))
    h, rem = divmod(seconds, 3600)
    m, s = divmod(rem, 60)
    return f"{h}:{m:02d}:{s:02d}"


# -- the cluster ---------------------------------------------------------------------------
def default_workers() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


def open_client(workers: int | None = None, scheduler: str | None = None):
    """A Dask client: of a running scheduler, or of a new local cluster of
    ``workers`` single-threaded processes, which load a snapshot of the built
    FMUs (:func:`master.studies.runner.snapshot_fmus`).  Returns (client, cluster or None)."""
    import logging
    from dask.distributed import Client, LocalCluster
    if scheduler:
        try:
            return Client(scheduler, timeout="20s"), None
        except (OSError, TimeoutError) as exc:
            raise SweepError(f"--scheduler {scheduler}: cannot connect: {exc}") from None
    import signal
    # the worker processes inherit an ignored SIGINT: a Ctrl-C in the terminal (sent
    # to the whole process group) is the client's to handle, the runs are cancelled
    main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
    snapshot = snapshot_fmus("subpilot-sweep-fmus-")
    try:
        import warnings
        with warnings.catch_warnings():  # its HTTP (health) port taken by another cluster: another is chosen
            warnings.filterwarnings("ignore", message="Port .* is already in use")
            cluster = LocalCluster(n_workers=workers or default_workers(), threads_per_worker=1, processes=True,
                                   dashboard_address=None, silence_logs=logging.ERROR,
                                   env={FMU_DIR_ENV: str(snapshot)} if snapshot else {})
    except BaseException:
        remove_snapshot(snapshot)
        raise
    finally:
        if main:
            signal.signal(signal.SIGINT, previous)
    cluster.subpilot_fmu_snapshot = snapshot
    return Client(cluster), cluster


def ship_fmus(client, directory: Path | None = None) -> list[str]:
    """Upload every built FMU of ``directory`` (the client's FMU folder) into the
    local directory of each worker of ``client``, present and future: Dask's
    ``UploadFile`` worker plugin (what ``Client.upload_file`` registers), one per
    FMU under a fixed name, so a second sweep replaces the files rather than
    piling up copies on the cluster."""
    from distributed.diagnostics.plugin import UploadFile
    directory = Path(directory or fmu_dir())
    fmus = sorted(directory.glob("*.fmu"))
    if not fmus:
        raise SweepError(f"--ship-fmus: no .fmu in {directory} (run python build.py)")
    for p in fmus:
        try:
            plugin = UploadFile(str(p), load=False)
        except TypeError:  # distributed before load=: an .fmu is not imported anyway
            plugin = UploadFile(str(p))
        client.register_plugin(plugin, name=f"subpilot-fmu-{p.name}")
    return [p.name for p in fmus]


# -- a sweep -------------------------------------------------------------------------------
@dataclass
class SweepOutcome:
    total: int
    ok: int
    failed: int
    done_before: int
    interrupted: bool
    rows: list[dict[str, Any]]
    table: Path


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


def run_sweep(design: Design, out: str | os.PathLike, *, workers: int | None = None,
              scheduler: str | None = None, client=None, keep_runs: bool = False,
              retry_failed: bool = False, ship: bool = False, progress: bool = True,
              log: Callable[[str], None] | None = None) -> SweepOutcome:
    """Run (or resume) a sweep into ``out``; returns when every run is done or on
    Ctrl-C (``interrupted``), with ``sweep.csv`` written in design order either way.
    ``client``: an existing Dask client (then ``workers``/``scheduler`` are unused)."""
    log = log or (lambda text: print(text, file=sys.stderr, flush=True))
    base = load_scenario(design.scenario, design.fixed)  # the scenario and --set must be valid
    check_keys(base, design.keys)
    document, path = base.document, find_scenario(design.scenario).resolve()
    points = design.points(scenario_digest(document))
    folder = OutputFolder(Path(out))
    journal, table = Journal(folder.path / JOURNAL), None
    interrupted = False
    try:
        write_json(folder.path / MANIFEST, {**design.describe(), "file": str(path), "runs": len(points),
                                            "command": sys.argv})
        done = journal.read()
        if retry_failed:
            done = {k: r for k, r in done.items() if r.get("status") != "failed"}
        leading = ["run_id"] + (["sample"] if design.random else []) + design.keys
        table = SweepTable(folder.path / TABLE, leading)
        finished = {p.run_id: done[p.run_id] for p in points if p.run_id in done}
        in_order = lambda: [finished[p.run_id] for p in points if p.run_id in finished]
        table.rewrite(in_order())
        todo = [p for p in points if p.run_id not in finished]
        n_failed_before = sum(r.get("status") == "failed" for r in finished.values())
        if finished:
            log(f"sweep: {len(finished)} of {len(points)} runs already in {folder.path / JOURNAL}, "
                f"{len(todo)} to do")
        bar = Progress(len(points), len(finished), n_failed_before, enabled=progress)
        if todo:
            own = client is None
            cluster = None
            if own:
                client, cluster = open_client(workers, scheduler)
            try:
                if ship:
                    ship_fmus(client)
                bar.t0 = time.perf_counter()
                interrupted = _execute(client, todo, document, path, design, keep_runs, ship,
                                       folder.path, journal, table, finished, bar)
                # sorted before the cluster closes: a second Ctrl-C meanwhile loses nothing
                table.rewrite(in_order())
            finally:
                if own:
                    _close(client, cluster)
        bar.show(final=True)
        rows = in_order()
        table.rewrite(rows)
        ok = sum(r.get("status") == "ok" for r in rows)
        return SweepOutcome(len(points), ok, len(rows) - ok, len(points) - len(todo), interrupted, rows,
                            table.path)
    finally:
        if table is not None:
            table.close()
        journal.close()
        folder.release()


class _WholeRows:
    """While a finished run is being recorded (files, journal line, CSV row), a
    Ctrl-C or SIGTERM waits for the row to be whole, then interrupts."""

    def __init__(self):
        self.busy = self.pending = False
        self.previous: dict[int, Any] = {}

    def _handler(self, signum, frame):
        if self.busy:
            self.pending = True
        else:
            raise KeyboardInterrupt

    def install(self) -> None:
        import signal
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self.previous[sig] = signal.signal(sig, self._handler)

    def restore(self) -> None:
        import signal
        for sig, handler in self.previous.items():
            signal.signal(sig, handler)

    def __enter__(self):
        self.busy = True

    def __exit__(self, *exc):
        self.busy = False
        if self.pending and exc[0] is None:
            raise KeyboardInterrupt


def _execute(client, todo: Sequence[Point], document, path: Path, design: Design, keep_runs: bool,
             ship: bool, out: Path, journal: Journal, table: SweepTable,
             finished: dict[str, dict[str, Any]], bar: Progress) -> bool:
    """Submit every run, record each as it finishes; True if interrupted (Ctrl-C)."""
    import uuid
    from dask.distributed import as_completed
    tag = uuid.uuid4().hex[:8]
    futures = {}
    whole = _WholeRows()
    whole.install()
    try:
        for p in todo:
            params = {**design.fixed, **p.values}
            f = client.submit(run_point, document, str(path), params, design.options, keep_runs, ship,
                              key=f"subpilot-run-{p.run_id}-{tag}", pure=False)
            futures[f] = p
        for f in as_completed(futures):
            p = futures[f]
            if f.status == "finished":
                out_ = f.result()
            elif f.status == "cancelled":
                continue  # not run (the cluster lost it): done on the next resume
            else:  # e.g. KilledWorker: the point crashed its worker process, again and again
                exc = f.exception()
                out_ = {"metrics": {"status": "failed", "message": f"{type(exc).__name__}: {exc}",
                                    "wall_time_s": None}, "files": {}}
            metrics = out_["metrics"]
            if metrics.get("status") == "interrupted":
                continue  # a worker saw the Ctrl-C: the run is redone next time
            with whole:
                if out_["files"]:
                    run_dir = out / "runs" / p.run_id
                    run_dir.mkdir(parents=True, exist_ok=True)
                    for name, text in out_["files"].items():
                        atomic_write(run_dir / name, text)
                row = row_of(p, metrics)
                journal.append(row)
                table.append(row)
                finished[p.run_id] = row
                bar.update(failed=row["status"] != "ok")
            f.release()
        return False
    except KeyboardInterrupt:
        try:
            client.cancel(list(futures))
        except Exception:  # the cluster may be gone already; the runs are not recorded either way
            pass
        return True
    finally:
        whole.restore()


def _close(client, cluster) -> None:
    try:
        client.close(timeout=10)
    except Exception:
        pass
    if cluster is not None:
        try:
            cluster.close(timeout=10)
        except Exception:
            pass
        remove_snapshot(getattr(cluster, "subpilot_fmu_snapshot", None))


# -- the summary plot ----------------------------------------------------------------------
def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def plot_sweep(rows: Sequence[Mapping[str, Any]], design: Design, metrics: Sequence[str],
               path: str | os.PathLike, title: str = "") -> Path:
    """``sweep.png``: each metric against the first varied key, one line per
    combination of the other varied keys; with Monte Carlo, a histogram of each
    metric (one per grid point).  Failed runs leave gaps."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    path = Path(path)
    ok = [r for r in rows if r.get("status") == "ok"]
    fig, axes = plt.subplots(len(metrics), 1, figsize=(7.5, 3.0 * len(metrics)), squeeze=False)
    grid_keys = list(design.grid)

    def group_label(r, keys):
        return ", ".join(f"{k} = {_cell(r.get(k))}" for k in keys)

    if design.random:
        groups: dict[str, list] = {}
        for r in ok:
            groups.setdefault(group_label(r, grid_keys), []).append(r)
        for ax, m in zip(axes[:, 0], metrics):
            for label, rs in groups.items():
                vals = [r[m] for r in rs if _is_number(r.get(m))]
                if vals:
                    ax.hist(vals, bins=min(30, max(5, int(math.sqrt(len(vals))) + 1)), alpha=0.6 if len(groups) > 1
                            else 0.9, label=f"{label} ({len(vals)} runs)" if label else f"{len(vals)} runs")
            if ax.get_legend_handles_labels()[0]:
                ax.legend(fontsize=7)
            else:
                ax.text(0.5, 0.5, f"no values of {m}", transform=ax.transAxes, ha="center", va="center")
            ax.set_xlabel(m)
            ax.set_ylabel("runs")
            ax.grid(alpha=0.3)
        fig.suptitle(title or f"{design.scenario}: {design.samples} random samples (seed {design.seed})\n"
                     + ", ".join(f"{k} ~ {d}" for k, d in design.random.items()), fontsize=9)
    else:
        if not grid_keys:
            raise SweepError("--plot needs a --vary or a --random key")
        x_key, others = grid_keys[0], grid_keys[1:]
        x_values = design.grid[x_key]
        numeric = all(_is_number(v) for v in x_values)
        position = {_canonical(v): (float(v) if numeric else i) for i, v in enumerate(x_values)}
        groups = {}
        for r in rows:
            groups.setdefault(group_label(r, others), []).append(r)
        for ax, m in zip(axes[:, 0], metrics):
            for label, rs in groups.items():
                pts = sorted((position[_canonical(r[x_key])],
                              r[m] if r.get("status") == "ok" and _is_number(r.get(m)) else math.nan) for r in rs)
                ax.plot([p[0] for p in pts], [p[1] for p in pts], marker="o", label=label or None)
            if not any(_is_number(r.get(m)) for r in ok):
                ax.text(0.5, 0.5, f"no values of {m}", transform=ax.transAxes, ha="center", va="center")
            if not numeric:
                ax.set_xticks(range(len(x_values)), [str(v) for v in x_values])
            ax.set_xlabel(x_key)
            ax.set_ylabel(m)
            if others:
                ax.legend(fontsize=7)
            ax.grid(alpha=0.3)
        fig.suptitle(title or f"{design.scenario}: {', '.join(grid_keys)}", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def metric_names() -> tuple[str, ...]:
    return CLOSED_LOOP_KEYS + OPEN_LOOP_KEYS + ("wall_time_s",)


def parse_plot(text: str | None) -> list[str]:
    if not text:
        return []
    names = [m.strip() for m in text.split(",") if m.strip()]
    known = metric_names()
    for m in names:
        if m not in known:
            raise SweepError(f"--plot {m}: not a metric" + nearest(m, known) + f"; metrics: {', '.join(known)}")
    return names


def summary_lines(rows: Sequence[Mapping[str, Any]], metrics: Sequence[str]) -> list[str]:
    """Mean, standard deviation, min and max of each metric over the ok runs."""
    import numpy as np
    lines = []
    for m in metrics:
        vals = np.array([r[m] for r in rows if r.get("status") == "ok" and _is_number(r.get(m))], float)
        if vals.size:
            lines.append(f"  {m:26s} mean {vals.mean():10.4g}  sd {vals.std(ddof=1) if vals.size > 1 else 0.0:10.4g}"
                         f"  min {vals.min():10.4g}  max {vals.max():10.4g}  ({vals.size} runs)")
    return lines


# -- the command line ----------------------------------------------------------------------
def add_parser(subparsers, epilog: str) -> None:
    """The ``sweep`` sub-command of ``python -m master``."""
    p = subparsers.add_parser(
        "sweep", help="run a scenario over a grid or Monte Carlo sample of parameters on Dask",
        epilog=epilog + "; a sweep with failed runs completes and exits 3",
        description="Run a scenario at every point of a parameter grid (--vary) and/or of Monte Carlo "
                    "draws (--random), on a local Dask cluster or a running one. DIR/sweep.csv gets one "
                    "row per run as runs finish; the same command again resumes.")
    p.add_argument("scenario", help="scenario file, or a name in scenarios/ (e.g. linear_depth_change)")
    p.add_argument("--vary", action="append", default=[], metavar="KEY=V1,V2|KEY=start:stop:step",
                   help="vary a parameter or FMU variable (repeatable: the full grid); a range includes "
                        "its stop when on the grid")
    p.add_argument("--random", action="append", default=[], metavar="KEY=normal(MEAN,SD)|uniform(LO,HI)",
                   help="Monte Carlo: draw KEY for each of --samples runs (repeatable)")
    p.add_argument("--samples", type=int, default=0, metavar="N", help="number of Monte Carlo draws")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="seed of the draws (default 0)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="K=V",
                   help="fix a parameter or FMU variable for every run (as run --set)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, metavar="N",
                       help=f"local Dask worker processes (default: one per core, here {default_workers()})")
    where.add_argument("--scheduler", metavar="ADDRESS",
                       help="address of a running Dask scheduler (tcp://host:8786)")
    p.add_argument("--ship-fmus", action="store_true",
                   help="upload the client's built FMUs to every worker (else each worker uses its own)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (an existing sweep resumes)")
    p.add_argument("--keep-runs", action="store_true", help="also write DIR/runs/<run_id>/results.csv, metrics.json")
    p.add_argument("--retry-failed", action="store_true", help="run the failed rows of an earlier sweep again")
    p.add_argument("--plot", metavar="METRIC[,METRIC]", help="write DIR/sweep.png of these metrics")
    p.add_argument("--algorithm", choices=["jacobi", "gauss-seidel"], help="as run --algorithm")
    p.add_argument("--coupling", choices=["midpoint", "zoh"], help="as run --coupling")
    p.add_argument("--step", type=float, help="communication step, s (as run --step)")
    p.add_argument("--adaptive", action="store_true", help="as run --adaptive")
    p.add_argument("--quiet", action="store_true", help="no progress line")
    p.set_defaults(handler=cmd_sweep)


def design_from_args(args) -> Design:
    grid: dict[str, list[Any]] = {}
    for text in args.vary:
        key, values = parse_vary(text)
        if key in grid:
            raise SweepError(f"--vary {key}: given twice")
        grid[key] = values
    random: dict[str, Distribution] = {}
    for text in args.random:
        key, dist = parse_random(text)
        if key in random:
            raise SweepError(f"--random {key}: given twice")
        random[key] = dist
    if args.samples < 0:
        raise SweepError("--samples must be >= 0")
    if args.step is not None and not (args.step > 0 and math.isfinite(args.step)):
        raise SweepError(f"--step {args.step}: must be > 0")
    options = {"algorithm": args.algorithm, "coupling": args.coupling, "step_s": args.step,
               "adaptive": args.adaptive}
    return Design(args.scenario, parse_overrides(args.overrides), grid, random, args.samples, args.seed,
                  {k: v for k, v in options.items() if v not in (None, False)})


def cmd_sweep(args) -> int:
    import signal
    try:
        design = design_from_args(args)
        plot = parse_plot(args.plot)
        if plot and not design.keys:
            raise SweepError("--plot needs a --vary or a --random key")
        if args.workers is not None and args.workers < 1:
            raise SweepError("--workers must be >= 1")
    except SweepError as exc:
        raise UsageError(str(exc)) from None

    def terminate(signum, frame):  # SIGTERM as Ctrl-C: keep every finished row
        raise KeyboardInterrupt
    previous = signal.signal(signal.SIGTERM, terminate)
    try:
        outcome = run_sweep(design, args.out, workers=args.workers, scheduler=args.scheduler,
                            keep_runs=args.keep_runs, retry_failed=args.retry_failed, ship=args.ship_fmus,
                            progress=not args.quiet)
    except SweepError as exc:
        raise UsageError(str(exc)) from None
    finally:
        signal.signal(signal.SIGTERM, previous)
    if plot and outcome.rows and not outcome.interrupted:
        png = plot_sweep(outcome.rows, design, plot, Path(args.out) / PLOT)
        print(f"  plot: {png}")
    print(f"{design.scenario}: {len(outcome.rows)} of {outcome.total} runs, {outcome.ok} ok, "
          f"{outcome.failed} failed; table in {outcome.table}")
    for r in [r for r in outcome.rows if r.get("status") == "failed"][:5]:
        print(f"  failed {r['run_id']} " + " ".join(f"{k}={_cell(r.get(k))}" for k in design.keys)
              + f": {r.get('message')}")
    if design.random and plot:
        print("\n".join(summary_lines(outcome.rows, plot)))
    if outcome.interrupted:
        print("interrupted: every finished run is kept; run the same command again to resume", file=sys.stderr)
        return EXIT_INTERRUPTED
    missing = outcome.total - len(outcome.rows)
    if missing:
        print(f"{missing} runs not done (cancelled by the cluster); run the same command again to resume",
              file=sys.stderr)
    return EXIT_FAILED if outcome.failed or missing else EXIT_OK
