"""Build the native FMU ``PlaneActuatorNative.fmu`` from its C source.

The second actuator of the project is not a pythonfmu FMU: it is hand-written C
against the FMI 2.0 headers (those shipped by fmpy), compiled here with the system
compiler into ``binaries/linux64/PlaneActuatorNative.so``, and zipped with its model
description (``PlaneActuatorNative.xml``), its source (``sources/``) and
``documentation/index.html`` (made from the model description)::

    python fmus/native/build_native.py build/fmus   # -> build/fmus/PlaneActuatorNative.fmu

or, from Python (``fmus/native`` is not a package: load the file)::

    spec = importlib.util.spec_from_file_location("build_native", "fmus/native/build_native.py")
    module = importlib.util.module_from_spec(spec); spec.loader.exec_module(module)
    module.build_native_fmu(Path("build/fmus"))

No Python is needed to run the result.  The compiler is ``$CC`` if set, else ``cc``
or ``gcc``; ``-ffp-contract=off`` keeps the compiler from fusing multiply-adds, so
the arithmetic is the same as that of the Python model it ports.
"""
from __future__ import annotations

import html
import os
import platform
import re
import shutil
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
MODEL_IDENTIFIER = "PlaneActuatorNative"
C_SOURCE = HERE / "plane_actuator_native.c"
MODEL_DESCRIPTION = HERE / f"{MODEL_IDENTIFIER}.xml"
CFLAGS = ("-std=c99", "-shared", "-fPIC", "-O2", "-ffp-contract=off", "-fvisibility=hidden", "-Wall")
LIBS = ("-lm",)


class NativeBuildError(RuntimeError):
    """The native FMU cannot be built (no compiler, no FMI headers, a compile error)."""


def find_compiler() -> str:
    """The C compiler: ``$CC``, else ``cc``, else ``gcc``; :class:`NativeBuildError` if none."""
    candidates = [os.environ["CC"]] if os.environ.get("CC") else ["cc", "gcc"]
    for name in candidates:
        path = shutil.which(name)
        if path:
            return path
    raise NativeBuildError(
        f"no C compiler found (tried {', '.join(candidates)}): {MODEL_IDENTIFIER}.fmu is built from C; "
        f"install one (e.g. 'apt-get install gcc') or set CC")


def fmi2_header_dir() -> Path:
    """The directory of the FMI 2.0 headers (``fmi2Functions.h``) shipped by fmpy."""
    try:
        import fmpy
    except ImportError:
        raise NativeBuildError("fmpy is not installed: the FMI 2.0 headers for "
                               f"{MODEL_IDENTIFIER} are taken from fmpy's c-code folder") from None
    path = Path(fmpy.__file__).resolve().parent / "c-code"
    if not (path / "fmi2Functions.h").exists():
        raise NativeBuildError(f"fmi2Functions.h not found in {path} (fmpy {fmpy.__version__})")
    return path


def platform_folder() -> str:
    """The FMI 2.0 binaries folder of this platform (only ``linux64`` is supported)."""
    if sys.platform.startswith("linux") and platform.architecture()[0] == "64bit":
        return "linux64"
    raise NativeBuildError(f"{MODEL_IDENTIFIER}: building on {sys.platform} ({platform.machine()}) is not "
                           f"supported; build.py compiles the native FMU for linux64 only")


def _checked_description() -> ET.Element:
    """The model description, checked against the C source (GUID, identifier)."""
    root = ET.parse(MODEL_DESCRIPTION).getroot()
    match = re.search(r'#define\s+MODEL_GUID\s+"([^"]+)"', C_SOURCE.read_text())
    if not match:
        raise NativeBuildError(f"{C_SOURCE.name}: no '#define MODEL_GUID \"...\"'")
    if root.get("guid") != match.group(1):
        raise NativeBuildError(f"GUID of {MODEL_DESCRIPTION.name} ({root.get('guid')}) differs from "
                               f"MODEL_GUID of {C_SOURCE.name} ({match.group(1)}): make them equal")
    cs = root.find("CoSimulation")
    if cs is None or cs.get("modelIdentifier") != MODEL_IDENTIFIER:
        raise NativeBuildError(f"{MODEL_DESCRIPTION.name}: CoSimulation modelIdentifier must be {MODEL_IDENTIFIER}")
    return root


