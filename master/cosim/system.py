"""A co-simulation *system*: named unit instances and the connections between them.

A :class:`System` is a description, checked before anything runs (it loads model
descriptions, never instances):

* every connection names an existing output of one unit and an existing input of
  another (causality checked), and units are converted where the declared units
  differ (from the FMUs' ``UnitDefinitions`` base units);
* every input is fed by exactly one connection or external signal, or has a
  start value in the scenario, or is an *optional* input (its FMU's model
  description marks it ``<Annotations><Tool name="subpilot"><OptionalInput .../>``):
  an unconnected optional input keeps the value its FMU gives it (its declared
  start value, or what the FMU documents, e.g. the plant's command speed follows
  its parameter); any other unconnected input is an error (a forgotten connection
  must not silently read its start value);
* algebraic loops (a cycle through outputs with direct feedthrough, from the
  ``ModelStructure/Outputs`` dependencies) are errors that name the cycle;
* parameters and start values name existing variables of the right kind.

Every problem found is reported at once in a :class:`SystemCheckError`.

The orders the algorithm needs are derived here too: :meth:`System.propagation_order`
(outputs evaluated after the inputs they depend on) and
:meth:`System.gauss_seidel_order` (the stepping order).
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping

from fmpy import read_model_description

from master.errors import nearest


class SystemCheckError(ValueError):
    """The system is inconsistent; ``problems`` lists every problem found."""

    def __init__(self, problems: Iterable[str]):
        self.problems = list(problems)
        super().__init__("system check failed:\n  - " + "\n  - ".join(self.problems))


@dataclass(frozen=True)
class Variable:
    """One model variable as the model description declares it."""

    name: str
    value_reference: int
    causality: str
    variability: str
    type: str  #: Real, Integer, Boolean, String, Enumeration
    unit: str | None
    start: Any
    description: str = ""
    minimum: float | None = None  #: the model description's min (inclusive), if any
    maximum: float | None = None  #: the model description's max (inclusive), if any
    #: an Integer that stands for a name: the names by value (0, 1, ...), from the
    #: ``<Annotations><Tool name="subpilot"><Choices><Choice value= name=/>`` of its ScalarVariable
    choices: tuple[str, ...] = ()

    def fmu_value(self, value: Any) -> Any:
        """The value to set for ``value``: a choice's Integer for its name, else ``value``."""
        if self.choices and isinstance(value, str):
            return self.choices.index(value)
        return value


@dataclass
class ModelInfo:
    """What the master needs from one FMU's model description."""

    path: str
    model_name: str
    variables: dict[str, Variable]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    #: output -> inputs it depends on directly
    feedthrough: dict[str, tuple[str, ...]]
    #: unit name -> (base-unit exponents, factor, offset)
    unit_definitions: dict[str, tuple[tuple, float, float]]
    can_get_and_set_state: bool
    model_description: Any = field(repr=False, default=None)
    #: inputs the FMU marks optional (they may stay unconnected; see the module docstring)
    optional_inputs: frozenset = frozenset()

    @classmethod
    def read(cls, path: str | os.PathLike) -> "ModelInfo":
        path = str(path)
        if not os.path.isfile(path):
            raise FileNotFoundError(f"FMU not found: {path}")
        try:
            md = read_model_description(path)
        except Exception as exc:
            raise ValueError(f"cannot read the model description of {path}: {exc}") from None
        if md.coSimulation is None:
            raise ValueError(f"{path} is not a co-simulation FMU")
        optional, choices = _our_annotations(path)
        variables: dict[str, Variable] = {}
        for v in md.modelVariables:
            if v.causality == "independent":   # FMI 3.0's time: the master's own clock
                continue
            unit = v.unit or (v.declaredType.unit if v.declaredType is not None else None)
            typ = FMI3_TYPES.get(v.type, v.type)
            variables[v.name] = Variable(v.name, v.valueReference, v.causality, v.variability,
                                         typ, unit, v.start, v.description or "",
                                         *_limits(v), choices.get(v.name, ()) if typ == "Integer" else ())
        inputs = tuple(v.name for v in md.modelVariables if v.causality == "input")
        outputs = tuple(v.name for v in md.modelVariables if v.causality == "output")
        input_set = set(inputs)
        feedthrough = {o: inputs for o in outputs}  # conservative default (FMI 2.0: no attribute)
        for unknown in md.outputs:
            if unknown.dependencies is not None:
                feedthrough[unknown.variable.name] = tuple(
                    d.name for d in unknown.dependencies if d.name in input_set)
        unit_definitions = {}
        for u in md.unitDefinitions:
            b = u.baseUnit
            if b is None:
                continue
            exps = tuple(int(getattr(b, k, 0) or 0) for k in ("kg", "m", "s", "A", "K", "mol", "cd", "rad"))
            unit_definitions[u.name] = (exps, float(b.factor or 1.0), float(b.offset or 0.0))
        return cls(path, md.modelName, variables, inputs, outputs, feedthrough, unit_definitions,
                   bool(md.coSimulation.canGetAndSetFMUstate), md, optional & input_set)


