"""``python -m master report``: run the thesis suite and write a Markdown report.

Every run is a shipped scenario file with overrides (``--set`` values), nothing
else: Tables 11-13 and the total-decoupling runs on the linear plant, the
open-loop comparison runs of Tables 01-05, and the non-linear runs of section V,
each closed-loop one also in its ``_limited`` variant (planes clamped by the
speed schedule) to measure what the physical clamp changes.  Tables 06-10 come
from the linear model (:func:`subpilot.analysis.roots_table`).

The runs go to separate worker processes (``spawn``), each run through
:func:`master.studies.runner.run_in_worker` (one at a time per process, one
snapshot of the built FMUs for the whole suite): pythonfmu runs all FMUs of a
process in one interpreter and refuses a second build of ``subpilot``, so each
worker loads its own FMUs, and this process, which imports ``subpilot`` from the
source tree for the root tables and the plane schedule, loads none.

``DIR/report.md`` holds the tables beside the thesis's printed ones
(:mod:`master.thesis_tables`, misprints flagged), the check of every closed-loop
run against the design specifications of section III, the clamp-effect table and
links to one figure per run (``DIR/figures/``); ``DIR/report.json`` all numbers.
"""
from __future__ import annotations

import json
import math
import multiprocessing
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np

from master.errors import EXIT_FAILED, EXIT_OK, UsageError
from master.outputs.metrics import PLANE_SETTLE_S
from master.outputs.plots import plot_overview
from master.scenario.loader import load_scenario
from master.studies import thesis_tables as thesis
from master.studies.runner import remove_snapshot, run_in_worker, snapshot_fmus


#: the communication step of ``--quick`` (the default is each scenario's, 0.01 s)
QUICK_STEP_S = 0.05

#: the groups of runs, in report order (``--only`` takes these names)
GROUPS = ("table11", "table12", "table13", "total_decoupling", "initial_pitch", "forced_planes",
          "depth_change", "turn", "turn_depth_change", "out_of_trim")
#: groups that exist in a thesis configuration and a ``_limited`` variant
CLOSED_LOOP_GROUPS = ("table11", "table12", "table13", "total_decoupling", "depth_change", "turn",
                      "turn_depth_change", "out_of_trim")

#: keys of the metrics document that are not the scenario's metrics
DOCUMENT_KEYS = ("status", "message", "wall_time_s", "run", "provenance")
#: recorded signals a worker sends back for the checks made here
KEPT_SIGNALS = ("plant.depth_ft", "compensator.ordered_depth_ft", "plant.pitch_deg",
                "compensator.ordered_pitch_deg", "actuators.bow_plane_deg", "actuators.stern_plane_deg",
                "plant.u_fps")

#: the tolerances of the comparison with Tables 11-13 (issue 3): depth reached 3 %,
#: overshoot 0.2 ft or 10 % (the larger), pitch and planes 5 %
REACHED_REL, OVERSHOOT_ABS_FT, OVERSHOOT_REL, ANGLE_REL = 0.03, 0.2, 0.10, 0.05
#: Tables 06-10: four printed digits; 1 % covers their rounding of UC and constants
ROOTS_REL = 0.01
#: Table 09, 4 kn: the small zero is a near-cancellation; its magnitude agrees to 3 %
ROOTS_REL_EXCEPTIONS = {("09", 4, "zero 2"): 0.03}
#: angles are printed to 0.1 deg: a plateau on the schedule passes within this
PLANE_LIMIT_TOLERANCE_DEG = 0.05


# -- the suite -----------------------------------------------------------------------------
@dataclass(frozen=True)
class RunSpec:
    """One run: a shipped scenario and its overrides."""
    key: str                 #: unique, the figure's file stem
    group: str
    scenario: str
    overrides: tuple[tuple[str, Any], ...]
    label: str               #: the row's label in its table
    row: Any = None          #: the thesis table's row (run number or speed), if any
    limited: bool = False    #: the ``_limited`` variant (planes clamped)

    @property
    def closed_loop(self) -> bool:
        return self.group in CLOSED_LOOP_GROUPS

    @property
    def base_key(self) -> str:
        return self.key[:-len("_limited")] if self.limited else self.key


def _tag(x: float) -> str:
    return f"{x:g}".replace(".", "p").replace("-", "m")


def _with_limited(specs: list[RunSpec]) -> list[RunSpec]:
    out = []
    for s in specs:
        out.append(s)
        out.append(RunSpec(s.key + "_limited", s.group, s.scenario + "_limited", s.overrides,
                           s.label, s.row, True))
    return out


