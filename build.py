#!/usr/bin/env python3
"""Package every FMU of the project into ``build/fmus/<Name>.fmu``.

The Python FMUs (plant, linear plant, compensators, actuators, signal generator:
pythonfmu writes them, their binary is the project's own export library,
``fmus/export/pyfmi2.c``) and their native twins, ``<Name>Native``, of
``fmus/native/build_units.py`` (the twin's equations traced from the Python into C,
compiled with one C runtime; no Python at run time; each can replace its Python twin
in any scenario, ``python -m master run SCENARIO --units native`` swaps them all), and each
native twin as an FMI 3.0 Co-Simulation FMU too, ``<Name>Native3`` (the same unit code and
runtime under ``fmus/native/runtime/fmi3_runtime.c``, the FMI 3.0 API).

    python build.py            # build what changed
    python build.py --force    # rebuild everything
    python build.py --list     # show the FMUs and whether they are up to date
    python build.py --fmi 3    # only the FMI 3.0 FMUs (--fmi 2: only the FMI 2.0 ones)

The Python FMUs are the rows of :data:`subpilot.registry.FMUS`.  Each one's
pythonfmu script is written here, at build time, from one template
(:data:`SCRIPT_TEMPLATE`: the import of the model code, the fallback of a host
without numpy or scipy, the namespace work-around) under a distinct module name
per FMU (``<snake_case name>_fmu``: pythonfmu runs all FMUs of a process in one
interpreter and imports scripts by name).  Each FMU bundles that script, an
identical copy of the model package ``subpilot`` stamped with this build's
version (``resources/subpilot_build_stamp.txt``), and ``documentation/index.html``.
The model description is completed by :meth:`subpilot.fmi_adapter.UnitSlave.to_xml`
(units, types, output dependencies, initial unknowns, default experiment).

The native FMUs get win64 binaries too when ``x86_64-w64-mingw32-gcc`` is here
(``fmus/native/cross.py``; without it build.py says so and builds linux64 alone).

An FMU is rebuilt when its generated script, the ``subpilot`` sources, this file,
the export library, the pythonfmu version or (a native FMU) the cross compilers change (a digest per FMU in ``build/fmus/digests.json``).
"""
from __future__ import annotations

import argparse
import hashlib
import html
import importlib
import importlib.util
import json
import os
import re
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent
FMU_SOURCES = ROOT / "fmus"
OUT_DIR = ROOT / "build" / "fmus"
DIGESTS = OUT_DIR / "digests.json"

#: the native (C) FMUs: the native twins of fmus/native/build_units.py (``<Name>Native``, its
#: NATIVE_UNITS, in that order; tests/subpilot/test_native_units.py holds the two lists equal);
#: each depends on its sources under fmus/native and on the subpilot sources it is traced from
NATIVE_FMUS = ("SubmarinePlantNative", "LinearPlantNative", "PlaneActuatorNative", "PlaneActuatorsNative",
               "SteadyStateDecouplingNative", "TotalDecouplingNative",
               "DesignedCompensatorNative", "SignalGeneratorNative", "ZigZagNative", "JamRecoveryNative")
#: the FMI 3.0 builds of the native FMUs, ``<Name>Native3`` (build_units.build_unit(..., fmi=3))
NATIVE3_FMUS = tuple(f"{name}3" for name in NATIVE_FMUS)


class BuildError(RuntimeError):
    pass


#: the pythonfmu script of every Python FMU; ``{name}``: its model name
SCRIPT_TEMPLATE = '''"""pythonfmu script of the {name} FMU, written by build.py: the model is the unit
class of its row in subpilot.registry (do not edit; it is not in the source tree)."""
try:
    from subpilot.fmi_adapter import hold_namespace
    from subpilot.registry import fmu_class  # the loader takes the Fmi2Slave subclass this module defines
except ImportError as exc:  # a host without numpy/scipy: a clear FMI error naming the package, not a crash
    from subpilot.missing import hold_namespace, missing_package_slave

    hold_namespace(globals())
    {name} = missing_package_slave("{name}", exc)
else:
    hold_namespace(globals())  # see subpilot.fmi_adapter.hold_namespace
    {name} = fmu_class("{name}", __name__)
'''


def script_module(name: str) -> str:
    """The module name of model ``name``'s script (``PlaneActuators`` ->
    ``plane_actuators_fmu``): distinct for distinct model names."""
    return re.sub(r"(?<!^)(?=[A-Z])", "_", name).lower() + "_fmu"


def script_source(name: str) -> str:
    """The pythonfmu script of model ``name``."""
    return SCRIPT_TEMPLATE.format(name=name)


def _require_pythonfmu():
    try:
        import pythonfmu
        from pythonfmu.builder import FmuBuilder
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise BuildError(
            "pythonfmu is not installed: install the project first (python -m pip install -e .) "
            f"[{exc}]") from None
    return pythonfmu, FmuBuilder


