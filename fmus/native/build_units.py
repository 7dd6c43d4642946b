"""Build the native twins of the Python FMUs: ``<Name>Native.fmu``, no Python at run time.

A native unit is three things compiled together with the system compiler
(``build_native.compile_command``: ``-ffp-contract=off``, ``-lm`` and nothing else):

* the one runtime, ``runtime/fmi2_runtime.c`` (the FMI 2.0 API) and
  ``runtime/numerics.c`` (RK4, sub-steps, the inverse, the solve, expm), for every unit;
* the unit's hand-written ``model.c`` (what is not an equation), e.g.
  ``submarine_plant/model.c``;
* two generated headers: ``<unit>_generated.h``, the unit's equations traced from the
  Python (``generate.py``), and ``config.h``, its variable table, written here from
  the model description of its Python twin (:func:`twin_model_description`) and the
  twin's ``RANGES`` and ``INPUT_DEFAULTS``.

The same compile command is run for win64 too when mingw-w64 is here (``cross.py``: one
hook in :func:`build_unit`, nothing per unit).

The model description *is* the twin's (variables, value references, causality,
variability, units, descriptions, start values, min/max, ModelStructure, default
experiment); only ``modelIdentifier``, the binary's name, ``guid``, ``generationTool``,
``generationDateAndTime`` and ``needsExecutionTool`` differ.  The FMU's ``sources/``
holds everything it was compiled from, and nothing of the build machine's paths.

    python fmus/native/build_units.py build/fmus      # every native unit

Each native unit is built as an FMI 3.0 Co-Simulation FMU too, ``<Name>Native3``
(:func:`build_unit` with ``fmi=3``): the same sources and config.h but for its identifier
and token, compiled with ``runtime/fmi3_runtime.c`` (the FMI 3.0 API over the one runtime)
in place of ``fmi2_runtime.c``; its model description is the FMI 2.0 one in FMI 3.0's
form (:func:`fmi3_model_description`).

    python fmus/native/build_units.py build/fmus 3    # every native unit, FMI 3.0
"""
from __future__ import annotations

import dataclasses
import datetime
import hashlib
import importlib.util
import shutil
import subprocess
import sys
import tempfile
import uuid
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path
from typing import Callable, Mapping

HERE = Path(__file__).resolve().parent
RUNTIME = HERE / "runtime"
RUNTIME_FILES = ("fmi2_runtime.c", "model.h", "numerics.c", "numerics.h")


def _sibling(name: str):
    """A module of this folder (it is not a package), loaded once."""
    key = f"subpilot_native_{name}"
    if key not in sys.modules:
        spec = importlib.util.spec_from_file_location(key, HERE / f"{name}.py")
        module = importlib.util.module_from_spec(spec)
        sys.modules[key] = module
        spec.loader.exec_module(module)
    return sys.modules[key]


build_native = _sibling("build_native")   # the compiler, headers and platform of the native actuator
cross = _sibling("cross")                 # the same build for win64 (mingw-w64), when its compiler is here
NativeBuildError = build_native.NativeBuildError


@dataclasses.dataclass(frozen=True)
class NativeUnit:
    """A native twin: its model name, its Python twin's (a row of subpilot.registry),
    the folder of its model.c, the generator of its equations (the header it writes:
    ``header``, default ``<folder>_generated.h``), the values of its String parameters
    and the hand-written headers it shares with other units (paths under fmus/native)."""

    name: str
    twin: str
    folder: str
    generated: Callable[[], str]
    choices: Mapping[str, tuple[str, ...]] = dataclasses.field(default_factory=dict)
    header: str = ""
    shared: tuple[str, ...] = ()

    @property
    def generated_header(self) -> str:
        return self.header or f"{self.folder}_generated.h"


def _generated(function: str) -> Callable[[], str]:
    """The generator ``function`` of generate.py (loaded when called)."""
    return lambda: getattr(_sibling("generate"), function)()


