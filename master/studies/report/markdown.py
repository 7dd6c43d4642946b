"""``report.md``: the tables, in Markdown, and ``report.json``'s document."""
from __future__ import annotations

import math
import os
from typing import Any, Iterable, Sequence

import numpy as np

from master.studies import thesis_tables as thesis
from master.studies.report.checks import (PLANE_LIMIT_TOLERANCE_DEG, ROOTS_REL, compare_roots, compare_runs,
                                          relative_deviation, spec_check, total_decoupling_figures)
from master.studies.report.suite import GROUPS, QUICK_STEP_S, ROOTS_GROUP, RunSpec


#: below this magnitude a computed value is float noise (a margin of 7e-15 deg): shown as 0
NOISE = 1e-9


def _number(x) -> float | None:
    """``x`` as a finite float, None for a missing or non-finite value."""
    if x is None or isinstance(x, bool):
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def _zero(text: str) -> str:
    """``-0.0``, ``0.00`` ... as ``0``."""
    try:
        return "0" if float(text) == 0.0 else text
    except ValueError:
        return text


def _fixed(x, decimals: int) -> str:
    """``x`` to ``decimals`` places (the printed precision: 0.1 ft, 0.1 deg, 0.1 s), ``-``
    if missing, ``0`` for a value that rounds to zero."""
    v = _number(x)
    return "-" if v is None else _zero(f"{v:.{decimals}f}")


def _fmt(x, digits: int = 3) -> str:
    """``x`` to ``digits`` significant digits (the roots: 4, as printed), never in
    exponent form for values from 0.001 to 10**digits, ``0`` for float noise."""
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, (int, np.integer)):
        return str(x)
    v = _number(x)
    if v is None:
        return "-"
    if abs(v) < NOISE:
        return "0"
    if abs(v) >= 10 ** (digits - 1):
        return _zero(f"{v:.0f}")
    if abs(v) < 1e-3:
        return f"{v:.{max(1, digits - 1)}e}"
    return _zero(f"{v:.{digits}g}")


def _decimals_of(printed) -> int:
    """The decimals a printed value was given with (``0.361`` -> 3, ``54.0`` -> 1)."""
    text = repr(float(printed))
    return 0 if "e" in text or "." not in text else len(text.split(".")[1])


#: the decimals our values are shown with, by the end of their name (the thesis prints
#: depths to 0.1 ft, angles to 0.1 deg, times to 0.1 s; overshoots to 0.01 ft, pitch to 0.01 deg)
DECIMALS = (("overshoot_ft", 2), ("max_pitch_deg", 2), ("_ft", 1), ("_deg", 1), ("_s", 1), ("_kn", 2),
            ("_fps", 2), ("_pct", 1), ("_lb", 0))


def _metric(key: str, x) -> str:
    """One of our metrics at its precision (:data:`DECIMALS`); differences between
    two models, withheld from the thesis, to two significant digits."""
    if "difference" in key:
        return _fmt(x, 2)
    decimals = next((d for suffix, d in DECIMALS if key.endswith(suffix)), None)
    return _fmt(x) if decimals is None else _fixed(x, decimals)


def _pct(x) -> str:
    """A relative deviation as a percentage, one decimal (``0 %`` when it rounds to zero)."""
    return "-" if _number(x) is None else _zero(f"{100.0 * x:+.1f}") + " %"


