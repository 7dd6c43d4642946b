"""Helpers shared by tests of several layers (``tests`` is a package: ``from tests.helpers import ...``)."""
from __future__ import annotations

import importlib.util
from pathlib import Path

from fmpy.fmi2 import FMU2Slave

ROOT = Path(__file__).resolve().parents[1]


def load_build_native():
    """``fmus/native/build_native.py`` (not a package), imported."""
    spec = importlib.util.spec_from_file_location("subpilot_build_native", ROOT / "fmus" / "native" / "build_native.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def free_instance(slave: FMU2Slave, generation_tool: str | None) -> None:
    """``fmi2FreeInstance`` and, as fmpy's ``freeInstance`` does, ``dlclose``: the
    project's export library is never unloaded (``-z nodelete``), so both are safe;
    the pythonfmu-made FMUs are named by their generation tool, and are freed
    without unloading so that a build of pythonfmu's own binary still runs."""
    if (generation_tool or "").startswith("PythonFMU"):
        slave.fmi2FreeInstance(slave.component)
    else:
        slave.freeInstance()
