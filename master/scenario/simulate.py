"""``run``: a scenario by co-simulation (the Python API's entry point)::

    from master import load_scenario, run
    sc = load_scenario("depth_change", ["speed_kn=9"])
    res = run(sc)                         # master.cosim.execution.Results
    res["plant.depth_ft"], res.time       # numpy arrays

The options are validated here, against :mod:`master.scenario.schema`; the
execution itself (:mod:`master.cosim.execution`) knows no scenario.
"""
from __future__ import annotations

from typing import Callable

from master.cosim.codegen import default_step
from master.cosim.execution import Results, simulate
from master.cosim.system import System
from master.scenario.document import Scenario, build_system
from master.scenario.schema import check_adaptive, check_options, check_sampling, check_timing


def run(scenario: Scenario, algorithm: str | None = None, step_s: float | None = None,
        adaptive: bool = False, progress: Callable[[float, float], None] | None = None,
        system: System | None = None, coupling: str | None = None,
        exchange: str = "propagated", step: str | None = None) -> Results:
    """Run a scenario by co-simulation; returns :class:`Results` (never raises
    for a unit failure or Ctrl-C: see ``status``).  Raises
    :class:`ScenarioError` / :class:`master.cosim.system.SystemCheckError`
    before anything runs if the scenario or the options are inconsistent.

    ``step`` is how each communication step runs: ``"plain"`` (a loop over the
    step plan's ops), ``"python"`` (the plan as one generated Python function) or
    ``"native"`` (the plan as C, compiled; Python if no compiler works); default
    ``$SUBPILOT_MASTER_STEP``, else native when a C compiler is found.  All give
    the same results, bit for bit; ``info["master_step"]`` says which ran."""
    algorithm = algorithm or scenario.algorithm
    coupling = coupling or scenario.coupling
    step = step or default_step()
    check_options(algorithm, coupling, exchange, step)
    h = step_s if step_s is not None else scenario.step_s
    t0, t_end = scenario.start_time_s, scenario.stop_time_s
    n_steps = check_timing(t0, t_end, h, "run", "step" if step_s is not None else "step_s")
    h = float(h)
    check_sampling(scenario.signals, h, "run")
    system = system or build_system(scenario)
    if adaptive:
        check_adaptive(system.units)
    every = max(1, int(round(scenario.record_interval_s / h)))
    res = simulate(system, scenario.signals, t0, t_end, h, n_steps, every, algorithm, coupling, exchange,
                   adaptive, progress, step, scenario.stop_when)
    res.scenario = scenario
    return res