def _import_subpilot():
    if str(FMU_SOURCES) not in sys.path:
        sys.path.insert(0, str(FMU_SOURCES))
    import subpilot
    src = Path(subpilot.__file__).resolve().parent
    if src != (FMU_SOURCES / "subpilot").resolve():
        raise BuildError(f"subpilot imported from {src}, expected the sources in {FMU_SOURCES / 'subpilot'}")
    return subpilot


def _python_fmus() -> tuple[str, ...]:
    _import_subpilot()
    from subpilot.registry import FMUS
    return tuple(FMUS)


#: the Python FMUs' model names: the rows of subpilot.registry.FMUS
PYTHON_FMUS: tuple[str, ...] = _python_fmus()


def _load_by_path(name: str, path: Path):
    """A build helper under fmus/ (no package there), loaded as a module."""
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def _export_builder():
    """fmus/export/build_export.py: the FMUs' own FMI export library (pyfmi2.c)."""
    return _load_by_path("subpilot_build_export", FMU_SOURCES / "export" / "build_export.py")


EXPORT_DIR = ROOT / "build" / "export"


def _native_units():
    """fmus/native/build_units.py: the native twins of the Python FMUs."""
    _import_subpilot()
    return _load_by_path("subpilot_build_units", FMU_SOURCES / "native" / "build_units.py")


def build_native_fmu(name: str) -> Path:
    OUT_DIR.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=f".{name}.", dir=OUT_DIR) as tmp:
        units = _native_units()
        fmi = 3 if name in NATIVE3_FMUS else 2
        try:
            built = units.build_unit(units.NATIVE_UNITS[name[:-1] if fmi == 3 else name], Path(tmp), fmi)
        except units.NativeBuildError as exc:
            raise BuildError(str(exc)) from None
        dest = OUT_DIR / built.name
        os.replace(built, dest)  # a reader sees the old FMU or the new one, never half of one
    return dest


def digest_of(name: str) -> str:
    """What an FMU's content depends on."""
    if name in NATIVE_FMUS or name in NATIVE3_FMUS:
        h = hashlib.sha256()
        units = _native_units()
        files = (units.fmi3_source_files(units.NATIVE_UNITS[name[:-1]]) if name in NATIVE3_FMUS
                 else units.source_files(units.NATIVE_UNITS[name]))
        for f in files:
            h.update(f.read_bytes())
        h.update(_import_subpilot().build_stamp().encode())
        h.update(Path(__file__).read_bytes())
        h.update(units.cross.identity().encode())  # with or without win64 binaries: not the same FMU
        return h.hexdigest()
    pythonfmu, _ = _require_pythonfmu()
    subpilot = _import_subpilot()
    h = hashlib.sha256()
    h.update(script_source(name).encode())
    h.update(subpilot.build_stamp().encode())
    h.update(Path(__file__).read_bytes())
    h.update(pythonfmu.__version__.encode())
    export = _export_builder()
    h.update(export.source_digest().encode())
    h.update(export.python_settings().encode())
    return h.hexdigest()


