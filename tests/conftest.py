"""Shared fixtures: the built FMUs (built once per session if missing or stale), the
native actuator FMU, the master's test FMUs; the tests under ``tests/hosts/`` get the
``hosts`` marker (``-m "not hosts"`` runs the rest alone).

Layout: ``subpilot/`` the model package and its FMUs, ``master/`` the co-simulation
master, ``thesis/`` the comparisons with the thesis's tables, ``hosts/`` our FMUs in
other FMI hosts (fmpy's CLI, C hosts, libcosim, Ecos, FMU containers).

The tests run with ``master.cli.STRICT_PLOTS_ENV`` set (for the processes they start
too): a plot of ``run`` that fails fails the run, instead of the warning a user gets."""
from __future__ import annotations

import fcntl
import importlib.util
import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _build_module():
    spec = importlib.util.spec_from_file_location("subpilot_build", ROOT / "build.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["subpilot_build"] = module
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="session")
def build_module():
    """The project's build.py, imported."""
    return _build_module()


@pytest.fixture(scope="session")
def built_fmus(build_module) -> Path:
    """``build/fmus`` with every FMU up to date (``python build.py`` if needed); one
    test process builds at a time (pytest-xdist's workers each ask), the others then
    find every FMU up to date."""
    build_module.OUT_DIR.mkdir(parents=True, exist_ok=True)
    with open(build_module.OUT_DIR.parent / ".build.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            build_module.build(quiet=True)
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)
    return build_module.OUT_DIR


@pytest.fixture(scope="session")
def native_fmu(built_fmus, tmp_path_factory) -> Path:
    """``PlaneActuatorNative.fmu``: the one of ``build/fmus`` if build.py made it, else built here."""
    from tests.helpers import load_build_native
    prebuilt = built_fmus / "PlaneActuatorNative.fmu"
    if prebuilt.exists():
        return prebuilt
    build_native = load_build_native()
    try:
        build_native.find_compiler()
    except build_native.NativeBuildError as exc:
        pytest.skip(str(exc))
    return build_native.build_native_fmu(tmp_path_factory.mktemp("native"))


@pytest.fixture(scope="session")
def master_test_fmus(tmp_path_factory) -> dict[str, Path]:
    """The master's own test FMUs (``master.testfmus``: gain, integrator, faulty ...),
    built once per session: model name -> FMU path."""
    from master.testfmus import build_test_fmus
    return build_test_fmus(tmp_path_factory.mktemp("master_test_fmus"))


def pytest_configure(config):
    from master.cli import STRICT_PLOTS_ENV
    os.environ.setdefault(STRICT_PLOTS_ENV, "1")


#: the test files that keep a pytest-xdist worker longest, longest first (measured, CPU
#: seconds of one run of each file: docs/guide/performance.md, "The suite's time"); they
#: are handed out first so that the two workers finish together, instead of a long file
#: handed out last running alone at the end.  The other files follow, most tests first
#: (pytest-xdist's own order, which ``--no-loadscope-reorder`` in pyproject.toml leaves
#: to this list).  A file missing here only runs later; nothing else depends on it.
LONGEST_FIRST = (
    "tests/test_doc_blocks.py",
    "tests/hosts/test_ssp_libcosim.py",
    "tests/hosts/test_ssp_ecos.py",
    "tests/hosts/test_c_host.py",
    "tests/hosts/test_fmpy_cli.py",
    "tests/master/test_recorded_results.py",
    "tests/master/test_sweep.py",
    "tests/test_docs.py",
    "tests/master/test_first_hour.py",
    "tests/master/test_specs.py",
)


def _longest_first(items) -> None:
    """``items`` reordered by file: :data:`LONGEST_FIRST`'s in its order, then the
    other files by their number of tests, most first; a file's tests stay in order."""
    files: dict[str, list] = {}
    for item in items:
        files.setdefault(Path(item.path).resolve().relative_to(ROOT).as_posix(), []).append(item)
    rank = {name: k for k, name in enumerate(LONGEST_FIRST)}
    order = sorted(files, key=lambda name: (rank.get(name, len(rank)), -len(files[name])))
    items[:] = [item for name in order for item in files[name]]


def pytest_collection_modifyitems(config, items):
    hosts = ROOT / "tests" / "hosts"
    for item in items:
        if hosts in Path(item.path).resolve().parents:
            item.add_marker(pytest.mark.hosts)
    _longest_first(items)