#: model name -> its native unit
NATIVE_UNITS: dict[str, NativeUnit] = {u.name: u for u in (
    NativeUnit("SubmarinePlantNative", "SubmarinePlant", "submarine_plant", _generated("submarine_plant_c")),
    NativeUnit("LinearPlantNative", "LinearPlant", "linear_plant", _generated("linear_plant_c")),
    NativeUnit("PlaneActuatorNative", "PlaneActuator", "plane_actuator", _generated("actuator_c"),
               header="actuator_generated.h", shared=("actuator/actuator_step.h", "compensator/error_limit.h")),
    NativeUnit("PlaneActuatorsNative", "PlaneActuators", "plane_actuators", _generated("actuator_c"),
               header="actuator_generated.h", shared=("actuator/actuator_step.h", "compensator/error_limit.h")),
    NativeUnit("SteadyStateDecouplingNative", "SteadyStateDecoupling", "steady_state_decoupling",
               _generated("steady_state_decoupling_c"), {"limit_speed_source": ("measured", "command")},
               shared=("compensator/compensator_step.h", "compensator/error_limit.h")),
    NativeUnit("TotalDecouplingNative", "TotalDecoupling", "total_decoupling", _generated("total_decoupling_c"),
               shared=("compensator/compensator_step.h",)),
    NativeUnit("DesignedCompensatorNative", "DesignedCompensator", "designed_compensator",
               _generated("designed_compensator_c"), shared=("compensator/error_limit.h",)),
    NativeUnit("SignalGeneratorNative", "SignalGenerator", "signal_generator", _generated("signal_generator_c")),
    NativeUnit("ZigZagNative", "ZigZag", "zigzag", _generated("zigzag_c")),
    NativeUnit("JamRecoveryNative", "JamRecovery", "jam_recovery", _generated("jam_recovery_c")),
)}

#: Python model name -> the model name of its native twin
NATIVE_TWINS: dict[str, str] = {u.twin: u.name for u in NATIVE_UNITS.values()}

#: what the pythonfmu FMUs declare in <CoSimulation> (build.py passes the same to pythonfmu)
CO_SIMULATION_OPTIONS = {"canGetAndSetFMUstate": "true", "canSerializeFMUstate": "true",
                         "canHandleVariableCommunicationStepSize": "true"}


def twin_model_description(twin: str) -> ET.Element:
    """The model description of the Python FMU ``twin``, as pythonfmu's builder makes it
    (the slave instantiated, :meth:`subpilot.fmi_adapter.UnitSlave.to_xml`, the
    capability flags of build.py)."""
    from subpilot.registry import fmu_class
    with tempfile.TemporaryDirectory() as tmp:
        root = fmu_class(twin)(instance_name="dummyInstance", resources=tmp).to_xml()
    cs = root.find("CoSimulation")
    for key, value in CO_SIMULATION_OPTIONS.items():
        cs.set(key, value)
    return root


