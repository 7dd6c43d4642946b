"""Recorded reference values of a run, and the comparison of a new run with them.

A run folder (``results.csv`` and ``metrics.json`` of ``python -m master run``) is
reduced to a compact *reference*, :func:`make_reference`:

* every **continuous** signal of ``results.csv`` at :data:`SAMPLES` evenly spaced record
  rows (the first and the last included), with its scale, the largest ``|value|``
  over the whole run;
* every **discrete** signal (a column whose values are all integers with at most
  :data:`MAX_DISCRETE_LEVELS` levels: switch states, phases, counts such as
  ``zigzag.reversal_count``) as its full list of transitions ``[time_s, value]``;
* every **metric** of ``metrics.json`` (the run description, the wall time and the
  provenance left out, :data:`NON_METRIC_KEYS`), nested values flattened to
  ``key.sub`` and ``key[i]``.

:func:`compare` holds a run against a reference and returns every difference beyond
its tolerance, the largest first, each naming the signal or metric, the time, both
values and the bound:

* continuous signals: ``|new - ref| <= rtol * scale`` (a signal that is exactly 0 over
  the whole run, such as a vertical-plane run's lateral states, must stay exactly 0);
* discrete signals: the same values in the same order, each transition within one
  record interval (an event that moves by one communication step moves its recorded
  transition by at most one record row);
* metrics: integers, booleans, nulls and text exactly; numbers within
  ``rtol * max(1, |ref|)``; event times (:func:`is_event_time`) within one
  communication step more.

The relative tolerance :data:`RTOL` is measured, not guessed:
``python benchmarks/cpu_paths.py`` runs shipped scenarios under every change of the
floating-point paths this machine can make (OpenBLAS core types, numpy's CPU feature
groups, glibc's hardware capabilities, the plant's two backends) and prints the largest
difference each makes; :data:`RTOL` is that times :data:`SAFETY_FACTOR` (see
:data:`MEASURED_RTOL`).
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: keys of metrics.json that describe the run, the machine or the time, not its result
NON_METRIC_KEYS = frozenset({"status", "message", "wall_time_s", "run", "provenance", "reference", "definitions"})
#: continuous signals are recorded at this many evenly spaced record rows
SAMPLES = 41
#: a column of integers with at most this many levels is a discrete signal
MAX_DISCRETE_LEVELS = 16
#: significant digits of the recorded values (their rounding, 5e-14 relative, is far
#: below :data:`RTOL`)
DIGITS = 14

#: the largest relative difference (to the signal's scale; to max(1, |value|) for a
#: metric) that any setting of ``python benchmarks/cpu_paths.py`` made in the eight
#: scenarios it runs, on the machine where it was measured (Intel Xeon with AVX-512, so
#: that every path below it can be switched off): 7.59e-14, ``turn``'s
#: ``compensator.bow_plane_command_deg`` under OPENBLAS_CORETYPE=Sandybridge (Nehalem and
#: Katmai alike; Haswell 5.5e-15; numpy without X86_V4/X86_V3 0; glibc's libm without
#: AVX2 and FMA 2e-16; the plant in plain Python 0; all at once 7.59e-14)
MEASURED_RTOL = 7.6e-14
#: the margin for paths that cannot be made here (other CPUs, other library builds)
SAFETY_FACTOR = 1000.0
#: the relative tolerance of every continuous comparison with recorded data
RTOL = MEASURED_RTOL * SAFETY_FACTOR


def flatten(obj, prefix: str = "") -> dict:
    """Nested dicts and lists as one level: ``{"a": {"b": [1, 2]}}`` ->
    ``{"a.b[0]": 1, "a.b[1]": 2}``; an empty list or dict is kept as it is."""
    if isinstance(obj, dict) and obj:
        out = {}
        for key, value in obj.items():
            out.update(flatten(value, f"{prefix}.{key}" if prefix else str(key)))
        return out
    if isinstance(obj, list) and obj:
        out = {}
        for i, value in enumerate(obj):
            out.update(flatten(value, f"{prefix}[{i}]"))
        return out
    return {prefix: obj}


def metric_values(metrics_doc: dict) -> dict:
    """The metrics part of a ``metrics.json`` document, flattened."""
    return flatten({k: v for k, v in metrics_doc.items() if k not in NON_METRIC_KEYS})


def is_event_time(key: str) -> bool:
    """A metric that is the time of an event (``depth_reached_s``,
    ``reversal_times_s[2]``, ``time_to_arrest_s``): a name ending in ``_s`` that is not
    an integral (``iae_depth_ft_s``) nor a period."""
    base = key.split("[")[0].rsplit(".", 1)[-1]
    return base.endswith("_s") and not base.startswith(("iae_", "ise_", "period"))


@dataclass(frozen=True)
class Run:
    """What a comparison reads of a run folder."""
    names: list[str]
    times: np.ndarray
    data: np.ndarray
    metrics: dict
    step_s: float

    @classmethod
    def read(cls, folder: Path) -> "Run":
        folder = Path(folder)
        with open(folder / "results.csv", encoding="utf-8") as fh:
            header = fh.readline().rstrip("\n").split(",")
        table = np.loadtxt(folder / "results.csv", delimiter=",", skiprows=1, ndmin=2)
        doc = json.loads((folder / "metrics.json").read_text(encoding="utf-8"))
        names = [h.split(" [")[0] for h in header[1:]]
        return cls(names, table[:, 0], table[:, 1:], metric_values(doc), float(doc["run"]["step_s"]))

    @property
    def record_interval_s(self) -> float:
        return float(np.max(np.diff(self.times))) if self.times.size > 1 else 0.0


def _g(x: float) -> float:
    return float(f"{x:.{DIGITS}g}")


def _discrete(column: np.ndarray) -> bool:
    finite = column[np.isfinite(column)]
    return finite.size == column.size and bool(np.all(finite == np.round(finite))) and (
        np.unique(finite).size <= MAX_DISCRETE_LEVELS)


def transitions(times: np.ndarray, column: np.ndarray) -> list[list[float]]:
    """``[[time_s, value], ...]``: the first value and each change of a discrete signal."""
    change = np.flatnonzero(np.diff(column) != 0.0) + 1
    rows = np.concatenate([[0], change])
    return [[float(times[i]), float(column[i])] for i in rows]


def sample_rows(n: int) -> np.ndarray:
    return np.unique(np.linspace(0, n - 1, min(SAMPLES, n)).round().astype(int))


def make_reference(folder: Path) -> dict:
    """The reference values of the run in ``folder`` (module doc)."""
    run = Run.read(folder)
    rows = sample_rows(run.times.size)
    continuous, scale, discrete = {}, {}, {}
    for j, name in enumerate(run.names):
        column = run.data[:, j]
        if _discrete(column):
            discrete[name] = transitions(run.times, column)
        else:
            continuous[name] = [_g(v) for v in column[rows].tolist()]
            scale[name] = _g(float(np.nanmax(np.abs(column))))
    return {
        "step_s": run.step_s,
        "record_interval_s": run.record_interval_s,
        "rows": int(run.times.size),
        "end_time_s": float(run.times[-1]),
        "sample_times_s": [float(run.times[i]) for i in rows],
        "scale": scale,
        "continuous": continuous,
        "discrete": discrete,
        "metrics": {k: (_g(v) if isinstance(v, float) and math.isfinite(v) else v)
                    for k, v in run.metrics.items()},
    }


@dataclass(frozen=True)
class Difference:
    """One value beyond its tolerance: ``excess`` is |new - ref| over the bound
    (inf for a value that must be exact, or a missing one)."""
    what: str
    where: str
    recorded: object
    now: object
    bound: float
    excess: float

    def __str__(self) -> str:
        bound = "exact" if self.bound == 0.0 else f"bound {self.bound:.3g}"
        return f"{self.what} at {self.where}: recorded {self.recorded!r}, now {self.now!r} ({bound})"


def _excess(now: float, ref: float, bound: float) -> float:
    if not (math.isfinite(now) and math.isfinite(ref)):
        return 0.0 if (now == ref or (math.isnan(now) and math.isnan(ref))) else math.inf
    diff = abs(now - ref)
    if bound == 0.0:
        return 0.0 if diff == 0.0 else math.inf
    return diff / bound


def compare(folder: Path, ref: dict, rtol: float = RTOL) -> list[Difference]:
    """Every value of the run in ``folder`` beyond its tolerance against ``ref``, the
    largest excess first (empty: the run agrees)."""
    run = Run.read(folder)
    out: list[Difference] = []
    if run.times.size != ref["rows"] or run.times[-1] != ref["end_time_s"]:
        out.append(Difference("record grid", "end", f"{ref['rows']} rows to {ref['end_time_s']} s",
                              f"{run.times.size} rows to {run.times[-1]} s", 0.0, math.inf))
        return out
    index = {name: j for j, name in enumerate(run.names)}
    expected = set(ref["continuous"]) | set(ref["discrete"])
    for name in sorted(expected ^ set(index)):
        out.append(Difference(f"signal {name}", "header", name in expected, name in index, 0.0, math.inf))
    rows = sample_rows(run.times.size)
    for name, values in ref["continuous"].items():
        if name not in index:
            continue
        bound = rtol * ref["scale"][name]
        column = run.data[rows, index[name]]
        excess = [_excess(now, r, bound) for now, r in zip(column.tolist(), values)]
        k = int(np.argmax(excess))
        if excess[k] > 1.0:
            out.append(Difference(f"signal {name}", f"t = {ref['sample_times_s'][k]} s", values[k],
                                  float(column[k]), bound, excess[k]))
    window = max(ref["record_interval_s"], ref["step_s"]) * (1.0 + 1e-9)
    for name, changes in ref["discrete"].items():
        if name not in index:
            continue
        now = transitions(run.times, run.data[:, index[name]])
        if [v for _, v in now] != [v for _, v in changes]:
            out.append(Difference(f"signal {name}", "its transitions", changes, now, 0.0, math.inf))
            continue
        shift = [abs(a[0] - b[0]) for a, b in zip(now, changes)]
        k = int(np.argmax(shift)) if shift else 0
        if shift and shift[k] > window:
            out.append(Difference(f"signal {name}", f"transition {k} to {changes[k][1]!r}", changes[k][0],
                                  now[k][0], window, shift[k] / window))
    for key in sorted(set(ref["metrics"]) | set(run.metrics)):
        r, now = ref["metrics"].get(key, "<absent>"), run.metrics.get(key, "<absent>")
        if isinstance(r, float) and isinstance(now, float):
            bound = rtol * max(1.0, abs(r)) + (ref["step_s"] if is_event_time(key) else 0.0)
            e = _excess(now, r, bound)
        else:
            e = 0.0 if (r == now and type(r) is type(now)) else math.inf
            bound = 0.0
        if e > 1.0:
            out.append(Difference(f"metric {key}", "metrics.json", r, now, bound, e))
    return sorted(out, key=lambda d: -d.excess)


def largest_relative_difference(a: Path, b: Path) -> tuple[float, str]:
    """The largest difference between two run folders of one scenario, relative to each
    signal's scale (to max(1, |value|) for a metric), over every record row and metric,
    and where it is: the measure of ``benchmarks/cpu_paths.py``."""
    ra, rb = Run.read(a), Run.read(b)
    if ra.names != rb.names or ra.times.shape != rb.times.shape:
        return math.inf, "the two runs have different signals or record grids"
    worst, where = 0.0, "nowhere"
    for j, name in enumerate(ra.names):
        x, y = ra.data[:, j], rb.data[:, j]
        scale = float(np.nanmax(np.abs(x)))
        d = np.abs(x - y)
        d[np.isnan(x) & np.isnan(y)] = 0.0
        if not d.size or not np.nanmax(d) > 0.0:
            continue
        rel = float(np.nanmax(d)) / scale if scale > 0 else math.inf
        if rel > worst:
            i = int(np.nanargmax(d))
            worst, where = rel, f"signal {name} at t = {ra.times[i]} s"
    for key, va in ra.metrics.items():
        vb = rb.metrics.get(key)
        if isinstance(va, float) and isinstance(vb, float) and math.isfinite(va) and math.isfinite(vb):
            rel = abs(va - vb) / max(1.0, abs(va))
            if rel > worst:
                worst, where = rel, f"metric {key}"
        elif va != vb:
            return math.inf, f"metric {key}: {va!r} against {vb!r}"
    return worst, where
