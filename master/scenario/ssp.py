"""SSP 1.0 archives: a scenario for other hosts, and SSP systems from elsewhere in ours.

``python -m master export-ssp SCENARIO [--set K=V]... --out FILE.ssp`` writes a
standard SSP archive (System Structure and Parameterization 1.0, Modelica
Association): ``SystemStructure.ssd`` at its root and the FMUs in ``resources/``.
libcosim (``libcosimpy``: ``CosimExecution.from_ssp_file``) and Ecos (``ecospy``:
``EcosSimulation(ssp_path=...)`` then ``init(parameter_set=<scenario name>)``, or
``ecos simulate --path FILE.ssp --parameterSet <scenario name> ...``) load and run it.
``python -m master run FILE.ssp`` (or :func:`scenario_from_ssp`) runs an SSP
system in our master.

What the export holds, from the resolved scenario (``--set`` applied):

* one ``ssd:Component`` per unit, its ``source`` the FMU copied to ``resources/``;
  ``ssd:Connectors`` list every input, output and parameter, Reals with the unit
  the FMU declares (defined in ``ssd:Units`` from the FMUs' ``UnitDefinitions``);
* the unit's parameter values, and start values of inputs, as an inline
  ``ssd:ParameterBinding`` (``ssv:ParameterSet``); every set of the system has
  one name, the scenario's (:func:`parameter_set_name`), because hosts apply
  parameter sets by name: Ecos applies exactly one named set per run
  (``ecos simulate --parameterSet NAME``, ``EcosSimulation.init(parameter_set=NAME)``)
  and silently nothing else, so a name per component would leave all but one
  unit at its FMU's start values; libcosim applies every binding, named or not;
* one ``ssd:Connection`` per connection; where the master converts units (ft to
  m, kn to ft/s ...) the connection carries the same ``ssc:LinearTransformation``
  with ``suppressUnitConversion="true"`` (SSP 1.0: the transformation then
  replaces the automatic unit conversion instead of adding to it; libcosim,
  which ignores units, applies exactly the transformation);
* each external signal (``step``, ``pulse``, ``piecewise``, ``sine``, and
  ``constant`` too, so that reading the archive back gives the same signals) as
  an instance of our ``SignalGenerator`` FMU (``build.py`` writes its script from
  its row in ``fmus/subpilot/registry.py``, class ``subpilot.signal_generator``)
  named ``sig_<unit>_<input>``, its parameters the signal's keys, its output of
  the input's unit connected to the input;
* ``ssd:DefaultExperiment`` with the start and stop times and libcosim's
  annotation ``osp:FixedStepAlgorithm baseStepSize`` = the scenario's step;
* on the ``ssd:System``, first OMSimulator's annotation ``org.openmodelica``
  (``oms:Annotations/oms:SimulationInformation/oms:FixedStepMaster
  description="oms-ma" stepSize=<step>``: a weakly coupled system, its fixed-step
  master; OMSimulator reads the type from the system's first annotation, and
  refuses any element at the SSD's root but the system, units and default
  experiment), then ours, ``org.subpilot.scenario`` (JSON: name, algorithm,
  coupling, record interval, metrics), that only our master reads (older exports
  wrote it at the root; both are read).

Reading (``run FILE.ssp``): components, their parameter bindings (inline or in
``.ssv`` files), connections and the default experiment become a scenario
document for :func:`master.scenario.from_document`:

* a binding of an FMU parameter is a unit parameter; of an input, a start value;
* an input without a connection keeps the FMU's start value, written as an
  explicit start (the master otherwise refuses unconnected inputs);
* a ``SignalGenerator`` component whose outputs feed inputs of the same unit
  becomes the scenario signals it describes again, so that the master samples
  them itself (every coupling, including the midpoint hold, then treats them
  exactly as in the TOML scenario);
* a connection's transformation must be the master's own unit conversion
  (``ssc:LinearTransformation`` with ``suppressUnitConversion="true"``, or none);
  any other transformation, nested systems, system-level connectors, parameter
  mappings and binding prefixes are refused with a :class:`SspError`;
* the step is libcosim's ``baseStepSize`` annotation if present, else
  :data:`DEFAULT_STEP_S`; the stop time the ``DefaultExperiment``'s, else 400 s;
  both overridable (``--set stop_time_s=60``).  Algorithm, coupling and metrics
  come from our annotation when the archive is one of ours.

The archive is extracted once per content into the temporary folder
(``<tmp>/subpilot-ssp/<digest>``).  This module never imports the model
package ``subpilot``: an SSP's FMUs may come from another build, and pythonfmu
FMUs refuse a different copy of it already imported in the process.
"""
from __future__ import annotations

import hashlib
import json
import math
import re
import shutil
import tempfile
import urllib.parse
import zipfile
from pathlib import Path
from typing import Any, Iterable, Mapping
from xml.etree import ElementTree as ET

from master.cosim.signals import signal_keys
from master.cosim.system import ModelInfo, System, model_info, unit_conversion
from master.scenario.document import Scenario, build_system, fmu_dir, from_document
from master.scenario.expressions import parse_overrides
from master.scenario.schema import ScenarioError
from master.scenario.units import FMI3_SUFFIX, NATIVE_SUFFIX, fmi3_build, native_twin