#: an FMI 3.0 variable's type as the master names it (FMI 2.0's): the layers above see one set
FMI3_TYPES = {"Float64": "Real", "Int32": "Integer"}

#: the annotations of a ScalarVariable written by subpilot.fmi_adapter: an optional input,
#: the names of an Integer choice
OPTIONAL_INPUT_TOOL, OPTIONAL_INPUT_TAG, CHOICE_PATH = "subpilot", "OptionalInput", "Choices/Choice"


def _our_annotations(path: str) -> tuple[frozenset, dict[str, tuple[str, ...]]]:
    """The variables whose ScalarVariable carries the optional-input annotation, and
    the names of each Integer choice (variable -> names by value 0, 1, ...)."""
    import zipfile
    from xml.etree import ElementTree
    try:
        with zipfile.ZipFile(path) as z:
            root = ElementTree.fromstring(z.read("modelDescription.xml"))
    except (OSError, KeyError, zipfile.BadZipFile, ElementTree.ParseError):
        return frozenset(), {}
    optional, choices = set(), {}
    fmi3 = root.get("fmiVersion", "").startswith("3.")
    variables = root.find("ModelVariables") if fmi3 else root.iter("ScalarVariable")
    for sv in variables if variables is not None else ():
        tool = sv.find(f"Annotations/Annotation[@type='{OPTIONAL_INPUT_TOOL}']" if fmi3 else
                       f"Annotations/Tool[@name='{OPTIONAL_INPUT_TOOL}']")   # FMI 3.0's form, FMI 2.0's
        if tool is None:
            continue
        if tool.find(OPTIONAL_INPUT_TAG) is not None:
            optional.add(sv.get("name"))
        named = {c.get("value"): c.get("name") for c in tool.findall(CHOICE_PATH)}
        if named and set(named) == {str(k) for k in range(len(named))} and all(named.values()):
            choices[sv.get("name")] = tuple(named[str(k)] for k in range(len(named)))
    return frozenset(optional), choices


_MODEL_CACHE: dict[tuple, ModelInfo] = {}


def model_info(path: str | os.PathLike) -> ModelInfo:
    """:meth:`ModelInfo.read`, cached per file content."""
    p = Path(path).resolve()
    st = p.stat() if p.exists() else None
    key = (str(p), st.st_mtime_ns if st else None, st.st_size if st else None)
    if key not in _MODEL_CACHE:
        _MODEL_CACHE[key] = ModelInfo.read(p)
    return _MODEL_CACHE[key]


@dataclass
class UnitInstance:
    """A named instance of an FMU with its parameters and start values."""

    name: str
    fmu: str
    parameters: dict[str, Any] = field(default_factory=dict)
    start: dict[str, float] = field(default_factory=dict)
    info: ModelInfo | None = field(default=None, repr=False)


@dataclass(frozen=True)
class Connection:
    """``source`` output -> ``target`` input; value converted as
    ``target = factor * source + offset``."""

    source_unit: str
    source_var: str
    target_unit: str
    target_var: str
    factor: float = 1.0
    offset: float = 0.0

    @property
    def source(self) -> str:
        return f"{self.source_unit}.{self.source_var}"

    @property
    def target(self) -> str:
        return f"{self.target_unit}.{self.target_var}"


def unit_conversion(src_unit: str | None, dst_unit: str | None, src_defs: Mapping, dst_defs: Mapping
                    ) -> tuple[float, float] | None:
    """(factor, offset) converting a value in ``src_unit`` to ``dst_unit``; (1, 0)
    when either is undeclared or they are equal; None when incompatible."""
    if not src_unit or not dst_unit or src_unit == dst_unit:
        return 1.0, 0.0
    a = src_defs.get(src_unit)
    b = dst_defs.get(dst_unit)
    if a is None or b is None or a[0] != b[0]:
        return None
    # SI = factor * value + offset
    fa, oa = a[1], a[2]
    fb, ob = b[1], b[2]
    return fa / fb, (oa - ob) / fb


