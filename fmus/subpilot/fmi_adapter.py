"""The one adapter between a :class:`subpilot.unit.Unit` and pythonfmu.

The FMU script of a model (written by ``build.py`` from :mod:`subpilot.registry`)
is a subclass of :class:`UnitSlave` that names the unit class; the unit class
declares its variables and parameters (``VARIABLES``, ``PARAMETERS``, ``UNITS_OF``,
constructor defaults).  Everything FMI lives here, once (the lesson of the FMI
Reference FMUs: the model never sees the boilerplate, the boilerplate never knows
the model):

* variables are registered from the unit's ``INPUTS``/``OUTPUTS`` and its
  constructor's keywords (:func:`parameters_of`), with units (from the name
  suffix: ``_ft`` is ft, ``_deg_s`` is deg/s ...; else the unit's ``UNITS_OF``) and
  descriptions;
* ``to_xml`` completes pythonfmu's model description: ``UnitDefinitions``,
  ``TypeDefinitions``, ``unit``/``declaredType`` on every real, output
  dependencies (the unit's ``FEEDTHROUGH``) and ``InitialUnknowns`` with theirs:
  the inputs of ``FEEDTHROUGH``, or of ``INITIAL_FEEDTHROUGH`` where
  ``initialize`` changes them, and every parameter (they all are initial="exact"; which ones an
  output's initial value reads is not declared, so all are listed, which FMI 2.0
  allows and which makes no loop: parameters are never unknowns);
* outputs are computed in ``exit_initialization_mode`` (valid before the first
  step) and after every step; for units with direct feedthrough, when they are
  read after a step or after an input changed;
* a parameter of named values (the unit's ``CHOICES``) is an Integer, the index
  of the name, its values in the description and min/max, and its names in the
  model description (``<Annotations><Tool name="subpilot"><Choices><Choice
  value="0" name="..."/>...``); the unit gets the name;
* a unit's optional inputs (``INPUT_DEFAULTS``) are marked in the model
  description (``<Annotations><Tool name="subpilot"><OptionalInput default=...>``);
  one the host never sets takes the unit's default when initialization ends (a
  number, or a parameter's value: the plant's command speed follows
  ``command_speed_kn``), its declared start being that default for the default
  parameters;
* the FMU state holds every variable *and* the unit's internal state
  (integrators, filters), so a master can roll back;
* every failure (invalid parameter, non-finite input, failed step, a copy of
  the model package from another build) is logged through the FMI logger at
  error (or fatal) status with a message naming the FMU instance, the variable
  and the time; the outputs become NaN and every later ``fmi2DoStep`` returns
  ``fmi2Discard`` (pythonfmu maps ``do_step() -> False`` to discard).  Nothing
  raises: pythonfmu 0.7.0 cannot survive a Python exception (see ``_fail``).

pythonfmu's C++ loader picks the class of the script whose MRO reaches
``Fmi2Slave`` deepest (older releases matched ``class X(Fmi2Slave):`` in the
source), so scripts import this class *as* ``Fmi2Slave``:
``from subpilot.fmi_adapter import UnitSlave as Fmi2Slave``; and they call
:func:`hold_namespace` (a work-around for a reference-count bug of that loader).
"""
from __future__ import annotations

import inspect
import itertools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, Sequence
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave as _PythonFmuSlave, Fmi2Variability, Integer, Real, String
from pythonfmu.enums import Fmi2Initial, Fmi2Status

import subpilot
from subpilot.checks import all_finite
from subpilot.unit import ModelError, Unit

#: an optional input's annotation in the model description:
#: <Annotations><Tool name="subpilot"><OptionalInput default="..."/></Tool></Annotations>
ANNOTATION_TOOL = "subpilot"
OPTIONAL_INPUT_TAG = "OptionalInput"
#: the names of an Integer parameter that stands for one (Unit.CHOICES):
#: <Annotations><Tool name="subpilot"><Choices><Choice value="0" name="neutral"/>...</Choices></Tool></Annotations>
CHOICES_TAG, CHOICE_TAG = "Choices", "Choice"

