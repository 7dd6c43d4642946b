"""Scenario files: TOML documents naming the units, the wiring, the external
signals and the run settings, with named parameters that ``--set`` overrides.

Format (see ``scenarios/depth_change.toml``)::

    name = "depth_change"                  # default: the file name
    description = "..."

    [parameters]                           # named, overridable: --set speed_kn=9
    speed_kn = 11.0
    depth_change_ft = 100.0
    stop_time_s = 400.0                    # run length (required names: stop_time_s, step_s)
    step_s = 0.01                          # communication step

    [simulation]                           # optional
    algorithm = "gauss-seidel"             # or "jacobi"
    record_interval_s = 0.1                # default: 0.1 s (at least one step)
    order = ["plant", ...]                 # optional Gauss-Seidel order
    stop_when = "zigzag.finished"          # optional: end the run once this output is nonzero

    [units.plant]
    fmu = "SubmarinePlant"                 # build/fmus/SubmarinePlant.fmu, or a path "x.fmu"
    parameters = { speed_kn = "= speed_kn", trim_mode = "neutral" }
    start = { }                            # start values of unconnected inputs

    [connections]                          # target input = source output
    "compensator.depth_ft" = "plant.depth_ft"

    [signals."compensator.ordered_depth_ft"]   # external inputs (master.signals)
    kind = "step"
    time_s = 0.0
    initial = "= initial_depth_ft"
    final = "= initial_depth_ft + depth_change_ft"

    [metrics]                              # which signals the metrics read (master.metrics)
    kind = "closed_loop"                   # or "open_loop"
    command_speed_kn = "= speed_kn"

A string value that starts with ``=`` is an expression over the parameters
(numbers, strings, + - * / ** % on numbers, comparisons, ``and``/``or``/``not``,
``x if c else y``, and abs, min, max, sqrt, sin, cos, radians, degrees).
Parameters may themselves be expressions of the parameters above them.

Overrides (``--set``): ``NAME=VALUE`` sets a parameter; ``unit.variable=VALUE``
sets an FMU parameter (or an input's start value) after the expressions are
resolved.  VALUE is read as a TOML value; a bare word is taken as a string.

Everything is validated before anything runs, against :mod:`master.schema` (the
keys of every table, the envelope of the named parameters, the limits of a run)
and, in :func:`build_system`, against each FMU's model description.
"""
from __future__ import annotations

import copy
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping

from master.cosim.signals import Signal, SignalError, make_signal
from master.cosim.system import System, SystemCheckError, model_info, range_problem, range_text
from master.errors import nearest
from master.scenario.expressions import misspelt_definition, names_in, parse_overrides, references, resolve
from master.scenario.schema import (
    ALGORITHMS, COUPLINGS, METRIC_KEYS, SCENARIO_KINDS, SIMULATION_KEYS, TOP_KEYS, UNIT_KEYS, ScenarioError, binary_problems,
    check_choice, check_envelope, check_metrics, check_name, check_number, check_parameter, check_recording, check_sampling,
    check_timing, check_variable_value, fmu_value_problems, unknown_keys, PARAMETER_CHOICES, PARAMETER_RANGES)

ROOT = Path(__file__).resolve().parent.parent.parent  #: the checkout (scenarios/, build/fmus/)


def fmu_dir() -> Path:
    """Where model names are looked up: ``$SUBPILOT_FMU_DIR`` or ``build/fmus``."""
    return Path(os.environ.get("SUBPILOT_FMU_DIR", ROOT / "build" / "fmus"))


# -- the resolved scenario ----------------------------------------------------------------
@dataclass
class UnitSpec:
    name: str
    fmu: Path
    parameters: dict[str, Any]
    start: dict[str, float]