def thesis_suite(groups: Iterable[str] | None = None) -> list[RunSpec]:
    """The runs of the report, those of ``groups`` (default: all :data:`GROUPS`)."""
    wanted = list(GROUPS) if groups is None else list(groups)
    unknown = [g for g in wanted if g not in GROUPS]
    if unknown:
        raise ValueError(f"unknown group(s) {', '.join(unknown)}; known: {', '.join(GROUPS)}")
    specs: list[RunSpec] = []
    for group in wanted:
        g: list[RunSpec] = []
        if group == "table11":
            for run_no, (k1, k2, *_rest) in thesis.TABLE_11.items():
                g.append(RunSpec(f"table11_run{run_no}", group, "linear_depth_change",
                                 (("compensator.K1", k1), ("compensator.K2", k2)),
                                 f"run {run_no}: K1 = {k1:g}, K2 = {k2:g}", run_no))
        elif group == "table12":
            for kn in thesis.TABLE_12:
                g.append(RunSpec(f"table12_{kn}kn", group, "linear_depth_change",
                                 (("speed_kn", float(kn)),), f"{kn} kn", kn))
        elif group == "table13":
            for kn in thesis.TABLE_13:
                g.append(RunSpec(f"table13_{kn}kn", group, "linear_depth_change",
                                 (("speed_kn", float(kn)), ("depth_change_ft", 100.0)), f"{kn} kn", kn))
        elif group == "total_decoupling":
            for change, kn, limit in ((10, 9, False), (10, 9, True), (100, 9, False), (100, 9, True),
                                      (10, 7, False), (10, 11, False)):
                what = "error-limited" if limit else "unconstrained"
                g.append(RunSpec(f"td_{change}ft_{kn}kn_{what.replace('-', '_')}", group, "total_decoupling",
                                 (("speed_kn", float(kn)), ("depth_change_ft", float(change)),
                                  ("compensator.error_limit_on", limit)),
                                 f"{change} ft, {kn} kn, {what}", (change, kn, limit)))
        elif group == "initial_pitch":
            for pitch in (2.5, 45.0):
                for kn in (3, 5, 7, 9, 11, 13, 15):
                    specs.append(RunSpec(f"initial_pitch_{_tag(pitch)}deg_{kn}kn", group, "initial_pitch",
                                         (("speed_kn", float(kn)), ("initial_pitch_deg", pitch)),
                                         f"{pitch:g} deg, {kn} kn", (pitch, kn)))
        elif group == "forced_planes":
            for plane in ("stern", "bow"):
                for amp in (5.0, 15.0, 35.0):
                    for omega in (0.1, 0.05):
                        for kn in (3, 9, 15):
                            specs.append(RunSpec(
                                f"forced_{plane}_{_tag(amp)}deg_{_tag(omega)}rads_{kn}kn", group, "forced_planes",
                                (("speed_kn", float(kn)), ("plane", plane), ("amplitude_deg", amp),
                                 ("omega_rad_s", omega)),
                                f"{plane} {amp:g} deg sin({omega:g} t), {kn} kn", (plane, amp, omega, kn)))
        elif group == "depth_change":
            for kn in (7, 9, 11, 13, 15):
                g.append(RunSpec(f"depth_change_{kn}kn", group, "depth_change", (("speed_kn", float(kn)),),
                                 f"100 ft, {kn} kn", kn))
        elif group in ("turn", "turn_depth_change"):
            for rudder in (10.0, 20.0, 30.0):
                g.append(RunSpec(f"{group}_rudder{rudder:g}", group, group, (("rudder_deg", rudder),),
                                 f"rudder {rudder:g} deg, 11 kn", rudder))
        elif group == "out_of_trim":
            for weight in (1000.0, -1000.0, 2000.0, -2000.0):
                g.append(RunSpec(f"out_of_trim_weight{_tag(weight)}lb", group, "out_of_trim",
                                 (("weight_error_lb", weight), ("forward_trim_lb", 0.0)),
                                 f"weight {weight:+g} lb", ("weight", weight)))
            for trim in (400.0, -400.0, 800.0, -800.0):
                g.append(RunSpec(f"out_of_trim_trim{_tag(trim)}lb", group, "out_of_trim",
                                 (("weight_error_lb", 0.0), ("forward_trim_lb", trim)),
                                 f"forward trim {trim:+g} lb", ("trim", trim)))
        specs.extend(_with_limited(g))
    return specs


# -- one run, in a worker process ------------------------------------------------------------
def _worker_init() -> None:
    import matplotlib
    matplotlib.use("Agg")


def execute(spec: RunSpec, step_s: float | None = None, figure_dir: str | None = None,
            fmus: str | None = None) -> dict[str, Any]:
    """Run ``spec`` in this process (call it in a worker:
    :func:`master.studies.runner.run_in_worker`, with the FMUs of ``fmus`` if
    given), draw its figure; returns its scenario metrics, kept signals and
    timings.  A failure is returned as ``status`` ``failed`` with the message,
    never raised."""
    wall0 = time.perf_counter()
    out: dict[str, Any] = {"key": spec.key, "status": "failed", "message": "", "metrics": {},
                           "signals": {}, "figure": None, "run_wall_s": 0.0, "plot_wall_s": 0.0}
    measured = run_in_worker(lambda: load_scenario(spec.scenario, dict(spec.overrides)), {"step_s": step_s},
                             fmus=fmus)
    res = measured.results
    out.update(status=measured.status, message=measured.message)
    if res is not None:
        out.update(run_wall_s=res.wall_time_s, info=res.info, parameters=measured.scenario.parameters,
                   step_s=res.info.get("step_s"))
        out["metrics"] = {k: v for k, v in measured.metrics.items() if k not in DOCUMENT_KEYS}
        try:
            if res.time.size:
                out["signals"] = {"time": res.time, **{n: res[n] for n in KEPT_SIGNALS if n in res}}
            if figure_dir is not None and res.time.size:
                t0 = time.perf_counter()
                path = plot_overview(res, Path(figure_dir) / f"{spec.key}.png")
                out["figure"] = path.name
                out["plot_wall_s"] = time.perf_counter() - t0
        except Exception as exc:  # reported in the table, the other runs go on
            out.update(status="failed", message=f"{type(exc).__name__}: {exc}")
    out["total_wall_s"] = time.perf_counter() - wall0
    return out