SSD_NS = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC_NS = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV_NS = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
OSP_NS = "http://opensimulationplatform.com/SSP/OSPAnnotations"
#: OMSimulator's namespace, as its own exports declare it (src/OMSimulatorLib/Model.cpp, exportToSSD)
OMS_NS = "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd"
SUBPILOT_NS = "urn:subpilot:ssp"
#: libcosim's and OMSimulator's parsers match these prefixes literally (boost property_tree and
#: pugixml have no namespaces)
PREFIXES = {"ssd": SSD_NS, "ssc": SSC_NS, "ssv": SSV_NS, "osp": OSP_NS, "oms": OMS_NS, "subpilot": SUBPILOT_NS}
for _prefix, _uri in PREFIXES.items():
    ET.register_namespace(_prefix, _uri)

SSD_NAME = "SystemStructure.ssd"
FMU_TYPE = "application/x-fmu-sharedlibrary"
ANNOTATION_TYPE = "org.subpilot.scenario"
OSP_ANNOTATION_TYPE = "com.opensimulationplatform"
OMS_ANNOTATION_TYPE = "org.openmodelica"
#: OMSimulator's fixed-step master of a weakly coupled system (SystemWC.cpp: "oms-ma")
OMS_FIXED_STEP_SOLVER = "oms-ma"
#: the relative tolerance OMSimulator writes by default with it (it steps with a fixed step)
OMS_RELATIVE_TOLERANCE = 1e-4
#: model name of the SignalGenerator FMU (its row in fmus/subpilot/registry.py; build.py builds it)
SIGNAL_GENERATOR = "SignalGenerator"
#: every build of it whose instances read back as signals: its native twin (the same
#: variables and parameters, no Python) and that twin's FMI 3.0 build (master.scenario.units)
SIGNAL_GENERATORS = (SIGNAL_GENERATOR, f"{SIGNAL_GENERATOR}{NATIVE_SUFFIX}",
                     f"{SIGNAL_GENERATOR}{NATIVE_SUFFIX}{FMI3_SUFFIX}")
SIGNAL_PREFIX = "sig_"
DEFAULT_STEP_S = 0.01
#: the order of SI base-unit exponents in master.system.ModelInfo.unit_definitions
BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
#: relative tolerance when comparing an SSP transformation with the master's conversion
CONVERSION_RTOL = 1e-12


class SspError(ScenarioError):
    """An SSP archive cannot be written or read (exit code 2)."""


def _q(prefix: str, tag: str) -> str:
    return f"{{{PREFIXES[prefix]}}}{tag}"


def _number(x: float) -> str:
    """A float as XML text that reads back exactly."""
    return repr(float(x))


# =====================================================================================
# export
# =====================================================================================
def signal_generator_fmu(model: str = SIGNAL_GENERATOR) -> Path:
    """``SignalGenerator.fmu`` (or ``model``'s, e.g. its native twin) of the build
    (``python build.py`` makes it)."""
    return fmu_dir() / f"{model}.fmu"


def signal_generator_model(units: str = "python", fmi: str = "2") -> str:
    """The build of the SignalGenerator that carries an archive's signals on the unit set
    ``units`` and FMI version ``fmi``: swapped as :func:`master.scenario.units.use_units`
    and :func:`~master.scenario.units.use_fmi` swap a unit (its native twin, then that
    twin's FMI 3.0 build), where the build has it; ``native`` gives an archive without Python."""
    path = signal_generator_fmu()
    if units == "native":
        path = native_twin(path, fmu_dir()) or path
    if fmi == FMI3_SUFFIX:
        path = fmi3_build(path, fmu_dir()) or path
    return path.stem


def _generator_parameters(spec: Mapping[str, Any], generator: ModelInfo) -> dict[str, Any]:
    """A resolved signal table -> the SignalGenerator's parameter values: the
    piecewise lists ``times_s``, ``values`` become the count ``breakpoints`` and
    the Reals ``time_<k>_s``, ``value_<k>`` (FMI 2.0 has no arrays; the generator
    has as many of them as its model description lists); the names of ``kind`` and
    ``interpolation`` stay names (written as their Integers)."""
    out: dict[str, Any] = {}
    for key, value in spec.items():
        if key in ("times_s", "values"):
            continue
        out[key] = value if isinstance(value, (bool, str)) else float(value)
    if "times_s" in spec:
        times, values = list(spec["times_s"]), list(spec["values"])
        if _breakpoint_room(generator) < len(times) or len(times) != len(values):
            raise SspError(f"a piecewise signal of {len(times)} breakpoints: the SignalGenerator FMU takes "
                           f"at most {_breakpoint_room(generator)}, as many times as values")
        out["breakpoints"] = len(times)
        for k, (t, v) in enumerate(zip(times, values), start=1):
            out[f"time_{k}_s"], out[f"value_{k}"] = float(t), float(v)
    return out


def _breakpoint_room(generator: ModelInfo) -> int:
    """How many breakpoints the SignalGenerator FMU has parameters for."""
    k = 0
    while f"time_{k + 1}_s" in generator.variables:
        k += 1
    return k


def _generator_output(generator: ModelInfo, target_unit: str | None, target_defs: Mapping) -> tuple[str, float, float]:
    """The generator output to connect to an input of ``target_unit``: the one of the
    same unit; else one convertible to it (with the conversion); else the
    dimensionless ``y``."""
    outputs = {name: generator.variables[name].unit for name in generator.outputs}
    for name, unit in outputs.items():
        if unit == target_unit:
            return name, 1.0, 0.0
    if target_unit:
        for name, unit in outputs.items():
            conv = unit_conversion(unit, target_unit, generator.unit_definitions, target_defs)
            if conv is not None and unit and unit != "1":
                return name, conv[0], conv[1]
    if "y" not in outputs:
        raise SspError(f"{generator.path}: a SignalGenerator without the output 'y'")
    return "y", 1.0, 0.0


