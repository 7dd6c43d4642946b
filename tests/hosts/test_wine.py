"""Our FMUs on Windows: the native FMUs' win64 binaries, run under wine by our own C hosts.

Every native FMU (``<Name>Native``, fmus/native/build_units.py) carries
``binaries/win64/<Name>Native.dll`` when build.py found mingw-w64
(``fmus/native/cross.py``): the same generated C and runtime, cross-compiled.  Here:

* each DLL imports nothing but the Windows system libraries and the C runtime
  (``x86_64-w64-mingw32-objdump -p``) and exports the FMI functions of its linux64 twin;
* ``tests/hosts/c_host/fmu_host.c``, the Linux host's source (its loading through
  ``dynlib.h``: LoadLibrary/GetProcAddress), cross-compiled, runs each DLL under wine:
  instantiate, initialize, the stepped input of tests/hosts/test_fmpy_cli.py's
  ``DRIVES`` over 20 s; every call fmi2OK (logging on: no warning, no error), the DLL
  unloaded (FreeLibrary), exit 0; a bad parameter an FMI error with its logged message;
  the outputs equal those of the linux64 binary in the Linux build of the same host
  within :data:`BOUND` (mingw-w64's libm, linked into each DLL, is not glibc's);
* ``loop_host.c``, cross-compiled, runs the closed loops of native units that
  ``python -m master export-ssp NAME --units native`` writes, under wine, and equals our
  master's run of the same archive (test_loop_host.py's reference: Jacobi, zero-order
  hold, direct exchange) within :data:`BOUND`.  The archive carries its signals by
  ``SignalGeneratorNative``: every unit of it has a win64 binary, the orders as the
  scenario times them;
* ``tests/subpilot/fmi3_host.c`` (its loading through ``dynlib.h`` too), cross-compiled,
  runs the win64 DLL of each FMI 3.0 build (``<Name>Native3``,
  ``binaries/x86_64-windows/``) under wine: the host's input and steps of
  test_native_fmi3.py, every call fmi3OK (nothing logged above OK), the DLL unloaded, exit
  0, the DLL exporting the FMI 3.0 functions of its linux64 twin; the outputs those of the
  linux64 binary in the Linux build of the same host within :data:`BOUND`;
* the Python FMUs ship linux64 alone (fmus/export/build_export.py says why), and the
  win64 DLL pythonfmu would have shipped does not load under wine (it needs a Windows
  Python, ``python3.dll``, and the MSVC runtime).

mingw-w64 and wine come from Debian (``gcc-mingw-w64-x86-64``, ``wine``, ``wine64``,
about 1.2 GB installed, 200 MB downloaded; 107 s to install on this project's
machine).  When they are missing the tests install them if they can (root, apt-get),
else skip saying why.  One wine prefix serves the session (``wineboot`` once, its
server kept running), and every wine process is submitted to the hosts' pool at once
(``tests/hosts/side_by_side.py``).
"""
from __future__ import annotations

import fcntl
import os
import shutil
import subprocess
import tempfile
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description

from master import cli
from tests.hosts.side_by_side import Ahead, selected
from tests.hosts.test_c_host import HOST_SOURCE as FMU_HOST_SOURCE, _drive_settings
from tests.hosts.test_c_host import fmu_host  # noqa: F401  (the Linux build of the host: a fixture)
from tests.hosts.test_fmpy_cli import STEP_S, STOP_S
from tests.hosts.test_loop_host import HOST_SOURCE as LOOP_HOST_SOURCE, master_reference, violations, write_plan
from tests.subpilot.test_native_fmi3 import HOST_SOURCE as FMI3_HOST_SOURCE, HOST_STEPS, host_arguments, hosted_outputs
from tests.subpilot.test_native_fmi3 import fmi3_host  # noqa: F401  (the Linux build of the host: a fixture)

pytestmark = pytest.mark.hosts

PACKAGES = ("gcc-mingw-w64-x86-64", "wine", "wine64")
TOOLS = ("x86_64-w64-mingw32-gcc", "x86_64-w64-mingw32-objdump", "wine", "wineboot", "wineserver")
#: |win64 under wine - linux64| <= BOUND * max(1, |linux64|), every sample of every output
#: (measured on this machine: 5.6e-17, one sample of one output of the 6-DOF plant, 0 for every
#: other unit and every closed loop; each test prints its figure)
BOUND = 1e-15
#: the closed loops run: scenario -> its --set (the orders by SignalGeneratorNative);
#: together they hold every native unit of today's build
LOOPS = {"depth_change": (), "linear_depth_change": (), "total_decoupling": (),
         "depth_change_native_actuators": ()}