@dataclass
class Scenario:
    """A scenario with every expression resolved and every override applied.

    ``document`` is the file as read; :meth:`override` re-resolves it with more
    overrides (scenarios are values: overriding returns a new one)."""

    name: str
    path: Path | None
    description: str
    parameters: dict[str, Any]
    units: dict[str, UnitSpec]
    connections: list[tuple[str, str]]  #: (source output, target input)
    signals: dict[str, Signal]
    signal_specs: dict[str, dict[str, Any]]
    stop_time_s: float
    step_s: float
    start_time_s: float
    algorithm: str
    record_interval_s: float
    coupling: str
    order: list[str] | None
    metrics: dict[str, Any]
    #: 'unit.output' that ends the run once it is nonzero (None: the run goes to stop_time_s)
    stop_when: str | None = None
    document: dict[str, Any] = field(repr=False, default_factory=dict)
    overrides: dict[str, Any] = field(default_factory=dict)
    #: one line each, for the user: a parameter no expression uses
    warnings: list[str] = field(default_factory=list)

    def override(self, items: Iterable[str] | Mapping[str, Any] | None = None, **kwargs: Any) -> "Scenario":
        """A new scenario with more overrides (``--set`` strings or keywords)."""
        more = dict(self.overrides)
        more.update(parse_overrides(items))
        more.update(kwargs)
        return from_document(self.document, self.path, more)

    def resolved(self) -> dict[str, Any]:
        """JSON-friendly description of what runs (for provenance)."""
        return {
            "name": self.name, "file": str(self.path) if self.path else None,
            "parameters": self.parameters, "overrides": self.overrides,
            "stop_time_s": self.stop_time_s, "step_s": self.step_s, "algorithm": self.algorithm,
            "coupling": self.coupling, "record_interval_s": self.record_interval_s,
            "units": {n: {"fmu": u.fmu.name, "parameters": u.parameters, "start": u.start}
                      for n, u in self.units.items()},
            "connections": [[s, t] for s, t in self.connections],
            **({"stop_when": self.stop_when} if self.stop_when else {}),
            "signals": self.signal_specs, "metrics": self.metrics,
        }


def _fmu_path(fmu: Any, path: Path | None, where: str) -> Path:
    if not isinstance(fmu, str) or not fmu.strip() or "\0" in fmu:
        raise ScenarioError(f"{where}: fmu = {fmu!r}; allowed: a model name in {fmu_dir()} "
                            "(e.g. \"SubmarinePlant\") or a path to a .fmu file")
    if fmu.endswith(".fmu"):
        fp = Path(fmu)
        if not fp.is_absolute() and path is not None:
            fp = path.parent / fp
        return fp
    if "/" in fmu or "\\" in fmu:
        raise ScenarioError(f"{where}: fmu = {fmu!r}: a path must end in .fmu; a model name has no '/'")
    return fmu_dir() / f"{fmu}.fmu"


def _table(doc: Mapping[str, Any], key: str, where: str) -> dict[str, Any]:
    value = doc.get(key, {})
    if not isinstance(value, Mapping):
        raise ScenarioError(f"{where} must be a table, got {value!r}")
    return dict(value)


def from_document(doc: Mapping[str, Any], path: Path | None = None,
                  overrides: Mapping[str, Any] | None = None) -> Scenario:
    """Validate and resolve a parsed scenario document (see :mod:`master.schema`
    for what is valid)."""
    where = str(path) if path else "scenario"
    overrides = dict(overrides or {})
    if not isinstance(doc, Mapping):
        raise ScenarioError(f"{where}: a scenario is a TOML table")
    unknown_keys(doc, TOP_KEYS, where)
    for key in ("parameters", "simulation", "units", "connections", "signals", "metrics"):
        if key in doc and not isinstance(doc[key], Mapping):
            raise ScenarioError(f"{where}: [{key}] must be a table, got {doc[key]!r}")
    name = check_name(doc["name"], where) if "name" in doc else (path.stem if path else "scenario")
    description = doc.get("description", "")
    if not isinstance(description, str):
        raise ScenarioError(f"{where}: description = {description!r}; allowed: a string")
    if "kind" in doc and doc["kind"] not in SCENARIO_KINDS:
        raise ScenarioError(f"{where}: kind = {doc['kind']!r}; allowed: {', '.join(SCENARIO_KINDS)}"
                            + nearest(str(doc["kind"]), SCENARIO_KINDS))

    refs = _references(doc, overrides)
    params = _parameters(doc, overrides, where, refs)
    start_t, rec, algorithm, coupling, order, stop_when = _simulation(doc, params, where)
    stop, step = params["stop_time_s"], params["step_s"]
    units = _units(doc, path, params, where)
    _override_variables(units, {k: v for k, v in overrides.items() if "." in k}, params, where)
    connections = []
    for target, source in _table(doc, "connections", f"{where}: [connections]").items():
        if not isinstance(source, str):
            raise ScenarioError(f"{where}: [connections] {target!r} must name a source 'unit.output', "
                                f"got {source!r}")
        connections.append((source, target))
    signals, specs = _signals(doc, params, step, where)
    metrics = _table(doc, "metrics", f"{where}: [metrics]")
    unknown_keys(metrics, METRIC_KEYS, f"{where}: [metrics]")
    metrics = resolve(metrics, params, f"{where}: [metrics]")
    check_metrics(metrics, units, where)

    return Scenario(name=str(name), path=path, description=description,
                    parameters=params, units=units, connections=connections, signals=signals,
                    signal_specs=specs, stop_time_s=float(stop), step_s=float(step),
                    start_time_s=float(start_t), algorithm=algorithm, record_interval_s=float(rec), coupling=coupling,
                    order=order, metrics=metrics, stop_when=stop_when,
                    document=copy.deepcopy(dict(doc)), overrides=overrides,
                    warnings=[f"{where}: [parameters] {k} is defined but no expression uses it (a --set {k} "
                              "changes nothing)" for k in _table(doc, "parameters", where)
                              if k not in refs and k not in READ_BY_THE_MASTER])