def split_name(qualified: str) -> tuple[str, str]:
    """'unit.variable' -> (unit, variable)."""
    unit, sep, var = qualified.partition(".")
    if not sep or not unit or not var:
        raise ValueError(f"{qualified!r} is not of the form <instance>.<variable>")
    return unit, var


class System:
    """Units, connections and the names of externally driven inputs."""

    def __init__(self) -> None:
        self.units: dict[str, UnitInstance] = {}
        self.connections: list[Connection] = []
        self._raw_connections: list[tuple[str, str]] = []
        #: 'unit.input' names driven by external signals (the scenario's manipulators)
        self.driven: list[str] = []
        self.order_hint: list[str] | None = None
        #: an unconnected input needs a start value in the scenario, not only the
        #: FMU's default (a forgotten connection must not silently read 0)
        self.require_explicit_start = True

    # -- building ---------------------------------------------------------------
    def add_unit(self, name: str, fmu: str | os.PathLike, parameters: Mapping[str, Any] | None = None,
                 start: Mapping[str, float] | None = None) -> UnitInstance:
        if name in self.units:
            raise ValueError(f"duplicate unit instance {name!r}")
        if not name.isidentifier():
            raise ValueError(f"unit instance name {name!r} must be an identifier")
        u = UnitInstance(name, str(fmu), dict(parameters or {}), dict(start or {}))
        self.units[name] = u
        return u

    def connect(self, source: str, target: str) -> None:
        """Connect ``'unit.output'`` to ``'unit.input'`` (checked by :meth:`check`)."""
        self._raw_connections.append((source, target))

    def drive(self, target: str) -> None:
        """Mark ``'unit.input'`` as fed by an external signal."""
        self.driven.append(target)

    # -- checking -----------------------------------------------------------------
    def check(self) -> "System":
        """Load model descriptions and check the whole system; raise
        :class:`SystemCheckError` listing every problem.  Returns self."""
        problems: list[str] = []
        for u in self.units.values():
            try:
                u.info = model_info(u.fmu)
            except (FileNotFoundError, ValueError) as exc:
                problems.append(f"unit '{u.name}': {exc}")
        if problems:
            raise SystemCheckError(problems)

        self._check_values(problems)
        fed = self._check_connections(problems)
        self._check_unconnected(fed, problems)
        if not problems:
            loops = self.algebraic_loops()
            for loop in loops:
                problems.append("algebraic loop: " + " -> ".join(loop + [loop[0]]))
        if self.order_hint is not None:
            unknown = [n for n in self.order_hint if n not in self.units]
            if unknown:
                problems.append(f"order names unknown units {unknown}")
            elif sorted(self.order_hint) != sorted(self.units):
                problems.append(f"order must list every unit once: {sorted(self.units)}")
        if problems:
            raise SystemCheckError(problems)
        return self

    def _check_values(self, problems: list[str]) -> None:
        """Parameters and start values: variables of the FMU, settable, of its type
        and within the min/max its model description declares."""
        for u in self.units.values():
            vars_ = u.info.variables
            for pname, value in u.parameters.items():
                v = vars_.get(pname)
                if v is None:
                    problems.append(f"unit '{u.name}' ({u.info.model_name}) has no variable {pname!r}"
                                    + nearest(pname, [n for n, x in vars_.items() if x.causality == "parameter"]))
                elif v.causality not in ("parameter", "input"):
                    problems.append(f"'{u.name}.{pname}' is an {v.causality}, not a parameter; it cannot be set")
                else:
                    err = _type_problem(v, value) or range_problem(v, value)
                    if err:
                        problems.append(f"'{u.name}.{pname}': {err}")
            for sname, value in u.start.items():
                v = vars_.get(sname)
                if v is None or v.causality != "input":
                    problems.append(f"start value for '{u.name}.{sname}': not an input of {u.info.model_name}"
                                    + nearest(sname, u.info.inputs))
                elif range_problem(v, value):
                    problems.append(f"start value for '{u.name}.{sname}': {range_problem(v, value)}")

    def _check_connections(self, problems: list[str]) -> dict[str, str]:
        """The connections and the external signals' targets; returns what feeds
        each input."""
        self.connections = []
        fed: dict[str, str] = {}
        for source, target in self._raw_connections:
            c = self._check_connection(source, target, problems)
            if c is None:
                continue
            if c.target in fed:
                problems.append(f"input '{c.target}' is fed twice: by {fed[c.target]} and by {c.source}")
            fed[c.target] = c.source
            self.connections.append(c)
        for target in self.driven:
            try:
                uname, var = split_name(target)
            except ValueError as exc:
                problems.append(f"signal target: {exc}")
                continue
            v = self._lookup(uname, var, problems, "signal target")
            if v is None:
                continue
            if v.causality != "input":
                problems.append(f"signal target '{target}' is an {v.causality}; signals drive inputs")
                continue
            if target in fed:
                problems.append(f"input '{target}' is fed twice: by {fed[target]} and by an external signal")
            fed[target] = "signal"
        return fed

    def _check_unconnected(self, fed: dict[str, str], problems: list[str]) -> None:
        for u in self.units.values():
            for name in u.info.inputs:
                q = f"{u.name}.{name}"
                if q in fed or name in u.start or name in u.parameters or name in u.info.optional_inputs:
                    continue
                if self.require_explicit_start or u.info.variables[name].start is None:
                    problems.append(f"input '{q}' is not connected, not driven and has no start value "
                                    f"(give one in [units.{u.name}.start])")

    def _lookup(self, uname: str, var: str, problems: list[str], what: str) -> Variable | None:
        u = self.units.get(uname)
        if u is None:
            problems.append(f"{what}: unknown unit instance {uname!r}" + nearest(uname, self.units))
            return None
        v = u.info.variables.get(var)
        if v is None:
            problems.append(f"{what}: unit '{uname}' ({u.info.model_name}) has no variable {var!r}"
                            + nearest(var, u.info.variables))
        return v

    def _check_connection(self, source: str, target: str, problems: list[str]) -> Connection | None:
        try:
            su, sv = split_name(source)
            tu, tv = split_name(target)
        except ValueError as exc:
            problems.append(f"connection {source} -> {target}: {exc}")
            return None
        a = self._lookup(su, sv, problems, f"connection {source} -> {target}")
        b = self._lookup(tu, tv, problems, f"connection {source} -> {target}")
        if a is None or b is None:
            return None
        bad = False
        if a.causality != "output":
            problems.append(f"connection {source} -> {target}: source is an {a.causality}, not an output")
            bad = True
        if b.causality != "input":
            problems.append(f"connection {source} -> {target}: target is an {b.causality}, not an input")
            bad = True
        if a.type != "Real" or b.type != "Real":
            problems.append(f"connection {source} -> {target}: only Real connections are supported "
                            f"({a.type} -> {b.type})")
            bad = True
        if bad:
            return None
        conv = unit_conversion(a.unit, b.unit, self.units[su].info.unit_definitions,
                               self.units[tu].info.unit_definitions)
        if conv is None:
            problems.append(f"connection {source} -> {target}: incompatible units {a.unit} -> {b.unit}")
            return None
        return Connection(su, sv, tu, tv, conv[0], conv[1])

    # -- graph ------------------------------------------------------------------------
    def _variable_graph(self) -> dict[str, list[str]]:
        g: dict[str, list[str]] = {}
        for c in self.connections:
            g.setdefault(c.source, []).append(c.target)
        for u in self.units.values():
            for out, ins in u.info.feedthrough.items():
                for i in ins:
                    g.setdefault(f"{u.name}.{i}", []).append(f"{u.name}.{out}")
        return g

    def algebraic_loops(self) -> list[list[str]]:
        """Cycles through direct feedthrough, as lists of variable names."""
        g = self._variable_graph()
        return [_cycle_in(scc, g) for scc in _sccs(g) if len(scc) > 1 or scc[0] in g.get(scc[0], ())]

    def _declared_order(self) -> list[str]:
        return list(self.order_hint) if self.order_hint else list(self.units)

    def feedthrough_edges(self) -> set[tuple[str, str]]:
        """(source unit, target unit) where the target's input feeds an output directly."""
        edges = set()
        for c in self.connections:
            ft = self.units[c.target_unit].info.feedthrough
            if c.source_unit != c.target_unit and any(c.target_var in ins for ins in ft.values()):
                edges.add((c.source_unit, c.target_unit))
        return edges

    def propagation_order(self) -> list[str]:
        """Units in an order where each unit comes after the units whose outputs
        feed its direct-feedthrough inputs (declaration order breaks ties)."""
        return _toposort(self._declared_order(), self.feedthrough_edges(), strict=True)

    def gauss_seidel_order(self) -> list[str]:
        """Stepping order for Gauss-Seidel: a topological order of all connections,
        cycles broken at a unit without direct feedthrough (the first declared)."""
        if self.order_hint:
            return list(self.order_hint)
        edges = {(c.source_unit, c.target_unit) for c in self.connections if c.source_unit != c.target_unit}
        return _toposort(self._declared_order(), edges, strict=False,
                         breakable=[n for n in self._declared_order()
                                    if not any(self.units[n].info.feedthrough.values())])