def config_h(unit: NativeUnit, root: ET.Element) -> str:
    """The unit's variable table for the runtime (model.h's Variable), from its model
    description and its twin's RANGES and INPUT_DEFAULTS."""
    from subpilot.registry import UNITS
    unit_cls = UNITS[unit.twin]
    variables = list(root.find("ModelVariables"))
    vr_of = {sv.get("name"): int(sv.get("valueReference")) for sv in variables}
    assert sorted(vr_of.values()) == list(range(len(variables))), "value references 0 .. n-1"
    outputs = [vr_of[name] for name in unit_cls.OUTPUTS]
    assert outputs == list(range(outputs[0], outputs[0] + len(outputs))), "outputs in one run, in OUTPUTS order"
    lines, choices = [], []
    for sv in sorted(variables, key=lambda sv: int(sv.get("valueReference"))):
        name, typ = sv.get("name"), sv[0]
        causality = {"input": "CAUSALITY_INPUT", "output": "CAUSALITY_OUTPUT",
                     "parameter": "CAUSALITY_PARAMETER"}[sv.get("causality")]
        allowed = unit_cls.RANGES.get(name)
        if typ.tag == "Real":
            start = float(typ.get("start", "0"))
            kind, choice = "TYPE_REAL", "NULL, 0"
        elif typ.tag == "Integer":
            start = float(int(typ.get("start", "0")))
            kind, choice = "TYPE_INTEGER", "NULL, 0"
        elif typ.tag == "Boolean":
            start = 1.0 if typ.get("start") == "true" else 0.0
            kind, choice = "TYPE_BOOLEAN", "NULL, 0"
        elif typ.tag == "String":
            options = unit.choices[name]
            start = float(options.index(typ.get("start")))
            choices.append(f"static const char *const CHOICES_{name}[] = {{{', '.join(f'{c!r}' for c in options)}}};"
                           .replace("'", '"'))
            kind, choice = "TYPE_STRING", f"CHOICES_{name}, {len(options)}"
        else:
            raise NativeBuildError(f"{unit.twin}: {typ.tag} variable {name} has no native form yet")
        default = unit_cls.INPUT_DEFAULTS.get(name, None) if causality == "CAUSALITY_INPUT" else None
        follows = ("NOT_OPTIONAL" if default is None else
                   str(vr_of[default]) if isinstance(default, str) else "OPTIONAL_NUMBER")
        lo, hi = typ.get("min"), typ.get("max")
        lines.append(f'    {{"{name}", {kind}, {causality}, {start!r}, {int(lo is not None)}, {int(hi is not None)}, '
                     f'{int(bool(allowed and allowed.exclusive_minimum))}, {float(lo or 0)!r}, {float(hi or 0)!r}, '
                     f'{follows}, {choice}}}')
    enum = ",\n".join(f"    VR_{sv.get('name')} = {sv.get('valueReference')}" for sv in variables)
    return "\n".join([
        f"/* Generated by fmus/native/build_units.py from the model description of {unit.twin} and",
        f" * {unit_cls.__module__}.{unit_cls.__name__}'s RANGES and INPUT_DEFAULTS.  Do not edit. */",
        "#ifndef SUBPILOT_CONFIG_H", "#define SUBPILOT_CONFIG_H", '#include "model.h"',
        f'#define MODEL_IDENTIFIER "{unit.name}"',
        f'#define MODEL_GUID "{root.get("guid")}"',
        f"#define N_VARIABLES {len(variables)}",
        f"#define FIRST_OUTPUT_VR {outputs[0]}",
        f"#define HAS_FEEDTHROUGH {int(any(unit_cls.FEEDTHROUGH.get(o) for o in unit_cls.OUTPUTS))}",
        f"enum {{\n{enum}\n}};",
        *choices,
        f"static const Variable VARIABLES[N_VARIABLES] = {{\n" + ",\n".join(lines) + "\n};",
        "#endif", ""])