def documentation_html(name: str, slave_cls) -> str:
    """``documentation/index.html``: what the unit is, its variables, the source."""
    unit_cls = slave_cls.UNIT
    from subpilot.fmi_adapter import declared_unit

    rows = []
    for var in unit_cls.INPUTS:
        rows.append(("input", var, declared_unit(unit_cls, var) or "1", "0", slave_cls.VARIABLE_DOCS[var]))
    for var in unit_cls.OUTPUTS:
        deps = ", ".join(unit_cls.FEEDTHROUGH.get(var, ())) or "none"
        rows.append(("output", var, declared_unit(unit_cls, var) or "1", "",
                     f"{slave_cls.VARIABLE_DOCS[var]} (direct feedthrough from: {deps})"))
    for p in slave_cls.PARAMETERS:
        rows.append(("parameter", p.name, p.real_unit if p.kind == "Real" else p.kind, repr(p.start), p.description))
    table = "\n".join(
        "<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in row) + "</tr>" for row in rows)
    model_doc = html.escape((unit_cls.__doc__ or "").strip())
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{name}</title>
<style>body{{font-family:sans-serif;max-width:60em;margin:2em auto}}td,th{{border:1px solid #ccc;padding:.2em .5em}}
table{{border-collapse:collapse}}pre{{white-space:pre-wrap}}</style></head>
<body>
<h1>{name}</h1>
<p>{html.escape(slave_cls.description)}</p>
<h2>Model</h2><pre>{model_doc}</pre>
<h2>Variables</h2>
<table><tr><th>causality</th><th>name</th><th>unit</th><th>start</th><th>description</th></tr>
{table}
</table>
<h2>Source</h2>
<p>V. Nitsche and K. J. C. Luessow, <i>Automatic Depth and Pitch Control Systems for Submarines</i>,
Naval Postgraduate School, Monterey, 1976; coefficients and their status in <code>subpilot/coefficients.toml</code>
inside this FMU's resources. Built by the subpilot project (model package {html.escape(_import_subpilot().build_stamp())}).</p>
<h2>Running it</h2>
<p>This FMU runs Python model code (its script and classes are pythonfmu's; its binary is the subpilot
project's own export library, <code>pyfmi2.c</code>). Inside a Python process (fmpy, libcosimpy, ecospy) it
uses that interpreter, which needs numpy and scipy. In any other host it loads the Python that built it,
named in <code>resources/pyfmi2_python.txt</code> (<code>PYFMI2_LIBPYTHON</code> names another): no
<code>LD_PRELOAD</code>, <code>PYTHONHOME</code> or <code>PYTHONPATH</code> is needed. The host may
unload it and exit as it likes. Its binary is for linux64 alone; the native twins (<code>&lt;Name&gt;Native</code>)
run on win64 too.</p>
</body></html>
"""


def build_python_fmu(name: str) -> Path:
    _, FmuBuilder = _require_pythonfmu()
    subpilot = _import_subpilot()
    from subpilot.registry import fmu_class
    slave_cls = fmu_class(name)
    OUT_DIR.mkdir(parents=True, exist_ok=True)
    dest = OUT_DIR / f"{name}.fmu"
    partial = OUT_DIR / f".{name}.partial.fmu"  # pythonfmu takes a name ending in .fmu for a file
    with tempfile.TemporaryDirectory(prefix=f"build_{name}_") as tmp:
        tmp = Path(tmp)
        script = tmp / "script" / f"{script_module(name)}.py"   # alone in its folder: pythonfmu imports it from there
        script.parent.mkdir()
        script.write_text(script_source(name))
        stamp = tmp / "subpilot_build_stamp.txt"
        stamp.write_text(subpilot.build_stamp() + "\n")
        docs = tmp / "documentation"
        docs.mkdir()
        (docs / "index.html").write_text(documentation_html(name, slave_cls))
        FmuBuilder.build_FMU(
            script, dest=partial, project_files=[FMU_SOURCES / "subpilot", stamp],
            documentation_folder=docs,
            **{option: True for option in _native_units().CO_SIMULATION_OPTIONS},  # the native twins' too
        )
    export = _export_builder()
    try:
        export.install_into(partial, name, export.build_library(EXPORT_DIR))
    except export.ExportBuildError as exc:
        partial.unlink(missing_ok=True)
        raise BuildError(str(exc)) from None
    os.replace(partial, dest)  # a reader (a running sweep) never sees half an FMU
    return dest


def load_digests() -> dict[str, str]:
    try:
        return json.loads(DIGESTS.read_text())
    except (OSError, ValueError):
        return {}


def up_to_date(name: str, digests: dict[str, str]) -> bool:
    return (OUT_DIR / f"{name}.fmu").exists() and digests.get(name) == digest_of(name)


def build(force: bool = False, only: list[str] | None = None, quiet: bool = False) -> list[Path]:
    """Build the FMUs that changed (all with ``force``); returns the paths built."""
    known = list(PYTHON_FMUS) + list(NATIVE_FMUS) + list(NATIVE3_FMUS)
    names = only or known
    unknown = [n for n in names if n not in known]
    if unknown:
        raise BuildError(f"unknown FMU(s) {unknown}; known: {', '.join(known)}")
    digests = load_digests()
    built = []
    if any(n in NATIVE_FMUS for n in names):
        for note in _native_units().cross.missing():  # linux64 alone: said once, even when quiet
            print(f"build.py: note: {note}", file=sys.stderr)
    for name in names:
        if not force and up_to_date(name, digests):
            if not quiet:
                print(f"  up to date  build/fmus/{name}.fmu")
            continue
        path = build_native_fmu(name) if name in NATIVE_FMUS or name in NATIVE3_FMUS else build_python_fmu(name)
        digests[name] = digest_of(name)
        DIGESTS.write_text(json.dumps(digests, indent=2, sort_keys=True) + "\n")
        built.append(path)
        if not quiet:
            print(f"  built       {path.relative_to(ROOT)}")
    return built


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("names", nargs="*", help="FMU model names (default: all)")
    parser.add_argument("--force", action="store_true", help="rebuild even if up to date")
    parser.add_argument("--list", action="store_true", help="list the FMUs and their state")
    parser.add_argument("--fmi", choices=("2", "3"), help="only the FMUs of this FMI version (default: both)")
    args = parser.parse_args(argv)
    try:
        names = args.names or None
        if args.fmi:   # the FMI 3.0 FMUs are NATIVE3_FMUS, every other one is FMI 2.0
            names = [n for n in names or list(PYTHON_FMUS) + list(NATIVE_FMUS) + list(NATIVE3_FMUS)
                     if (n in NATIVE3_FMUS) == (args.fmi == "3")]
            if not names:
                return 0   # none of those named is of that version
        if args.list:
            digests = load_digests()
            for name in names or list(PYTHON_FMUS) + list(NATIVE_FMUS) + list(NATIVE3_FMUS):
                state = "up to date" if up_to_date(name, digests) else "stale"
                print(f"{name:24s} {state}")
            return 0
        build(force=args.force, only=names)
    except BuildError as exc:
        print(f"build.py: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