LOOP_STOP_S = 20.0
WINE_TIMEOUT_S = 300


# -- the tools -------------------------------------------------------------------------------
def _missing_tools() -> list[str]:
    return [t for t in TOOLS if shutil.which(t) is None]


def _install() -> str | None:
    """apt-get install the tools when they are missing and can be (root, Debian): None
    when they were here, "installed ... in N s", or why they are not."""
    if not _missing_tools():
        return None
    if os.geteuid() != 0 or shutil.which("apt-get") is None or not Path("/etc/debian_version").exists():
        return (f"{', '.join(_missing_tools())} missing and not installable here (needs root and Debian's "
                f"apt-get: apt-get install {' '.join(PACKAGES)})")
    env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
    cmd = ["apt-get", "install", "-y", "--no-install-recommends", *PACKAGES]
    t0 = time.monotonic()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
    if proc.returncode != 0:  # stale package lists: once more after an update
        subprocess.run(["apt-get", "update"], capture_output=True, text=True, env=env)
        proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
    took = time.monotonic() - t0
    if _missing_tools():
        return f"installing {' '.join(PACKAGES)} failed ({took:.0f} s): {proc.stderr[-1000:]}"
    return f"installed {' '.join(PACKAGES)} in {took:.0f} s"


def _say(config, text: str) -> None:
    """A line on the terminal, not in the captured output (print under an xdist worker)."""
    reporter = config.pluginmanager.getplugin("terminalreporter")
    reporter.write_line(text) if reporter else print(text)


@pytest.fixture(scope="session")
def windows_tools(request):
    """mingw-w64 and wine, installed if missing and possible (how long it took is said),
    else every test that needs them skips, saying why."""
    outcome = _install()
    if outcome and not outcome.startswith("installed"):
        pytest.skip(outcome)
    if outcome:
        _say(request.config, f"test_wine: {outcome}")


@pytest.fixture(scope="session")
def cross(windows_tools, build_module):
    """``fmus/native/cross.py``, as build_units.py loads it."""
    return build_module._native_units().cross


