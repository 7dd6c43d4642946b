"""``soe``: the safe operating envelope of the jammed-stern-plane casualty.

The scenario ``jammed_stern_plane`` (the stern planes jam at ``jam_deg`` dive, the
recovery after ``reaction_s``) at every speed and jam angle of a grid, on the Dask
sweep (:mod:`master.studies.sweep`: journalled, resumable, one row per run), and
the envelope drawn from the rows: the depth excursion (the deepest point below the
start) against speed, one curve per jam angle, the cases that reached the plant's
limits (pitch 85 deg: ``unrecovered``) marked with their time, those still sinking
at the end marked open, and a line at the depth limit.  A speed is *safe* for a
jam angle when that run was arrested within the depth limit and never reached the
plant's limits.

Files in ``DIR``: those of the sweep (``sweep.csv``, ``journal.jsonl``,
``sweep.json``), ``soe.json`` (per jam angle: speeds, excursions, flags, the safe
speeds) and ``soe.png`` (the envelope).
"""
from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any, Callable, Sequence

from master.outputs.files import write_json
from master.studies.sweep import Design, SweepOutcome, run_sweep

SCENARIO = "jammed_stern_plane"
ENVELOPE_JSON, ENVELOPE_PNG = "soe.json", "soe.png"
DEFAULT_SPEEDS, DEFAULT_JAMS, DEFAULT_DEPTH_LIMIT_FT = "5:20:2.5", "10,20,30", 500.0


def _number(value: Any) -> float | None:
    try:
        x = float(value)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def _flag(value: Any) -> bool:
    return value is True or str(value).strip().lower() == "true"


def envelope(rows: Sequence[dict[str, Any]], depth_limit_ft: float) -> dict[str, Any]:
    """The envelope from sweep rows (``speed_kn``, ``jam_deg`` and the run's metrics):
    per jam angle (ascending) the points by speed, each with its excursion, flags and
    whether it is safe, and the safe speeds."""
    by_jam: dict[float, list[dict[str, Any]]] = {}
    for r in rows:
        speed, jam = _number(r.get("speed_kn")), _number(r.get("jam_deg"))
        if speed is None or jam is None:
            continue
        ok = r.get("status") == "ok"
        excursion = _number(r.get("max_depth_excursion_ft")) if ok else None
        unrecovered = ok and _flag(r.get("unrecovered"))
        arrested = ok and _flag(r.get("arrested"))
        point = {"speed_kn": speed, "max_depth_excursion_ft": excursion, "max_pitch_deg": _number(r.get("max_pitch_deg")),
                 "time_to_arrest_s": _number(r.get("time_to_arrest_s")), "unrecovered": unrecovered,
                 "limit_time_s": _number(r.get("limit_time_s")), "arrested": arrested,
                 "failed": not ok, "message": "" if ok else r.get("message", "")}
        point["safe"] = bool(arrested and not unrecovered and excursion is not None and excursion <= depth_limit_ft)
        by_jam.setdefault(jam, []).append(point)
    curves = []
    for jam in sorted(by_jam):
        points = sorted(by_jam[jam], key=lambda p: p["speed_kn"])
        curves.append({"jam_deg": jam, "points": points,
                       "safe_speeds_kn": [p["speed_kn"] for p in points if p["safe"]]})
    return {"scenario": SCENARIO, "depth_limit_ft": depth_limit_ft, "curves": curves}


def plot_envelope(env: dict[str, Any], path: str | os.PathLike, dpi: int = 150) -> Path:
    """``soe.png``: depth excursion against speed, one curve per jam angle; an x marks a
    run that reached the plant's limits (at the excursion it had then), an open
    circle one still sinking at the end; a dashed line at the depth limit."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 5.0))
    limit = env["depth_limit_ft"]
    for curve in env["curves"]:
        pts = [p for p in curve["points"] if p["max_depth_excursion_ft"] is not None]
        speeds = [p["speed_kn"] for p in pts]
        line, = ax.plot(speeds, [p["max_depth_excursion_ft"] for p in pts], "o-", ms=4, lw=1.2,
                        label=f"stern planes jammed at {curve['jam_deg']:g} deg dive")
        for p in pts:
            if p["unrecovered"]:
                ax.plot([p["speed_kn"]], [p["max_depth_excursion_ft"]], "x", color="k", ms=9, mew=2)
                ax.annotate(f"85 deg at {p['limit_time_s']:.0f} s", (p["speed_kn"], p["max_depth_excursion_ft"]),
                            textcoords="offset points", xytext=(4, 6), fontsize=7)
            elif not p["arrested"]:
                ax.plot([p["speed_kn"]], [p["max_depth_excursion_ft"]], "o", mfc="white", mec=line.get_color(), ms=8)
    ax.axhline(limit, color="tab:red", ls="--", lw=1.0, label=f"depth limit {limit:g} ft below the start")
    ax.plot([], [], "x", color="k", ms=8, mew=2, label="unrecovered: plant limit (pitch 85 deg)")
    ax.plot([], [], "o", mfc="white", mec="k", ms=8, label="still sinking at the end")
    ax.set_xlabel("speed at the jam (kn)")
    ax.set_ylabel("depth excursion below the start (ft)")
    ax.set_title("jammed stern planes: recovery after the reaction time (bow planes full rise, stop)", fontsize=9)
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def run_soe(out: str | os.PathLike, *, speeds: Sequence[float], jam_degs: Sequence[float],
            depth_limit_ft: float = DEFAULT_DEPTH_LIMIT_FT, fixed: dict[str, Any] | None = None,
            workers: int | None = None, scheduler: str | None = None, progress: bool = True,
            log: Callable[[str], None] | None = None) -> tuple[SweepOutcome, dict[str, Any]]:
    """Sweep ``jammed_stern_plane`` over ``speeds`` x ``jam_degs`` into ``out`` and
    write the envelope (``soe.json``, ``soe.png``); returns (the sweep's outcome, the
    envelope)."""
    design = Design(SCENARIO, fixed=dict(fixed or {}), grid={"speed_kn": list(speeds), "jam_deg": list(jam_degs)})
    outcome = run_sweep(design, out, workers=workers, scheduler=scheduler, progress=progress, log=log)
    env = envelope(outcome.rows, depth_limit_ft)
    write_json(Path(out) / ENVELOPE_JSON, env)
    if outcome.rows:
        plot_envelope(env, Path(out) / ENVELOPE_PNG)
    return outcome, env


def summary_lines(env: dict[str, Any]) -> list[str]:
    """One line per jam angle: the excursion at each speed (U: unrecovered, S: still
    sinking at the end) and the safe speeds."""
    lines = []
    for curve in env["curves"]:
        cells = []
        for p in curve["points"]:
            x = p["max_depth_excursion_ft"]
            mark = "U" if p["unrecovered"] else ("" if p["arrested"] else "S")
            cells.append(f"{p['speed_kn']:g} kn: " + ("failed" if x is None else f"{x:.0f} ft{mark}"))
        safe = ", ".join(f"{s:g}" for s in curve["safe_speeds_kn"])
        lines.append(f"  jam {curve['jam_deg']:g} deg: " + "; ".join(cells)
                     + (f"; safe at {safe} kn" if safe else "; no speed was safe"))
    return lines