class _Component:
    """What the SSD says about one component."""

    def __init__(self, name: str, fmu: Path, info: ModelInfo, parameters: Mapping[str, Any]):
        self.name = name
        self.fmu = fmu
        self.info = info
        self.parameters = dict(parameters)  #: parameter and input start values by variable name
        self.source = ""


def _plan(scenario: Scenario, system: System,
          generator: str = SIGNAL_GENERATOR) -> tuple[list[_Component], list[tuple[str, str, str, str, float, float]]]:
    """Components and connections (start unit, output, end unit, input, factor, offset)."""
    components: list[_Component] = []
    for name, unit in system.units.items():
        values = dict(unit.parameters)
        values.update(unit.start)
        components.append(_Component(name, Path(unit.fmu), unit.info, values))
    connections = [(c.source_unit, c.source_var, c.target_unit, c.target_var, c.factor, c.offset)
                   for c in system.connections]
    taken = set(system.units)
    generator_info: ModelInfo | None = None
    for target, spec in scenario.signal_specs.items():
        uname, _, var = target.partition(".")
        target_unit = system.units[uname]
        if generator_info is None:
            path = signal_generator_fmu(generator)
            if not path.is_file():
                raise SspError(f"{path} not found: the time-varying signals of scenario '{scenario.name}' need "
                               f"the {generator} FMU (run 'python build.py')")
            generator_info = model_info(path)
        name = f"{SIGNAL_PREFIX}{uname}_{var}"
        k = 2
        while name in taken:
            name, k = f"{SIGNAL_PREFIX}{uname}_{var}_{k}", k + 1
        taken.add(name)
        params = _generator_parameters(spec, generator_info)
        unknown = [p for p in params if p not in generator_info.variables]
        if unknown:
            raise SspError(f"signal '{target}': the SignalGenerator FMU has no parameter(s) {unknown}")
        components.append(_Component(name, Path(generator_info.path), generator_info, params))
        unit_name = target_unit.info.variables[var].unit
        out, factor, offset = _generator_output(generator_info, unit_name, target_unit.info.unit_definitions)
        connections.append((name, out, uname, var, factor, offset))
    return components, connections


def _connector_type(connector: ET.Element, var) -> None:
    """The ``ssc:Real unit=...`` (or Integer, Boolean, String) of a connector."""
    tag = {"Real": "Real", "Integer": "Integer", "Boolean": "Boolean", "String": "String",
           "Enumeration": "Integer"}[var.type]
    el = ET.SubElement(connector, _q("ssc", tag))
    if var.type == "Real" and var.unit:
        el.set("unit", var.unit)


def _parameter_value(var, value: Any) -> tuple[str, str]:
    """(ssv element tag, value text) of a parameter value for a variable."""
    if var.type == "Real":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise SspError(f"'{var.name}' expects a number, got {value!r}")
        return "Real", _number(value)
    if var.type in ("Integer", "Enumeration"):
        value = var.fmu_value(value)   # a choice's name -> its Integer
        if isinstance(value, bool) or not isinstance(value, int):
            raise SspError(f"'{var.name}' expects an integer, got {value!r}")
        return "Integer", str(value)
    if var.type == "Boolean":
        return "Boolean", "true" if value else "false"
    return "String", str(value)


def parameter_set_name(scenario: Scenario) -> str:
    """The name of every ``ssv:ParameterSet`` of the scenario's export: the
    scenario's name (one name for the whole system, so that a host applying one
    named set, as Ecos does, applies every binding)."""
    return scenario.name