#: parameters the master reads itself (used without an expression)
READ_BY_THE_MASTER = ("stop_time_s", "step_s")
#: the tables whose "= expr" values refer to parameters
EXPRESSION_TABLES = ("parameters", "simulation", "units", "signals", "metrics")


def _references(doc: Mapping[str, Any], overrides: Mapping[str, Any]) -> dict[str, list[str]]:
    """name -> where an expression of the file (or of a ``--set`` value) refers to it."""
    refs = references({k: doc[k] for k in EXPRESSION_TABLES if isinstance(doc.get(k), Mapping)})
    for k, v in overrides.items():
        if isinstance(v, str) and v.startswith("="):
            for name in sorted(names_in(v[1:])):
                refs.setdefault(name, []).append(f"--set {k}")
    return refs


def _misspelt(name: str, raw_params: Mapping[str, Any], refs: Mapping[str, list[str]]) -> str | None:
    """The parameter of the file that is probably a misspelling of ``name``
    (:func:`master.scenario.expressions.misspelt_definition`)."""
    return misspelt_definition(name, raw_params, set(refs) | set(READ_BY_THE_MASTER),
                               set(PARAMETER_RANGES) | set(PARAMETER_CHOICES))


def _check_references(raw_params: Mapping[str, Any], refs: Mapping[str, list[str]], where: str) -> None:
    """A name the expressions refer to that is not defined, when a parameter that no
    expression uses is its likely misspelling: the hint names that parameter and
    points to the name the expressions use (the other way round, an expression's
    misspelt name, :func:`master.scenario.expressions.evaluate` reports)."""
    for name, places in refs.items():
        if name in raw_params:
            continue
        wrong = _misspelt(name, raw_params, refs)
        if wrong is not None:
            more = f" and {len(places) - 1} more refer" if len(places) > 1 else " refers"
            raise ScenarioError(f"{where}: [parameters] {wrong!r} is defined but no expression uses it (did you "
                                f"mean {name!r}?); {places[0]}{more} to {name!r}, which is not defined")


def _parameters(doc: Mapping[str, Any], overrides: Mapping[str, Any], where: str,
                refs: Mapping[str, list[str]]) -> dict[str, Any]:
    """[parameters], in file order, each may use the ones above; overrides replace."""
    raw_params = dict(doc.get("parameters", {}))
    raw_params.setdefault("stop_time_s", 400.0)
    raw_params.setdefault("step_s", 0.01)
    for k, v in overrides.items():
        if not isinstance(k, str) or not k:
            raise ScenarioError(f"--set {k!r}: expected NAME=VALUE or instance.variable=VALUE")
    _check_references(raw_params, refs, where)
    param_over = {k: v for k, v in overrides.items() if "." not in k}
    for k, v in param_over.items():
        if k not in raw_params:
            wrong = _misspelt(k, raw_params, refs)
            if wrong is not None:
                raise ScenarioError(f"{where}: --set {k}: no such parameter; [parameters] {wrong!r} is defined but "
                                    f"no expression uses it (did you mean {k!r}?)")
            raise ScenarioError(f"{where}: --set {k}: no such parameter" + nearest(k, raw_params)
                                + f"; parameters: {', '.join(raw_params)}")
        default = raw_params[k]
        if isinstance(default, str) and default.startswith("="):
            pass
        elif isinstance(default, bool) != isinstance(v, bool) or \
                (isinstance(default, (int, float)) and not isinstance(v, (int, float))) or \
                (isinstance(default, str) and not isinstance(v, str)):
            raise ScenarioError(f"{where}: --set {k}={v!r}: expected a value like {default!r}")
        raw_params[k] = v
    params: dict[str, Any] = {}
    for k, v in raw_params.items():
        if not k.isidentifier():
            raise ScenarioError(f"{where}: [parameters] name {k!r} must be an identifier (letters, digits, _)")
        pw = f"{where}: [parameters]" if k not in param_over else f"{where}: --set {k}"
        val = resolve(v, params, pw + f" {k}")
        check_parameter(k, val, pw)
        if isinstance(val, int) and not isinstance(val, bool):
            val = float(val)
        params[k] = val
    check_envelope(params, where)
    return params