def _deviation_cell(row: dict, corrected_text: str) -> str:
    """The deviation a row is judged by: from the printed value, or for a known
    misprint from its corrected value, said so (a sign misprint is +200 % from the
    printed value and agrees with the corrected one)."""
    if row["misprint"] and row.get("corrected") is not None:
        return f"{_pct(row['deviation_from_corrected'])} from the corrected {corrected_text}"
    return _pct(row["deviation"])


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
                 load_average: tuple[float | None, float | None] = (None, None),
                 saved: tuple[Sequence[str], Sequence[str]] = ((), ())) -> tuple[str, dict[str, Any]]:
    """The Markdown text and the JSON document of a finished suite; ``saved``: the
    verdict lines and the section of saved ``specs`` results (:mod:`.specs_section`),
    shown after the suite's own verdict and tables."""
    checks = {s.key: spec_check(s, results[s.key]) for s in specs if s.closed_loop and s.key in results}
    run_rows = compare_runs(results)
    roots = compare_roots() if ROOTS_GROUP in groups else []   # Tables 06-10 only when asked for
    td = {s.key: total_decoupling_figures(results[s.key]) for s in specs
          if s.group == "total_decoupling" and s.key in results}
    failed = [k for k, r in results.items() if r["status"] != "ok"]
    md: list[str] = ["# The thesis suite: Nitsche & Luessow (1976) by co-simulation", ""]
    step_text = f"{step_s:g} s" if step_s is not None else "each scenario's, 0.01 s"
    if quick:
        md += [f"> **QUICK RUN: communication step {QUICK_STEP_S:g} s instead of 0.01 s.** The numbers are "
               "coarser than the default's (the coupling error grows with the step); do not quote them.", ""]
    cpu = sum(r.get("total_wall_s", 0.0) for r in results.values())
    verdict_md = _verdict_section(specs, roots, run_rows, checks)
    if saved[0]:
        verdict_md = (verdict_md[:-1] if verdict_md else ["## Verdict", ""]) + list(saved[0]) + [""]
    md += verdict_md
    if results:
        md += [f"{len(results)} runs ({len(failed)} failed) from the shipped scenario files with overrides, "
               f"communication step {step_text}, {workers} worker processes; wall time **{wall_s:.1f} s** "
               f"(sum of the runs' own times {cpu:.1f} s; where it goes: the last section).", ""]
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
    md += list(saved[1])
    if any(r.get("figure") for r in results.values()):
        md += ["## Figures", "", "One sheet per run (depth going down, pitch, plane deflections, speed, track).", ""]
    for s in specs:
        r = results.get(s.key)
        if r and r.get("figure"):
            md.append(f"- [{s.key}](figures/{r['figure']}): {s.group}, {s.label}"
                      + (", planes limited" if s.limited else ""))
    md.append("")
    if results:
        md += _timing_section(specs, results, wall_s, workers, load_average)
    doc = {
        "quick": quick, "step_s": step_s, "workers": workers, "wall_time_s": wall_s, "groups": list(groups),
        "cpu_count": os.cpu_count(), "load_average_start_end": list(load_average),
        "runs": {s.key: {"group": s.group, "scenario": s.scenario, "overrides": dict(s.overrides),
                         "label": s.label, "limited": s.limited, "status": results[s.key]["status"],
                         "message": results[s.key]["message"], "metrics": results[s.key]["metrics"],
                         "run_wall_s": results[s.key]["run_wall_s"], "plot_wall_s": results[s.key]["plot_wall_s"],
                         "figure": results[s.key]["figure"], "design_specifications": checks.get(s.key),
                         "total_decoupling": td.get(s.key), "units": results[s.key].get("units"),
                         "fmi": results[s.key].get("fmi"), "fmus": results[s.key].get("fmus")}
                 for s in specs if s.key in results},
        "verdict": verdict(specs, roots, run_rows, checks),
        "tables_11_13": run_rows, "tables_06_10": roots,
        "total_decoupling_statements": thesis.TOTAL_DECOUPLING_STATEMENTS,
    }
    return "\n".join(md), doc


def verdict(specs, roots, run_rows, checks) -> dict[str, Any]:
    """The counts the report opens with: printed values reproduced (Tables 06-10 and
    11-13, a misprint judged against its corrected value) and closed-loop runs that
    meet the specifications of section III (in the thesis's configuration and with
    the planes limited)."""
    limited = {s.key: s.limited for s in specs}
    out = {"roots": (sum(1 for r in roots if r["pass"]), len(roots)),
           "runs": (sum(1 for r in run_rows if r["pass"]), len(run_rows)),
           "specifications": (sum(1 for c in checks.values() if c["pass"]), len(checks))}
    for name, want in (("specifications_thesis", False), ("specifications_limited", True)):
        cs = [c for k, c in checks.items() if limited.get(k) == want]
        out[name] = (sum(1 for c in cs if c["pass"]), len(cs))
    out["printed"] = (out["roots"][0] + out["runs"][0], out["roots"][1] + out["runs"][1])
    return out