def ssd_tree(scenario: Scenario, components: list[_Component],
             connections: list[tuple[str, str, str, str, float, float]]) -> ET.ElementTree:
    """The ``SystemStructure.ssd`` of a planned export."""
    root = ET.Element(_q("ssd", "SystemStructureDescription"), version="1.0", name=scenario.name)
    system = ET.SubElement(root, _q("ssd", "System"), name=scenario.name)
    if scenario.description:
        system.set("description", scenario.description)
    elements = ET.SubElement(system, _q("ssd", "Elements"))
    units_used: dict[str, tuple[tuple, float, float]] = {}
    for comp in components:
        el = ET.SubElement(elements, _q("ssd", "Component"), name=comp.name, type=FMU_TYPE, source=comp.source,
                           implementation="CoSimulation")
        connectors = ET.SubElement(el, _q("ssd", "Connectors"))
        info = comp.info
        for kind, names in (("input", info.inputs), ("output", info.outputs),
                            ("parameter", [n for n, v in info.variables.items() if v.causality == "parameter"])):
            for vname in names:
                var = info.variables[vname]
                c = ET.SubElement(connectors, _q("ssd", "Connector"), name=vname, kind=kind)
                if var.description:
                    c.set("description", var.description)
                _connector_type(c, var)
                if var.type == "Real" and var.unit:
                    definition = info.unit_definitions.get(var.unit)
                    if definition is not None:
                        if units_used.setdefault(var.unit, definition) != definition:
                            raise SspError(f"unit {var.unit!r} is defined differently by two FMUs "
                                           f"({units_used[var.unit]} and {definition}, in {comp.fmu})")
        if comp.parameters:
            bindings = ET.SubElement(el, _q("ssd", "ParameterBindings"))
            binding = ET.SubElement(bindings, _q("ssd", "ParameterBinding"))
            values = ET.SubElement(binding, _q("ssd", "ParameterValues"))
            pset = ET.SubElement(values, _q("ssv", "ParameterSet"), version="1.0",
                                 name=parameter_set_name(scenario))
            params = ET.SubElement(pset, _q("ssv", "Parameters"))
            for pname, value in comp.parameters.items():
                var = info.variables.get(pname)
                if var is None:
                    raise SspError(f"unit '{comp.name}' ({info.model_name}) has no variable {pname!r}")
                tag, text = _parameter_value(var, value)
                p = ET.SubElement(params, _q("ssv", "Parameter"), name=pname)
                v = ET.SubElement(p, _q("ssv", tag), value=text)
                if tag == "Real" and var.unit:
                    v.set("unit", var.unit)
    conns = ET.SubElement(system, _q("ssd", "Connections"))
    for su, sv, tu, tv, factor, offset in connections:
        c = ET.SubElement(conns, _q("ssd", "Connection"), startElement=su, startConnector=sv,
                          endElement=tu, endConnector=tv)
        if factor != 1.0 or offset != 0.0:
            c.set("suppressUnitConversion", "true")
            ET.SubElement(c, _q("ssc", "LinearTransformation"), factor=_number(factor), offset=_number(offset))
    _system_annotations(system, scenario)
    if units_used:
        units = ET.SubElement(root, _q("ssd", "Units"))
        for uname in sorted(units_used):
            exps, factor, offset = units_used[uname]
            u = ET.SubElement(units, _q("ssc", "Unit"), name=uname)
            base = {k: str(e) for k, e in zip(BASE_UNITS, exps) if e}
            if factor != 1.0:
                base["factor"] = _number(factor)
            if offset != 0.0:
                base["offset"] = _number(offset)
            ET.SubElement(u, _q("ssc", "BaseUnit"), base)
    experiment = ET.SubElement(root, _q("ssd", "DefaultExperiment"), startTime=_number(scenario.start_time_s),
                               stopTime=_number(scenario.stop_time_s))
    annotations = ET.SubElement(experiment, _q("ssd", "Annotations"))
    osp = ET.SubElement(annotations, _q("ssc", "Annotation"), type=OSP_ANNOTATION_TYPE)
    algorithm = ET.SubElement(osp, _q("osp", "Algorithm"))
    ET.SubElement(algorithm, _q("osp", "FixedStepAlgorithm"), baseStepSize=_number(scenario.step_s))
    ET.indent(root)
    return ET.ElementTree(root)


def _system_annotations(system: ET.Element, scenario: Scenario) -> None:
    """The ``ssd:Annotations`` of the system: OMSimulator's first (it reads the
    system's type, weakly coupled, and its fixed step from the first annotation
    only, and refuses annotations at the SSD's root), then ours."""
    annotations = ET.SubElement(system, _q("ssd", "Annotations"))
    oms = ET.SubElement(annotations, _q("ssc", "Annotation"), type=OMS_ANNOTATION_TYPE)
    information = ET.SubElement(ET.SubElement(oms, _q("oms", "Annotations")), _q("oms", "SimulationInformation"))
    ET.SubElement(information, _q("oms", "FixedStepMaster"), description=OMS_FIXED_STEP_SOLVER,
                  stepSize=_number(scenario.step_s), relativeTolerance=_number(OMS_RELATIVE_TOLERANCE))
    ours = ET.SubElement(annotations, _q("ssc", "Annotation"), type=ANNOTATION_TYPE)
    settings = ET.SubElement(ours, _q("subpilot", "Scenario"))
    settings.text = json.dumps({
        "name": scenario.name, "description": scenario.description, "file": str(scenario.path or ""),
        "overrides": scenario.overrides, "parameters": scenario.parameters,
        "algorithm": scenario.algorithm, "coupling": scenario.coupling,
        "record_interval_s": scenario.record_interval_s, "order": scenario.order, "metrics": scenario.metrics,
    }, default=str)


def export_ssp(scenario: Scenario, out: str | Path, system: System | None = None,
               generator: str = SIGNAL_GENERATOR) -> Path:
    """Write the SSP archive of a resolved scenario to ``out`` (replaced if it
    exists); returns its path.  ``generator``: the model whose FMU carries the
    time-varying signals (:data:`SIGNAL_GENERATOR`, or another of
    :data:`SIGNAL_GENERATORS`: :func:`signal_generator_model`)."""
    out = Path(out)
    system = system or build_system(scenario)
    components, connections = _plan(scenario, system, generator)
    sources: dict[Path, str] = {}
    for comp in components:
        fmu = comp.fmu.resolve()
        if fmu not in sources:
            name, k = fmu.name, 2
            while f"resources/{name}" in sources.values():
                name, k = f"{fmu.stem}_{k}.fmu", k + 1
            sources[fmu] = f"resources/{name}"
        comp.source = sources[fmu]
    tree = ssd_tree(scenario, components, connections)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".part")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr(SSD_NAME, ET.tostring(tree.getroot(), encoding="UTF-8", xml_declaration=True))
        for fmu, arcname in sources.items():
            z.write(fmu, arcname, compress_type=zipfile.ZIP_STORED)  # FMUs are zip files already
    tmp.replace(out)
    return out


