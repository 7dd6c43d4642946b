"""The suite's results as text: one table, the compensators side by side (console
and ``specs.md``), and ``specs.json``."""
from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, Sequence

from master.outputs.files import write_json
from master.studies import criteria
from master.studies.specs import limits

#: per compensator: (title, the number shown); the verdict follows ("time / min": the time over the
#: minimum time of the shipped limit tables, :mod:`.limits`)
COLUMNS = (("time s", "depth_reached_s"), ("time / min", "time_over_minimum"), ("over ft", "overshoot_ft"), ("pitch deg", "max_pitch_deg"),
           ("cmd peak deg", None), ("cmd-sched deg", None))

#: short names of the criteria in the verdict column
SHORT = {"time": "time", "overshoot": "over", "depth_kept": "depth", "pitch": "pitch",
         "plane_schedule": "sched", "plane_limit": "35deg", "simulation": "SIM"}


def _num(x, digits: int = 1) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    return f"{x:.{digits}f}"


def _peak(r: dict[str, Any], pattern: str):
    values = [r.get(pattern.format(p)) for p in criteria.COMMAND_SIGNALS]
    values = [v for v in values if v is not None]
    return max(values) if values else None


def cells(r: dict[str, Any]) -> list[str]:
    """The cells of one result: the numbers of :data:`COLUMNS` and the verdict."""
    return [_num(r.get("depth_reached_s")), limits.ratio_cell(r), _num(r.get("overshoot_ft"), 2), _num(r.get("max_pitch_deg"), 2),
            _num(_peak(r, "peak_{}_plane_command_deg")), _num(_peak(r, "{}_plane_command_excess_deg")),
            verdict(r)]


def verdict(r: dict[str, Any]) -> str:
    return "pass" if r["passed"] else "FAIL " + ",".join(SHORT.get(f, f) for f in r["failed"])


def rows(docs: Sequence[dict[str, Any]]) -> tuple[list[str], list[list[str]]]:
    """Header and rows: the run, then for each compensator :func:`cells`; the last
    row the passes of each."""
    header = ["run"]
    for d in docs:
        header += [f"{d['compensator']}: {t}" for t, _ in COLUMNS] + [f"{d['compensator']}: verdict"]
    by_run = [{r["run"]: r for r in d["results"]} for d in docs]
    out = []
    for r0 in docs[0]["results"]:
        line = [r0["run"]]
        for d in by_run:
            line += cells(d[r0["run"]]) if r0["run"] in d else ["-"] * (len(COLUMNS) + 1)
        out.append(line)
    total = ["passed"]
    for d in docs:
        total += [""] * len(COLUMNS) + [f"{d['passed']}/{d['runs']}"]
    return header, out + [total]


def console_table(docs: Sequence[dict[str, Any]]) -> str:
    """The side-by-side table as aligned text (the compensators' names above their
    columns), with the legend."""
    header, body = rows(docs)
    titles = ["run"] + [t for _ in docs for t in [t for t, _ in COLUMNS] + ["verdict"]]
    widths = [max(len(str(x[i])) for x in [titles] + body) for i in range(len(titles))]
    group = len(COLUMNS) + 1
    names = [""]
    for k, d in enumerate(docs):
        span = sum(widths[1 + k * group:1 + (k + 1) * group]) + 2 * (group - 1)
        names.append(f"{d['compensator']} ".ljust(span, "-"))
    lines = ["  ".join(n.ljust(widths[0]) if i == 0 else n for i, n in enumerate(names))]
    lines += ["  ".join(str(c).ljust(w) if i == 0 else str(c).rjust(w) for i, (c, w) in enumerate(zip(x, widths)))
              for x in [titles] + body]
    return "\n".join(lines + ["", legend()])


def markdown_table(docs: Sequence[dict[str, Any]]) -> str:
    """``specs.md``: what ran and the side-by-side table."""
    header, body = rows(docs)
    d0 = docs[0]
    md = ["# Specification suite (section III)", "",
          f"{d0['runs']} runs, planes {d0['planes']}, wall time {d0['wall_time_s']:.1f} s. "
          + "; ".join(f"{d['compensator']} ({d['fmu']}): {d['passed']}/{d['runs']} pass" for d in docs) + ".", "",
          *units_lines(docs), *limits.provenance_lines(docs),
          "| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    md += ["| " + " | ".join(str(c) for c in line) + " |" for line in body]
    return "\n".join(md + ["", legend(), ""])


def units_lines(docs: Sequence[dict[str, Any]]) -> list[str]:
    """What each compensator's runs ran on (``--units``; :func:`master.scenario.units.record`),
    one Markdown paragraph, or none for a run on the Python units."""
    told = [f"{d['compensator']}: {line}" for d in docs for line in d.get("units", {}).get("told", [])
            if not line.startswith("units: Python")]
    return ["; ".join(told) + ".", ""] if told else []


def legend() -> str:
    return ("time s: depth reached after the order; time / min: time s over the minimum time of the shipped "
            "tables of python -m master limit (no min: the tables lack the case); over ft: overshoot; pitch deg: largest |pitch - order|; "
            "cmd peak deg: largest plane command over the run (limit 35); cmd-sched deg: largest excess of a plane "
            f"command over the speed schedule from 5 s after the order (limit {criteria.PLANE_LIMIT_TOLERANCE_DEG}). "
            "FAIL lists the failed criteria: " + ", ".join(f"{v} = {k}" for k, v in SHORT.items()) + ".")


def document(docs: Sequence[dict[str, Any]]) -> Any:
    """``specs --json``: the one compensator's document, or the list of them."""
    return docs[0] if len(docs) == 1 else list(docs)


def dumps(docs: Sequence[dict[str, Any]]) -> str:
    return json.dumps(_plain(document(docs)), indent=1)


def _plain(x):
    if isinstance(x, dict):
        return {k: _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if hasattr(x, "item"):  # numpy scalars
        return _plain(x.item())
    return x


def write_outputs(out: Path, docs: Sequence[dict[str, Any]]) -> None:
    """``out/specs.json`` and ``out/specs.md``."""
    write_json(out / "specs.json", _plain(document(docs)))
    (out / "specs.md").write_text(markdown_table(docs), encoding="utf-8")