#: file, inside an FMU's resources folder, holding the stamp of its subpilot copy
STAMP_FILE = "subpilot_build_stamp.txt"

#: unit name -> (quantity, SI base-unit exponents, factor to SI)
UNITS: dict[str, tuple[str, dict[str, int], float]] = {
    "ft": ("Length", {"m": 1}, 0.3048),
    "ft/s": ("Velocity", {"m": 1, "s": -1}, 0.3048),
    "kn": ("Velocity", {"m": 1, "s": -1}, 6080.0 * 0.3048 / 3600.0),  # 6080 ft nautical mile
    "deg": ("Angle", {"rad": 1}, math.pi / 180.0),
    "deg/s": ("AngularVelocity", {"rad": 1, "s": -1}, math.pi / 180.0),
    "rad/s": ("AngularVelocity", {"rad": 1, "s": -1}, 1.0),
    "rad/ft": ("AngleGradient", {"rad": 1, "m": -1}, 1.0 / 0.3048),
    "ft/s2": ("Acceleration", {"m": 1, "s": -2}, 0.3048),
    "lb": ("Force", {"kg": 1, "m": 1, "s": -2}, 4.4482216152605),
    "lb/s": ("ForceRate", {"kg": 1, "m": 1, "s": -3}, 4.4482216152605),
    "s": ("Time", {"s": 1}, 1.0),
    "1": ("Dimensionless", {}, 1.0),
}

#: name suffix -> unit, longest first
_SUFFIX_UNITS = (
    ("_rad_per_ft", "rad/ft"), ("_deg_s", "deg/s"), ("_rad_s", "rad/s"), ("_ft_s", "ft/s"),
    ("_fps", "ft/s"), ("_ft", "ft"), ("_kn", "kn"), ("_deg", "deg"), ("_lb_s", "lb/s"),
    ("_lb", "lb"), ("_s", "s"),
)


_NAMESPACES: list[dict] = []


def hold_namespace(namespace: dict) -> None:
    """Work around pythonfmu 0.7.0's loader, which on every ``fmi2Instantiate``
    re-executes the FMU script in its module's namespace and then releases one
    reference to that namespace that it never owned (``Py_DECREF`` of the borrowed
    ``PyModule_GetDict``).  A script with no functions of its own holds few
    references, so its namespace was freed by the second instantiation and the host
    crashed.  Each FMU script calls this at the top, so every execution adds the
    reference that the loader takes away."""
    _NAMESPACES.append(namespace)


def unit_of(name: str) -> str | None:
    """The unit a variable name declares by its suffix (``depth_ft`` -> ``ft``)."""
    for suffix, unit in _SUFFIX_UNITS:
        if name.endswith(suffix):
            return unit
    return None


def declared_unit(unit_cls: type[Unit], name: str) -> str | None:
    """The unit of a unit class's variable or parameter ``name``: the one its
    ``UNITS_OF`` declares, else the one its suffix says (None: neither)."""
    return unit_cls.UNITS_OF.get(name) or unit_of(name)


def parameters_of(unit_cls: type[Unit]) -> tuple[Parameter, ...]:
    """The FMU parameters of a unit class: its constructor's keywords, with their
    defaults (the one place they are defined), the descriptions of its
    ``PARAMETERS`` and the units of :func:`declared_unit`."""
    params = []
    for name, p in inspect.signature(unit_cls.__init__).parameters.items():
        if name == "self" or p.kind in (p.VAR_KEYWORD, p.VAR_POSITIONAL):
            continue
        if p.default is inspect.Parameter.empty:
            raise TypeError(f"{unit_cls.__name__}.{name} has no default")
        default = p.default
        if default is None:
            raise TypeError(f"{unit_cls.__name__}.{name}: default None cannot be an FMU parameter")
        if not unit_cls.PARAMETERS.get(name):
            raise TypeError(f"{unit_cls.__name__}.{name}: no description in {unit_cls.__name__}.PARAMETERS")
        description = unit_cls.PARAMETERS[name]
        allowed = unit_cls.RANGES.get(name)
        lo, hi = (None, None) if allowed is None else (allowed.minimum, allowed.maximum)
        choices = tuple(unit_cls.CHOICES.get(name, ()))
        if choices:   # a name: the Integer index of it
            if default not in choices:
                raise TypeError(f"{unit_cls.__name__}.{name}: default {default!r} is not one of {choices}")
            default, lo, hi = choices.index(default), 0, len(choices) - 1
            description += " (" + ", ".join(f"{k} = {c}" for k, c in enumerate(choices)) + ")"
        elif name in unit_cls.INTEGER_PARAMETERS:
            default = int(default)
        elif isinstance(default, int) and not isinstance(default, bool):
            default = float(default)
        params.append(Parameter(name, default, description, unit_cls.UNITS_OF.get(name), lo, hi, choices))
    return tuple(params)


