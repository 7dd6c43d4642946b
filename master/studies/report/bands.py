"""The design specifications of section III as bands on a closed-loop run's plots
(:class:`master.outputs.plots.Guide`): the overshoot allowance beyond the ordered
depth, pitch within 2 deg of the order, and the plane schedule 0.015 rad/ft x
LIM(u) at the measured speed (at most 35 deg) as dashed lines.  The limits are
those the runs are judged by (:mod:`master.studies.criteria`, shared by the
report and ``specs``); here they are only drawn."""
from __future__ import annotations

import numpy as np

from master.outputs.metrics import signal_of_role
from master.outputs.plots import Guide
from master.studies import thesis_tables as thesis
from master.studies.criteria import overshoot_requirement_ft, plane_schedule_deg

#: at most this many points per band (the limits vary slowly; a band of every
#: sample of a 400 s run would cost the report's figures time for nothing seen)
MAX_POINTS = 800


def _signal(results, role: str):
    spec = results.scenario.metrics if results.scenario is not None else {}
    name = signal_of_role(results, spec, role)
    return results[name] if name is not None else None


def spec_guides(results) -> list[Guide]:
    """The section III bands of a closed-loop run (``[metrics] kind = "closed_loop"``),
    none for any other run: the overshoot band on the depth plot (from the order on,
    when the run orders a depth change), the pitch band, the plane schedule."""
    sc = results.scenario
    if sc is None or sc.metrics.get("kind") != "closed_loop" or results.time.size < 2:
        return []
    t = results.time
    idx = np.unique(np.linspace(0, t.size - 1, min(t.size, MAX_POINTS)).astype(int))
    tt = t[idx]
    guides: list[Guide] = []
    change = float(sc.parameters.get("depth_change_ft", 0.0) or 0.0)
    allowance = overshoot_requirement_ft(change)
    ordered = _signal(results, "ordered_depth")
    if allowance is not None and ordered is not None:
        order_time = float(sc.metrics.get("order_time_s", 0.0) or 0.0)
        after = tt >= order_time
        target = ordered[idx][after]
        guides.append(Guide("depth", f"OVERSHOOT LIMIT ({allowance:.1f} FT)", tt[after], target,
                            target + np.sign(change) * allowance))
    pitch_order = _signal(results, "ordered_pitch")
    center = pitch_order[idx] if pitch_order is not None else np.zeros_like(tt)
    tol = thesis.PITCH_DEVIATION_LIMIT_DEG
    guides.append(Guide("pitch", f"ORDER +-{tol:g} DEG", tt, center - tol, center + tol))
    if "plant.u_fps" in results:
        u = results["plant.u_fps"][idx]
    else:
        from subpilot.conversions import kn_to_fps
        u = np.full(tt.shape, kn_to_fps(float(sc.parameters.get("speed_kn", 0.0) or 0.0)))
    limit = plane_schedule_deg(u)
    if not np.all(limit > 0.0):   # a speed the schedule does not cover (LIM(u) <= 0, or not finite): no band
        return guides
    guides.append(Guide("planes", "PLANE SCHEDULE", tt, -limit, limit, dashed=True))
    return guides
