"""Fixtures of the master's tests that more than one test file reads: an expensive
command run once per session (under pytest-xdist, once per worker that needs it),
its output folder shared and only read."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def report_quick_table11(built_fmus, tmp_path_factory) -> tuple[subprocess.CompletedProcess, Path]:
    """``python -m master report --quick --only table11 --workers 2 --quiet``, run
    once for test_plots_report and test_report_html: (the finished process, its
    --out folder).  The tests only read the folder."""
    out = tmp_path_factory.mktemp("report_quick_table11") / "report"
    proc = subprocess.run([sys.executable, "-m", "master", "report", "--quick", "--only", "table11", "--out",
                           str(out), "--workers", "2", "--quiet"], cwd=ROOT, capture_output=True, text=True,
                          timeout=600)
    return proc, out