def _verdict_section(specs, roots, run_rows, checks) -> list[str]:
    v = verdict(specs, roots, run_rows, checks)
    md = ["## Verdict", ""]
    if v["printed"][1]:
        parts = [f"Tables 06-10, the linear model's roots, zeros and gains: {v['roots'][0]} of {v['roots'][1]} "
                 f"within {100 * ROOTS_REL:g} %"] if v["roots"][1] else []
        if v["runs"][1]:
            parts.append(f"Tables 11-13, the compensated linear model's runs: {v['runs'][0]} of {v['runs'][1]} "
                         "within their tolerances")
        md.append(f"- **We reproduce {v['printed'][0]} of {v['printed'][1]} printed values** ("
                  + "; ".join(parts) + "; a known misprint judged against its corrected value).")
    if v["specifications"][1]:
        md.append(f"- **{v['specifications'][0]} of {v['specifications'][1]} closed-loop runs meet the design "
                  f"specifications of section III** (thesis configuration {v['specifications_thesis'][0]} of "
                  f"{v['specifications_thesis'][1]}, planes limited {v['specifications_limited'][0]} of "
                  f"{v['specifications_limited'][1]}).")
    return md + [""] if len(md) > 2 else []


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
          f"(deviation relative to the printed value; for a known misprint, \\*, relative to its corrected "
          f"value, which it is judged by). Agreement within {100 * ROOTS_REL:g} % (a sign misprint's "
          "corrected value is the printed value's negative).", ""]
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
                            f"({_deviation_cell(c, _fmt(c['corrected'], 4))}){verdict}")
            out.append(line + [""] * (width + 1 - len(line)))
        md += [f"### {titles[table]}", ""] + _table(header[:width + 1], out)
        for r in (r for r in trows if r["misprint"]):
            md.append(f"\\* {r['speed_kn']} kn, {r['column']}: known misprint ({r['misprint']}); "
                      f"ours {_fmt(r['ours'], 4)}, {_pct(relative_deviation(r['ours'], r['corrected']))} from "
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
        # a column's printed precision: the most decimals of its printed values (0.09 and 0.50 ft:
        # two; the table's 0.50 is stored as 0.5)
        places = {c: max((_decimals_of(r["printed"]) for r in trows if r["column"] == c
                          and _number(r["printed"]) is not None), default=2) for c in thesis.RUN_COLUMNS}
        out = []
        for row, cells in by_row.items():
            line: list[Any] = [row]
            for c in cells:
                d = places[c["column"]]
                printed = _fixed(c["printed"], d)
                mark = f"{printed}\\*" if c["misprint"] else printed
                line += [mark, _fixed(c["ours"], d), _deviation_cell(c, _fixed(c["corrected"], d))]
            line.append(_pf(all(c["pass"] for c in cells)))
            line.append(_pf(checks.get(cells[0]["key"], {}).get("pass")))
            out.append(line)
        md += _table(header, out)
        notes = [r for r in trows if r["misprint"]]
        for r in notes:
            md.append(f"\\* {'run' if table == '11' else ''} {r['row']}{'' if table == '11' else ' kn'}, "
                      f"{COLUMN_TITLES[r['column']]}: known misprint ({r['misprint']}); corrected "
                      f"{_fixed(r['corrected'], places[r['column']])}, ours {_fixed(r['ours'], places[r['column']])} "
                      f"({_pct(r['deviation_from_corrected'])}).")
        md.append("")
    return md


def _td_section(specs, results, td) -> list[str]:
    st = thesis.TOTAL_DECOUPLING_STATEMENTS
    md = ["## Total decoupling (section IV.C.2)", "",
          "Linear plant, the 9 kn compensator as printed, order at t = 2 s (the DSL's `STEP(2.)`), actuator "
          "lag 0.667 s, limiter off. Times are after the order.", ""]
    md += _table(["run", "99 % at (s)", "max dev. from (0.2/(s+0.2))^2 (ft)", "overshoot (%)", "max pitch (deg)",
                  "peak bow (deg)", "bow > 30 deg (s)", "peak stern (deg)"],
                 [(specs_label(specs, k), _fixed(v.get("t99_after_order_s"), 1),
                   _fmt(v.get("max_deviation_from_designed_ft"), 2), _fixed(v.get("overshoot_pct"), 1),
                   _fmt(v.get("max_pitch_deg"), 2), _fixed(v.get("peak_bow_plane_deg"), 1),
                   _fixed(v.get("bow_above_30_deg_s"), 1), _fixed(v.get("peak_stern_plane_deg"), 1))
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


OPEN_LOOP_COLUMNS = ("max_pitch_difference_deg", "max_z_dot_difference_fps", "max_depth_difference_ft",
                     "max_speed_difference_kn")
#: the metric each specification's value is (its precision)
SPEC_METRIC = {"time": "depth_reached_s", "overshoot": "overshoot_ft", "pitch": "max_pitch_deg"}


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
                     [(s.label, *(_metric(k, results[s.key]["metrics"].get(k)) for k in OPEN_LOOP_COLUMNS),
                       results[s.key]["status"]) for s in ss])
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
                  + tuple(_metric(k, results[s.key]["metrics"].get(k)) for k, _ in NONLINEAR_COLUMNS) for s in ss])
    return md


