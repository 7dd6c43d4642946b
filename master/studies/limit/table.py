"""The table of minimum times (issue 29, item 3): ``limit.json`` (every row, the
solver's account, the replay's figures, the provenance), ``limit.csv`` (one row a
case, units in the header) and ``limit.md``; and the console table.

With compensators (``--compensator``), each depth change the specification suite
runs (:func:`master.studies.specs.run_specs`, its ``depth_change_<ft>ft_<kn>kn``
runs) is run with each and its time to depth stands beside the minimum, with the
ratio "time / minimum time" and section III's required time.
"""
from __future__ import annotations

import csv
import json
import math
import re
from pathlib import Path
from typing import Any, Mapping, Sequence

from master.studies import criteria

#: the CSV's columns (units in the names)
CSV_COLUMNS = ("speed_kn", "depth_change_ft", "plant", "minimum_time_s", "mesh_time_s", "mesh_change_s",
               "backed_off_time_s", "replay_depth_reached_s", "replay_overshoot_ft", "replay_max_pitch_deg",
               "replay_holds", "required_time_s", "cpu_s")


def spec_run_name(speed_kn: float, depth_change_ft: float) -> str:
    """The specification suite's name of a depth change (``depth_change_100ft_3kn``)."""
    return f"depth_change_{depth_change_ft:g}ft_{speed_kn:g}kn"


def row_of(doc: Mapping[str, Any]) -> dict[str, Any]:
    """A case's row: numbers only (the solution objects and signals left out)."""
    replay = doc.get("replay") or {}
    row = {k: doc.get(k) for k in ("speed_kn", "depth_change_ft", "plant", "minimum_time_s", "mesh_time_s",
                                   "mesh_change_s", "mesh_within_tolerance", "backed_off_time_s", "replay_margins",
                                   "cpu_s")}
    row["required_time_s"] = criteria.time_requirement_s(doc["speed_kn"], doc["depth_change_ft"])
    row["solves"] = doc.get("solves")
    if replay:
        row["replay"] = {k: replay.get(k) for k in ("status", "depth_reached_s", "overshoot_ft", "max_pitch_deg",
                                                   "peak_stern_plane_command_deg", "peak_bow_plane_command_deg",
                                                   "stern_plane_command_excess_deg", "bow_plane_command_excess_deg",
                                                   "time_bound_s", "within_time", "passed", "holds")}
    row["compensators"] = dict(doc.get("compensators") or {})
    return row


def document(rows: Sequence[Mapping[str, Any]], provenance: Mapping[str, Any]) -> dict[str, Any]:
    return {"what": "minimum time to first reach an ordered depth change (python -m master limit)",
            "provenance": dict(provenance), "rows": [dict(r) for r in rows]}


def _f(x, fmt: str = "8.1f") -> str:
    """``x`` formatted, or ``-`` (right-aligned to the format's width) where there is none."""
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        width = re.match(r"[+-]?(\d*)", fmt).group(1)
        return "-".rjust(int(width or 1))
    return format(x, fmt)


def console_table(rows: Sequence[Mapping[str, Any]]) -> str:
    names = sorted({n for r in rows for n in r.get("compensators", {})})
    head = f"{'speed kn':>8} {'change ft':>9} {'minimum s':>9} {'refined':>8} {'replay s':>8} {'holds':>5} {'required':>8}"
    head += "".join(f" {n[:14]:>14} {'/ min':>6}" for n in names)
    lines = [head]
    for r in rows:
        rep = r.get("replay") or {}
        line = (f"{r['speed_kn']:8g} {r['depth_change_ft']:9g} {_f(r['minimum_time_s'], '9.1f')} "
                f"{_f(r['mesh_change_s'], '+8.2f')} {_f(rep.get('depth_reached_s'))} "
                f"{('yes' if rep.get('holds') else 'no') if rep else '-':>5} {_f(r['required_time_s'])}")
        for n in names:
            t = (r["compensators"].get(n) or {}).get("depth_reached_s")
            ratio = None if t is None else t / r["minimum_time_s"]
            line += f" {_f(t, '14.1f')} {_f(ratio, '6.2f')}"
        lines.append(line)
    return "\n".join(lines)