def run_suite(specs: Sequence[RunSpec], step_s: float | None = None, figure_dir: str | Path | None = None,
              workers: int | None = None, progress: bool = False) -> dict[str, dict[str, Any]]:
    """Run ``specs`` in ``workers`` spawned processes (default ``os.cpu_count()``),
    which load one snapshot of the built FMUs (:func:`master.studies.runner.snapshot_fmus`);
    returns :func:`execute`'s result per key."""
    workers = max(1, int(workers or os.cpu_count() or 1))
    results: dict[str, dict[str, Any]] = {}
    snapshot = snapshot_fmus("subpilot-report-fmus-")
    try:
        _run_pool(specs, step_s, figure_dir, workers, progress, snapshot and str(snapshot), results)
    finally:
        remove_snapshot(snapshot)
    return results


def _run_pool(specs, step_s, figure_dir, workers, progress, fmus, results) -> None:
    # the non-linear and open-loop runs are the longest: start them first
    order = sorted(specs, key=lambda s: s.group in ("table11", "table12", "table13", "total_decoupling"))
    ctx = multiprocessing.get_context("spawn")
    fig = str(figure_dir) if figure_dir is not None else None
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_worker_init) as pool:
        futures = {pool.submit(execute, s, step_s, fig, fmus): s for s in order}
        for n, fut in enumerate(as_completed(futures), 1):
            spec = futures[fut]
            try:
                results[spec.key] = fut.result()
            except Exception as exc:  # the worker died
                results[spec.key] = {"key": spec.key, "status": "failed", "message": f"worker: {exc}",
                                     "metrics": {}, "signals": {}, "figure": None, "run_wall_s": 0.0,
                                     "plot_wall_s": 0.0, "total_wall_s": 0.0}
            if progress:
                r = results[spec.key]
                print(f"  [{n:3d}/{len(order)}] {spec.key:44s} {r['status']:6s} {r['run_wall_s']:5.1f} s",
                      file=sys.stderr, flush=True)


# -- checks and derived numbers (this process) -----------------------------------------------
def plane_schedule_deg(u_fps: np.ndarray) -> np.ndarray:
    """The speed-dependent plane limit of section III: 0.015 rad/ft x LIM(u), at most 35 deg."""
    from subpilot.compensators import error_limit_ft
    lim = np.array([error_limit_ft(float(u)) for u in np.atleast_1d(u_fps)])
    return np.minimum(thesis.MECHANICAL_PLANE_LIMIT_DEG, np.degrees(thesis.PLANE_SCHEDULE_RAD_PER_FT * lim))


def spec_check(spec: RunSpec, result: dict[str, Any]) -> dict[str, Any]:
    """A closed-loop run against section III: time and overshoot of the depth
    change, pitch within 2 deg, planes within the speed schedule at the measured
    speed from 5 s after the order on (the thesis's plane metric), and, shown
    apart, the whole run against the 35 deg mechanical limit."""
    from subpilot.conversions import kn_to_fps
    m, sig, par = result["metrics"], result["signals"], result.get("parameters", {})
    change = float(par.get("depth_change_ft", 0.0) or 0.0)
    kn = float(par.get("speed_kn", math.nan))
    out: dict[str, Any] = {}
    req_t = thesis.time_requirement_s(kn, change)
    if req_t is not None:
        got = m.get("depth_reached_s")
        out["time"] = {"required_s": req_t, "value_s": got, "pass": got is not None and got <= req_t}
    req_o = thesis.overshoot_requirement_ft(change)
    if req_o is not None:
        got = m.get("overshoot_ft")
        out["overshoot"] = {"required_ft": req_o, "value_ft": got, "pass": got is not None and got <= req_o}
    got = m.get("max_pitch_deg")
    out["pitch"] = {"required_deg": thesis.PITCH_DEVIATION_LIMIT_DEG, "value_deg": got,
                    "pass": got is not None and got < thesis.PITCH_DEVIATION_LIMIT_DEG}
    if sig and "plant.u_fps" in sig:
        t = sig["time"]
        order_time = float(par.get("order_time_s", 0.0) or 0.0)
        settled = t >= order_time + PLANE_SETTLE_S - 1e-9
        limit = plane_schedule_deg(sig["plant.u_fps"])
        excess, peak = -math.inf, 0.0
        for name in ("actuators.bow_plane_deg", "actuators.stern_plane_deg"):
            if name in sig:
                a = np.abs(sig[name])
                excess = max(excess, float(np.max(a[settled] - limit[settled])))
                peak = max(peak, float(np.max(a)))
        out["planes"] = {"largest_excess_deg": excess, "pass": excess <= PLANE_LIMIT_TOLERANCE_DEG,
                         "limit_at_command_speed_deg": float(plane_schedule_deg(np.array([kn_to_fps(kn)]))[0])}
        out["mechanical"] = {"peak_deg": peak, "pass": peak <= thesis.MECHANICAL_PLANE_LIMIT_DEG
                             + PLANE_LIMIT_TOLERANCE_DEG}
    verdict_keys = [k for k in ("time", "overshoot", "pitch", "planes") if k in out]
    out["pass"] = bool(verdict_keys) and result["status"] == "ok" and all(out[k]["pass"] for k in verdict_keys)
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


