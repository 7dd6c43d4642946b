"""Checks and derived numbers of a finished suite (in the report's process): the
design specifications of section III (by :mod:`master.studies.criteria`), the
total-decoupling statements, Tables 06-13 beside the printed values."""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from master.studies import criteria, thesis_tables as thesis
from master.studies.report.suite import RunSpec


#: the tolerances of the comparison with Tables 11-13 (issue 3): depth reached 3 %,
#: overshoot 0.2 ft or 10 % (the larger), pitch and planes 5 %
REACHED_REL, OVERSHOOT_ABS_FT, OVERSHOOT_REL, ANGLE_REL = 0.03, 0.2, 0.10, 0.05
#: Tables 06-10: four printed digits; 1 % covers their rounding of UC and constants
ROOTS_REL = 0.01
#: Table 09, 4 kn: the small zero is a near-cancellation; its magnitude agrees to 3 %
ROOTS_REL_EXCEPTIONS = {("09", 4, "zero 2"): 0.03}
#: the plane tolerance of section III's check (:mod:`master.studies.criteria`)
PLANE_LIMIT_TOLERANCE_DEG = criteria.PLANE_LIMIT_TOLERANCE_DEG


def spec_check(spec: RunSpec, result: dict[str, Any]) -> dict[str, Any]:
    """A closed-loop run against section III by :func:`master.studies.criteria.judge`
    (the one judgement ``python -m master specs`` makes too): time and overshoot of
    the depth change, pitch within 2 deg, the compensator's plane commands within
    the speed schedule at the measured speed from 5 s after the order and within
    35 deg over the whole run.  The judgement is under ``criteria`` and ``failed``;
    ``time``, ``overshoot``, ``pitch``, ``planes`` and ``mechanical`` give the
    numbers of the table."""
    from subpilot.conversions import kn_to_fps
    m, sig, par = result["metrics"], result["signals"], result.get("parameters", {})
    kn = float(par.get("speed_kn", math.nan))
    order_time = float(par.get("order_time_s", 0.0) or 0.0)
    figures = {**m, **criteria.command_figures_of(sig, order_time)}
    verdict = criteria.judge(figures, speed_kn=kn, depth_change_ft=float(par.get("depth_change_ft", 0.0) or 0.0),
                             kind=result.get("kind") or "depth_change", status=result["status"])
    c = verdict["criteria"]
    out: dict[str, Any] = {"criteria": c, "failed": verdict["failed"], "not_judged": verdict["not_judged"]}
    for name, unit in (("time", "s"), ("overshoot", "ft"), ("pitch", "deg")):
        if name in c:
            out[name] = {f"required_{unit}": c[name]["required"], f"value_{unit}": c[name]["value"],
                         "pass": c[name]["pass"]}
    if c["plane_schedule"]["value"] is not None:
        out["planes"] = {"largest_excess_deg": c["plane_schedule"]["value"], "pass": c["plane_schedule"]["pass"],
                         "limit_at_command_speed_deg": float(criteria.plane_schedule_deg([kn_to_fps(kn)])[0])}
        out["mechanical"] = {"peak_deg": c["plane_limit"]["value"], "pass": c["plane_limit"]["pass"]}
    out["pass"] = verdict["passed"]
    return out


def total_decoupling_figures(result: dict[str, Any]) -> dict[str, float | None]:
    """The numbers of the total-decoupling statements (section IV.C.2) of one run."""
    sig, par = result["signals"], result.get("parameters", {})
    if not sig:
        return {}
    t, z = sig["time"], sig["plant.depth_ft"]
    order_time = float(par.get("order_time_s", 0.0) or 0.0)
    change = float(par.get("depth_change_ft", 0.0))
    z0 = float(np.interp(order_time, t, z))
    after = t >= order_time - 1e-9
    dz = (z - z0) * (1.0 if change >= 0 else -1.0)
    i99 = np.flatnonzero(after & (dz >= 0.99 * abs(change)))
    a = thesis.TOTAL_DECOUPLING_ALPHA
    tau = np.clip(t - order_time, 0.0, None)
    designed = z0 + change * (1.0 - np.exp(-a * tau) * (1.0 + a * tau))
    bow = np.abs(sig["actuators.bow_plane_deg"])
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    return {
        "t99_after_order_s": float(t[i99[0]] - order_time) if i99.size else None,
        "designed_t99_s": thesis.TOTAL_DECOUPLING_T99_S,
        "max_deviation_from_designed_ft": float(np.max(np.abs(z - designed))),
        "overshoot_pct": 100.0 * (result["metrics"].get("overshoot_ft") or 0.0) / abs(change) if change else None,
        "max_pitch_deg": result["metrics"].get("max_pitch_deg"),
        "peak_bow_plane_deg": float(np.max(bow)),
        "bow_above_30_deg_s": float(np.count_nonzero(bow > 30.0) * dt),
        "peak_stern_plane_deg": float(np.max(np.abs(sig["actuators.stern_plane_deg"]))),
    }


