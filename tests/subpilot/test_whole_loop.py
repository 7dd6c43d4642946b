"""The limit (``fmus/native/whole_loop.py``, :mod:`master.studies.compiled_loop`): the closed loop of
the native units integrated by one compiled C function is the native co-simulation, bit
for bit on this machine (the same C operations in the same order: the units' own sources,
the master's generated step, its loop), for each of the master's step plans; and it
refuses what it cannot run."""
from __future__ import annotations

import shutil

import numpy as np
import pytest

from master.scenario.loader import load_scenario
from master.studies.compiled_loop import limit_run, max_relative_difference
from master.studies.runner import run_and_measure


def _both(name: str, overrides: list[str], **options):
    """(native co-simulation results, limit run) of the scenario, with the master's options
    (``algorithm``, ``coupling``) the same for both."""
    scenario = load_scenario(name, overrides)
    native = run_and_measure(scenario, units="native", **options)
    assert native.status == "ok", native.message
    scenario = load_scenario(name, overrides)
    for key, value in options.items():     # the limit takes them from the scenario
        setattr(scenario, key, value)
    return native.results, limit_run(scenario)


@pytest.mark.parametrize("name, overrides, options", [
    ("depth_change_thesis", ["stop_time_s=40"], {}),                       # Gauss-Seidel, midpoint hold
    ("depth_change", ["stop_time_s=30", "order_time_s=5.003"], {"algorithm": "jacobi"}),  # a jump mid-step
    ("linear_depth_change", ["stop_time_s=30"], {"algorithm": "gauss-seidel", "coupling": "zoh"}),
    ("total_decoupling", ["stop_time_s=30"], {"algorithm": "jacobi", "coupling": "zoh"}),
])
def test_the_limit_is_the_native_cosimulation_bit_for_bit(built_fmus, name, overrides, options):
    res, lim = _both(name, overrides, **options)
    assert res.info["master_step"] == "native"
    assert "Python, no native twin" not in lim.units
    assert res.names[:len(lim.names)] == lim.names
    assert np.array_equal(res.time, lim.time)
    native = res.data[:, :len(lim.names)]
    assert np.array_equal(lim.data, native), max_relative_difference(lim.data, native)
    assert lim.steps == res.info["steps"] and lim.wall_s > 0 and lim.cpu_s >= 0
    depth = lim.data[:, lim.names.index("plant.depth_ft")]
    assert np.ptp(depth) > 1.0        # the loop moved the boat (not a copy of its start)


def test_the_limit_refuses_a_python_unit_and_names_it(built_fmus, tmp_path):
    scenario = load_scenario("depth_change_thesis", ["stop_time_s=1"])
    own = tmp_path / "SteadyStateDecoupling.fmu"          # a path is never swapped: it stays Python
    shutil.copy(scenario.units["compensator"].fmu, own)
    scenario.units["compensator"].fmu = own
    with pytest.raises(ValueError, match=r"native units only .*Python, no native twin: compensator "
                                         r"\(SteadyStateDecoupling\)"):
        limit_run(scenario)


def test_the_limit_refuses_a_run_that_ends_on_an_output(built_fmus):
    scenario = load_scenario("depth_change_thesis", ["stop_time_s=1"])
    scenario.stop_when = "plant.depth_ft"
    with pytest.raises(ValueError, match="stop_when"):
        limit_run(scenario)
