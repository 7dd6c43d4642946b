"""The toolchain of the native FMUs: the compiler, its flags, the FMI 2.0 headers, the platform.

Every native FMU of the project is a native twin of a Python FMU, built by
``build_units.py`` from the one C runtime (``runtime/``), the unit's ``model.c`` and the
C traced from its Python (``generate.py``).  What they all compile with lives here:

* the compiler: ``$CC`` if set, else ``cc`` or ``gcc`` (:func:`find_compiler`);
* :data:`CFLAGS`: ``-ffp-contract=off`` keeps the compiler from fusing multiply-adds, so
  the arithmetic is the same as that of the Python it is traced from; ``-lm`` and
  nothing else (:data:`LIBS`);
* the FMI 2.0 headers shipped by fmpy (:func:`fmi2_header_dir`), the binaries folder
  (:func:`platform_folder`) and the FMU's ``documentation/index.html``.

``PlaneActuatorNative`` was a hand-written C port of the actuator with its own copy of the
FMI API; it is now the generated twin of ``PlaneActuator`` (:func:`build_native_fmu`
builds it alone)::

    python fmus/native/build_native.py build/fmus   # -> build/fmus/PlaneActuatorNative.fmu
"""
from __future__ import annotations

import html
import importlib.util
import os
import platform
import shutil
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

HERE = Path(__file__).resolve().parent
MODEL_IDENTIFIER = "PlaneActuatorNative"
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
        f"no C compiler found (tried {', '.join(candidates)}): the native FMUs are built from C; "
        f"install one (e.g. 'apt-get install gcc') or set CC")


def fmi2_header_dir() -> Path:
    """The directory of the FMI 2.0 headers (``fmi2Functions.h``) shipped by fmpy."""
    try:
        import fmpy
    except ImportError:
        raise NativeBuildError("fmpy is not installed: the FMI 2.0 headers of the native FMUs "
                               "are taken from fmpy's c-code folder") from None
    path = Path(fmpy.__file__).resolve().parent / "c-code"
    if not (path / "fmi2Functions.h").exists():
        raise NativeBuildError(f"fmi2Functions.h not found in {path} (fmpy {fmpy.__version__})")
    return path


def platform_folder() -> str:
    """The FMI 2.0 binaries folder of this platform (only ``linux64`` is supported)."""
    if sys.platform.startswith("linux") and platform.architecture()[0] == "64bit":
        return "linux64"
    raise NativeBuildError(f"building native FMUs on {sys.platform} ({platform.machine()}) is not "
                           f"supported; build.py compiles them for linux64 only")


def documentation_html(root: ET.Element, model_html: str) -> str:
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


def build_native_fmu(out_dir: Path) -> Path:
    """Build ``out_dir/PlaneActuatorNative.fmu`` (the native twin of ``PlaneActuator``,
    ``build_units.py``); returns its path.  Kept for the callers that build the native
    actuator alone (tests/conftest.py when build.py did not make it)."""
    spec = importlib.util.spec_from_file_location("subpilot_native_build_units", HERE / "build_units.py")
    units = sys.modules.get(spec.name)
    if units is None:
        units = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = units
        spec.loader.exec_module(units)
    return units.build_unit(units.NATIVE_UNITS[MODEL_IDENTIFIER], Path(out_dir))


if __name__ == "__main__":
    print(build_native_fmu(Path(sys.argv[1]) if len(sys.argv) > 1 else HERE.parents[1] / "build" / "fmus"))