def relative_deviation(ours, printed) -> float | None:
    if ours is None or printed is None or printed == 0:
        return None
    return (float(ours) - float(printed)) / abs(float(printed))


def compare_runs(results: dict[str, dict[str, Any]]) -> list[dict[str, Any]]:
    """Tables 11-13: ours (thesis configuration) beside the printed values, with the
    relative deviation, the tolerance verdict, and the misprints flagged (their
    verdict is taken against the corrected value)."""
    rows = []
    for table, printed_rows in (("11", thesis.TABLE_11), ("12", thesis.TABLE_12), ("13", thesis.TABLE_13)):
        for row, values in printed_rows.items():
            key = f"table11_run{row}" if table == "11" else f"table{table}_{row}kn"
            if key not in results:
                continue
            printed = values[2:] if table == "11" else values
            m = results[key]["metrics"]
            for col, p in zip(thesis.RUN_COLUMNS, printed):
                ours = m.get(col)
                mis = thesis.MISPRINTS.get((table, row, col))
                target = mis[0] if mis and mis[0] is not None else p
                ok = _within(col, ours, target)
                rows.append({"table": table, "row": row, "key": key, "column": col, "printed": p, "ours": ours,
                             "deviation": relative_deviation(ours, p), "misprint": mis[1] if mis else None,
                             "corrected": mis[0] if mis else None,
                             "deviation_from_corrected": relative_deviation(ours, mis[0]) if mis and mis[0] is not None else None,
                             "pass": ok})
    return rows


def _within(column: str, ours, target) -> bool:
    if ours is None or target is None:
        return False
    if column == "depth_reached_s":
        return abs(ours - target) <= REACHED_REL * abs(target)
    if column == "overshoot_ft":
        return abs(ours - target) <= max(OVERSHOOT_ABS_FT, OVERSHOOT_REL * abs(target))
    return abs(ours - target) <= ANGLE_REL * abs(target)


def compare_roots() -> list[dict[str, Any]]:
    """Tables 06-10: our roots, zeros and gains (linear model) beside the printed."""
    from subpilot.analysis import roots_table
    rows = []
    ours_rows = {r["speed_kn"]: r for r in roots_table(range(1, 16))}

    def add(table, speed, column, printed, ours):
        mis = thesis.MISPRINTS.get((table, speed, column))
        corrected = None
        if mis:
            corrected = mis[0] if mis[0] is not None else -printed   # None: a sign misprint
        target = corrected if mis else printed
        dev = relative_deviation(ours, target)
        tol = ROOTS_REL_EXCEPTIONS.get((table, speed, column), ROOTS_REL)
        rows.append({"table": table, "speed_kn": speed, "column": column, "printed": printed, "ours": ours,
                     "deviation": relative_deviation(ours, printed), "misprint": mis[1] if mis else None,
                     "corrected": corrected, "deviation_from_corrected": dev if mis else None,
                     "tolerance": tol, "pass": dev is not None and abs(dev) <= tol})

    def pair(zs):
        z = max(zs, key=lambda z: z.imag)
        return float(z.real), float(abs(z.imag))

    for speed, (real_root, re, im) in thesis.TABLE_06.items():
        roots = ours_rows[speed]["characteristic_roots"]
        add("06", speed, "real root", real_root, float(min((r for r in roots if abs(r.imag) < 1e-12),
                                                           key=lambda r: abs(r.real - real_root)).real))
        o_re, o_im = pair(roots)
        add("06", speed, "pair re", re, o_re)
        add("06", speed, "pair im", im, o_im)
    for table, key, printed_table in (("07", "pitch_ds", thesis.TABLE_07), ("08", "pitch_db", thesis.TABLE_08)):
        for speed, (g, zero) in printed_table.items():
            e = ours_rows[speed][key]
            add(table, speed, "gain", g, float(e["gain"]))
            add(table, speed, "zero", zero, float(e["zeros"][0].real))
    for table, key, printed_table, descending in (("09", "depth_ds", thesis.TABLE_09, True),
                                                 ("10", "depth_db", thesis.TABLE_10, False)):
        for speed, (g, zeros) in printed_table.items():
            e = ours_rows[speed][key]
            add(table, speed, "gain", g, float(e["gain"]))
            if zeros[0] == "c":
                o_re, o_im = pair(e["zeros"])
                add(table, speed, "pair re", zeros[1], o_re)
                add(table, speed, "pair im", zeros[2], o_im)
            else:
                ours = sorted((float(z.real) for z in e["zeros"]), reverse=descending)
                add(table, speed, "zero 1", zeros[0], ours[0])
                add(table, speed, "zero 2", zeros[1], ours[1])
    return rows
