"""The minimum time beside each depth change of the suite (issue 29, item 3).

The shipped tables of ``python -m master limit`` (:data:`TABLES`,
``master/studies/limit/tables/limit_<ft>ft.json``: the minimum time to first reach
the order with the physical actuators, proven by replay through the FMUs) are read
as they are.  Each depth-change run of the suite on the physical boat's planes
(``planes = "limited"``, the actuators the minimum was computed with) whose speed
and change a table holds gains ``minimum_time_s``, ``time_over_minimum`` (its time
to depth over the minimum) and ``minimum_table`` (the table's file); a run whose
case no table holds gets ``minimum_time_s = None`` and the note
:data:`NO_MINIMUM`: nothing is interpolated between the tabled speeds.  The turns
(with or without a depth change) have no minimum and no column.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Mapping, Sequence

#: the folder of the shipped tables of ``python -m master limit``
TABLES = Path(__file__).resolve().parents[1] / "limit" / "tables"
#: the note of a depth change no shipped table holds
NO_MINIMUM = "no minimum known"
#: the provenance fields of a table named in ``specs.json`` and ``specs.md``
PROVENANCE_KEYS = ("solver", "plant", "tolerance", "mesh_tolerance", "coefficients_sha256")


def shipped_minima(folder: Path = TABLES) -> tuple[dict[tuple[float, float], tuple[float, str]], list[dict]]:
    """``{(speed kn, change ft): (minimum s, table file)}`` of every 6-DOF row of the
    tables in ``folder`` whose replay holds, and each table's provenance."""
    minima: dict[tuple[float, float], tuple[float, str]] = {}
    tables = []
    for path in sorted(folder.glob("limit_*.json")):
        doc = json.loads(path.read_text(encoding="utf-8"))
        prov = doc["provenance"]
        if prov.get("plant") != "sixdof":
            continue
        name = f"master/studies/limit/tables/{path.name}"
        tables.append({"table": name, **{k: prov.get(k) for k in PROVENANCE_KEYS}})
        for r in doc["rows"]:
            if (r.get("replay") or {}).get("holds"):
                minima[(float(r["speed_kn"]), float(r["depth_change_ft"]))] = (float(r["minimum_time_s"]), name)
    return minima, tables


def is_depth_change(result: Mapping[str, Any]) -> bool:
    """A straight depth change of the suite (the turns during a change are not)."""
    return result["run"].startswith("depth_change_") and "depth_change_ft" in result.get("overrides", {})


def add_minima(docs: Sequence[dict[str, Any]], folder: Path = TABLES) -> None:
    """Each document's depth changes gain the minimum and the ratio (see the module);
    each document gains ``limit_tables`` (the tables read, their provenance)."""
    minima, tables = shipped_minima(folder)
    for d in docs:
        d["limit_tables"] = tables
        for r in d["results"]:
            if not is_depth_change(r):
                continue
            key = (float(r["overrides"]["speed_kn"]), float(r["overrides"]["depth_change_ft"]))
            found = minima.get(key) if d.get("planes", "limited") == "limited" else None
            t = r.get("depth_reached_s")
            if found is None:
                r.update(minimum_time_s=None, time_over_minimum=None, minimum_table=NO_MINIMUM)
            else:
                r.update(minimum_time_s=found[0], time_over_minimum=None if t is None else t / found[0],
                         minimum_table=found[1])


def figure_rows(docs: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """The rows of :func:`master.studies.limit.figure.plot_times` from specs documents (each
    after :func:`add_minima`): one per depth change with a known minimum, each document's
    time to depth beside it under its compensator's name, and section III's required time."""
    from master.studies import criteria
    rows: dict[tuple[float, float], dict[str, Any]] = {}
    for d in docs:
        for r in d["results"]:
            if r.get("minimum_time_s") is None:
                continue
            kn, ft = float(r["overrides"]["speed_kn"]), float(r["overrides"]["depth_change_ft"])
            row = rows.setdefault((kn, ft), {"speed_kn": kn, "depth_change_ft": ft,
                                             "minimum_time_s": r["minimum_time_s"],
                                             "required_time_s": criteria.time_requirement_s(kn, ft),
                                             "compensators": {}})
            row["compensators"][d["compensator"]] = {"depth_reached_s": r.get("depth_reached_s")}
    return [rows[k] for k in sorted(rows)]


def ratio_cell(r: Mapping[str, Any]) -> str:
    """The "time / min" cell: the ratio, :data:`NO_MINIMUM` shortened, or ``-`` (a turn)."""
    if "minimum_table" not in r:
        return "-"
    if r["minimum_time_s"] is None:
        return "no min"
    return "-" if r["time_over_minimum"] is None else f"{r['time_over_minimum']:.2f}"


def provenance_lines(docs: Sequence[Mapping[str, Any]]) -> list[str]:
    """The Markdown paragraph naming the tables of the "time / min" column."""
    tables = docs[0].get("limit_tables") if docs else None
    if not tables:
        return []
    named = "; ".join(f"`{t['table']}` ({t['solver']}, tol {t['tolerance']:g}, coefficient file sha256 "
                      f"`{t['coefficients_sha256'][:12]}...`)" for t in tables)
    return [f"time / min: the time to depth over the minimum time of `python -m master limit` (the shipped "
            f"tables {named}; physical planes only); \"no min\": {NO_MINIMUM}, the tables lack the case "
            "(nothing interpolated).", ""]