#: the Model, Source and Running sections of the actuator's documentation
ACTUATOR_HTML = """<h2>Model</h2>
<p>angle' = (command - angle) / T, held at the position limit without wind-up; the limit is
<code>max_angle_deg</code>, or with <code>speed_schedule_on</code>
min(max_angle_deg, schedule_gain_rad_per_ft * LIM(U)) with LIM(U) = 40 ft below 11.82 ft/s, else
-1.6655 U + 59.6875 ft (thesis section IV.B.c). Over a communication step the inputs are held and the
motion is solved exactly (linear at the rate limit, then exponential). A speed at which LIM(U) &lt;= 0
(above about 21.2 kn) makes the step fail with fmi2Discard and a logged message.</p>
<h2>Source</h2>
<p>V. Nitsche and K. J. C. Luessow, <i>Automatic Depth and Pitch Control Systems for Submarines</i>,
Naval Postgraduate School, Monterey, 1976, section II.C.3 (actuator) and IV.B.c (limiter).
A C port of <code>subpilot.actuator.PlaneActuator</code> with the same variables as the pythonfmu
FMU <code>PlaneActuator</code>; the C source is in <code>sources/</code>.</p>
<h2>Running it</h2>
<p>A native FMI 2.0 Co-Simulation FMU for linux64: no Python or other run time is needed.</p>
"""


def documentation_html(root: ET.Element, model_html: str = ACTUATOR_HTML) -> str:
    """``documentation/index.html``: what the unit is (``model_html``: its Model, Source
    and Running sections), its variables."""
    rows = []
    for sv in root.find("ModelVariables"):
        typ = sv[0]
        unit = typ.get("unit") or typ.tag
        start = typ.get("start", "")
        cells = (sv.get("causality"), sv.get("name"), sv.get("valueReference"), unit, start, sv.get("description"))
        rows.append("<tr>" + "".join(f"<td>{html.escape(str(c or ''))}</td>" for c in cells) + "</tr>")
    table = "\n".join(rows)
    name = root.find("CoSimulation").get("modelIdentifier")
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{name}</title>
<style>body{{font-family:sans-serif;max-width:60em;margin:2em auto}}td,th{{border:1px solid #ccc;padding:.2em .5em}}
table{{border-collapse:collapse}}</style></head>
<body>
<h1>{name}</h1>
<p>{html.escape(root.get("description", ""))}</p>
{model_html}
<h2>Variables</h2>
<table><tr><th>causality</th><th>name</th><th>value reference</th><th>unit</th><th>start</th><th>description</th></tr>
{table}
</table>
</body></html>
"""


def compile_binary(dest: Path) -> Path:
    """Compile the C source into the shared library ``dest``; returns ``dest``."""
    compiler = find_compiler()
    cmd = [compiler, *CFLAGS, f"-I{fmi2_header_dir()}", str(C_SOURCE), "-o", str(dest), *LIBS]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise NativeBuildError(f"compiling {C_SOURCE.name} failed ({' '.join(cmd)}):\n{proc.stderr}")
    return dest


def build_native_fmu(out_dir: Path) -> Path:
    """Build ``out_dir/PlaneActuatorNative.fmu``; returns its path.

    Raises :class:`NativeBuildError` with a clear message when there is no C
    compiler, no FMI headers, or the source does not compile.
    """
    out_dir = Path(out_dir)
    root = _checked_description()
    folder = platform_folder()
    out_dir.mkdir(parents=True, exist_ok=True)
    dest = out_dir / f"{MODEL_IDENTIFIER}.fmu"
    with tempfile.TemporaryDirectory(prefix=f"build_{MODEL_IDENTIFIER}_") as tmp:
        binary = compile_binary(Path(tmp) / f"{MODEL_IDENTIFIER}.so")
        partial = Path(tmp) / f"{MODEL_IDENTIFIER}.fmu"
        with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as fmu:
            fmu.write(MODEL_DESCRIPTION, "modelDescription.xml")
            fmu.write(binary, f"binaries/{folder}/{MODEL_IDENTIFIER}.so")
            fmu.write(C_SOURCE, f"sources/{C_SOURCE.name}")
            fmu.writestr("documentation/index.html", documentation_html(root))
        shutil.move(str(partial), dest)  # whole or not at all
    return dest


if __name__ == "__main__":
    print(build_native_fmu(Path(sys.argv[1]) if len(sys.argv) > 1 else HERE.parents[1] / "build" / "fmus"))
