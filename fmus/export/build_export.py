"""Build the project's own FMI 2.0 export library, ``pyfmi2.c``, for the pythonfmu FMUs.

pythonfmu writes each FMU (its script, model description, resources); its binary
is then replaced by this library, compiled here with the system compiler, and the
FMU's resources gain ``pyfmi2_python.txt``: the libpython, home and site-packages of
the interpreter that built it, so that a host that is not Python (fmusim, Ecos,
libcosim's C++ tools, a hand-written host) runs the FMU with no ``LD_PRELOAD``,
``PYTHONHOME`` or ``PYTHONPATH``.  Why the library exists (what in pythonfmu 0.7.0's
binary aborts hosts at exit) is told at the top of ``pyfmi2.c``.

``fmus/export`` is not a package; ``build.py`` loads this file by path.
"""
from __future__ import annotations

import hashlib
import os
import platform
import site
import subprocess
import sys
import sysconfig
import tempfile
import zipfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
C_SOURCE = HERE / "pyfmi2.c"
SETTINGS_FILE = "pyfmi2_python.txt"
#: -z nodelete: dlclose never unmaps the library (see pyfmi2.c); the Python C-API is
#: looked up at run time, so libpython is not linked (--no-undefined proves it)
CFLAGS = ("-std=c11", "-shared", "-fPIC", "-O2", "-fvisibility=hidden", "-Wall", "-Wextra",
          "-Wno-unused-parameter", "-Wl,-z,nodelete", "-Wl,-z,now", "-Wl,--no-undefined")
LIBS = ("-ldl",)


class ExportBuildError(RuntimeError):
    """The export library cannot be built (no compiler, headers or shared libpython)."""


def _native():
    """``fmus/native/build_native.py``: the compiler and FMI-header lookup, written once."""
    import importlib.util
    spec = importlib.util.spec_from_file_location("subpilot_build_native_tools", HERE.parent / "native" / "build_native.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def find_compiler() -> str:
    """The C compiler (``$CC``, ``cc`` or ``gcc``), as for the native FMU."""
    native = _native()
    try:
        return native.find_compiler()
    except native.NativeBuildError as exc:
        raise ExportBuildError(f"{exc} (the FMUs' export library {C_SOURCE.name} is C too)") from None


def fmi2_header_dir() -> Path:
    """The FMI 2.0 headers shipped by fmpy, as for the native FMU."""
    native = _native()
    try:
        return native.fmi2_header_dir()
    except native.NativeBuildError as exc:
        raise ExportBuildError(str(exc)) from None


def python_include_dir() -> Path:
    path = Path(sysconfig.get_paths()["include"])
    if not (path / "Python.h").exists():
        raise ExportBuildError(f"Python.h not found in {path}: install the Python headers (python3-dev)")
    return path


def libpython() -> str | None:
    """The shared libpython of this interpreter (None if it has none)."""
    if not sysconfig.get_config_var("Py_ENABLE_SHARED"):
        return None
    name = sysconfig.get_config_var("INSTSONAME") or sysconfig.get_config_var("LDLIBRARY")
    for folder in (sysconfig.get_config_var("LIBDIR"), sysconfig.get_config_var("LIBPL")):
        if folder and name and (Path(folder) / name).exists():
            return str(Path(folder) / name)
    return None


def python_settings() -> str:
    """``resources/pyfmi2_python.txt``: where a host without Python finds this one."""
    lines = [f"# the Python that built this FMU ({platform.python_implementation()} {platform.python_version()}); "
             f"read by the FMU's binary only in a process that has no Python of its own"]
    lib = libpython()
    if lib:
        lines.append(f"libpython={lib}")
    lines.append(f"home={sys.base_prefix}")
    sites = [p for p in site.getsitepackages() if Path(p).is_dir()]
    lines.append("site=" + os.pathsep.join(sites))
    return "\n".join(lines) + "\n"


def source_digest() -> str:
    h = hashlib.sha256()
    h.update(C_SOURCE.read_bytes())
    h.update(Path(__file__).read_bytes())
    h.update(sys.version.encode())
    return h.hexdigest()


def build_library(out_dir: Path) -> Path:
    """Compile ``pyfmi2.c`` into ``out_dir/pyfmi2-<digest>.so`` (kept: rebuilt only when
    the source, this file or the Python version changes)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    dest = out_dir / f"pyfmi2-{source_digest()[:16]}.so"
    if dest.exists():
        return dest
    compiler = find_compiler()
    with tempfile.TemporaryDirectory(prefix=".pyfmi2.", dir=out_dir) as tmp:
        partial = Path(tmp) / dest.name
        cmd = [compiler, *CFLAGS, f"-I{fmi2_header_dir()}", f"-I{python_include_dir()}", str(C_SOURCE),
               "-o", str(partial), *LIBS]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise ExportBuildError(f"compiling {C_SOURCE.name} failed ({' '.join(cmd)}):\n{proc.stderr}")
        if "warning" in proc.stderr:
            raise ExportBuildError(f"compiling {C_SOURCE.name} gave warnings:\n{proc.stderr}")
        os.replace(partial, dest)
    return dest


def platform_folder() -> str:
    machine = platform.machine().lower()
    if sys.platform.startswith("linux") and machine in ("x86_64", "amd64"):
        return "linux64"
    raise ExportBuildError(f"the export library is built for linux64 only, not {sys.platform}/{machine}")


def install_into(fmu: Path, model_identifier: str, library: Path) -> None:
    """Replace pythonfmu's binary of ``fmu`` by ``library``, drop pythonfmu's binaries of
    every other platform, and add the Python settings (the archive is rewritten in place,
    member order kept).

    Why no win64 binary (pythonfmu ships its own ``binaries/win64/*.dll``): the FMU runs
    the Python recorded in ``pyfmi2_python.txt``, a Linux interpreter of the build machine,
    which no Windows machine has; pythonfmu's DLL is the one with the exit-time write into
    freed memory, and it loads under none of our tests' hosts.  A Windows tool then says
    "no binary for win64" when it opens the FMU, instead of failing later; the native twins
    (``<Name>Native``, fmus/native/cross.py) are the FMUs that run on Windows."""
    binary = f"binaries/{platform_folder()}/{model_identifier}.so"
    settings = f"resources/{SETTINGS_FILE}"
    rewritten = fmu.with_name(fmu.name + ".tmp")
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(rewritten, "w", zipfile.ZIP_DEFLATED) as dst:
        names = src.namelist()
        if binary not in names:
            raise ExportBuildError(f"{fmu.name} has no {binary} to replace")
        for info in src.infolist():
            if info.filename == settings:
                continue
            if info.filename.startswith("binaries/") and info.filename != binary:
                continue  # pythonfmu's binaries of other platforms (the docstring: why)
            if info.filename == binary:
                dst.write(library, binary)
            else:
                dst.writestr(info, src.read(info.filename))
        dst.writestr(settings, python_settings())
    os.replace(rewritten, fmu)
