"""The designed compensator against the design specifications of section III, 31 runs
of the shipped scenarios (non-linear plant, physical plane limits on) with the
compensator unit swapped for ``DesignedCompensator`` (issue 16 item 2):

    python benchmarks/design_check.py [--compensator DesignedCompensator] [--step 0.01] [--only KEY,...]
                                      [--workers N] [--json FILE]

Criteria: time to depth (below 9 kn 10 ft in 120 s and 100 ft in 240 s, from 9 kn on
10 ft in 60 s and 100 ft in 100 s; 300 ft not judged), overshoot (5 % up to 100 ft,
5 ft above), |pitch - ordered pitch| < 2 deg over the whole run, the compensator's plane
commands within the speed schedule (0.015 rad/ft x LIM(u), at most 35 deg; 0.05 deg
tolerance) from 5 s after the order and within 35 deg over the whole run.  Prints one
line per run and the count that pass; exit 1 if any fails.
"""
from __future__ import annotations

import argparse
import copy
import json
import sys
from concurrent.futures import ProcessPoolExecutor

import numpy as np

TOL_DEG = 0.05


def cases() -> list[tuple[str, str, dict]]:
    """(key, scenario, overrides) of the 31 runs."""
    out = []
    for change in (10.0, 100.0):
        for kn in (3, 5, 7, 9, 11, 13, 15):
            out.append((f"dc_{change:g}ft_{kn}kn", "depth_change", {"speed_kn": float(kn), "depth_change_ft": change}))
    for kn in (7, 11, 15):
        out.append((f"dc_300ft_{kn}kn", "depth_change", {"speed_kn": float(kn), "depth_change_ft": 300.0}))
    for group in ("turn", "turn_depth_change"):
        for rudder in (10.0, 20.0, 30.0):
            out.append((f"{group}_{rudder:g}deg", group, {"rudder_deg": rudder}))
    for w in (1000.0, -1000.0, 2000.0, -2000.0):
        out.append((f"oot_weight{w:+g}lb", "out_of_trim", {"weight_error_lb": w, "forward_trim_lb": 0.0}))
    for f in (400.0, -400.0, 800.0, -800.0):
        out.append((f"oot_trim{f:+g}lb", "out_of_trim", {"weight_error_lb": 0.0, "forward_trim_lb": f}))
    return out


def swapped(name: str, overrides: dict, compensator: str):
    """The shipped scenario ``name`` with the compensator unit replaced."""
    from master.scenario.document import from_document
    from master.scenario.loader import load_scenario
    sc = load_scenario(name, overrides)
    doc = copy.deepcopy(sc.document)
    doc["units"]["compensator"] = {"fmu": compensator, "parameters": {}}
    return from_document(doc, sc.path, sc.overrides)


def judge(res, params: dict) -> dict:
    """The criteria of section III on one result."""
    from master.outputs.metrics import scenario_metrics
    from master.studies.thesis_tables import overshoot_requirement_ft, time_requirement_s
    from subpilot.compensators import error_limit_ft
    m = scenario_metrics(res)
    change, kn = float(params.get("depth_change_ft", 0.0)), float(params["speed_kn"])
    out = {"status": res.status, "depth_reached_s": m["depth_reached_s"], "overshoot_ft": m["overshoot_ft"],
           "max_pitch_deg": m["max_pitch_deg"]}
    ok = res.status == "ok"
    req_t = None if abs(change) >= 300.0 else time_requirement_s(kn, change)
    if req_t is not None:
        ok &= m["depth_reached_s"] is not None and m["depth_reached_s"] <= req_t
        out["time_required_s"] = req_t
    req_o = overshoot_requirement_ft(change)
    if req_o is not None:
        ok &= m["overshoot_ft"] is not None and m["overshoot_ft"] <= req_o
        out["overshoot_allowed_ft"] = req_o
    ok &= m["max_pitch_deg"] is not None and m["max_pitch_deg"] < 2.0
    t, u = res.time, res["plant.u_fps"]
    sched = np.minimum(35.0, np.degrees(0.015 * np.array([error_limit_ft(float(x)) for x in u])))
    late = t >= float(params.get("order_time_s", 0.0)) + 5.0 - 1e-9
    cmds = np.abs(np.vstack([res["compensator.stern_plane_command_deg"], res["compensator.bow_plane_command_deg"]]))
    out["command_excess_deg"] = float(np.max(cmds[:, late] - sched[late]))
    out["peak_command_deg"] = float(np.max(cmds))
    out["peak_plane_deg"] = float(max(np.max(np.abs(res["actuators.stern_plane_deg"])),
                                      np.max(np.abs(res["actuators.bow_plane_deg"]))))
    ok &= out["command_excess_deg"] <= TOL_DEG and out["peak_command_deg"] <= 35.0 + TOL_DEG
    out["pass"] = bool(ok)
    return out


def run_case(case, compensator: str = "DesignedCompensator", step_s: float | None = None) -> tuple[str, dict]:
    from master import run
    key, name, overrides = case
    sc = swapped(name, overrides, compensator)
    res = run(sc, step_s=step_s)
    return key, judge(res, sc.parameters)


def _line(key: str, r: dict) -> str:
    f = lambda v, fmt: "-" if v is None else format(v, fmt)
    return (f"{key:24s} {'PASS' if r['pass'] else 'FAIL'}  reached {f(r['depth_reached_s'], '7.1f')} s"
            f" (<= {f(r.get('time_required_s'), '4.0f')})  overshoot {f(r['overshoot_ft'], '5.2f')} ft"
            f" (<= {f(r.get('overshoot_allowed_ft'), '4.1f')})  pitch {f(r['max_pitch_deg'], '4.2f')} deg"
            f"  command excess {r['command_excess_deg']:+6.2f} deg  peak command {r['peak_command_deg']:5.2f} deg")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--compensator", default="DesignedCompensator", help="model name of the compensator FMU")
    p.add_argument("--step", type=float, default=None, help="communication step, s (default: the scenario's)")
    p.add_argument("--only", default="", help="comma-separated case keys (or key prefixes)")
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--json", help="write the results as JSON to this file")
    a = p.parse_args(argv)
    todo = [c for c in cases() if not a.only or any(c[0].startswith(k) for k in a.only.split(","))]
    results = {}
    if a.workers > 1:
        with ProcessPoolExecutor(a.workers) as ex:
            futures = [ex.submit(run_case, c, a.compensator, a.step) for c in todo]
            for fut in futures:
                key, r = fut.result()
                results[key] = r
                print(_line(key, r), flush=True)
    else:
        for c in todo:
            key, r = run_case(c, a.compensator, a.step)
            results[key] = r
            print(_line(key, r), flush=True)
    n_pass = sum(r["pass"] for r in results.values())
    print(f"{n_pass} of {len(results)} pass")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(results, fh, indent=2)
    return 0 if n_pass == len(results) else 1


if __name__ == "__main__":
    sys.exit(main())
