"""Proof by replay (issue 29, item 2): the optimizer's commands run open loop
through our co-simulation of the plant FMU and the actuators FMU.

The commands of a :class:`~.problem.Solution` (solved with each constraint backed
off by :data:`~.problem.REPLAY_MARGINS`) are sampled at the start of every
0.01 s communication step, so piecewise constant on that step, and written as the
master's own ``piecewise`` signal tables (``kind = "piecewise"``, hold) on the
actuators FMU's command inputs; the plant FMU (``SubmarinePlant``, or
``LinearPlant`` for ``--plant linear``) and the physical actuators
(``PlaneActuators`` with :data:`subpilot.actuator.PHYSICAL_ACTUATOR`: lag,
command limit, slew limit, the schedule on the plant's measured speed) are
connected as in the shipped ``depth_change`` scenario, recorded at 0.1 s as the
specification suite records, and the run is judged by the suite's own code:
:func:`master.outputs.metrics.closed_loop_metrics` ("depth reached",
overshoot, pitch), :func:`master.studies.criteria.plane_command_figures` and
:func:`master.studies.criteria.judge`.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from subpilot.actuator import PHYSICAL_ACTUATOR

from master.outputs.metrics import closed_loop_metrics
from master.scenario.document import from_document
from master.studies.runner import run_and_measure
from master.studies import criteria

#: the communication step of the replay, s (the shipped scenarios')
STEP_S = 0.01
#: the recording interval, s (the specification suite's)
RECORD_S = 0.1
#: the depth the replay starts from, ft (the shipped depth_change scenario's)
INITIAL_DEPTH_FT = 400.0
PLANT_FMU = {"sixdof": "SubmarinePlant", "linear": "LinearPlant"}


def held_commands(solution, step_s: float = STEP_S) -> tuple[list[float], list[float], list[float]]:
    """(times s, stern deg, bow deg): the commands at the start of every
    communication step of the horizon, as a hold table (only the steps where a
    command changes)."""
    n = int(round(solution.mesh.horizon_s / step_s))
    t = np.arange(n) * step_s
    c = solution.command_at(t)
    keep = np.concatenate([[True], np.any(np.diff(c, axis=0) != 0.0, axis=1)])
    return [round(float(x), 9) for x in t[keep]], c[keep, 0].tolist(), c[keep, 1].tolist()


def replay_document(solution, step_s: float = STEP_S) -> dict[str, Any]:
    """The scenario document of the replay (a plain ``dict``, as a TOML file parses)."""
    times, stern, bow = held_commands(solution, step_s)
    plant = PLANT_FMU[solution.plant]
    plant_parameters = {"command_speed_kn": solution.speed_kn, "initial_depth_ft": INITIAL_DEPTH_FT}
    if solution.plant == "sixdof":
        plant_parameters["trim_mode"] = "neutral"
    return {
        "name": "limit_replay", "kind": "open_loop",
        "description": f"the minimum-time commands of {solution.depth_change_ft:g} ft at {solution.speed_kn:g} kn "
                       f"({solution.plant}), open loop through the plant and the physical actuators",
        "parameters": {"stop_time_s": solution.mesh.horizon_s, "step_s": step_s},
        "simulation": {"algorithm": "gauss-seidel", "record_interval_s": RECORD_S},
        "units": {"plant": {"fmu": plant, "parameters": plant_parameters},
                  "actuators": {"fmu": "PlaneActuators", "parameters": dict(PHYSICAL_ACTUATOR)}},
        "connections": {"actuators.speed_fps": "plant.u_fps",
                        "plant.stern_plane_deg": "actuators.stern_plane_deg",
                        "plant.bow_plane_deg": "actuators.bow_plane_deg",
                        "plant.rudder_deg": "actuators.rudder_deg"},
        "signals": {"actuators.stern_plane_command_deg": {"kind": "piecewise", "times_s": times, "values": stern},
                    "actuators.bow_plane_command_deg": {"kind": "piecewise", "times_s": times, "values": bow},
                    "actuators.rudder_command_deg": {"kind": "constant", "value": 0.0}},
    }


def replay(solution, step_s: float = STEP_S) -> dict[str, Any]:
    """Run the replay and judge it: the run's status, its metrics (``depth_reached_s``,
    ``overshoot_ft``, ``max_pitch_deg``, the plane-command figures) and the
    verdict of :func:`master.studies.criteria.judge`; ``signals``: the recorded
    time, depth, pitch, speed and commands."""
    scenario = from_document(replay_document(solution, step_s))
    measured = run_and_measure(scenario)      # the one runner of every study's runs
    res = measured.results
    if res is None:
        return {"status": measured.status, "message": measured.metrics.get("message", ""), "passed": False}
    out: dict[str, Any] = {"status": res.status, "message": res.message, "cpu_s": res.wall_time_s}
    if res.status != "ok" or res.time.size == 0:
        out["passed"] = False
        return out
    t = res.time
    order = INITIAL_DEPTH_FT + solution.depth_change_ft
    commands = solution.command_at(t)
    metrics = closed_loop_metrics(t, res["plant.depth_ft"], order, res["plant.pitch_deg"], 0.0,
                                  res["actuators.bow_plane_deg"], res["actuators.stern_plane_deg"],
                                  order_time_s=0.0)
    figures = {k: metrics[k] for k in ("depth_reached_s", "overshoot_ft", "max_pitch_deg",
                                       "max_depth_deviation_ft", "final_depth_error_ft")}
    figures.update(criteria.plane_command_figures(t, res["plant.u_fps"],
                                                  {"stern": commands[:, 0], "bow": commands[:, 1]}))
    verdict = criteria.judge(figures, speed_kn=solution.speed_kn, depth_change_ft=solution.depth_change_ft,
                             kind="depth_change")
    # the time criterion is section III's; the replay's own is the optimizer's time (the caller's)
    out.update(figures)
    out.update({"passed": all(c["pass"] for name, c in verdict["criteria"].items() if name != "time"),
                "criteria": verdict["criteria"],
                "signals": {"time": t, "depth_ft": res["plant.depth_ft"], "pitch_deg": res["plant.pitch_deg"],
                            "u_fps": res["plant.u_fps"], "stern_command_deg": commands[:, 0],
                            "bow_command_deg": commands[:, 1]}})
    return out