def _spec_section(specs, results, checks) -> list[str]:
    md = ["## Design specifications of section III", "",
          "Every closed-loop run: depth change time (below 9 kn 10 ft in 120 s, 100 ft in 240 s; from 9 kn on "
          "10 ft in 60 s, 100 ft in 100 s), overshoot (5 % up to 100 ft, 5 ft above), pitch within 2 deg of the "
          "order, the compensator's plane commands (not the clamped plane angles) within the speed schedule "
          "0.015 rad/ft x LIM(u) at the measured speed (at most 35 deg) from 5 s after the order (the thesis's "
          f"plane metric; {PLANE_LIMIT_TOLERANCE_DEG} deg for the printed rounding) and within 35 deg over the "
          "whole run (the last column): the step order drives the steady-state decoupling's bow command far "
          "beyond it for about a second. Judged by master.studies.criteria, as python -m master specs judges.",
          "", "Times are those at which the ordered depth is first reached; an overdamped response (the total "
          "decoupling runs) creeps to the order, so its first-reach time is long although it is within 1 % of "
          "the order much sooner (see the total-decoupling table).", ""]
    rows = []
    for s in specs:
        c = checks.get(s.key)
        if c is None:
            continue
        cell = lambda k, v: "-" if k not in c else f"{_metric(SPEC_METRIC[k], c[k][v])} {_pf(c[k]['pass'])}"
        rows.append((s.group, s.label, "limited" if s.limited else "thesis",
                     cell("time", "value_s") if "time" in c else "n/a",
                     cell("overshoot", "value_ft") if "overshoot" in c else "n/a",
                     cell("pitch", "value_deg"),
                     "-" if "planes" not in c else f"{_fixed(-c['planes']['largest_excess_deg'], 1)} "
                                                   f"{_pf(c['planes']['pass'])}",
                     "-" if "mechanical" not in c else f"{_fixed(c['mechanical']['peak_deg'], 1)} "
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
        rows.append((a.group, a.label) + tuple(f"{_metric(k, ma.get(k))} / {_metric(k, mb.get(k))}"
                                               for k, _ in CLAMP_COLUMNS))
    md += _table(["group", "run"] + [t for _, t in CLAMP_COLUMNS], rows)
    return md
