"""Shared fixtures: the built FMUs (built once per session if missing or stale)."""
from __future__ import annotations

import importlib.util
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
    """``build/fmus`` with every FMU up to date (``python build.py`` if needed)."""
    build_module.build(quiet=True)
    return build_module.OUT_DIR