# =====================================================================================
# import
# =====================================================================================
def extract_ssp(path: str | Path) -> Path:
    """The folder holding ``SystemStructure.ssd`` of an archive (extracted once per
    content into ``<tmp>/subpilot-ssp/<digest>``), or of an ``.ssd`` file."""
    path = Path(path)
    if not path.is_file():
        raise SspError(f"SSP file not found: {path}")
    if path.suffix.lower() == ".ssd":
        return path.parent
    digest = hashlib.sha256(path.read_bytes()).hexdigest()[:20]
    target = Path(tempfile.gettempdir()) / "subpilot-ssp" / digest
    if (target / ".complete").is_file():
        return target
    partial = target.with_name(digest + f".part{id(path)}")
    shutil.rmtree(partial, ignore_errors=True)
    try:
        with zipfile.ZipFile(path) as z:
            if SSD_NAME not in z.namelist():
                raise SspError(f"{path}: no {SSD_NAME} at the archive's root")
            z.extractall(partial)  # zipfile drops absolute paths and '..' components
    except zipfile.BadZipFile as exc:
        raise SspError(f"{path}: not an SSP archive (zip): {exc}") from None
    (partial / ".complete").write_text(str(path))
    try:
        partial.replace(target)
    except OSError:  # extracted meanwhile by another process
        shutil.rmtree(partial, ignore_errors=True)
    return target


def _attr_float(el: ET.Element, key: str, default: float | None = None, where: str = "") -> float | None:
    text = el.get(key)
    if text is None:
        return default
    try:
        value = float(text)
    except ValueError:
        raise SspError(f"{where}: {key}={text!r} is not a number") from None
    if not math.isfinite(value):
        raise SspError(f"{where}: {key}={text!r} must be finite")
    return value


def _parameter_set(el: ET.Element, where: str) -> list[tuple[str, Any, str | None]]:
    """(name, value, unit) of an ``ssv:ParameterSet``."""
    params = el.find(_q("ssv", "Parameters"))
    out = []
    for p in [] if params is None else params.findall(_q("ssv", "Parameter")):
        name = p.get("name")
        typed = next(iter(p), None)
        if not name or typed is None:
            raise SspError(f"{where}: a parameter without a name or a value")
        tag = typed.tag.rpartition("}")[2]
        text = typed.get("value")
        pw = f"{where}: parameter {name!r}"
        if text is None:
            raise SspError(f"{pw}: no value")
        if tag == "Real":
            value: Any = _attr_float(typed, "value", where=pw)
        elif tag == "Integer":
            try:
                value = int(text)
            except ValueError:
                raise SspError(f"{pw}: {text!r} is not an integer") from None
        elif tag == "Boolean":
            if text not in ("true", "false", "1", "0"):
                raise SspError(f"{pw}: {text!r} is not a boolean")
            value = text in ("true", "1")
        elif tag == "String":
            value = text
        else:
            raise SspError(f"{pw}: values of type {tag} are not supported")
        out.append((name, value, typed.get("unit")))
    return out


def _bindings(comp: ET.Element, ssd_dir: Path, where: str) -> list[tuple[str, Any, str | None]]:
    """Every parameter value bound to a component, in binding order (later ones win)."""
    out = []
    bindings = comp.find(_q("ssd", "ParameterBindings"))
    for binding in [] if bindings is None else bindings.findall(_q("ssd", "ParameterBinding")):
        bw = f"{where}: ParameterBinding"
        if binding.get("prefix"):
            raise SspError(f"{bw}: prefix={binding.get('prefix')!r} is not supported")
        if binding.find(_q("ssd", "ParameterMapping")) is not None:
            raise SspError(f"{bw}: parameter mappings (ssm) are not supported")
        kind = binding.get("type", "application/x-ssp-parameter-set")
        if kind != "application/x-ssp-parameter-set":
            raise SspError(f"{bw}: type {kind!r} is not supported")
        inline = binding.find(_q("ssd", "ParameterValues"))
        source = binding.get("source")
        if inline is not None:
            pset = inline.find(_q("ssv", "ParameterSet"))
            if pset is None:
                raise SspError(f"{bw}: ParameterValues without an ssv:ParameterSet")
            out += _parameter_set(pset, bw)
        elif source:
            if binding.get("sourceBase", "SSD") != "SSD":
                raise SspError(f"{bw}: sourceBase={binding.get('sourceBase')!r} is not supported")
            pset = _read_xml(ssd_dir / _relative_uri(source), ("ssv", "ParameterSet"), f"{bw} {source}")
            out += _parameter_set(pset, f"{bw} {source}")
    return out


def _relative_uri(uri: str) -> str:
    """A ``source`` URI (relative to the SSD, or ``file:``) as a path."""
    parsed = urllib.parse.urlparse(uri)
    if parsed.scheme not in ("", "file"):
        raise SspError(f"source {uri!r}: only files (inside the archive) are supported")
    return urllib.parse.unquote(parsed.path)


def _read_xml(path: Path, root_tag: tuple[str, str], where: str) -> ET.Element:
    """The root element of an XML file, which must be ``root_tag`` (prefix, name)."""
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise SspError(f"{where}: cannot read {path.name}: {exc}") from None
    if root.tag != _q(*root_tag):
        raise SspError(f"{where}: {path.name} is not an SSP 1.0 {root_tag[0]}:{root_tag[1]} (root {root.tag})")
    return root