def _rel(ours, printed) -> float | None:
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
                             "deviation": _rel(ours, p), "misprint": mis[1] if mis else None,
                             "corrected": mis[0] if mis else None,
                             "deviation_from_corrected": _rel(ours, mis[0]) if mis and mis[0] is not None else None,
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
        dev = _rel(ours, target)
        tol = ROOTS_REL_EXCEPTIONS.get((table, speed, column), ROOTS_REL)
        rows.append({"table": table, "speed_kn": speed, "column": column, "printed": printed, "ours": ours,
                     "deviation": _rel(ours, printed), "misprint": mis[1] if mis else None,
                     "corrected": corrected, "tolerance": tol, "pass": dev is not None and abs(dev) <= tol})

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


# -- the report -----------------------------------------------------------------------------
def _fmt(x, digits: int = 3) -> str:
    if x is None:
        return "-"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, (int, np.integer)):
        return str(x)
    x = float(x)
    if not math.isfinite(x):
        return "-"
    if x != 0 and (abs(x) < 1e-2 or abs(x) >= 1e5):
        return f"{x:.{digits}e}"
    return f"{x:.{digits}g}" if abs(x) < 1 else f"{x:.{max(digits, len(str(int(abs(x)))) + 1)}g}"


def _pct(x) -> str:
    return "-" if x is None else f"{100.0 * x:+.1f} %"


def _pf(ok) -> str:
    return "-" if ok is None else ("pass" if ok else "**FAIL**")


