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

from master.cosim.execution import Results, simulate
from master.cosim.system import System
from master.scenario.document import Scenario, build_system
from master.scenario.schema import ALGORITHMS, COUPLINGS, ScenarioError, check_sampling, check_timing

EXCHANGES = ("propagated", "direct")


def run(scenario: Scenario, algorithm: str | None = None, step_s: float | None = None,
        adaptive: bool = False, progress: Callable[[float, float], None] | None = None,
        system: System | None = None, coupling: str | None = None,
        exchange: str = "propagated") -> Results:
    """Run a scenario by co-simulation; returns :class:`Results` (never raises
    for a unit failure or Ctrl-C: see ``status``).  Raises
    :class:`ScenarioError` / :class:`master.cosim.system.SystemCheckError`
    before anything runs if the scenario or the options are inconsistent."""
    algorithm = algorithm or scenario.algorithm
    coupling = coupling or scenario.coupling
    if exchange not in EXCHANGES or (exchange == "direct" and (coupling != "zoh" or algorithm == "gauss-seidel")):
        raise ScenarioError(f"exchange {exchange!r}: allowed 'propagated', or 'direct' with "
                            f"algorithm 'jacobi' and coupling 'zoh' (libcosim's fixed-step algorithm)")
    if algorithm not in ALGORITHMS:
        raise ScenarioError(f"algorithm = {algorithm!r}; allowed: {', '.join(ALGORITHMS)}")
    if coupling not in COUPLINGS:
        raise ScenarioError(f"coupling = {coupling!r}; allowed: {', '.join(COUPLINGS)}")
    h = step_s if step_s is not None else scenario.step_s
    t0, t_end = scenario.start_time_s, scenario.stop_time_s
    n_steps = check_timing(t0, t_end, h, "run", "step" if step_s is not None else "step_s")
    h = float(h)
    check_sampling(scenario.signals, h, "run")
    system = system or build_system(scenario)
    if adaptive:
        missing = [n for n, u in system.units.items() if not u.info.can_get_and_set_state]
        if missing:
            raise ScenarioError(f"--adaptive needs fmi2GetFMUstate/fmi2SetFMUstate; units {missing} do not "
                                "declare canGetAndSetFMUstate")
    every = max(1, int(round(scenario.record_interval_s / h)))
    res = simulate(system, scenario.signals, t0, t_end, h, n_steps, every, algorithm, coupling, exchange,
                   adaptive, progress)
    res.scenario = scenario
    return res
