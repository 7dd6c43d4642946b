"""Helpers shared by tests of several layers (``tests`` is a package: ``from tests.helpers import ...``)."""
from __future__ import annotations

import importlib.util
import sys
import math
from pathlib import Path

from fmpy.fmi2 import FMU2Slave

ROOT = Path(__file__).resolve().parents[1]


def _load_native_module(name: str):
    """``fmus/native/<name>.py`` (fmus/native is not a package), imported (and registered in
    sys.modules, as its dataclasses need)."""
    spec = importlib.util.spec_from_file_location(f"subpilot_{name}", ROOT / "fmus" / "native" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def load_build_native():
    """``fmus/native/build_native.py``, imported."""
    return _load_native_module("build_native")


def load_cross():
    """``fmus/native/cross.py`` (the cross targets of build.py), imported."""
    return _load_native_module("cross")


def time_to_full_deflection_s(times, angles, full_deg: float) -> float:
    """The first time ``angles`` (deg, from 0 toward ``full_deg`` > 0) are within exp(-5) of
    ``full_deg``, interpolated linearly between samples: the thesis's "the maximum deflection is
    reached in 5 time constants" (section II.C.3), 99.3 %, within 0.24 deg of 35 deg."""
    import numpy as np
    reached = (1.0 - math.exp(-5.0)) * full_deg
    angles = np.asarray(angles, float)
    k = int(np.argmax(angles >= reached))
    assert k > 0 and angles[k] >= reached, "never reached"
    a0, a1 = angles[k - 1], angles[k]
    return float(times[k - 1] + (times[k] - times[k - 1]) * (reached - a0) / (a1 - a0))


def free_instance(slave: FMU2Slave, generation_tool: str | None) -> None:
    """``fmi2FreeInstance`` and, as fmpy's ``freeInstance`` does, ``dlclose``: the
    project's export library is never unloaded (``-z nodelete``), so both are safe;
    the pythonfmu-made FMUs are named by their generation tool, and are freed
    without unloading so that a build of pythonfmu's own binary still runs."""
    if (generation_tool or "").startswith("PythonFMU"):
        slave.fmi2FreeInstance(slave.component)
    else:
        slave.freeInstance()


def read_terminal(process, master_fd: int, timeout: float, on_output=None) -> tuple[bytes, bool]:
    """What ``process`` writes to the pseudo-terminal ``master_fd`` until it exits
    or ``timeout`` s pass; ``on_output(seen)`` is called after each poll with all
    that was read so far.  Returns (what was read, whether the time ran out)."""
    import os
    import select
    import time
    seen, deadline = b"", time.monotonic() + timeout
    while time.monotonic() < deadline:
        ready, _, _ = select.select([master_fd], [], [], 0.2)
        if ready:
            try:
                chunk = os.read(master_fd, 4096)
            except OSError:  # the child closed its end
                chunk = b""
            seen += chunk
            if not chunk and process.poll() is not None:
                return seen, False
        elif process.poll() is not None:
            return seen, False
        if on_output is not None:
            on_output(seen)
    return seen, True


def assert_png(path, figsize_in: tuple[float, float], dpi: float) -> None:
    """``path`` is a PNG that decodes, ``figsize_in`` (width, height, in) at ``dpi``
    in pixels (matplotlib truncates a fraction of a pixel: within 1 px)."""
    import matplotlib.image
    image = matplotlib.image.imread(path, format="png")
    height_px, width_px = image.shape[:2]
    want = (figsize_in[0] * dpi, figsize_in[1] * dpi)
    assert abs(width_px - want[0]) < 1.0 and abs(height_px - want[1]) < 1.0, \
        f"{path}: {width_px} x {height_px} px, expected {want[0]:g} x {want[1]:g} ({figsize_in} in at {dpi:g} dpi)"


def side_by_side(*calls, at_once: int = 2) -> list:
    """Call each of ``calls`` (no arguments; each starts a process and waits for it,
    e.g. a ``subprocess.run``), ``at_once`` at a time in threads: their results, in
    the order given; the first exception is raised.  For independent processes
    that the tests ran one after another (two cores: two at a time)."""
    from concurrent.futures import ThreadPoolExecutor
    with ThreadPoolExecutor(max_workers=at_once) as pool:
        return list(pool.map(lambda call: call(), calls))


def selected(request, test_name: str) -> list:
    """The session's items of the test function ``test_name`` of ``request``'s
    module, its parametrizations included: a fixture that prepares work for some
    tests does only that of the selected ones."""
    return [item for item in request.session.items
            if getattr(item, "originalname", None) == test_name and getattr(item, "module", None) is request.module]


def compile_c_host(source: Path, exe: Path, *flags: str) -> Path:
    """A C host ``source`` compiled to ``exe`` with the system compiler against fmpy's FMI
    headers (FMI 2.0 and 3.0), warnings as errors; the test is skipped without a compiler."""
    import subprocess
    import pytest
    build_native = load_build_native()
    try:
        compiler = build_native.find_compiler()
    except build_native.NativeBuildError as exc:
        pytest.skip(str(exc))
    proc = subprocess.run([compiler, "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror",
                           f"-I{build_native.fmi2_header_dir()}", str(source), "-o", str(exe), "-ldl", *flags],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return exe