def _annotation(parent: ET.Element | None, kind: str) -> ET.Element | None:
    if parent is None:
        return None
    annotations = parent.find(_q("ssd", "Annotations"))
    for a in [] if annotations is None else annotations.findall(_q("ssc", "Annotation")):
        if a.get("type") == kind:
            return a
    return None


def _system(root: ET.Element, where: str) -> ET.Element:
    """The SSD's ``ssd:System``, which must be closed (no system-level connectors)."""
    system = root.find(_q("ssd", "System"))
    if system is None:
        raise SspError(f"{where}: no ssd:System")
    system_connectors = system.find(_q("ssd", "Connectors"))
    if system_connectors is not None and len(system_connectors):
        raise SspError(f"{where}: system-level connectors are not supported (a closed system is needed)")
    return system


def _component_fmu(el: ET.Element, ssd_dir: Path, where: str, taken: Iterable[str]) -> tuple[str, Path, ModelInfo]:
    """Name, FMU path and model description of one element of ``ssd:Elements``,
    which must be a co-simulation FMU ``ssd:Component`` whose ``source`` is in the
    archive and whose name is an identifier not in ``taken``."""
    tag = el.tag.rpartition("}")[2]
    name = el.get("name", "")
    cw = f"{where}: component {name!r}"
    if tag != "Component":
        raise SspError(f"{where}: element {name!r}: {tag} elements (nested systems, signal "
                       f"dictionaries) are not supported")
    if el.get("type", FMU_TYPE) != FMU_TYPE:
        raise SspError(f"{cw}: type {el.get('type')!r} is not an FMU")
    if el.get("implementation", "any") == "ModelExchange":
        raise SspError(f"{cw}: implementation='ModelExchange'; the master runs co-simulation FMUs")
    source = el.get("source")
    if not source:
        raise SspError(f"{cw}: no source")
    fmu = (ssd_dir / _relative_uri(source)).resolve()
    if not fmu.is_file():
        raise SspError(f"{cw}: source {source!r} not found in the archive")
    if not name.isidentifier() or name in taken:
        raise SspError(f"{cw}: names must be distinct identifiers")
    try:
        info = model_info(fmu)
    except (FileNotFoundError, ValueError) as exc:
        raise SspError(f"{cw}: {exc}") from None
    return name, fmu, info


def _component_values(el: ET.Element, info: ModelInfo, ssd_dir: Path,
                      cw: str) -> tuple[dict[str, Any], dict[str, Any]]:
    """The (parameters, start values of inputs) a component's parameter bindings
    give its FMU's variables, checked against the FMU's declarations (variable,
    causality, unit)."""
    parameters: dict[str, Any] = {}
    start: dict[str, Any] = {}
    for pname, value, unit in _bindings(el, ssd_dir, cw):
        var = info.variables.get(pname)
        if var is None:
            raise SspError(f"{cw}: parameter binding {pname!r}: {info.model_name} has no such variable")
        if unit and var.unit and unit != var.unit:
            raise SspError(f"{cw}: parameter {pname!r} bound in {unit!r}, the FMU declares {var.unit!r}; "
                           f"give the value in {var.unit!r}")
        if var.causality == "input":
            start[pname] = value
        elif var.causality == "parameter":
            parameters[pname] = float(value) if var.type == "Real" else _choice_name(var, value)
        else:
            raise SspError(f"{cw}: parameter binding {pname!r}: a {var.causality} cannot be set")
    return parameters, start


def _choice_name(var, value: Any) -> Any:
    """The name an Integer choice's ``value`` stands for (the scenario's form), else ``value``."""
    if var.choices and isinstance(value, int) and not isinstance(value, bool) and 0 <= value < len(var.choices):
        return var.choices[value]
    return value


def _read_components(system: ET.Element, ssd_dir: Path,
                     where: str) -> tuple[dict[str, dict[str, Any]], dict[str, ModelInfo]]:
    """The system's ``ssd:Elements``: the scenario's units (FMU, parameters, start
    values) and each unit's model description, by component name."""
    units: dict[str, dict[str, Any]] = {}
    infos: dict[str, ModelInfo] = {}
    elements = system.find(_q("ssd", "Elements"))
    for el in [] if elements is None else list(elements):
        name, fmu, info = _component_fmu(el, ssd_dir, where, units)
        infos[name] = info
        parameters, start = _component_values(el, info, ssd_dir, f"{where}: component {name!r}")
        units[name] = {"fmu": str(fmu), "parameters": parameters, "start": start}
    return units, infos


def _check_transformation(c: ET.Element, a, b, expected: tuple[float, float] | None, lw: str) -> None:
    """Refuse a connection's transformation (``ssc:LinearTransformation`` and
    ``suppressUnitConversion``) unless it is the unit conversion ``expected``
    from ``a``'s unit to ``b``'s that the master applies itself, or none."""
    transformations = [t for t in c if t.tag.rpartition("}")[2] not in ("ConnectionGeometry", "Annotations")]
    suppress = c.get("suppressUnitConversion", "false") in ("true", "1")
    if transformations:
        t = transformations[0]
        if t.tag != _q("ssc", "LinearTransformation"):
            raise SspError(f"{lw}: transformation {t.tag.rpartition('}')[2]} is not supported")
        got = (_attr_float(t, "factor", 1.0, lw), _attr_float(t, "offset", 0.0, lw))
        if not suppress and got != (1.0, 0.0):
            raise SspError(f"{lw}: a LinearTransformation in addition to the unit conversion "
                           f"(suppressUnitConversion is not true) is not supported")
        if suppress and (expected is None or not _same_conversion(got, expected)):
            raise SspError(f"{lw}: LinearTransformation factor {got[0]!r}, offset {got[1]!r} is not the unit "
                           f"conversion {a.unit} -> {b.unit} the master applies ({expected}); other "
                           f"transformations are not supported")
    elif suppress and expected not in (None, (1.0, 0.0)):
        raise SspError(f"{lw}: suppressUnitConversion between {a.unit} and {b.unit} without a transformation "
                       f"is not supported (the master converts declared units)")


