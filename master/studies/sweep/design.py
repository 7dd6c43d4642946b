"""The design of a sweep: ``--vary`` grids, ``--random`` Monte Carlo draws, the
runs they make (:class:`Design`, :class:`Point`) and their run ids."""
from __future__ import annotations

import decimal
import hashlib
import json
import math
import re
from dataclasses import dataclass, field
from typing import Any, Iterable, Mapping

from master.cosim.system import SystemCheckError, model_info
from master.errors import nearest
from master.scenario.document import from_document, value_problems
from master.scenario.expressions import parse_value
from master.scenario.schema import ScenarioError


MAX_RUNS = 1_000_000


class SweepError(ValueError):
    """A malformed ``--vary``/``--random``/``--plot`` or an unusable ``--out`` (exit code 2)."""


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
    if ":" in spec:
        if spec.count(":") != 2 or "," in spec:
            raise SweepError(f"{where}: a range is start:stop:step with a step (e.g. 7:11:1), got {spec.strip()!r}")
        values = parse_range(spec, where)
    else:
        values = [parse_value(v) for v in spec.split(",")]
        if any(v == "" for v in values):
            raise SweepError(f"{where}: empty value in {spec!r}")
    seen = set()
    for v in values:
        c = json.dumps(canonical_value(v), sort_keys=True, default=str)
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


def canonical_value(value: Any) -> Any:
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
        params = {k: canonical_value(v) for k, v in {**self.fixed, **values}.items()}
        options = {k: canonical_value(v) for k, v in self.options.items() if v not in (None, False)}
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


def check_values(scenario, design: Design) -> None:
    """Every value of the design, before anything runs, as ``run --set`` checks it:
    against the scenario's envelope (:mod:`master.scenario.schema`: ``speed_kn`` above
    0 and at most 20 kn, ...) and against the min/max the FMU declares for every
    variable the value ends up in (directly, ``compensator.K2``, or through an
    expression, ``command_speed_kn = "= speed_kn"``).  Each value of a ``--vary`` key
    is checked with the other keys at their first values, each Monte Carlo draw whole;
    raises :class:`SweepError`, one line naming the value and what is allowed."""
    draws = design.draws() if design.random else []
    base = {**design.fixed, **{k: v[0] for k, v in design.grid.items()}, **(draws[0] if draws else {})}
    seen: set[str] = set()
    _check_point(scenario, dict(design.fixed), None, seen)  # --set alone (its message names it)
    for key, values in design.grid.items():
        for v in values:
            _check_point(scenario, {**base, key: v}, f"--vary {key}={v!r}", seen)
    for s, draw in enumerate(draws):
        text = ", ".join(f"{k}={v!r}" for k, v in draw.items())
        _check_point(scenario, {**base, **draw}, f"--random sample {s} ({text})", seen)


def _check_point(scenario, overrides: dict[str, Any], where: str | None, seen: set[str]) -> None:
    """One run's values; ``where`` labels the message (None: the scenario's own)."""
    identity = json.dumps({k: canonical_value(v) for k, v in overrides.items()}, sort_keys=True, default=str)
    if identity in seen:
        return
    seen.add(identity)
    try:
        point = from_document(scenario.document, scenario.path, overrides)
        problems = value_problems(point)
    except ScenarioError as exc:
        problems = [str(exc)]
    if problems and where is None:
        raise SweepError(problems[0])
    if problems:
        raise SweepError(f"{where}: {_plain_problem(problems[0], scenario)}")


def _plain_problem(text: str, scenario) -> str:
    """A scenario's message without the file name and ``--set K`` prefixes that the
    ``--vary`` or ``--random`` label replaces."""
    where = str(scenario.path) if scenario.path else "scenario"
    if text.startswith(where + ": "):
        text = text[len(where) + 2:]
    if text.startswith("--set "):
        text = text.partition(": ")[2] or text
    return text
