"""An FMI 2.0 Co-Simulation model description in FMI 3.0's form, for the native units'
FMI 3.0 builds (``build_units.build_unit(unit, out, fmi=3)``).

What it keeps, element by element: the model's attributes (the guid becomes the
``instantiationToken``), the capability flags (``canGetAndSetFMUState``,
``canSerializeFMUState``, ``canHandleVariableCommunicationStepSize``, FMI 3.0's spelling),
``UnitDefinitions`` as they are, every ``SimpleType`` as its ``Float64Type``/``Int32Type``/...,
``LogCategories``, ``DefaultExperiment``, and every variable with its name, value
reference, causality, variability, initial, description, declared type, unit, start, min
and max (``Real`` -> ``Float64``, ``Integer`` -> ``Int32``; a ``String``'s start is a
``<Start value=>`` child), its ``<Annotations><Tool name=X>`` as FMI 3.0's
``<Annotation type=X>``; ``ModelStructure``'s ``Outputs``/``InitialUnknowns`` with their
dependencies, from FMI 2.0's 1-based indices to FMI 3.0's value references.

What FMI 3.0 adds: the one independent variable, ``time`` (s), which FMI 2.0 leaves
implicit; it takes the first value reference after the unit's own (the runtime answers
``fmi3GetFloat64`` of it with the instance's time).  The unit's variables keep their value
references.
"""
from __future__ import annotations

import xml.etree.ElementTree as ET

#: FMI 2.0 type element -> FMI 3.0 variable element (and ``<X>Type`` in TypeDefinitions)
TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String",
         "Enumeration": "Enumeration"}
#: FMI 3.0's CoSimulation attributes from FMI 2.0's (the others are dropped or fixed below)
CAPABILITIES = {"canGetAndSetFMUstate": "canGetAndSetFMUState", "canSerializeFMUstate": "canSerializeFMUState",
                "canHandleVariableCommunicationStepSize": "canHandleVariableCommunicationStepSize",
                "needsExecutionTool": "needsExecutionTool",
                "canBeInstantiatedOnlyOncePerProcess": "canBeInstantiatedOnlyOncePerProcess"}
#: what these FMUs do not do, said explicitly (FMI 3.0's defaults, but a reader need not know them)
WITHOUT = {"providesDirectionalDerivatives": "false", "providesAdjointDerivatives": "false",
           "providesPerElementDependencies": "false", "maxOutputDerivativeOrder": "0",
           "providesIntermediateUpdate": "false", "mightReturnEarlyFromDoStep": "false",
           "canReturnEarlyAfterIntermediateUpdate": "false", "hasEventMode": "false",
           "providesEvaluateDiscreteStates": "false"}
#: the model attributes of FMI 3.0, in the schema's order
MODEL_ATTRIBUTES = ("modelName", "description", "author", "version", "copyright", "license",
                    "generationTool", "generationDateAndTime", "variableNamingConvention")
TIME = "time"


def fmi3_model_description(root2: ET.Element) -> ET.Element:
    """The FMI 3.0 model description of the FMI 2.0 one ``root2`` (not changed)."""
    root = ET.Element("fmiModelDescription", {"fmiVersion": "3.0"})
    for key in MODEL_ATTRIBUTES[:1]:
        root.set(key, root2.get(key))
    root.set("instantiationToken", root2.get("guid"))
    for key in MODEL_ATTRIBUTES[1:]:
        if root2.get(key) is not None:
            root.set(key, root2.get(key))
    cs2 = root2.find("CoSimulation")
    cs = ET.SubElement(root, "CoSimulation", {"modelIdentifier": cs2.get("modelIdentifier")})
    for old, new in CAPABILITIES.items():
        if cs2.get(old) is not None:
            cs.set(new, cs2.get(old))
    cs.attrib.update(WITHOUT)
    units = root2.find("UnitDefinitions")
    units = ET.SubElement(root, "UnitDefinitions") if units is None else _append(root, units)
    if units.find("Unit[@name='s']") is None:
        ET.SubElement(ET.SubElement(units, "Unit", {"name": "s"}), "BaseUnit", {"s": "1"})
    types = root2.find("TypeDefinitions")
    if types is not None:
        into = ET.SubElement(root, "TypeDefinitions")
        for simple in types:
            typ = simple[0]
            ET.SubElement(into, f"{TYPES[typ.tag]}Type", {"name": simple.get("name"), **typ.attrib})
    for tag in ("LogCategories", "DefaultExperiment"):
        element = root2.find(tag)
        if element is not None:
            _append(root, element)
    for category in root.iter("Category"):
        if category.get("description"):
            category.set("description", category.get("description").replace("fmi2", "fmi3"))
    variables2 = list(root2.find("ModelVariables"))
    vr_at = {k + 1: sv.get("valueReference") for k, sv in enumerate(variables2)}   # FMI 2.0 index -> vr
    names = {sv.get("name") for sv in variables2}
    if TIME in names:
        raise ValueError(f"a variable is named {TIME!r}: FMI 3.0's independent variable needs that name")
    variables = ET.SubElement(root, "ModelVariables")
    ET.SubElement(variables, "Float64", {"name": TIME, "valueReference": str(len(variables2)),
                                         "causality": "independent", "variability": "continuous",
                                         "description": "Simulation time", "unit": "s"})
    for sv in variables2:
        variables.append(_variable(sv))
    structure = ET.SubElement(root, "ModelStructure")
    for group, tag in (("Outputs", "Output"), ("InitialUnknowns", "InitialUnknown")):
        for unknown in root2.findall(f"ModelStructure/{group}/Unknown"):
            attrs = {"valueReference": vr_at[int(unknown.get("index"))]}
            deps = unknown.get("dependencies")
            if deps is not None:
                attrs["dependencies"] = " ".join(vr_at[int(i)] for i in deps.split())
            if unknown.get("dependenciesKind") is not None:
                attrs["dependenciesKind"] = unknown.get("dependenciesKind")
            ET.SubElement(structure, tag, attrs)
    return root


def _append(root: ET.Element, element: ET.Element) -> ET.Element:
    """A copy of ``element`` appended to ``root``."""
    copy = ET.fromstring(ET.tostring(element))
    root.append(copy)
    return copy


def _variable(sv: ET.Element) -> ET.Element:
    """One ScalarVariable as its FMI 3.0 variable element."""
    typ = sv[0]
    attrs = {k: v for k, v in sv.attrib.items()}
    start = typ.get("start")
    attrs.update({k: v for k, v in typ.attrib.items() if k != "start" and not (typ.tag == "String")})
    if start is not None and typ.tag != "String":
        attrs["start"] = start
    var = ET.Element(TYPES[typ.tag], attrs)
    if typ.tag == "String" and start is not None:
        ET.SubElement(var, "Start", {"value": start})
    annotations = sv.find("Annotations")
    if annotations is not None:
        into = ET.SubElement(var, "Annotations")
        for tool in annotations.findall("Tool"):
            annotation = ET.SubElement(into, "Annotation", {"type": tool.get("name")})
            for child in tool:
                annotation.append(ET.fromstring(ET.tostring(child)))
    return var