def _read_connections(system: ET.Element, infos: Mapping[str, ModelInfo], where: str) -> dict[str, str]:
    """The system's ``ssd:Connections`` as the scenario's connections (target
    ``unit.input`` -> source ``unit.output``), between known connectors of
    components, each input fed at most once, transformations checked."""
    connections: dict[str, str] = {}
    conns = system.find(_q("ssd", "Connections"))
    for c in [] if conns is None else conns.findall(_q("ssd", "Connection")):
        su, sv, tu, tv = (c.get(k) for k in ("startElement", "startConnector", "endElement", "endConnector"))
        lw = f"{where}: connection {su}.{sv} -> {tu}.{tv}"
        if not su or not tu:
            raise SspError(f"{lw}: connections to the system's own connectors are not supported")
        if su not in infos or tu not in infos:
            raise SspError(f"{lw}: unknown component")
        a, b = infos[su].variables.get(sv), infos[tu].variables.get(tv)
        if a is None or b is None:
            raise SspError(f"{lw}: unknown connector")
        expected = unit_conversion(a.unit, b.unit, infos[su].unit_definitions, infos[tu].unit_definitions)
        _check_transformation(c, a, b, expected, lw)
        target = f"{tu}.{tv}"
        if target in connections:
            raise SspError(f"{lw}: input {target} is already fed by {connections[target]}")
        connections[target] = f"{su}.{sv}"
    return connections


def _start_unconnected_inputs(units: dict[str, dict[str, Any]], infos: Mapping[str, ModelInfo],
                              connections: Mapping[str, str], signals: Mapping[str, Any], where: str) -> None:
    """Give every input that no connection, signal or binding sets its FMU's start
    value as an explicit start (the master refuses unconnected inputs), but the FMU's
    optional inputs: left alone, they keep the FMU's own default (the plant's command
    speed follows its parameter, which a fixed start would not)."""
    for name, unit in units.items():
        info = infos[name]
        for inp in info.inputs:
            q = f"{name}.{inp}"
            if q in connections or q in signals or inp in unit["start"] or inp in info.optional_inputs:
                continue
            start = info.variables[inp].start
            if start is None:
                raise SspError(f"{where}: input {q} is not connected and its FMU gives no start value")
            unit["start"][inp] = float(start) if info.variables[inp].type == "Real" else start


def _read_experiment(root: ET.Element, where: str) -> tuple[dict[str, Any], dict[str, Any]]:
    """The scenario parameters (``stop_time_s``, ``step_s``) and simulation settings
    (``start_time_s``) of the SSD's ``ssd:DefaultExperiment`` and its libcosim
    ``baseStepSize`` annotation (else :data:`DEFAULT_STEP_S`)."""
    experiment = root.find(_q("ssd", "DefaultExperiment"))
    params: dict[str, Any] = {}
    simulation: dict[str, Any] = {}
    if experiment is not None:
        start_t = _attr_float(experiment, "startTime", None, f"{where}: DefaultExperiment")
        stop = _attr_float(experiment, "stopTime", None, f"{where}: DefaultExperiment")
        if stop is not None:
            params["stop_time_s"] = stop
        if start_t is not None:
            simulation["start_time_s"] = start_t
    params["step_s"] = _osp_step(experiment, where) or DEFAULT_STEP_S
    return params, simulation


def _our_settings(root: ET.Element, where: str) -> dict[str, Any] | None:
    """The JSON of our own annotation (:data:`ANNOTATION_TYPE`, written by
    :func:`export_ssp` on the ``ssd:System``; older exports wrote it at the SSD's
    root), or None when the archive has none."""
    ours = _annotation(root.find(_q("ssd", "System")), ANNOTATION_TYPE)
    if ours is None:
        ours = _annotation(root, ANNOTATION_TYPE)
    settings_el = None if ours is None else ours.find(_q("subpilot", "Scenario"))
    if settings_el is None or not settings_el.text:
        return None
    try:
        return json.loads(settings_el.text)
    except ValueError as exc:
        raise SspError(f"{where}: annotation {ANNOTATION_TYPE}: {exc}") from None