def markdown(doc: Mapping[str, Any]) -> str:
    rows = doc["rows"]
    names = sorted({n for r in rows for n in r.get("compensators", {})})
    p = doc["provenance"]
    out = ["# Minimum times of depth changes (`python -m master limit`)", "",
           f"Solver: {p['solver']}; plant: {p['plant']}; mesh: {p['mesh']['intervals']} intervals to the order, "
           f"{p['mesh']['after_intervals']} + {p['mesh']['settle_intervals']} after it to {p['mesh']['horizon_s']:g} s, "
           f"{p['mesh']['substeps']} RK4 sub-steps each ({p['mesh']['settle_substeps']} in the last "
           f"{p['mesh']['settle_intervals']}), refined to twice as many; "
           f"IPOPT tol {p['tolerance']:g}; replay margins {p['replay_margins']}"
           + (f" (the overshoot's the larger of that and {p['overshoot_margin_per_ft']:g} x the change)"
              if "overshoot_margin_per_ft" in p else "") + "; coefficient file sha256 "
           f"`{p['coefficients_sha256']}`.", "",
           "| speed kn | change ft | minimum s | refinement moves it s | replay reaches s | replay holds | required s |"
           + "".join(f" {n} s | {n} / minimum |" for n in names),
           "|---:|---:|---:|---:|---:|:---:|---:|" + "---:|---:|" * len(names)]
    for r in rows:
        rep = r.get("replay") or {}
        cells = [f"{r['speed_kn']:g}", f"{r['depth_change_ft']:g}", _f(r["minimum_time_s"]).strip(),
                 _f(r["mesh_change_s"], "+.3f"), _f(rep.get("depth_reached_s")).strip(),
                 ("yes" if rep.get("holds") else "no") if rep else "-", _f(r["required_time_s"]).strip()]
        for n in names:
            t = (r["compensators"].get(n) or {}).get("depth_reached_s")
            cells += [_f(t).strip(), _f(None if t is None else t / r["minimum_time_s"], ".2f")]
        out.append("| " + " | ".join(cells) + " |")
    return "\n".join(out) + "\n"


def write_outputs(out: Path, doc: Mapping[str, Any]) -> list[Path]:
    """``limit.json``, ``limit.csv``, ``limit.md`` in ``out``; returns their paths."""
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / "limit.json", out / "limit.csv", out / "limit.md"]
    paths[0].write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
    names = sorted({n for r in doc["rows"] for n in r.get("compensators", {})})
    with paths[1].open("w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(list(CSV_COLUMNS) + [f"{n}_time_s" for n in names])
        for r in doc["rows"]:
            rep = r.get("replay") or {}
            values = {**r, "replay_depth_reached_s": rep.get("depth_reached_s"),
                      "replay_overshoot_ft": rep.get("overshoot_ft"), "replay_max_pitch_deg": rep.get("max_pitch_deg"),
                      "replay_holds": rep.get("holds")}
            w.writerow([("" if values.get(c) is None else values.get(c)) for c in CSV_COLUMNS]
                       + [("" if (r["compensators"].get(n) or {}).get("depth_reached_s") is None
                           else r["compensators"][n]["depth_reached_s"]) for n in names])
    paths[2].write_text(markdown(doc), encoding="utf-8")
    return paths


def read_table(path: Path) -> dict[str, Any]:
    """A ``limit.json`` as written (raises ``ValueError`` if it is not one)."""
    doc = json.loads(Path(path).read_text(encoding="utf-8"))
    if not isinstance(doc, dict) or "rows" not in doc or "provenance" not in doc:
        raise ValueError(f"{path}: not a limit table (no rows and provenance)")
    return doc
