"""Tiny pythonfmu FMUs for testing the master (and for measuring its overhead):

* ``MasterGain``: ``y = k * u`` (direct feedthrough), units declared by parameter;
* ``MasterIntegrator``: ``x' = u`` (no feedthrough, exact for a held input), with
  state get/set;
* ``MasterFaulty``: passes ``u`` through to ``y`` and fails (FMI error, or a
  non-finite output with ``mode = "nan"``) once ``t >= fail_time_s``;
* ``MasterPassThroughPython``: ``y = u`` at the end of each step (no direct
  feedthrough), and its native twin ``MasterPassThrough`` (``passthrough.c``,
  plain C): trivial units whose own work is negligible, for measuring what a
  master costs per FMU and step (``python -m master bench``).

:func:`build_test_fmus` builds the pythonfmu ones into a folder (a few seconds;
cached by the caller), :func:`build_native_passthrough` the C one (needs a C
compiler and fmpy's FMI headers).  They depend on pythonfmu only, not on subpilot;
in a checkout of the project their binary is the project's export library
(``fmus/export/pyfmi2.c``), as the project's own FMUs': pythonfmu 0.7.0's binary
corrupts the heap when the process exits (see that file), and the tests load these
FMUs in the pytest process itself.
"""
from __future__ import annotations

import shutil
import subprocess
import tempfile
import zipfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
SCRIPTS = {
    "MasterGain": HERE / "master_gain_fmu.py",
    "MasterIntegrator": HERE / "master_integrator_fmu.py",
    "MasterFaulty": HERE / "master_faulty_fmu.py",
    "MasterPassThroughPython": HERE / "master_pass_through_fmu.py",
}


#: the project's export library builder, where the project's sources are (a checkout)
EXPORT_BUILDER = HERE.parents[1] / "fmus" / "export" / "build_export.py"


def _export_builder():
    if not EXPORT_BUILDER.exists():
        return None
    import importlib.util
    spec = importlib.util.spec_from_file_location("subpilot_build_export_testfmus", EXPORT_BUILDER)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def build_test_fmus(dest: str | Path) -> dict[str, Path]:
    """Build every test FMU into ``dest``; returns model name -> path."""
    from pythonfmu.builder import FmuBuilder
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    export = _export_builder()
    out = {}
    for name, script in SCRIPTS.items():
        target = dest / f"{name}.fmu"
        if not target.exists():
            partial = dest / f".{name}.partial.fmu"
            FmuBuilder.build_FMU(script, dest=partial, canGetAndSetFMUstate=True,
                                 canHandleVariableCommunicationStepSize=True)
            if export is not None:
                export.install_into(partial, name, export.build_library(HERE.parents[1] / "build" / "export"))
            partial.replace(target)
        out[name] = target
    return out


#: the native pass-through: its C source and the GUID both it and the model description carry
PASSTHROUGH_C = HERE / "passthrough.c"
PASSTHROUGH_GUID = "{8f0b6d52-1976-4e11-a7c3-5a55e1f0a001}"

PASSTHROUGH_XML = f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="MasterPassThrough" guid="{PASSTHROUGH_GUID}"
  description="y = u at the end of each step (native C, for measuring a master)"
  generationTool="master.testfmus" variableNamingConvention="structured" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="MasterPassThrough" canHandleVariableCommunicationStepSize="true"
    canNotUseMemoryManagementFunctions="true"/>
  <DefaultExperiment startTime="0.0" stopTime="10.0" stepSize="0.01"/>
  <ModelVariables>
    <ScalarVariable name="u" valueReference="0" causality="input" variability="continuous">
      <Real start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="y" valueReference="1" causality="output" variability="continuous" initial="exact">
      <Real start="0.0"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="2" dependencies=""/>
    </Outputs>
  </ModelStructure>
</fmiModelDescription>
"""


def build_native_passthrough(dest: str | Path) -> Path:
    """Build ``dest/MasterPassThrough.fmu`` from ``passthrough.c`` (unless it is
    there already and newer than the source); returns its path.  Uses the
    compiler and FMI headers of the project's native build
    (``fmus/native/build_native.py``); raises its ``NativeBuildError`` if there is
    no compiler."""
    import importlib.util
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    target = dest / "MasterPassThrough.fmu"
    if target.exists() and target.stat().st_mtime >= PASSTHROUGH_C.stat().st_mtime:
        return target
    spec = importlib.util.spec_from_file_location(
        "subpilot_build_native", HERE.parents[1] / "fmus" / "native" / "build_native.py")
    native = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(native)
    with tempfile.TemporaryDirectory(prefix="build_MasterPassThrough_") as tmp:
        binary = Path(tmp) / "MasterPassThrough.so"
        cmd = [native.find_compiler(), "-std=c99", "-shared", "-fPIC", "-O2", "-fvisibility=hidden", "-Wall",
               f"-I{native.fmi2_header_dir()}", str(PASSTHROUGH_C), "-o", str(binary)]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise native.NativeBuildError(f"compiling {PASSTHROUGH_C.name} failed ({' '.join(cmd)}):\n"
                                          f"{proc.stderr}")
        partial = Path(tmp) / target.name
        with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as fmu:
            fmu.writestr("modelDescription.xml", PASSTHROUGH_XML)
            fmu.write(binary, f"binaries/{native.platform_folder()}/MasterPassThrough.so")
            fmu.write(PASSTHROUGH_C, f"sources/{PASSTHROUGH_C.name}")
        shutil.move(str(partial), target)  # whole or not at all
    return target