def declared_type(unit: str) -> str:
    """Name of the TypeDefinitions entry for a unit (``ft/s`` -> ``Velocity_ft_per_s``)."""
    quantity = UNITS[unit][0]
    return f"{quantity}_{unit.replace('/', '_per_')}" if unit != "1" else quantity


def _reason(exc: Exception) -> str:
    """What a failure of the model code says: a :class:`ModelError`'s (or a
    ValueError's) own message; any other exception is a defect of the model code,
    named as such, caught all the same (a Python exception inside an FMI call
    tears a pythonfmu 0.7.0 instance down, see :meth:`UnitSlave._fail`)."""
    if isinstance(exc, (ModelError, ValueError)):
        return str(exc)
    return f"internal error in the model code: {type(exc).__name__}: {exc}"


@dataclass(frozen=True)
class Parameter:
    """A parameter of an FMU: its value maps onto the unit constructor's keyword."""

    name: str
    start: float | bool | str
    description: str
    unit: str | None = None  #: default: from the name suffix; "1" for dimensionless reals
    minimum: float | None = None  #: declared as the variable's min (the unit's RANGES)
    maximum: float | None = None  #: declared as its max
    #: the names an Integer parameter stands for (its value is the index of one; Unit.CHOICES)
    choices: tuple[str, ...] = ()

    @property
    def kind(self) -> str:
        if isinstance(self.start, bool):
            return "Boolean"
        if isinstance(self.start, str):
            return "String"
        if isinstance(self.start, int):
            return "Integer"
        return "Real"

    def unit_value(self, value: Any) -> Any:
        """The constructor keyword's value for the FMU variable's ``value``: the name
        of a choice's index (:class:`ValueError` for an index out of range)."""
        if not self.choices:
            return value
        if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value < len(self.choices):
            raise ValueError(f"{self.name} = {value!r}: must be one of "
                             + ", ".join(f"{k} ({c})" for k, c in enumerate(self.choices)))
        return self.choices[value]

    @property
    def real_unit(self) -> str:
        return self.unit or unit_of(self.name) or "1"