def read_ssd(ssd_dir: Path, where: str, generators_as_signals: bool = True) -> dict[str, Any]:
    """A scenario document (see :func:`master.scenario.from_document`) from the
    ``SystemStructure.ssd`` in ``ssd_dir``; ``generators_as_signals=False`` keeps
    SignalGenerator components as units (the system exactly as an FMU-only host
    such as libcosim runs it)."""
    root = _read_xml(ssd_dir / SSD_NAME, ("ssd", "SystemStructureDescription"), where)
    system = _system(root, where)
    units, infos = _read_components(system, ssd_dir, where)
    connections = _read_connections(system, infos, where)
    signals = _generators_to_signals(units, infos, connections) if generators_as_signals else {}
    _start_unconnected_inputs(units, infos, connections, signals, where)

    params, simulation = _read_experiment(root, where)
    doc: dict[str, Any] = {"name": root.get("name") or system.get("name") or "ssp",
                           "description": system.get("description", ""), "parameters": params}
    settings = _our_settings(root, where)
    metrics: dict[str, Any] = {}
    if settings is not None:
        doc["name"] = settings.get("name") or doc["name"]
        doc["description"] = settings.get("description") or doc["description"]
        for key in ("algorithm", "coupling", "record_interval_s", "order"):
            if settings.get(key) is not None:
                simulation[key] = settings[key]
        metrics = settings.get("metrics") or {}
    name = str(doc["name"]).strip()
    if not name or name.startswith(".") or any(c in name for c in "/\\\0") or len(name) > 100:
        doc["name"] = Path(where).stem  # the name makes the output folder runs/<name>
    if "order" in simulation and sorted(simulation["order"]) != sorted(units):
        del simulation["order"]  # the order named units the archive does not have as such
    doc.update(simulation=simulation, units=units, connections=connections, signals=signals, metrics=metrics)
    return doc


def _same_conversion(a: tuple[float, float], b: tuple[float, float]) -> bool:
    return all(math.isclose(x, y, rel_tol=CONVERSION_RTOL, abs_tol=1e-15) for x, y in zip(a, b))


def _osp_step(experiment: ET.Element | None, where: str) -> float | None:
    osp = _annotation(experiment, OSP_ANNOTATION_TYPE)
    if osp is None:
        return None
    fixed = osp.find(f"{_q('osp', 'Algorithm')}/{_q('osp', 'FixedStepAlgorithm')}")
    return None if fixed is None else _attr_float(fixed, "baseStepSize", None, f"{where}: osp:FixedStepAlgorithm")


def _generators_to_signals(units: dict[str, dict[str, Any]], infos: dict[str, ModelInfo],
                           connections: dict[str, str]) -> dict[str, dict[str, Any]]:
    """Replace SignalGenerator components (outputs only into inputs of their unit)
    by the scenario signals they describe; returns the signals."""
    signals: dict[str, dict[str, Any]] = {}
    for name in list(units):
        info = infos[name]
        if info.model_name not in SIGNAL_GENERATORS:
            continue
        fed = [(t, s) for t, s in connections.items() if s.partition(".")[0] == name]
        if not fed or any(not _same_unit(info, s.partition(".")[2], infos[t.partition(".")[0]], t.partition(".")[2])
                          for t, s in fed):
            continue  # kept as a unit
        values = {v: _choice_name(info.variables[v], info.variables[v].start)
                  for v in info.variables if info.variables[v].causality == "parameter"}
        values.update(units[name]["parameters"])
        _breakpoints_to_lists(values)
        kind = values.get("kind")
        try:
            keys = signal_keys(kind)[1:]  # the generator's parameters are the signal's keys
        except KeyError:
            continue  # not a kind the master knows: kept as a unit
        if any(key not in values for key in keys):
            continue  # a generator of another make: kept as a unit
        spec: dict[str, Any] = {"kind": kind}
        for key in keys:
            value = values[key]
            if key in ("times_s", "values"):
                if isinstance(value, str):   # an older archive: numbers in a String parameter
                    value = [float(x) for x in re.split(r"[\s,;]+", value.strip().strip("[]")) if x]
            elif key != "interpolation":
                value = float(value)
            spec[key] = value
        for target, _ in fed:
            signals[target] = dict(spec)
            del connections[target]
        del units[name]
    return signals


def _breakpoints_to_lists(values: dict[str, Any]) -> None:
    """A generator's ``breakpoints`` and ``time_<k>_s``, ``value_<k>`` (the Integer
    count and the Reals of its FMU) as the scenario's lists ``times_s``, ``values``,
    in place; a generator of String lists (older archives) is left as it is."""
    n = values.get("breakpoints")
    if "times_s" in values or isinstance(n, bool) or not isinstance(n, (int, float)):
        return
    n = int(n)
    if not all(f"time_{k}_s" in values and f"value_{k}" in values for k in range(1, n + 1)):
        return
    values["times_s"] = [float(values[f"time_{k}_s"]) for k in range(1, n + 1)]
    values["values"] = [float(values[f"value_{k}"]) for k in range(1, n + 1)]


def _same_unit(a: ModelInfo, av: str, b: ModelInfo, bv: str) -> bool:
    conv = unit_conversion(a.variables[av].unit, b.variables[bv].unit, a.unit_definitions, b.unit_definitions)
    return conv == (1.0, 0.0)


def scenario_from_ssp(path: str | Path, overrides: Iterable[str] | Mapping[str, Any] | None = None,
                      generators_as_signals: bool = True) -> Scenario:
    """A :class:`master.scenario.Scenario` from an SSP archive (or a
    ``SystemStructure.ssd``), with ``--set`` style overrides (``stop_time_s=60``,
    ``plant.initial_depth_ft=50``); see :func:`read_ssd` for
    ``generators_as_signals``."""
    path = Path(path)
    doc = read_ssd(extract_ssp(path), str(path), generators_as_signals)
    return from_document(doc, path, parse_overrides(overrides))