def _table(header: Sequence[str], rows: Iterable[Sequence[Any]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return lines + [""]


COLUMN_TITLES = {"depth_reached_s": "depth reached (s)", "overshoot_ft": "overshoot (ft)",
                 "max_pitch_deg": "max pitch (deg)", "max_bow_plane_deg": "max DB (deg)",
                 "max_stern_plane_deg": "max DS (deg)"}


def build_report(specs: Sequence[RunSpec], results: dict[str, dict[str, Any]], *, step_s: float | None,
                 quick: bool, wall_s: float, workers: int, groups: Sequence[str],
                 load_average: tuple[float | None, float | None] = (None, None)) -> tuple[str, dict[str, Any]]:
    """The Markdown text and the JSON document of a finished suite."""
    checks = {s.key: spec_check(s, results[s.key]) for s in specs if s.closed_loop and s.key in results}
    run_rows = compare_runs(results)
    roots = compare_roots() if {"table11", "table12", "table13"} & set(groups) else []
    td = {s.key: total_decoupling_figures(results[s.key]) for s in specs
          if s.group == "total_decoupling" and s.key in results}
    failed = [k for k, r in results.items() if r["status"] != "ok"]
    md: list[str] = ["# The thesis suite: Nitsche & Luessow (1976) by co-simulation", ""]
    step_text = f"{step_s:g} s" if step_s is not None else "each scenario's, 0.01 s"
    if quick:
        md += [f"> **QUICK RUN: communication step {QUICK_STEP_S:g} s instead of 0.01 s.** The numbers are "
               "coarser than the default's (the coupling error grows with the step); do not quote them.", ""]
    cpu = sum(r.get("total_wall_s", 0.0) for r in results.values())
    md += [f"{len(results)} runs ({len(failed)} failed) from the shipped scenario files with overrides, "
           f"communication step {step_text}, {workers} worker processes; wall time **{wall_s:.1f} s** "
           f"(sum of the runs' own times {cpu:.1f} s).", ""]
    md += _timing_section(specs, results, wall_s, workers, load_average)
    if failed:
        md += ["## Failed runs", ""] + _table(["run", "message"], [(k, results[k]["message"]) for k in failed])
    if roots:
        md += _roots_section(roots)
    if run_rows:
        md += _runs_section(run_rows, results, checks)
    if td:
        md += _td_section(specs, results, td)
    md += _open_loop_section(specs, results)
    md += _nonlinear_section(specs, results)
    if checks:
        md += _spec_section(specs, results, checks)
        md += _clamp_section(specs, results)
    if any(r.get("figure") for r in results.values()):
        md += ["## Figures", "", "One sheet per run (depth going down, pitch, plane deflections, speed, track).", ""]
    for s in specs:
        r = results.get(s.key)
        if r and r.get("figure"):
            md.append(f"- [{s.key}](figures/{r['figure']}): {s.group}, {s.label}"
                      + (", planes limited" if s.limited else ""))
    md.append("")
    doc = {
        "quick": quick, "step_s": step_s, "workers": workers, "wall_time_s": wall_s, "groups": list(groups),
        "cpu_count": os.cpu_count(), "load_average_start_end": list(load_average),
        "runs": {s.key: {"group": s.group, "scenario": s.scenario, "overrides": dict(s.overrides),
                         "label": s.label, "limited": s.limited, "status": results[s.key]["status"],
                         "message": results[s.key]["message"], "metrics": results[s.key]["metrics"],
                         "run_wall_s": results[s.key]["run_wall_s"], "plot_wall_s": results[s.key]["plot_wall_s"],
                         "figure": results[s.key]["figure"], "design_specifications": checks.get(s.key),
                         "total_decoupling": td.get(s.key)}
                 for s in specs if s.key in results},
        "tables_11_13": run_rows, "tables_06_10": roots,
        "total_decoupling_statements": thesis.TOTAL_DECOUPLING_STATEMENTS,
    }
    return "\n".join(md), doc


def _timing_section(specs, results, wall_s, workers, load_average=(None, None)) -> list[str]:
    rows = []
    for group in GROUPS:
        rs = [results[s.key] for s in specs if s.group == group and s.key in results]
        if rs:
            rows.append((group, len(rs), f"{sum(r['run_wall_s'] for r in rs):.1f}",
                         f"{sum(r['plot_wall_s'] for r in rs):.1f}",
                         f"{sum(r.get('total_wall_s', 0.0) for r in rs):.1f}"))
    return (["## Where the time goes", "",
             f"Wall time {wall_s:.1f} s on {workers} worker processes, {os.cpu_count()} CPUs"
             + (f", one-minute load average {load_average[0]:.1f} at the start and {load_average[1]:.1f} at the end "
                "(above the CPU count, other processes shared the machine)" if None not in load_average else "")
             + ". Per group, the sum over its runs of the "
             "co-simulation time, the plotting time and the whole time in the worker (loading the scenario and "
             "the FMUs included):", ""]
            + _table(["group", "runs", "co-simulation (s)", "figures (s)", "total (s)"], rows))


def _roots_section(rows) -> list[str]:
    md = ["## Tables 06-10: the linear model's roots, zeros and gains", "",
          f"From the printed constants A11...B22 (`subpilot.analysis.roots_table`). Each cell: printed / ours "
          f"(deviation relative to the printed value). Agreement within {100 * ROOTS_REL:g} % (of the corrected "
          "value for a misprint, \\*; a sign misprint is compared with the printed value's negative).", ""]
    bad = [r for r in rows if not r["pass"]]
    mis = [r for r in rows if r["misprint"]]
    md.append(f"{len(rows)} printed values: {len(rows) - len(bad)} agree, {len(mis)} of them known misprints "
              f"(flagged), {len(bad)} disagree" + (": " + ", ".join(
                  f"Table {r['table']} {r['speed_kn']} kn {r['column']}" for r in bad) if bad else "") + ".")
    md.append("")
    titles = {"06": "Table 06: characteristic roots", "07": "Table 07: pitch/ds", "08": "Table 08: pitch/db",
              "09": "Table 09: depth/ds", "10": "Table 10: depth/db"}
    for table in ("06", "07", "08", "09", "10"):
        trows = [r for r in rows if r["table"] == table]
        by_speed: dict[int, list] = {}
        for r in trows:
            by_speed.setdefault(r["speed_kn"], []).append(r)
        width = max(len(v) for v in by_speed.values())
        header = ["speed (kn)"] + (["real root", "pair re", "pair im"] if table == "06" else
                                   ["gain", "zero"] if table in ("07", "08") else ["gain", "zeros", ""])
        out = []
        for speed, cells in by_speed.items():
            line = [speed]
            for c in cells:
                name = c["column"] + ": " if table in ("09", "10") and c["column"] != "gain" else ""
                star = "\\*" if c["misprint"] else ""
                verdict = "" if c["pass"] else " **differs**"
                line.append(f"{name}{_fmt(c['printed'], 4)}{star} / {_fmt(c['ours'], 4)} "
                            f"({_pct(c['deviation'])}){verdict}")
            out.append(line + [""] * (width + 1 - len(line)))
        md += [f"### {titles[table]}", ""] + _table(header[:width + 1], out)
        for r in (r for r in trows if r["misprint"]):
            md.append(f"\\* {r['speed_kn']} kn, {r['column']}: known misprint ({r['misprint']}); "
                      f"ours {_fmt(r['ours'], 4)}, {_pct(_rel(r['ours'], r['corrected']))} from "
                      f"{_fmt(r['corrected'], 4)}.")
        md.append("")
    return md


def _runs_section(rows, results, checks) -> list[str]:
    md = ["## Tables 11-13: the compensated linear model", "",
          "Linear plant, steady-state decoupling, actuator limiter off (the thesis's configuration), "
          "`scenarios/linear_depth_change.toml` with overrides. Plane maxima from 5 s after the order "
          "(the thesis quotes the plateau after the initial spike). Tolerances: depth reached 3 %, overshoot "
          "0.2 ft or 10 % (the larger), pitch and planes 5 %; a misprint's verdict is against the corrected "
          "value of the reading notes.", ""]
    titles = {"11": "Table 11: gains, 10 ft at 9 kn", "12": "Table 12: 10 ft, 3-15 kn",
              "13": "Table 13: 100 ft, 7-15 kn"}
    for table in ("11", "12", "13"):
        trows = [r for r in rows if r["table"] == table]
        if not trows:
            continue
        md += [f"### {titles[table]}", ""]
        header = ["run" if table == "11" else "speed (kn)"]
        for c in thesis.RUN_COLUMNS:
            header += [f"{COLUMN_TITLES[c]} printed", "ours", "dev."]
        header += ["agrees", "spec (III)"]
        by_row: dict[Any, list] = {}
        for r in trows:
            by_row.setdefault(r["row"], []).append(r)
        out = []
        for row, cells in by_row.items():
            line: list[Any] = [row]
            for c in cells:
                mark = f"{_fmt(c['printed'])}\\*" if c["misprint"] else _fmt(c["printed"])
                line += [mark, _fmt(c["ours"]), _pct(c["deviation"])]
            line.append(_pf(all(c["pass"] for c in cells)))
            line.append(_pf(checks.get(cells[0]["key"], {}).get("pass")))
            out.append(line)
        md += _table(header, out)
        notes = [r for r in trows if r["misprint"]]
        for r in notes:
            md.append(f"\\* {'run' if table == '11' else ''} {r['row']}{'' if table == '11' else ' kn'}, "
                      f"{COLUMN_TITLES[r['column']]}: known misprint ({r['misprint']}); corrected "
                      f"{_fmt(r['corrected'])}, ours {_fmt(r['ours'])} ({_pct(r['deviation_from_corrected'])}).")
        md.append("")
    return md


def _td_section(specs, results, td) -> list[str]:
    st = thesis.TOTAL_DECOUPLING_STATEMENTS
    md = ["## Total decoupling (section IV.C.2)", "",
          "Linear plant, the 9 kn compensator as printed, order at t = 2 s (the DSL's `STEP(2.)`), actuator "
          "lag 0.667 s, limiter off. Times are after the order.", ""]
    md += _table(["run", "99 % at (s)", "max dev. from (0.2/(s+0.2))^2 (ft)", "overshoot (%)", "max pitch (deg)",
                  "peak bow (deg)", "bow > 30 deg (s)", "peak stern (deg)"],
                 [(specs_label(specs, k), _fmt(v.get("t99_after_order_s")),
                   _fmt(v.get("max_deviation_from_designed_ft")), _fmt(v.get("overshoot_pct")),
                   _fmt(v.get("max_pitch_deg")), _fmt(v.get("peak_bow_plane_deg")),
                   _fmt(v.get("bow_above_30_deg_s")), _fmt(v.get("peak_stern_plane_deg")))
                  for k, v in td.items()])
    u = td.get("td_10ft_9kn_unconstrained", {})
    s7, s11 = td.get("td_10ft_7kn_unconstrained", {}), td.get("td_10ft_11kn_unconstrained", {})
    l10, l100 = td.get("td_10ft_9kn_error_limited", {}), td.get("td_100ft_9kn_error_limited", {})
    stmt = [
        ("10 ft, 9 kn: 99 % of the order", f"{thesis.TOTAL_DECOUPLING_T99_S:.1f} s (designed response)",
         u.get("t99_after_order_s"), "the actuator lag in the loop speeds the response up; without it 33.2 s"),
        ("10 ft, 9 kn: pitch", "of the order of 1e-4 deg (text: 1e-5)", u.get("max_pitch_deg"),
         "coupling error of the order step mid-run (see below)"),
        ("10 ft, 9 kn: peak bow plane", f"{st['peak_bow_plane_deg']:g} deg", u.get("peak_bow_plane_deg"), ""),
        ("10 ft, 9 kn: bow plane above 30 deg", f"{st['bow_above_30_deg_s']:g} s", u.get("bow_above_30_deg_s"), ""),
        ("10 ft, 9 kn: peak stern plane", f"{st['peak_stern_plane_deg']:g} deg", u.get("peak_stern_plane_deg"), ""),
        ("10 ft, 7 kn: overshoot", f"{st['overshoot_7kn_pct']:g} %", s7.get("overshoot_pct"), ""),
        ("10 ft, 7 kn: pitch", f"{st['pitch_7kn_deg']:g} deg", s7.get("max_pitch_deg"), ""),
        ("10 ft, 11 kn: overshoot", f"{st['overshoot_11kn_pct']:g} %", s11.get("overshoot_pct"), ""),
        ("10 ft, 11 kn: pitch", f"{st['pitch_11kn_deg']:g} deg", s11.get("max_pitch_deg"), ""),
        ("10 ft error-limited: peak bow plane", f"< {st['limited_10ft_bow_deg']:g} deg",
         l10.get("peak_bow_plane_deg"), ""),
        ("100 ft error-limited: peak bow plane", f"< {st['limited_100ft_bow_deg']:g} deg",
         l100.get("peak_bow_plane_deg"), "the reading notes: about 31 deg in the ramp phase"),
    ]
    md += ["### The statements", ""]
    md += _table(["statement", "thesis", "ours", "note"], [(a, b, _fmt(c), d) for a, b, c, d in stmt if c is not None])
    md += ["The thesis's simulation includes the plane actuators (`REALPL(0.,.667,...)` in the DSL of Appendix "
           "D.B), which the design neglects: with them the loop closes on s(s+0.4)(1+0.667 s) + 0.04 instead of "
           "(s+0.2)^2 and reaches 99 % about 5 s sooner (with 0.001 s actuators the co-simulation gives 33.2 s; "
           "`tests/test_thesis_runs.py`). The pitch: with the order mid-run (t = 2 s) the master's midpoint "
           "hold averages the compensator's output across the jump for one step, a first-order coupling error "
           "(measured: 1.9e-3 deg at h = 0.01 s, 1.1e-3 at 0.005 s, 5e-4 at 0.002 s); with the order at t0 "
           "(compensator states zero), and in the monolithic reference, the pitch is 1.8e-4 deg, the thesis's "
           "order of magnitude.", ""]
    return md


def specs_label(specs, key) -> str:
    for s in specs:
        if s.key == key:
            return s.label + (", planes limited" if s.limited else "")
    return key


def _open_loop_section(specs, results) -> list[str]:
    md: list[str] = []
    for group, title in (("initial_pitch", "Tables 01-02: initial pitch, open loop"),
                         ("forced_planes", "Tables 03-05: sinusoidal planes A sin(B t), open loop")):
        ss = [s for s in specs if s.group == group and s.key in results]
        if not ss:
            continue
        md += [f"## {title}", "",
               "Non-linear and linear plant side by side on the same inputs, 400 s. The thesis's tables are "
               "withheld from this copy: our values only.", ""]
        md += _table(["run", "max pitch diff. (deg)", "max z_dot diff. (ft/s)", "max depth diff. (ft)",
                      "max speed diff. (kn)", "status"],
                     [(s.label, _fmt(results[s.key]["metrics"].get("max_pitch_difference_deg")),
                       _fmt(results[s.key]["metrics"].get("max_z_dot_difference_fps")),
                       _fmt(results[s.key]["metrics"].get("max_depth_difference_ft")),
                       _fmt(results[s.key]["metrics"].get("max_speed_difference_kn")), results[s.key]["status"])
                      for s in ss])
    return md


NONLINEAR_COLUMNS = (("depth_reached_s", "reached (s)"), ("overshoot_ft", "overshoot (ft)"),
                     ("max_pitch_deg", "max pitch (deg)"), ("max_bow_plane_deg", "max DB (deg)"),
                     ("max_stern_plane_deg", "max DS (deg)"), ("max_speed_loss_kn", "speed loss (kn)"),
                     ("max_depth_deviation_ft", "max depth dev. (ft)"), ("final_yaw_deg", "yaw at end (deg)"),
                     ("final_pitch_error_deg", "pitch error at end (deg)"),
                     ("final_depth_error_ft", "depth error at end (ft)"))


def _nonlinear_section(specs, results) -> list[str]:
    ss = [s for s in specs if s.group in ("depth_change", "turn", "turn_depth_change", "out_of_trim")
          and s.key in results]
    if not ss:
        return []
    md = ["## Section V: the compensated non-linear model (Tables 14-18)", "",
          "Non-linear 6-DOF plant, in trim for the command speed, 400 s; the error limit on the measured speed. "
          "The thesis's tables are withheld from this copy: our values only. Plane maxima from 5 s after the "
          "order; the depth deviation over the run includes the ordered change itself.", ""]
    md += _table(["group", "run", "planes"] + [t for _, t in NONLINEAR_COLUMNS],
                 [(s.group, s.label, "limited" if s.limited else "thesis")
                  + tuple(_fmt(results[s.key]["metrics"].get(k)) for k, _ in NONLINEAR_COLUMNS) for s in ss])
    return md


def _spec_section(specs, results, checks) -> list[str]:
    md = ["## Design specifications of section III", "",
          "Every closed-loop run: depth change time (below 9 kn 10 ft in 120 s, 100 ft in 240 s; from 9 kn on "
          "10 ft in 60 s, 100 ft in 100 s), overshoot (5 % up to 100 ft, 5 ft above), pitch within 2 deg of the "
          "order, planes within the speed schedule 0.015 rad/ft x LIM(u) at the measured speed (at most 35 deg) "
          f"from 5 s after the order (the thesis's plane metric; {PLANE_LIMIT_TOLERANCE_DEG} deg for the "
          "printed rounding). The last column, not part of the verdict, is the whole run against the 35 deg "
          "mechanical limit: the unclamped step order drives the bow plane far beyond it for about a second.",
          "", "Times are those at which the ordered depth is first reached; an overdamped response (the total "
          "decoupling runs) creeps to the order, so its first-reach time is long although it is within 1 % of "
          "the order much sooner (see the total-decoupling table).", ""]
    rows = []
    for s in specs:
        c = checks.get(s.key)
        if c is None:
            continue
        cell = lambda k, v: "-" if k not in c else f"{_fmt(c[k][v])} {_pf(c[k]['pass'])}"
        rows.append((s.group, s.label, "limited" if s.limited else "thesis",
                     cell("time", "value_s") if "time" in c else "n/a",
                     cell("overshoot", "value_ft") if "overshoot" in c else "n/a",
                     cell("pitch", "value_deg"),
                     "-" if "planes" not in c else f"{_fmt(-c['planes']['largest_excess_deg'])} {_pf(c['planes']['pass'])}",
                     "-" if "mechanical" not in c else f"{_fmt(c['mechanical']['peak_deg'])} "
                                                       f"{'ok' if c['mechanical']['pass'] else 'exceeded'}",
                     _pf(c["pass"])))
    md += ["The thesis drops Table 11 runs 4 and 5 because their fairwater planes \"exceed the design "
           "specifications\": their 10 ft plateaus (9.8 deg) are well inside the schedule; what exceeds it is "
           "K1 = 2.0 (0.02 rad/ft) times the error limit LIM(U) of a large change, against the schedule's "
           "0.015 rad/ft x LIM(U). The check here measures the runs as they are.", ""]
    n_pass = sum(1 for c in checks.values() if c["pass"])
    md.append(f"{n_pass} of {len(checks)} closed-loop runs meet the specifications.")
    md.append("")
    md += _table(["group", "run", "planes", "time (s)", "overshoot (ft)", "max pitch (deg)",
                  "margin to plane schedule (deg)", "whole-run peak (deg) vs 35", "verdict"], rows)
    return md


CLAMP_COLUMNS = (("depth_reached_s", "reached (s)"), ("overshoot_ft", "overshoot (ft)"),
                 ("max_pitch_deg", "max pitch (deg)"), ("max_bow_plane_deg", "max DB from 5 s (deg)"),
                 ("peak_bow_plane_deg", "peak DB (deg)"), ("max_stern_plane_deg", "max DS (deg)"))


def _clamp_section(specs, results) -> list[str]:
    pairs = [(s, next((x for x in specs if x.limited and x.base_key == s.key), None)) for s in specs
             if s.closed_loop and not s.limited]
    pairs = [(a, b) for a, b in pairs if b is not None and a.key in results and b.key in results]
    if not pairs:
        return []
    md = ["## What the physical clamp changes", "",
          "Each closed-loop run in the thesis's configuration (actuator lag only) and in its `_limited` variant "
          "(bow and stern planes clamped by the speed schedule, at most 35 deg; rudder at 35 deg): "
          "thesis / limited.", ""]
    rows = []
    for a, b in pairs:
        ma, mb = results[a.key]["metrics"], results[b.key]["metrics"]
        rows.append((a.group, a.label) + tuple(f"{_fmt(ma.get(k))} / {_fmt(mb.get(k))}" for k, _ in CLAMP_COLUMNS))
    md += _table(["group", "run"] + [t for _, t in CLAMP_COLUMNS], rows)
    return md


# -- command line ---------------------------------------------------------------------------
def add_parser(subparsers, epilog: str) -> None:
    p = subparsers.add_parser(
        "report", help="run the thesis suite and write a Markdown report", epilog=epilog,
        description="Run the thesis's runs (Tables 01-05 and 11-13, total decoupling, section V) from the "
                    "shipped scenario files, in parallel processes, and write DIR/report.md, DIR/report.json "
                    "and DIR/figures/.")
    p.add_argument("--out", default="runs/report", help="output folder (default runs/report)")
    p.add_argument("--workers", type=int, default=None, help="worker processes (default: os.cpu_count())")
    p.add_argument("--quick", action="store_true",
                   help=f"communication step {QUICK_STEP_S:g} s instead of the scenarios' 0.01 s (labelled)")
    p.add_argument("--only", action="append", default=[], metavar="GROUP",
                   help=f"run only these groups (repeatable or comma-separated): {', '.join(GROUPS)}")
    p.add_argument("--no-figures", action="store_true", help="skip the figures (about a fifth of the time)")
    p.add_argument("--force", action="store_true", help="overwrite an existing report folder")
    p.add_argument("--quiet", action="store_true", help="no progress")
    p.set_defaults(handler=cmd_report)


def cmd_report(args) -> int:
    groups = [g.strip() for item in args.only for g in item.split(",") if g.strip()] or list(GROUPS)
    try:
        specs = thesis_suite(groups)
    except ValueError as exc:
        raise UsageError(f"--only: {exc}") from None
    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers {args.workers}: must be at least 1")
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out}: exists and is not a folder")
    if out.is_dir() and any(out.iterdir()) and not args.force:
        raise UsageError(f"--out {out}: folder exists and is not empty (use --force to overwrite)")
    figures = out / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    step_s = QUICK_STEP_S if args.quick else None
    workers = args.workers or os.cpu_count() or 1
    show = not args.quiet
    if show:
        print(f"report: {len(specs)} runs on {workers} worker processes"
              + (f" (QUICK: step {QUICK_STEP_S:g} s)" if args.quick else ""), file=sys.stderr)
    load0 = _load_average()
    wall0 = time.perf_counter()
    results = run_suite(specs, step_s, None if args.no_figures else figures, workers, progress=show)
    wall = time.perf_counter() - wall0
    text, doc = build_report(specs, results, step_s=step_s, quick=args.quick, wall_s=wall, workers=workers,
                             groups=groups, load_average=(load0, _load_average()))
    (out / "report.md").write_text(text, encoding="utf-8")
    (out / "report.json").write_text(json.dumps(doc, indent=1, default=_json_default), encoding="utf-8")
    failed = [k for k, r in results.items() if r["status"] != "ok"]
    print(f"report: {len(results)} runs, {len(failed)} failed, wall time {wall:.1f} s; {out / 'report.md'}")
    return EXIT_FAILED if failed else EXIT_OK


def _load_average() -> float | None:
    try:
        return os.getloadavg()[0]
    except (OSError, AttributeError):
        return None


def _json_default(x):
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, complex):
        return [x.real, x.imag]
    if isinstance(x, Path):
        return str(x)
    return str(x)


__all__ = ["RunSpec", "thesis_suite", "execute", "run_suite", "spec_check", "total_decoupling_figures",
           "compare_runs", "compare_roots", "build_report", "add_parser", "GROUPS"]