def _simulation(doc: Mapping[str, Any], params: Mapping[str, Any], where: str) -> tuple:
    """[simulation]: (start time, record interval, algorithm, coupling, order, stop_when)."""
    sim = _table(doc, "simulation", f"{where}: [simulation]")
    unknown_keys(sim, SIMULATION_KEYS, f"{where}: [simulation]")
    sim = resolve(sim, params, f"{where}: [simulation]")
    stop = params["stop_time_s"]
    step = params["step_s"]
    start_t = sim.get("start_time_s", 0.0)
    n_steps = check_timing(start_t, stop, step, where)
    algorithm = check_choice("algorithm", sim.get("algorithm", "gauss-seidel"), ALGORITHMS, f"{where}: [simulation] ")
    coupling = check_choice("coupling", sim.get("coupling", "midpoint"), COUPLINGS, f"{where}: [simulation] ")
    rec = sim.get("record_interval_s", max(step, 0.1))
    check_recording(rec, step, n_steps, where)
    order = sim.get("order")
    if order is not None and (not isinstance(order, list) or not all(isinstance(x, str) for x in order)):
        raise ScenarioError(f"{where}: [simulation] order = {order!r}; allowed: a list of unit names")
    stop_when = sim.get("stop_when")
    if stop_when is not None and (not isinstance(stop_when, str) or stop_when.count(".") != 1
                                  or not all(part.isidentifier() for part in stop_when.split("."))):
        raise ScenarioError(f"{where}: [simulation] stop_when = {stop_when!r}; allowed: a unit's output "
                            f"'unit.output' (the run ends once it is nonzero)")
    return start_t, rec, algorithm, coupling, order, stop_when


def _units(doc: Mapping[str, Any], path: Path | None, params: Mapping[str, Any], where: str) -> dict[str, UnitSpec]:
    """[units.<name>]: each unit's FMU, parameters and start values."""
    units_doc = _table(doc, "units", f"{where}: [units]")
    if not units_doc:
        raise ScenarioError(f"{where}: no [units.<name>] tables")
    units: dict[str, UnitSpec] = {}
    for uname, udoc in units_doc.items():
        uw = f"{where}: [units.{uname}]"
        if not isinstance(udoc, Mapping):
            raise ScenarioError(f"{uw} must be a table, got {udoc!r}")
        if not uname.isidentifier():
            raise ScenarioError(f"{uw}: instance name must be an identifier (letters, digits, _)")
        unknown_keys(udoc, UNIT_KEYS, uw)
        fp = _fmu_path(udoc.get("fmu"), path, uw)
        uparams = resolve(_table(udoc, "parameters", f"{uw} parameters"), params, f"{uw} parameters")
        ustart = resolve(_table(udoc, "start", f"{uw} start"), params, f"{uw} start")
        for kind, table in (("parameters", uparams), ("start", ustart)):
            for k, v in table.items():
                check_variable_value(k, v, f"{uw} {kind}")
        for k, v in ustart.items():
            check_number(k, v, f"{uw} start")  # inputs are Real
        units[uname] = UnitSpec(uname, fp, uparams, ustart)
    return units


def _override_variables(units: dict[str, UnitSpec], var_over: Mapping[str, Any], params: Mapping[str, Any],
                        where: str) -> None:
    """``--set instance.variable=VALUE``: a start value or a parameter of a unit."""
    for k, v in var_over.items():
        uname, _, var = k.partition(".")
        if uname not in units:
            raise ScenarioError(f"{where}: --set {k}: unknown unit instance {uname!r}" + nearest(uname, units)
                                + f"; units: {', '.join(units)}")
        if not var:
            raise ScenarioError(f"--set {k}: expected instance.variable=VALUE")
        v = resolve(v, params, f"--set {k}")  # "= expr" as in the file
        check_variable_value(var, v, f"--set {k}")
        if var in units[uname].start:
            check_number(var, v, f"--set {k}")
            units[uname].start[var] = v
        else:
            units[uname].parameters[var] = v  # checked against the FMU by build_system



def _signals(doc: Mapping[str, Any], params: Mapping[str, Any], step: float, where: str) -> tuple[dict, dict]:
    """[signals."unit.input"]: the external signals and their resolved specs."""
    signals: dict[str, Signal] = {}
    specs: dict[str, dict[str, Any]] = {}
    for target, sdoc in _table(doc, "signals", f"{where}: [signals]").items():
        sw = f"{where}: [signals.\"{target}\"]"
        if not isinstance(sdoc, Mapping):
            raise ScenarioError(f"{sw} must be a table, got {sdoc!r}")
        spec = resolve(dict(sdoc), params, sw)
        try:
            signals[target] = make_signal(spec, sw)
        except SignalError as exc:
            raise ScenarioError(str(exc)) from None
        specs[target] = spec
    check_sampling(signals, step, where)

    return signals, specs


