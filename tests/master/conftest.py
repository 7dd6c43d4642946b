"""Fixtures of the master's tests that more than one test file reads: an expensive
command run once per session (under pytest-xdist, once per worker that needs it),
its output folder shared and only read; and a Dask cluster that a module's sweeps
share."""
from __future__ import annotations

import os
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


#: a local Dask cluster as ``sweep --workers 2`` makes one (two single-threaded worker
#: processes), in a process of its own that prints the scheduler's address and closes
#: the cluster when its standard input closes
_CLUSTER = """
import logging, sys, warnings
from dask.distributed import LocalCluster
warnings.filterwarnings("ignore", message="Port .* is already in use")   # another is chosen, as the master's sweeps do
with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None,
                  silence_logs=logging.ERROR) as cluster:
    print(cluster.scheduler_address, flush=True)
    sys.stdin.read()
"""


@pytest.fixture(scope="module")
def dask_scheduler(built_fmus) -> str:
    """The address of a local Dask cluster of two worker processes that a module's
    sweeps share (``sweep --scheduler ADDRESS`` in place of ``--workers 2``): each
    worker process starts (Python, distributed, then the master, fmpy and numba at its
    first run: about 1.6 s of CPU) once for the module instead of once per sweep.  Its
    workers find the FMUs in ``built_fmus``.  For the sweeps whose point is not the
    local cluster a sweep starts itself (its process group, Ctrl-C, SIGKILL)."""
    from master.studies.runner import FMU_DIR_ENV
    proc = subprocess.Popen([sys.executable, "-c", _CLUSTER], cwd=ROOT, stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True, env={**os.environ, FMU_DIR_ENV: str(built_fmus)})
    address = proc.stdout.readline().strip()
    if not address.startswith("tcp://"):
        proc.kill()
        pytest.fail(f"the shared Dask cluster did not start: {address!r}, return code {proc.wait()}")
    yield address
    proc.stdin.close()
    try:
        proc.wait(timeout=60)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
