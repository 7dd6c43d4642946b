"""Fixtures of the hosts tests: the pool that runs their host processes side by side
(``tests/hosts/side_by_side.py``), and the references that several hosts are
compared with, each computed once per session."""
from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from tests.hosts.side_by_side import WORKERS


@pytest.fixture(scope="session")
def host_pool():
    """The session's pool of host processes, :data:`WORKERS` at a time (a job is a
    function that runs one process and waits for it); at the end what never started
    is cancelled."""
    pool = ThreadPoolExecutor(WORKERS, thread_name_prefix="host")
    yield pool
    pool.shutdown(wait=True, cancel_futures=True)


@pytest.fixture(scope="session")
def fmi_layer_run(built_fmus):
    """``model -> (outputs, rows)``: ``tests/hosts/test_fmpy_cli.py``'s
    :func:`our_fmi_layer` of the built FMU, run once per session (fmpy's CLI and the C
    host are both compared with it); the rows are read-only."""
    from tests.hosts.test_fmpy_cli import our_fmi_layer
    runs: dict[str, tuple[list[str], np.ndarray]] = {}

    def get(model: str) -> tuple[list[str], np.ndarray]:
        if model not in runs:
            names, rows = our_fmi_layer(built_fmus / f"{model}.fmu")
            rows.setflags(write=False)
            runs[model] = names, rows
        return runs[model]
    return get