def native_model_description(unit: NativeUnit, digest: str) -> ET.Element:
    """The twin's model description with this unit's identifier, guid and generation tool."""
    root = twin_model_description(unit.twin)
    root.set("guid", "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, f"subpilot:{unit.name}:{digest}")) + "}")
    root.set("generationTool", "subpilot fmus/native/build_units.py (sympy trace, C runtime)")
    root.set("generationDateAndTime", datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"))
    cs = root.find("CoSimulation")
    cs.set("modelIdentifier", unit.name)
    cs.set("needsExecutionTool", "false")
    return root


def sources(unit: NativeUnit) -> dict[str, bytes]:
    """Every file the unit is compiled from but config.h (it holds the guid), by its name in
    ``sources/``: the runtime, the model, the generated equations."""
    files = {name: (RUNTIME / name).read_bytes() for name in RUNTIME_FILES}
    files["model.c"] = (HERE / unit.folder / "model.c").read_bytes()
    for shared in unit.shared:
        files[Path(shared).name] = (HERE / shared).read_bytes()
    files[unit.generated_header] = unit.generated().encode()
    return files


def source_files(unit: NativeUnit) -> list[Path]:
    """The files of the source tree the unit depends on (build.py's digest; with the
    subpilot package's stamp, which covers the Python the equations are traced from)."""
    return [RUNTIME / n for n in RUNTIME_FILES] + [HERE / unit.folder / "model.c", HERE / "generate.py",
                                                  Path(__file__), HERE / "build_native.py", HERE / "cross.py"] + [
        HERE / shared for shared in unit.shared]


#: the FMI 3.0 API over the runtime (it compiles fmi2_runtime.c into itself), and the suffix
#: of the FMI 3.0 builds' model names: ``SubmarinePlantNative`` -> ``SubmarinePlantNative3``
FMI3_RUNTIME, FMI3_SUFFIX = "fmi3_runtime.c", "3"


def fmi3_unit(unit: NativeUnit) -> NativeUnit:
    """The FMI 3.0 build of ``unit``: the same unit under ``<name>3``."""
    return dataclasses.replace(unit, name=unit.name + FMI3_SUFFIX)


def fmi3_model_description(root: ET.Element) -> ET.Element:
    """The FMI 3.0 form of a native unit's model description (``fmi3_description.py``)."""
    return _sibling("fmi3_description").fmi3_model_description(root)


def fmi3_platform_folder() -> str:
    """FMI 3.0's binaries folder of this platform (``x86_64-linux``; build_native's rule)."""
    return {"linux64": "x86_64-linux"}[build_native.platform_folder()]


def fmi3_source_files(unit: NativeUnit) -> list[Path]:
    """:func:`source_files` of the FMI 3.0 build: those and the FMI 3.0 layer."""
    return source_files(unit) + [RUNTIME / FMI3_RUNTIME, HERE / "fmi3_description.py"]


def build_unit(unit: NativeUnit, out_dir: Path, fmi: int = 2) -> Path:
    """Build ``out_dir/<name>.fmu`` (``fmi=3``: ``out_dir/<name>3.fmu``, FMI 3.0); returns its
    path (:class:`NativeBuildError` when it cannot)."""
    files = sources(unit)
    runtime_c = "fmi2_runtime.c"
    if fmi == 3:
        unit, runtime_c = fmi3_unit(unit), FMI3_RUNTIME
        files[FMI3_RUNTIME] = (RUNTIME / FMI3_RUNTIME).read_bytes()
    digest = hashlib.sha256(b"".join(hashlib.sha256(v).digest() for _, v in sorted(files.items()))).hexdigest()
    root = native_model_description(unit, digest)
    files["config.h"] = config_h(unit, root).encode()
    documented = root   # documentation_html reads the FMI 2.0 form
    if fmi == 3:
        root = fmi3_model_description(root)
    ET.indent(root, "\t")
    xml = b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="utf-8")
    folder = build_native.platform_folder() if fmi == 2 else fmi3_platform_folder()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=f"build_{unit.name}_") as tmp:
        tmp = Path(tmp)
        src = tmp / "sources"
        src.mkdir()
        for name, content in files.items():
            (src / name).write_bytes(content)
        # relative paths, compiled from the temporary folder: no path of this machine in the binary
        headers = tmp / "fmi2"
        shutil.copytree(build_native.fmi2_header_dir(), headers)
        cmd = [build_native.find_compiler(), *build_native.CFLAGS, "-Ifmi2", "-Isources",
               f"sources/{runtime_c}", "sources/numerics.c", "sources/model.c",
               "-o", f"{unit.name}.so", *build_native.LIBS]
        proc = subprocess.run(cmd, cwd=tmp, capture_output=True, text=True)
        if proc.returncode != 0:
            raise NativeBuildError(f"compiling {unit.name} failed ({' '.join(cmd)}):\n{proc.stderr}")
        try:  # the same command for every other platform whose compiler is here (cross.py)
            others = cross.binaries(tmp, cmd, folder)
        except cross.CrossBuildError as exc:
            raise NativeBuildError(str(exc)) from None
        partial = tmp / f"{unit.name}.fmu"
        with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as fmu:
            fmu.writestr("modelDescription.xml", xml)
            fmu.write(tmp / f"{unit.name}.so", f"binaries/{folder}/{unit.name}.so")
            for other, binary in others:
                fmu.write(binary, f"binaries/{other}/{binary.name}")
            for name in sorted(files):
                fmu.writestr(f"sources/{name}", files[name])
            fmu.writestr("documentation/index.html", build_native.documentation_html(documented, _model_html(unit, fmi)))
        dest = out_dir / f"{unit.name}.fmu"
        shutil.move(str(partial), dest)
    return dest


def _model_html(unit: NativeUnit, fmi: int = 2) -> str:
    api = ("" if fmi == 2 else "as FMI 3.0 (<code>sources/fmi3_runtime.c</code>, the FMI 3.0 API over it) ")
    return (f"<p>The native twin of the Python FMU <code>{unit.twin}</code>: the same variables, the same "
            f"equations, traced from the Python source into C at build time (<code>sources/"
            f"{unit.generated_header}</code>) and compiled {api}with subpilot's one runtime "
            f"(<code>sources/fmi2_runtime.c</code>, <code>sources/numerics.c</code>) and the unit's "
            f"<code>sources/model.c</code>. No Python or other run time is needed.</p>")


if __name__ == "__main__":
    target = Path(sys.argv[1]) if len(sys.argv) > 1 else HERE.parents[1] / "build" / "fmus"
    for unit in NATIVE_UNITS.values():
        print(build_unit(unit, target, int(sys.argv[2]) if len(sys.argv) > 2 else 2))