def _limits(v) -> tuple[float | None, float | None]:
    """(min, max) of an fmpy ScalarVariable (its own, else its declared type's), as
    numbers; None where not declared (or not a number)."""
    out = []
    for attr in ("min", "max"):
        text = getattr(v, attr, None)
        if text is None and v.declaredType is not None:
            text = getattr(v.declaredType, attr, None)
        try:
            out.append(float(text) if text is not None else None)
        except (TypeError, ValueError):
            out.append(None)
    return out[0], out[1]


def range_text(v: Variable) -> str:
    """The range a variable's model description allows, as text (``[0, inf)``)."""
    low = "-inf" if v.minimum is None else f"{v.minimum:g}"
    high = "inf" if v.maximum is None else f"{v.maximum:g}"
    return f"{'(' if v.minimum is None else '['}{low}, {high}{')' if v.maximum is None else ']'}"


def range_problem(v: Variable, value: Any) -> str | None:
    """Why ``value`` is outside the min/max the FMU declares for ``v`` (None if
    inside, if none is declared, or if it is not a number)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or value != value:
        return None
    if (v.minimum is not None and value < v.minimum) or (v.maximum is not None and value > v.maximum):
        return f"{value!r} is outside the range its FMU declares; allowed: {range_text(v)}"
    return None


def _type_problem(v: Variable, value: Any) -> str | None:
    if v.type == "Real":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return f"expects a number, got {value!r}"
    elif v.choices and isinstance(value, str):
        if value not in v.choices:
            return f"expects one of {', '.join(v.choices)}, got {value!r}"
    elif v.type in ("Integer", "Enumeration"):
        if isinstance(value, bool) or not isinstance(value, int):
            return f"expects an integer, got {value!r}"
    elif v.type == "Boolean":
        if not isinstance(value, bool):
            return f"expects true or false, got {value!r}"
    elif v.type == "String":
        if not isinstance(value, str):
            return f"expects a string, got {value!r}"
    return None


def _toposort(nodes: list[str], edges: set[tuple[str, str]], strict: bool,
              breakable: list[str] | None = None) -> list[str]:
    """Kahn's algorithm, ties broken by ``nodes`` order; when stuck on a cycle and
    not ``strict``, the first remaining node of ``breakable`` (else of ``nodes``)
    is taken next, its incoming edges from the cycle becoming delayed."""
    preds = {n: set() for n in nodes}
    for a, b in edges:
        if a != b:
            preds[b].add(a)
    done: list[str] = []
    remaining = list(nodes)
    while remaining:
        ready = [n for n in remaining if not (preds[n] - set(done))]
        if not ready:
            if strict:
                raise SystemCheckError([f"feedthrough cycle between units {remaining} (no variable-level "
                                        "algebraic loop, but the exchange cannot be ordered per unit)"])
            ready = [n for n in (breakable or []) if n in remaining] or remaining
        done.append(ready[0])
        remaining.remove(ready[0])
    return done


def _sccs(g: dict[str, list[str]]) -> list[list[str]]:
    """Tarjan's strongly connected components (iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    result: list[list[str]] = []
    counter = 0
    nodes = list(g) + [t for ts in g.values() for t in ts]
    for root in dict.fromkeys(nodes):
        if root in index:
            continue
        work = [(root, iter(g.get(root, ())))]
        index[root] = low[root] = counter; counter += 1
        stack.append(root); on_stack.add(root)
        while work:
            v, it = work[-1]
            advanced = False
            for w in it:
                if w not in index:
                    index[w] = low[w] = counter; counter += 1
                    stack.append(w); on_stack.add(w)
                    work.append((w, iter(g.get(w, ()))))
                    advanced = True
                    break
                if w in on_stack:
                    low[v] = min(low[v], index[w])
            if advanced:
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = []
                while True:
                    w = stack.pop(); on_stack.discard(w); comp.append(w)
                    if w == v:
                        break
                result.append(comp)
    return result


def _cycle_in(scc: list[str], g: dict[str, list[str]]) -> list[str]:
    """One cycle inside a strongly connected component, starting at its first
    name in sorted order (deterministic)."""
    members = set(scc)
    start = sorted(scc)[0]
    # BFS back to start
    prev = {start: None}
    queue = [start]
    found = None
    while queue and found is None:
        v = queue.pop(0)
        for w in g.get(v, ()):
            if w == start:
                found = v
                break
            if w in members and w not in prev:
                prev[w] = v
                queue.append(w)
    path = []
    v = found
    while v is not None:
        path.append(v)
        v = prev[v]
    return list(reversed(path))