def build_system(scenario: Scenario) -> System:
    """The :class:`master.system.System` a scenario describes, checked before
    anything runs: every unit's parameter and start values against its model
    description (:func:`master.schema.fmu_value_problems`), that it has a binary for
    this platform, then the connection graph (:meth:`master.system.System.check`).
    Raises :class:`master.system.SystemCheckError` naming the scenario file and
    every problem."""
    where = str(scenario.path) if scenario.path else "scenario"

    def fail(problems):
        err = SystemCheckError(problems)
        err.args = (f"{where}: {err.args[0]}",)
        return err

    s = System()
    for u in scenario.units.values():
        s.add_unit(u.name, u.fmu, u.parameters, u.start)
    for source, target in scenario.connections:
        s.connect(source, target)
    for target in scenario.signals:
        s.drive(target)
    s.order_hint = scenario.order
    problems: list[str] = []
    if scenario.stop_when:
        problems += stop_when_problems(scenario.stop_when, scenario.units)
    for u in scenario.units.values():
        try:
            info = model_info(u.fmu)
        except (FileNotFoundError, ValueError, OSError) as exc:
            hint = ""
            if isinstance(exc, FileNotFoundError) and Path(u.fmu).parent == fmu_dir():
                models = sorted(f.stem for f in fmu_dir().glob("*.fmu"))
                hint = nearest(Path(u.fmu).stem, models) + (f"; models in {fmu_dir()}: {', '.join(models)}"
                                                          if models else f"; build them: python build.py")
            problems.append(f"unit '{u.name}': {exc}{hint}")
            continue
        problems += unit_value_problems(scenario, u, info)
        problems += binary_problems(u.name, info)
    if problems:
        raise fail(problems)
    try:
        return s.check()
    except SystemCheckError as exc:
        raise fail(exc.problems) from None


def unit_value_problems(scenario: Scenario, u: UnitSpec, info) -> list[str]:
    """The problems of one unit's parameter and start values against its model
    description (``info``): type, choices, then the min/max it declares; each
    names where the value came from (``--set`` or the file's table)."""
    def label(kind, name, value, unit=u.name):
        key = f"{unit}.{name}"
        if key in scenario.overrides:
            return f"--set {key}={value!r}"
        return f"[units.{unit}] {kind}.{name}"
    return fmu_value_problems(u.name, info, u.parameters, u.start, label) \
        or range_problems(u.name, info, u.parameters, u.start, label)


def value_problems(scenario: Scenario) -> list[str]:
    """:func:`unit_value_problems` of every unit whose FMU is at hand (a unit
    whose FMU is not is left to :func:`build_system`, or to the worker that has it)."""
    problems: list[str] = []
    for u in scenario.units.values():
        try:
            info = model_info(u.fmu) if Path(u.fmu).is_file() else None
        except (ValueError, OSError):  # a corrupt FMU: build_system names it
            info = None
        if info is not None:
            problems += unit_value_problems(scenario, u, info)
    return problems


def stop_when_problems(stop_when: str, units: Mapping[str, UnitSpec]) -> list[str]:
    """[simulation] stop_when: an output of a unit of the scenario."""
    uname, _, var = stop_when.partition(".")
    if uname not in units:
        return [f"[simulation] stop_when = {stop_when!r}: no unit {uname!r}" + nearest(uname, units)]
    try:
        outputs = model_info(units[uname].fmu).outputs
    except (FileNotFoundError, ValueError, OSError):
        return []   # the unit's own problem is reported
    if var not in outputs:
        return [f"[simulation] stop_when = {stop_when!r}: {uname!r} has no output {var!r}" + nearest(var, outputs)
                + f"; outputs: {', '.join(outputs)}"]
    return []


def range_problems(unit: str, info, parameters: Mapping[str, Any], start: Mapping[str, Any], label) -> list[str]:
    """Parameter and start values outside the min/max the unit's model description
    declares (what the FMU itself would refuse), one line each: the value, the
    variable, the allowed range."""
    problems = []
    for kind, table in (("parameters", parameters), ("start", start)):
        for name, value in table.items():
            v = info.variables.get(name)
            if v is not None and range_problem(v, value):
                problems.append(f"{label(kind, name, value)}: '{unit}.{name}' = {value!r} is outside the range "
                                f"its FMU declares; allowed: {range_text(v)}")
    return problems
