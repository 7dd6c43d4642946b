"""The native FMUs' binaries for other platforms: win64, cross-compiled with mingw-w64.

``build_units.build_unit`` compiles every native unit for linux64 with the system
compiler, then hands its compile command to :func:`binaries`, which runs it once more
for each cross target whose compiler is on this machine (the same sources, flags and
libraries, the target's compiler and output); no unit has code of its own here, so
every unit of ``NATIVE_UNITS`` gets the same platforms, and an FMI 3.0 build
(``x86_64-linux``) gets FMI 3.0's folder (``x86_64-windows``).  The one target:

* **win64**: ``x86_64-w64-mingw32-gcc`` (Debian: ``apt-get install gcc-mingw-w64-x86-64``;
  ``$MINGW_CC`` names another), the native FMUs' own flags and libraries
  (``build_native.CFLAGS``, ``-ffp-contract=off`` among them, and ``-lm``) without ``-fPIC`` and ``-fvisibility=hidden``, which mean nothing in a PE DLL (the FMI
  functions are exported by ``fmi2Functions.h``'s ``__declspec(dllexport)``, nothing
  else is), and with ``-static-libgcc`` and no link time in the PE header (a DLL is a
  function of its sources: two builds give the same bytes).  The DLL imports
  ``KERNEL32.dll`` and the C runtime ``msvcrt.dll`` alone (:data:`SYSTEM_DLLS`;
  :func:`imports` reads them with ``objdump -p``); its libm (sin, cos, pow, sqrt, ...)
  is mingw-w64's, linked in, not msvcrt's: the same code under wine and on Windows.

When a target's compiler is missing the FMU gets no binary for it, and :func:`identity`
(a part of build.py's digest of every native FMU) says so, so that installing or
upgrading the compiler rebuilds the FMUs; :func:`missing` is what build.py prints.
"""
from __future__ import annotations

import dataclasses
import os
import re
import shutil
import subprocess
from pathlib import Path

#: what a win64 DLL of ours may import: the Windows system libraries and the C runtime
#: (msvcrt.dll, mingw-w64's default; the Universal CRT's api-ms-win-crt-* and ucrtbase.dll
#: when the toolchain targets it)
SYSTEM_DLLS = ("kernel32.dll", "msvcrt.dll", "ucrtbase.dll")
SYSTEM_DLL_PATTERN = re.compile(r"api-ms-win-crt-[a-z0-9-]+\.dll")


@dataclasses.dataclass(frozen=True)
class Target:
    """A platform the native FMUs are cross-compiled for: its binaries folder by that of
    the host build (FMI 2.0's ``linux64``, FMI 3.0's ``x86_64-linux``), the compiler (``env`` overrides ``compiler``), the file suffix, the flags of
    the linux64 build it drops and those it adds, the objdump that reads the imports, and
    how to install the compiler."""

    name: str
    folders: dict[str, str]
    compiler: str
    env: str
    suffix: str
    drop_flags: tuple[str, ...]
    add_flags: tuple[str, ...]
    objdump: str
    install: str

    def find_compiler(self) -> str | None:
        return shutil.which(os.environ.get(self.env) or self.compiler)


WIN64 = Target(
    name="win64",
    folders={"linux64": "win64", "x86_64-linux": "x86_64-windows"},   # FMI 2.0's names, FMI 3.0's
    compiler="x86_64-w64-mingw32-gcc",
    env="MINGW_CC",
    suffix=".dll",
    drop_flags=("-fPIC", "-fvisibility=hidden"),
    add_flags=("-static-libgcc", "-Wl,--no-insert-timestamp"),
    objdump="x86_64-w64-mingw32-objdump",
    install="apt-get install gcc-mingw-w64-x86-64",
)

#: every cross target
TARGETS = (WIN64,)


class CrossBuildError(RuntimeError):
    """A cross-compilation that was attempted failed."""


def available() -> list[tuple[Target, str]]:
    """The targets whose compiler is here, with the compiler's path."""
    return [(t, c) for t in TARGETS if (c := t.find_compiler())]


def missing() -> list[str]:
    """One sentence per target whose compiler is not here (what build.py prints)."""
    return [f"{t.compiler} not found: the native FMUs are built without {t.name} binaries "
            f"(install it: '{t.install}', or set {t.env})" for t in TARGETS if not t.find_compiler()]


def identity() -> str:
    """Which cross compilers a build uses, and their versions ('absent' for a missing one):
    part of build.py's digest of a native FMU."""
    parts = []
    for target in TARGETS:
        compiler = target.find_compiler()
        if compiler is None:
            parts.append(f"{target.name}: absent")
            continue
        version = subprocess.run([compiler, "--version"], capture_output=True, text=True).stdout.split("\n")[0]
        parts.append(f"{target.name}: {Path(compiler).name} {version}")
    return "; ".join(parts)


def binaries(workdir: Path, cmd: list[str], folder: str) -> list[tuple[str, Path]]:
    """Run the host build's compile command ``cmd`` (its compiler first, ``-o NAME.so``
    among its arguments, paths relative to ``workdir``), binaries folder ``folder``
    (``linux64``; FMI 3.0's ``x86_64-linux``), once more for every available target:
    its compiler, its flags, ``NAME<suffix>`` in ``workdir/<target>/``.  Returns
    ``(the target's binaries folder, path)`` for each (:class:`CrossBuildError` on a
    failure)."""
    out_at = cmd.index("-o") + 1
    name = Path(cmd[out_at]).stem
    out = []
    for target, compiler in available():
        binary = Path(workdir) / target.name / f"{name}{target.suffix}"
        binary.parent.mkdir(parents=True, exist_ok=True)
        args = [str(binary.relative_to(workdir)) if i == out_at else a for i, a in enumerate(cmd) if i > 0]
        cross_cmd = [compiler, *(a for a in args if a not in target.drop_flags), *target.add_flags]
        proc = subprocess.run(cross_cmd, cwd=workdir, capture_output=True, text=True)
        if proc.returncode != 0:   # warnings pass, as in the host build (gcc's and mingw's differ)
            raise CrossBuildError(f"compiling {name} for {target.name} failed ({' '.join(cross_cmd)}):\n{proc.stderr}")
        out.append((target.folders[folder], binary))
    return out


def imports(binary: Path, target: Target = WIN64) -> list[str]:
    """The DLLs ``binary`` imports, as ``objdump -p`` lists them ("DLL Name: ...")."""
    objdump = shutil.which(target.objdump)
    if objdump is None:
        raise CrossBuildError(f"{target.objdump} not found ({target.install})")
    proc = subprocess.run([objdump, "-p", str(binary)], capture_output=True, text=True, check=True)
    return re.findall(r"DLL Name:\s*(\S+)", proc.stdout)


def foreign_imports(binary: Path, target: Target = WIN64) -> list[str]:
    """The imports of ``binary`` that are neither a Windows system library nor the C runtime."""
    return [d for d in imports(binary, target)
            if d.lower() not in SYSTEM_DLLS and not SYSTEM_DLL_PATTERN.fullmatch(d.lower())]