@pytest.fixture(scope="session")
def win64_fmus(cross, built_fmus, build_module) -> Path:
    """``build/fmus`` with the native FMUs' win64 binaries: rebuilt (one test process at a
    time, as tests/conftest.py's built_fmus) if the build was made without mingw-w64
    (the tools were installed by this session)."""
    def complete() -> bool:
        return (all(f"binaries/win64/{n}.dll" in zipfile.ZipFile(built_fmus / f"{n}.fmu").namelist()
                    for n in build_module.NATIVE_FMUS)
                and all(f"binaries/x86_64-windows/{n}.dll" in zipfile.ZipFile(built_fmus / f"{n}.fmu").namelist()
                        for n in build_module.NATIVE3_FMUS))
    if not complete():
        with open(build_module.OUT_DIR.parent / ".build.lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            try:
                build_module.build(only=[*build_module.NATIVE_FMUS, *build_module.NATIVE3_FMUS], quiet=True)
            finally:
                fcntl.flock(lock, fcntl.LOCK_UN)
    assert complete()
    return built_fmus


def windows_path(path: Path) -> str:
    """``path`` as a wine process names it: drive Z: is the Unix root (checked by :func:`wine`)."""
    return "Z:" + str(Path(path).resolve()).replace("/", "\\")


class Wine:
    """A wine prefix for the session, booted once; :meth:`run` runs a Windows program in it."""

    def __init__(self, prefix: Path):
        drop = ("PYTHON", "PYFMI2_", "LD_PRELOAD", "VIRTUAL_ENV", "MALLOC_")
        self.env = {k: v for k, v in os.environ.items() if not k.startswith(drop)}
        self.env.update(WINEPREFIX=str(prefix), WINEDEBUG="-all", WINEDLLOVERRIDES="mscoree,mshtml=")
        self.prefix = prefix

    def run(self, *args, timeout: float = WINE_TIMEOUT_S, **env) -> subprocess.CompletedProcess:
        """``wine ARGS...``; its output through files, not pipes: the wine processes a
        first run starts (services.exe, ...) live on with the server and inherit them."""
        with tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err:
            proc = subprocess.run(["wine", *map(str, args)], stdin=subprocess.DEVNULL, stdout=out, stderr=err,
                                  env={**self.env, **env}, timeout=timeout)
            out.seek(0)
            err.seek(0)
            return subprocess.CompletedProcess(proc.args, proc.returncode, out.read(), err.read())


@pytest.fixture(scope="session")
def wine(windows_tools, tmp_path_factory, request):
    """The session's wine prefix (``wineboot -i`` once; its wineserver kept running, so
    that a wine process starts in a fraction of a second), stopped at the end."""
    w = Wine(tmp_path_factory.mktemp("wineprefix"))
    t0 = time.monotonic()
    quiet = {"stdin": subprocess.DEVNULL, "stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    server = subprocess.Popen(["wineserver", "-p", "-f"], env=w.env, **quiet)
    subprocess.run(["wineboot", "-i"], env=w.env, timeout=WINE_TIMEOUT_S, **quiet)
    assert os.path.realpath(w.prefix / "dosdevices" / "z:") == "/", "wine's drive Z: is not the Unix root"
    _say(request.config, f"test_wine: wine prefix {w.prefix} booted in {time.monotonic() - t0:.1f} s")
    yield w
    subprocess.run(["wineserver", "-k"], env=w.env, capture_output=True, timeout=60)
    server.wait(timeout=60)


def cross_compile(source: Path, out: Path, build_module, flags: tuple[str, ...]) -> Path:
    """A C host, compiled with mingw-w64 for win64 (warnings fail)."""
    headers = build_module._native_units().build_native.fmi2_header_dir()
    cmd = ["x86_64-w64-mingw32-gcc", *flags, "-static-libgcc", f"-I{headers}", str(source), "-o", str(out)]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    assert proc.returncode == 0 and "warning" not in proc.stderr, proc.stderr
    return out


@pytest.fixture(scope="module")
def hosts_exe(windows_tools, build_module, tmp_path_factory) -> dict[str, Path]:
    """``fmu_host.exe`` and ``loop_host.exe``: the Linux hosts' sources (and flags),
    cross-compiled."""
    folder = tmp_path_factory.mktemp("win64_hosts")
    return {"fmu_host": cross_compile(FMU_HOST_SOURCE, folder / "fmu_host.exe", build_module,
                                      ("-std=c99", "-O2", "-Wall", "-Wextra")),
            "loop_host": cross_compile(LOOP_HOST_SOURCE, folder / "loop_host.exe", build_module,
                                       ("-std=c99", "-O2", "-Wall", "-Wextra", "-pedantic"))}


# -- item 1: the binaries ------------------------------------------------------------------------
def native_fmus() -> list[str]:
    from tests.hosts.test_fmpy_cli import DRIVES
    return [name for name in DRIVES if name.endswith("Native")]


def fmi_exports(binary: Path, prefix: str = "fmi2") -> set[str]:
    """The ``prefix``* functions a binary exports (objdump -p's export table of a DLL, nm -D of a .so)."""
    if binary.suffix == ".dll":
        text = subprocess.run(["x86_64-w64-mingw32-objdump", "-p", str(binary)], capture_output=True,
                              text=True, check=True).stdout
        return {w for w in text.split() if w.startswith(prefix)}
    text = subprocess.run(["nm", "-D", "--defined-only", str(binary)], capture_output=True, text=True,
                          check=True).stdout
    return {line.split()[-1] for line in text.splitlines() if line.split() and line.split()[-1].startswith(prefix)}


def test_build_names_every_native_fmu(build_module):
    assert native_fmus() == list(build_module.NATIVE_FMUS)


@pytest.mark.parametrize("model", native_fmus())
def test_the_win64_binary_imports_only_windows_and_the_c_runtime(model, cross, win64_fmus, tmp_path):
    with zipfile.ZipFile(win64_fmus / f"{model}.fmu") as z:
        z.extractall(tmp_path)
    dll = tmp_path / "binaries" / "win64" / f"{model}.dll"
    so = tmp_path / "binaries" / "linux64" / f"{model}.so"
    imports = cross.imports(dll)
    print(f"\n{model}.dll imports: {', '.join(imports)}")
    assert imports and cross.foreign_imports(dll) == [], imports
    assert "msvcrt.dll" in [d.lower() for d in imports]
    assert fmi_exports(dll) == fmi_exports(so) and len(fmi_exports(so)) == 34  # FMI 2.0: 25 common + 9 CS


def test_the_cross_compiler_is_part_of_the_native_fmus_digest(cross, build_module, monkeypatch):
    """A build with mingw-w64 and one without are different FMUs to build.py."""
    name = build_module.NATIVE_FMUS[0]
    with_it = build_module.digest_of(name)
    assert cross.identity().startswith("win64: x86_64-w64-mingw32-gcc")
    monkeypatch.setenv("MINGW_CC", "no-such-compiler-here")
    assert cross.identity() == "win64: absent"
    assert cross.available() == [] and "x86_64-w64-mingw32-gcc not found" in cross.missing()[0]
    assert build_module.digest_of(name) != with_it


def test_without_mingw_build_py_says_so_and_builds_linux64_alone(build_module, tmp_path, monkeypatch, capsys):
    """No cross compiler (``MINGW_CC`` naming none): build.py's note on stderr, and a
    native FMU with its linux64 binary alone."""
    monkeypatch.setenv("MINGW_CC", "no-such-compiler-here")
    monkeypatch.setattr(build_module, "up_to_date", lambda name, digests: True)  # nothing rebuilt in build/fmus
    build_module.build(only=["PlaneActuatorNative"], quiet=True)
    assert ("build.py: note: x86_64-w64-mingw32-gcc not found: the native FMUs are built without win64 binaries"
            in capsys.readouterr().err)
    units = build_module._native_units()
    fmu = units.build_unit(units.NATIVE_UNITS["PlaneActuatorNative"], tmp_path)
    with zipfile.ZipFile(fmu) as z:
        assert [n for n in z.namelist() if n.startswith("binaries/")] == ["binaries/linux64/PlaneActuatorNative.so"]


# -- item 2: under wine ----------------------------------------------------------------------------
def _host_args(fmu: Path, workdir: Path, folder: str, path) -> tuple[list[str], list[int]]:
    """fmu_host's arguments for ``fmu``'s binary of ``folder`` (paths as ``path`` names them)."""
    settings, outputs = _drive_settings(fmu)
    md = read_model_description(str(fmu))
    unzipped = Path(extract(str(fmu), unzipdir=str(workdir / "fmu")))
    suffix = ".dll" if folder == "win64" else ".so"
    binary = unzipped / "binaries" / folder / f"{md.coSimulation.modelIdentifier}{suffix}"
    resources = "file:///" + path(unzipped / "resources").replace("\\", "/").lstrip("/")
    return [path(binary), md.guid, resources, "0.0", repr(STOP_S), repr(STEP_S), path(workdir / "out.csv"),
            ",".join(map(str, outputs)), *settings], outputs


def _wine_fmu_run(wine: Wine, exe: Path, fmu: Path, workdir: Path):
    args, _ = _host_args(fmu, workdir, "win64", windows_path)
    return wine.run(exe, *args, FMU_HOST_LOGGING="1", FMU_HOST_EXIT="dlclose")   # FreeLibrary before main returns


def _linux_fmu_run(host: Path, fmu: Path, workdir: Path):
    args, _ = _host_args(fmu, workdir, "linux64", str)
    return subprocess.run([str(host), *args], capture_output=True, text=True, timeout=WINE_TIMEOUT_S,
                          env=dict(os.environ, FMU_HOST_LOGGING="1"))


@pytest.fixture(scope="module")
def fmu_runs(request, wine, hosts_exe, fmu_host, win64_fmus, host_pool, tmp_path_factory) -> Ahead:  # noqa: F811
    """``model -> (win64 run folder, its process, linux64 run folder, its process)``, every
    selected model's submitted at once."""
    def submit(model: str):
        fmu = win64_fmus / f"{model}.fmu"
        w, lx = tmp_path_factory.mktemp(f"wine_{model}"), tmp_path_factory.mktemp(f"linux_{model}")
        return (w, host_pool.submit(_wine_fmu_run, wine, hosts_exe["fmu_host"], fmu, w),
                lx, host_pool.submit(_linux_fmu_run, fmu_host, fmu, lx))
    return Ahead(submit, selected(request, "test_native_fmu_runs_under_wine_as_on_linux", "model"))


def _log_statuses(stderr: str) -> set[str]:
    return {line.split("]")[0] + "]" for line in stderr.splitlines() if line.startswith("[")}


def _relative(theirs: np.ndarray, ours: np.ndarray) -> float:
    return float(np.max(np.abs(theirs - ours) / np.maximum(1.0, np.abs(ours))))


@pytest.mark.parametrize("model", native_fmus())
def test_native_fmu_runs_under_wine_as_on_linux(model, fmu_runs):
    """fmu_host.exe under wine: the stepped input over 20 s, every call fmi2OK (nothing
    logged above OK, no call returned a warning), exit 0; the outputs those of the
    linux64 binary in the Linux host within BOUND, and moved by the input."""
    w, wine_proc, lx, linux_proc = fmu_runs[model]
    wine_proc, linux_proc = wine_proc.result(), linux_proc.result()
    assert wine_proc.returncode == 0, f"wine fmu_host.exe {model}: exit {wine_proc.returncode}\n{wine_proc.stderr}"
    assert linux_proc.returncode == 0, linux_proc.stderr
    assert _log_statuses(wine_proc.stderr) <= {"[OK]"}, wine_proc.stderr
    assert "returned" not in wine_proc.stderr, wine_proc.stderr
    theirs = np.loadtxt(w / "out.csv", delimiter=",", skiprows=1, ndmin=2)
    ours = np.loadtxt(lx / "out.csv", delimiter=",", skiprows=1, ndmin=2)
    assert theirs.shape == ours.shape == (int(round(STOP_S / STEP_S)) + 1, ours.shape[1])
    from tests.hosts.test_fmpy_cli import DRIVES
    if DRIVES[model][1] is not None:
        assert np.ptp(ours[:, 1:], axis=0).max() > 0.1  # the step moved the outputs
    d = _relative(theirs, ours)
    print(f"\n{model}: win64 under wine vs linux64, {ours.shape[1] - 1} outputs x {ours.shape[0]} samples: "
          f"max |d| / max(1, |linux64|) = {d:.3g} (bound {BOUND:g})")
    assert d <= BOUND


def test_bad_input_under_wine_is_an_fmi_error_with_a_logged_message(wine, hosts_exe, win64_fmus, tmp_path):
    """The native actuator's time constant set to 0 under wine: fmu_host.exe's failure
    code (3, not a crash), the unit's message (variable and value) through the logger's
    varargs, the failed call named."""
    args, _ = _host_args(win64_fmus / "PlaneActuatorNative.fmu", tmp_path, "win64", windows_path)
    settings_from = 8   # fmu_host's arguments: 8 fixed, then the settings
    proc = wine.run(hosts_exe["fmu_host"], *args[:settings_from], "r:3=0", FMU_HOST_LOGGING="1")
    assert proc.returncode == 3, proc.stderr
    assert "invalid parameter: time_constant_s = 0" in proc.stderr, proc.stderr
    assert "[Error]" in proc.stderr and "returned status" in proc.stderr, proc.stderr
    print(f"\n{proc.stderr.strip()}")


# -- the FMI 3.0 builds ----------------------------------------------------------------------------
def native3_fmus() -> list[str]:
    return [f"{name}3" for name in native_fmus()]


@pytest.fixture(scope="module")
def fmi3_host_exe(windows_tools, build_module, tmp_path_factory) -> Path:
    """``fmi3_host.exe``: the Linux FMI 3.0 host's source (and flags), cross-compiled."""
    return cross_compile(FMI3_HOST_SOURCE, tmp_path_factory.mktemp("win64_fmi3_host") / "fmi3_host.exe",
                         build_module, ("-std=c99", "-O2", "-Wall", "-Wextra"))


def _fmi3_binaries(fmu: Path, workdir: Path) -> tuple[Path, Path]:
    """(the win64 DLL, the linux64 .so) of the FMI 3.0 build ``fmu``, extracted into ``workdir``."""
    with zipfile.ZipFile(fmu) as z:
        z.extractall(workdir)
    return (workdir / "binaries" / "x86_64-windows" / f"{fmu.stem}.dll",
            workdir / "binaries" / "x86_64-linux" / f"{fmu.stem}.so")


def _fmi3_linux_run(host: Path, so: Path, args: list[str]):
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTHON") and k not in ("LD_PRELOAD", "VIRTUAL_ENV")}
    return subprocess.run([str(host), str(so), *args[:3], "1", *args[3:]], capture_output=True, text=True,
                          timeout=WINE_TIMEOUT_S, env=env)


@pytest.fixture(scope="module")
def fmi3_runs(request, wine, fmi3_host_exe, fmi3_host, win64_fmus, host_pool, tmp_path_factory) -> Ahead:  # noqa: F811
    """``model -> (win64 DLL, linux64 .so, the wine process, the Linux process)``, every
    selected model's submitted at once; both hosts unload the library before main returns."""
    def submit(model: str):
        fmu = win64_fmus / f"{model}.fmu"
        dll, so = _fmi3_binaries(fmu, tmp_path_factory.mktemp(f"fmi3_{model}"))
        args = host_arguments(read_model_description(str(fmu)))
        return (dll, so, host_pool.submit(wine.run, fmi3_host_exe, windows_path(dll), *args[:3], "1", *args[3:]),
                host_pool.submit(_fmi3_linux_run, fmi3_host, so, args))
    return Ahead(submit, selected(request, "test_fmi3_build_runs_under_wine_as_on_linux", "model"))


@pytest.mark.parametrize("model", native3_fmus())
def test_fmi3_build_runs_under_wine_as_on_linux(model, fmi3_runs):
    """fmi3_host.exe under wine on the FMI 3.0 build's win64 DLL: exit 0 (the DLL freed),
    nothing logged above fmi3OK; the DLL exports the FMI 3.0 functions of the linux64
    binary; every output at every step that of the linux64 binary in the Linux host
    within BOUND."""
    dll, so, wine_proc, linux_proc = fmi3_runs[model]
    wine_proc, linux_proc = wine_proc.result(), linux_proc.result()
    assert fmi_exports(dll, "fmi3") == fmi_exports(so, "fmi3") and len(fmi_exports(so, "fmi3")) == 75
    assert wine_proc.returncode == 0, f"wine fmi3_host.exe {model}: exit {wine_proc.returncode}\n{wine_proc.stderr}"
    assert linux_proc.returncode == 0, linux_proc.stderr
    assert _log_statuses(wine_proc.stderr) <= {"[0]"}, wine_proc.stderr    # fmi3OK
    theirs, ours = np.array(hosted_outputs(wine_proc.stdout)), np.array(hosted_outputs(linux_proc.stdout))
    assert theirs.shape == ours.shape and ours.shape[0] == HOST_STEPS and ours.shape[1] > 0
    d = _relative(theirs, ours)
    print(f"\n{model}: win64 under wine vs linux64, {ours.shape[1]} outputs x {ours.shape[0]} steps: "
          f"max |d| / max(1, |linux64|) = {d:.3g} (bound {BOUND:g})")
    assert d <= BOUND


# -- the closed loops ------------------------------------------------------------------------------
def _win64_binary(linux_binary: Path) -> Path:
    """The win64 DLL beside an extracted FMU's ``binaries/linux64/<id>.so``."""
    assert linux_binary.parent.name == "linux64", linux_binary
    return linux_binary.parent.parent / "win64" / f"{linux_binary.stem}.dll"


def wine_plan(ssp: Path, workdir: Path) -> tuple[Path, list[str]]:
    """test_loop_host.py's plan of ``ssp`` for loop_host.exe: the win64 binaries by their
    Windows paths; a unit without one fails (``export-ssp --units native`` carries the
    signals by ``SignalGeneratorNative``: every unit of the archive is native)."""
    plan, labels = write_plan(ssp, workdir)
    text = plan.read_text()
    without = sorted(f[1] for f in (line.split("\t") for line in text.splitlines())
                     if f[0] == "unit" and not _win64_binary(Path(f[3])).is_file())
    assert not without, f"{ssp.name}: no win64 binary for {without}"
    lines = []
    for line in text.splitlines():
        fields = line.split("\t")
        if fields[0] == "unit":
            fields[3] = windows_path(_win64_binary(Path(fields[3])))
            fields[4] = "file:///" + windows_path(Path(fields[4].removeprefix("file://"))).replace("\\", "/")
        lines.append("\t".join(fields))
    out = workdir / "plan_win64.txt"
    out.write_text("\n".join(lines) + "\n")
    return out, labels


def export_native(name: str, sets: tuple[str, ...], out: Path) -> Path:
    """``python -m master export-ssp NAME --units native --set stop_time_s=20 [--set ...]``."""
    args = ["export-ssp", name, "--units", "native", "--set", f"stop_time_s={LOOP_STOP_S}"]
    for s in sets:
        args += ["--set", s]
    assert cli.main([*args, "--out", str(out), "--force"]) == 0
    return out


@pytest.fixture(scope="module")
def loop_runs(request, wine, hosts_exe, win64_fmus, host_pool, tmp_path_factory) -> Ahead:
    """``scenario -> (ssp, plan folder, labels, the wine process)``, every selected
    scenario's submitted at once."""
    def submit(name: str):
        work = tmp_path_factory.mktemp(f"wine_loop_{name}")
        ssp = export_native(name, LOOPS[name], work / f"{name}.ssp")
        plan, labels = wine_plan(ssp, work)
        (work / "out").mkdir()
        return ssp, work, labels, host_pool.submit(wine.run, hosts_exe["loop_host"], "--dlclose", windows_path(plan),
                                                   windows_path(work / "out"))
    return Ahead(submit, selected(request, "test_native_closed_loop_runs_under_wine_as_our_master_runs_it",
                                  "scenario"))


@pytest.mark.parametrize("scenario", list(LOOPS))
def test_native_closed_loop_runs_under_wine_as_our_master_runs_it(scenario, loop_runs):
    """loop_host.exe under wine on the native loop of ``export-ssp --units native``: exit
    0, no warning or error, both runs byte-identical, every output of every unit equal to
    our master's run of the archive (linux64 binaries) within BOUND."""
    ssp, work, labels, process = loop_runs[scenario]
    ref = master_reference(ssp)   # in this process, while wine runs
    proc = process.result()
    assert proc.returncode == 0, f"wine loop_host.exe {scenario}: exit {proc.returncode}\n{proc.stderr}"
    assert not _log_statuses(proc.stderr) - {"[OK]"} and "returned" not in proc.stderr, proc.stderr
    units = [line.split("\t")[1] for line in (work / "plan_win64.txt").read_text().splitlines()
             if line.startswith("unit\t")]
    assert len(units) >= 3 and {"plant", "compensator"} <= set(units)
    out = work / "out"
    assert (out / "run2.csv").read_bytes() == (out / "run1.csv").read_bytes()
    v = violations(out / "run1.csv", ref)
    worst = max(v.values())
    assert len(v) == len(labels) and worst <= BOUND, v
    moved = np.ptp(ref["plant.depth_ft"]) if "plant.depth_ft" in ref.names else 0.0
    print(f"\n{scenario}: {', '.join(units)} under wine vs our master (linux64), {len(labels)} signals x "
          f"{ref.time.size} samples: max |d| / max(1, |ref|) = {worst:.3g} (bound {BOUND:g}); depth moved "
          f"{moved:.3g} ft")
    assert moved > 1.0


# -- item 3: the Python FMUs --------------------------------------------------------------------
def test_the_python_fmus_ship_linux64_alone(build_module, built_fmus):
    """No win64 binary in a Python FMU (fmus/export/build_export.py: why); the native
    twins are the FMUs for Windows."""
    for name in build_module.PYTHON_FMUS:
        with zipfile.ZipFile(built_fmus / f"{name}.fmu") as z:
            binaries = [n for n in z.namelist() if n.startswith("binaries/") and not n.endswith("/")]
        assert binaries == [f"binaries/linux64/{name}.so"], (name, binaries)


def test_pythonfmus_own_win64_binary_needs_what_windows_lacks_and_does_not_load(cross, wine, hosts_exe, tmp_path):
    """The DLL pythonfmu would have shipped (its pythonfmu-export.dll) imports a Windows
    Python and the MSVC runtime; under wine the host cannot load it (exit 2, the reason
    named)."""
    import pythonfmu
    dll = Path(pythonfmu.__file__).parent / "resources" / "binaries" / "win64" / "pythonfmu-export.dll"
    foreign = [d.lower() for d in cross.foreign_imports(dll)]
    assert "python3.dll" in foreign and "msvcp140.dll" in foreign, foreign
    proc = wine.run(hosts_exe["fmu_host"], windows_path(dll), "{no-guid}", "file:///Z:/tmp", "0", "1", "0.1",
                    windows_path(tmp_path / "out.csv"), "2")
    assert proc.returncode == 2, proc.stderr
    assert "cannot load" in proc.stderr, proc.stderr
    print(f"\npythonfmu-export.dll imports {', '.join(cross.imports(dll))}; under wine: {proc.stderr.strip()}")