class UnitSlave(_PythonFmuSlave):
    """Base of every pythonfmu FMU class of this project.

    A subclass sets ``UNIT`` (the :class:`Unit` class) and the FMU metadata
    (``description``); ``VARIABLE_DOCS`` (input/output name -> description) and
    ``PARAMETERS`` (a tuple of :class:`Parameter`) default to the unit class's
    declarations (its ``VARIABLES``; :func:`parameters_of`).
    """

    UNIT: ClassVar[type[Unit]]
    PARAMETERS: ClassVar[tuple[Parameter, ...]] = ()
    VARIABLE_DOCS: ClassVar[dict[str, str]] = {}
    DOCUMENTATION: ClassVar[str] = ""
    DEFAULT_STOP_TIME_S: ClassVar[float] = 400.0
    DEFAULT_STEP_S: ClassVar[float] = 0.01

    author = "subpilot developers"
    license = "MIT"

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        unit_cls = cls.__dict__.get("UNIT")
        if unit_cls is not None:
            if "VARIABLE_DOCS" not in cls.__dict__:
                cls.VARIABLE_DOCS = dict(unit_cls.VARIABLES)
            if "PARAMETERS" not in cls.__dict__:
                cls.PARAMETERS = parameters_of(unit_cls)

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        # pythonfmu's C++ side calls _get_log_queue() after every FMI call to drain
        # the log; answering with a C-level callable that returns the very same
        # list spares a Python frame per call (the queue list is never rebound)
        self._get_log_queue = itertools.repeat(self.log_queue).__next__
        cls = type(self)
        self.modelName = cls.__name__
        self.version = subpilot.__version__
        unit_cls = cls.UNIT
        self._n_in = len(unit_cls.INPUTS)
        self._n_out = len(unit_cls.OUTPUTS)
        self._has_feedthrough = any(unit_cls.FEEDTHROUGH.get(o) for o in unit_cls.OUTPUTS)
        # One list holds every variable's value, indexed by value reference:
        # inputs first (0 .. n_in-1), then outputs, then parameters.
        self._values: list[Any] = []
        self._kinds: list[str] = []
        self._names: list[str] = []
        self._t0 = 0.0
        self._time = 0.0
        self._unit: Unit | None = None
        self._failure: str | None = None
        self._in_initialization = False
        self._dirty = False
        #: optional inputs not set by the host yet (value reference -> name): at the end of
        #: initialization they take the unit's default (Unit.INPUT_DEFAULTS), e.g. a parameter's value
        self._following: dict[int, str] = {}
        defaults = {p.name: p.start for p in cls.PARAMETERS}
        for name in unit_cls.INPUTS:
            default = unit_cls.INPUT_DEFAULTS.get(name, 0.0)
            if name in unit_cls.INPUT_DEFAULTS:
                self._following[len(self._values)] = name
            self._add(Real(name, causality=Fmi2Causality.input, variability=Fmi2Variability.continuous,
                           description=self._doc(name)),
                      float(defaults[default] if isinstance(default, str) else default), "input")
        for name in unit_cls.OUTPUTS:
            self._add(Real(name, causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                           initial=Fmi2Initial.calculated, description=self._doc(name)), 0.0, "output")
        for p in cls.PARAMETERS:
            var_cls = {"Real": Real, "Integer": Integer, "Boolean": Boolean, "String": String}[p.kind]
            self._add(var_cls(p.name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                              initial=Fmi2Initial.exact, description=p.description), p.start, "parameter")
        self._param_slice = slice(self._n_in + self._n_out, len(self._values))
        # the hot path: the value references of all outputs, in order (what a
        # master usually asks for), and the slice of _values they occupy
        self._output_vrs = list(range(self._n_in, self._n_in + self._n_out))
        self._output_slice = slice(self._n_in, self._n_in + self._n_out)
        self._input_vrs = list(range(self._n_in))
        self._input_slice = slice(0, self._n_in)
        self.default_experiment = None
        self._check_bundle()

    # -- registration ---------------------------------------------------------
    def _doc(self, name: str) -> str:
        doc = type(self).VARIABLE_DOCS.get(name)
        if not doc:
            raise ValueError(f"{type(self).__name__}: variable {name!r} has no description")
        return doc

    def _add(self, var: Any, start: Any, kind: str) -> None:
        vr = len(self._values)
        self._values.append(start)
        self._kinds.append(kind)
        self._names.append(var.name)
        values = self._values
        var.getter = lambda: values[vr]
        var.setter = lambda v: self._set_one(vr, v)
        self.register_variable(var)
        if var.value_reference != vr:  # pythonfmu numbers variables in registration order
            raise RuntimeError("value references out of step with registration order")

    def _check_bundle(self) -> None:
        """Refuse a subpilot copy other than the one this FMU was built with."""
        if not self.resources:
            return
        stamp_path = Path(self.resources) / STAMP_FILE
        if not stamp_path.exists():
            return  # building: the model description is being generated
        expected = stamp_path.read_text().strip()
        actual = subpilot.build_stamp()
        if expected != actual:
            self._fail(f"this FMU was built with subpilot {expected}, but this process has already "
                       f"imported subpilot {actual} from {Path(subpilot.__file__).parent}; load FMUs of "
                       f"one build only (rebuild with 'python build.py'), or run them in separate processes",
                       Fmi2Status.fatal)

    # -- failures -------------------------------------------------------------------
    # pythonfmu 0.7.0 turns a Python exception into fmi2Fatal *and* leaves its
    # instance half torn down (a later fmi2FreeInstance or garbage collection then
    # crashes the host).  So nothing here raises: a failure is logged through the
    # FMI logger (error or fatal status, with instance, variable and time), the
    # instance remembers it, outputs become NaN, and every later fmi2DoStep returns
    # fmi2Discard with the message logged again.

    def _fail(self, message: str, status: Fmi2Status = Fmi2Status.error) -> None:
        msg = f"{type(self).__name__} instance {self.instance_name!r} at t = {self._time:.6g} s: {message}"
        if self._failure is None:
            self._failure = msg
        self.log(msg, status)

    def _poison_outputs(self) -> None:
        self._values[self._n_in:self._n_in + self._n_out] = [math.nan] * self._n_out

    @property
    def failure(self) -> str | None:
        """The first failure of this instance (None while all is well)."""
        return self._failure

    # -- values -----------------------------------------------------------------
    def _set_one(self, vr: int, value: Any) -> None:
        kind = self._kinds[vr]
        if kind == "output":
            self._fail(f"cannot set output {self._names[vr]!r}")
        elif kind == "parameter" and self._unit is not None:
            self._fail(f"parameter {self._names[vr]!r} is fixed after initialization; not changed")
        elif isinstance(value, float) and not math.isfinite(value):
            self._fail(f"non-finite value {value} for {kind} {self._names[vr]!r} refused")
        else:
            self._values[vr] = value
            if kind == "input":
                self._following.pop(vr, None)
                self._dirty = True

    def set_real(self, vrs: Sequence[int], values: Sequence[float]) -> None:
        if self._following:
            for vr in vrs:
                self._following.pop(vr, None)
        if vrs == self._input_vrs:
            if all_finite(values):  # every input, finite: the hot path
                self._values[self._input_slice] = values
                self._dirty = True
                return
        vals = self._values
        n_in = self._n_in
        for vr, v in zip(vrs, values):
            if vr < n_in and v - v == 0.0:  # finite input: the hot path
                vals[vr] = v
            else:
                self._set_one(vr, v)
        self._dirty = True

    def enter_initialization_mode(self) -> None:
        self._in_initialization = True

    def _provisional_outputs(self) -> None:
        """Outputs read in Initialization Mode (FMI 2.0 allows it; libcosim does it
        to propagate start values): computed by a provisional unit from the
        parameters and inputs set so far.  A parameter that is not valid yet is
        not an error here (it may still be set); exit_initialization_mode reports it."""
        try:
            unit = type(self).UNIT(**self.parameters())
            unit.initialize(self._t0, self._inputs())
            outs = unit.outputs(self._t0, self._inputs())
        except Exception:   # exit_initialization_mode names it, with what is set by then
            return
        if all(map(math.isfinite, outs)):
            self._values[self._output_slice] = outs

    def get_real(self, vrs: Sequence[int]) -> list[float]:
        if self._unit is None:
            if self._in_initialization and self._failure is None:
                self._provisional_outputs()
        elif self._dirty and self._has_feedthrough and self._failure is None:
            self._update_outputs()
        vals = self._values
        if vrs == self._output_vrs:
            return vals[self._output_slice]
        return [vals[vr] for vr in vrs]

    def _inputs(self) -> list[float]:
        return self._values[:self._n_in]

    def _update_outputs(self, inputs: list[float] | None = None) -> None:
        """Outputs from the unit (at ``_time``, for ``inputs`` if given, else the
        current inputs), checked: a failure is logged and poisons them."""
        try:
            outs = self._unit.outputs(self._time, self._values[:self._n_in] if inputs is None else inputs)
        except Exception as exc:  # e.g. a limit undefined at the inputs' speed (ModelError)
            self._fail(_reason(exc))
            self._poison_outputs()
            self._dirty = False
            return
        self._values[self._output_slice] = outs
        self._dirty = False
        if all_finite(outs):
            return
        for v, name in zip(outs, type(self).UNIT.OUTPUTS):
            if not math.isfinite(v):
                self._fail(f"output {name!r} is not finite ({v})")
                return

    def parameters(self) -> dict[str, Any]:
        """Current parameter values by name, as the unit constructor's keywords (a
        choice's name for its Integer index; :class:`ValueError` for an index out of range)."""
        return {p.name: p.unit_value(value)
                for p, value in zip(type(self).PARAMETERS, self._values[self._param_slice])}

    # -- FMI life cycle ---------------------------------------------------------
    def setup_experiment(self, start_time: float, stop_time: float | None = None,
                         tolerance: float | None = None) -> None:
        self._t0 = self._time = float(start_time)

    def exit_initialization_mode(self) -> None:
        self._in_initialization = False
        if self._failure is not None:
            self._poison_outputs()
            return
        try:
            unit = type(self).UNIT(**self.parameters())
            for vr, name in self._following.items():   # optional inputs nothing set: their defaults
                self._values[vr] = unit.default_input(name)
            unit.initialize(self._t0, self._inputs())
        except Exception as exc:
            self._fail(f"invalid parameter: {exc}" if isinstance(exc, ValueError) else _reason(exc))
            self._poison_outputs()
            return
        self._unit = unit
        self._update_outputs()

    def do_step(self, current_time: float, step_size: float) -> bool:
        # pythonfmu maps do_step() -> False to fmi2Discard: the step is refused, the
        # reason is in the log, the host may roll back or stop
        if self._failure is not None or self._unit is None:
            self._fail("cannot step: " + (self._failure or "not initialized (call fmi2ExitInitializationMode)"))
            return False
        self._time = current_time
        inputs = self._values[:self._n_in]
        try:
            self._unit.advance(current_time, step_size, inputs)
        except Exception as exc:
            self._fail(f"step of {step_size:.6g} s failed: {_reason(exc)}")
            return False
        self._time = current_time + step_size
        if self._has_feedthrough:
            # outputs that depend on inputs are computed when read (get_real),
            # for the inputs set by then: a master of the Gauss-Seidel order or
            # of the midpoint coupling sets new inputs before it reads them
            self._dirty = True
            return True
        self._update_outputs(inputs)
        return self._failure is None

    # -- FMU state ----------------------------------------------------------------
    def _get_fmu_state(self) -> dict[str, Any]:
        if self._dirty and self._has_feedthrough and self._unit is not None and self._failure is None:
            self._update_outputs()  # the state holds current outputs (restored clean)
        return {
            "values": list(self._values),
            "time": self._time,
            "t0": self._t0,
            "failure": self._failure,
            "initialized": self._unit is not None,
            "unit": self._unit.get_state() if self._unit is not None else None,
        }

    def _set_fmu_state(self, state: dict[str, Any]) -> None:
        self._values[:] = state["values"]
        self._time = state["time"]
        self._t0 = state["t0"]
        self._failure = state["failure"]
        self._dirty = False
        if state["initialized"]:
            try:
                if self._unit is None:
                    self._unit = type(self).UNIT(**self.parameters())
                    self._unit.initialize(self._t0, self._inputs())
                self._unit.set_state(state["unit"])
            except Exception as exc:   # a state this unit cannot take: refused, never raised
                self._fail(f"cannot restore the FMU state: {_reason(exc)}")
                self._poison_outputs()
        else:
            self._unit = None

    # -- model description ----------------------------------------------------------
    def to_xml(self, model_options: dict[str, str] = dict()) -> Element:
        root = super().to_xml(model_options)
        cls = type(self)
        real_units: dict[str, str] = {}
        for name in cls.UNIT.INPUTS + cls.UNIT.OUTPUTS:
            real_units[name] = declared_unit(cls.UNIT, name) or "1"
        for p in cls.PARAMETERS:
            if p.kind == "Real":
                real_units[p.name] = p.real_unit
        used = sorted(set(real_units.values()))
        unknown = [u for u in used if u not in UNITS]
        if unknown:
            raise ValueError(f"{cls.__name__}: no unit definition for {unknown}")

        # UnitDefinitions and TypeDefinitions go right after <CoSimulation>
        pos = list(root).index(root.find("CoSimulation")) + 1
        unit_defs = Element("UnitDefinitions")
        type_defs = Element("TypeDefinitions")
        for u in used:
            quantity, exponents, factor = UNITS[u]
            unit_el = SubElement(unit_defs, "Unit", name=u)
            base = {k: str(v) for k, v in exponents.items()}
            if factor != 1.0:
                base["factor"] = repr(factor)
            SubElement(unit_el, "BaseUnit", base)
            simple = SubElement(type_defs, "SimpleType", name=declared_type(u))
            SubElement(simple, "Real", quantity=quantity, unit=u)
        root.insert(pos, unit_defs)
        root.insert(pos + 1, type_defs)

        parameters = {p.name: p for p in cls.PARAMETERS}
        index_of: dict[str, int] = {}
        for i, sv in enumerate(root.find("ModelVariables"), start=1):
            name = sv.get("name")
            index_of[name] = i
            real = sv.find("Real")
            if real is not None:
                real.set("declaredType", declared_type(real_units[name]))
                real.set("unit", real_units[name])
            p = parameters.get(name)
            typed = sv.find(p.kind) if p is not None and p.kind in ("Real", "Integer") else None
            if typed is not None:
                number = float if p.kind == "Real" else int
                for attr, bound in (("min", p.minimum), ("max", p.maximum)):
                    if bound is not None:
                        typed.set(attr, repr(number(bound)))
            if p is not None and p.choices:
                # the names of an Integer choice, by value (subpilot's master reads them); one
                # element in the Tool (the FMI 2.0 schema allows one there)
                tool = SubElement(SubElement(sv, "Annotations"), "Tool", name=ANNOTATION_TOOL)
                names = SubElement(tool, CHOICES_TAG)
                for k, choice in enumerate(p.choices):
                    SubElement(names, CHOICE_TAG, value=str(k), name=choice)
            if sv.get("causality") == "input" and name in cls.UNIT.INPUT_DEFAULTS:
                # an optional input: unconnected, it keeps its default (subpilot's master reads this)
                default = cls.UNIT.INPUT_DEFAULTS[name]
                tool = SubElement(SubElement(sv, "Annotations"), "Tool", name=ANNOTATION_TOOL)
                SubElement(tool, OPTIONAL_INPUT_TAG, default=f"parameter {default}" if isinstance(default, str)
                           else repr(float(default)))

        structure = root.find("ModelStructure")
        for child in list(structure):
            structure.remove(child)
        outputs = SubElement(structure, "Outputs")
        initial = Element("InitialUnknowns")
        # FMI 2.0, 2.2.8: an initial unknown may depend on inputs and on variables with
        # initial="exact" (every parameter here); our FMUs have no states in the ModelStructure
        parameter_indices = [index_of[p.name] for p in cls.PARAMETERS]
        for name in cls.UNIT.OUTPUTS:
            direct = cls.UNIT.FEEDTHROUGH.get(name, ())
            at_start = set(cls.UNIT.initial_feedthrough(name))
            SubElement(outputs, "Unknown", index=str(index_of[name]),
                       dependencies=" ".join(str(index_of[d]) for d in direct))
            inputs = [index_of[i] for i in cls.UNIT.INPUTS if i in at_start]
            SubElement(initial, "Unknown", index=str(index_of[name]),
                       dependencies=" ".join(str(i) for i in inputs + parameter_indices))
        structure.append(initial)

        experiment = root.find("DefaultExperiment")
        if experiment is None:
            experiment = Element("DefaultExperiment")
            root.insert(list(root).index(root.find("ModelVariables")), experiment)
        experiment.set("startTime", "0.0")
        experiment.set("stopTime", repr(cls.DEFAULT_STOP_TIME_S))
        experiment.set("stepSize", repr(cls.DEFAULT_STEP_S))
        return root
