"""The report's section on the specification suite, from saved ``python -m master
specs --json`` results (``report --specs FILE...``): the compensators side by side
(:mod:`master.studies.specs.table`) and overlaid time histories of a few telling
runs, re-plotted from the ``results.csv`` each saved run folder holds (``specs
--out DIR``: the folders are found beside ``DIR/specs.json``).  Nothing is rerun."""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from master.errors import UsageError
from master.outputs.files import read_csv
from master.studies.specs import limits, table

#: runs shown when the verdicts do not single any out (and after those that do)
PREFERRED_RUNS = ("depth_change_10ft_9kn", "depth_change_100ft_7kn", "turn_depth_change_rudder30",
                  "out_of_trim_weight2000lb")
#: how many runs get a figure
FIGURE_RUNS = 4
#: the panels of a figure: (title, y label, [(column, line style)])
PANELS = (("depth", "depth (ft, down)", [("plant.depth_ft", "-"), ("compensator.ordered_depth_ft", ":")]),
          ("pitch", "pitch (deg)", [("plant.pitch_deg", "-")]),
          ("stern plane", "command (deg)", [("compensator.stern_plane_command_deg", "-"),
                                           ("actuators.stern_plane_deg", "--")]),
          ("bow plane", "command (deg)", [("compensator.bow_plane_command_deg", "-"),
                                         ("actuators.bow_plane_deg", "--")]))


def load_specs(files: Sequence[str | Path]) -> list[dict[str, Any]]:
    """The documents of saved ``specs --json`` files (one document or a list each),
    each with ``_base``, the folder its run folders are relative to; a missing or
    malformed file is a :class:`UsageError`."""
    docs = []
    for f in files:
        p = Path(f)
        try:
            data = json.loads(p.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise UsageError(f"--specs {p}: cannot read saved specs results: {exc}") from None
        for d in data if isinstance(data, list) else [data]:
            if not isinstance(d, dict) or not {"compensator", "planes", "runs", "passed", "results"} <= set(d):
                raise UsageError(f"--specs {p}: not the output of python -m master specs --json "
                                 "(needs compensator, planes, runs, passed, results)")
            docs.append({**d, "_base": str(p.parent)})
    labels = [d["compensator"] for d in docs]
    for d in docs:   # the same compensator on both planes: say which
        if labels.count(d["compensator"]) > 1:
            d["compensator"] = f"{d['compensator']} ({d['planes']})"
    return docs


def telling_runs(docs: Sequence[dict[str, Any]]) -> list[str]:
    """The runs worth a figure: those whose verdicts differ between the compensators,
    then :data:`PREFERRED_RUNS`, at most :data:`FIGURE_RUNS`, each present in every document."""
    common = [r["run"] for r in docs[0]["results"]
              if all(any(x["run"] == r["run"] for x in d["results"]) for d in docs)]
    verdicts = {run: {next(x["passed"] for x in d["results"] if x["run"] == run) for d in docs} for run in common}
    differ = [run for run in common if len(verdicts[run]) > 1][:FIGURE_RUNS // 2]
    rest = [run for run in PREFERRED_RUNS if run in common and run not in differ]
    return (differ + rest + [r for r in common if r not in differ and r not in rest])[:FIGURE_RUNS]


def _columns(path: Path) -> dict[str, np.ndarray] | None:
    if not path.is_file():
        return None
    header, data = read_csv(path)
    return {name.split(" [")[0]: data[:, i] for i, name in enumerate(header)}


def plot_run(docs: Sequence[dict[str, Any]], run: str, path: Path) -> Path | None:
    """Depth, pitch and both planes (command solid, angle dashed) of ``run``, one
    colour per compensator, from the saved ``results.csv``; None if none is saved."""
    series = []
    for d in docs:
        r = next(x for x in d["results"] if x["run"] == run)
        cols = _columns(Path(d["_base"]) / r["folder"] / "results.csv") if r.get("folder") else None
        if cols is not None:
            series.append((d["compensator"], cols))
    if not series:
        return None
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(2, 2, figsize=(10, 6.5), sharex=True)
    for ax, (title, ylabel, columns) in zip(axes.flat, PANELS):
        for k, (label, cols) in enumerate(series):
            for name, style in columns:
                if name in cols and not (name.startswith("compensator.ordered") and k):
                    ax.plot(cols["time"], cols[name], style, color=f"C{k}", lw=1.0,
                            label=f"{label}: {name.split('.')[1]}")
        if title == "depth":
            ax.invert_yaxis()
        if "plane" in title:   # the commands can be hundreds of deg: show the planes' range
            ax.set_ylim(-40.0, 40.0)
        ax.set_title(title, fontsize=9)
        ax.set_ylabel(ylabel, fontsize=8)
        ax.grid(True, lw=0.4, color="0.8")
        ax.legend(fontsize=6)
    for ax in axes[1]:
        ax.set_xlabel("time (s)", fontsize=8)
    fig.suptitle(f"{run}: " + ", ".join(label for label, _ in series), fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def specs_verdict_lines(docs: Sequence[dict[str, Any]]) -> list[str]:
    """One verdict line per saved ``specs`` document: how many of its runs pass."""
    return [f"- **{d['compensator']}: {d['passed']} of {d['runs']} runs of the specification suite pass** "
            f"(planes {d['planes']}; saved `python -m master specs` results)" for d in docs]


#: the report's figure of each compensator's time to depth beside the limit
LIMIT_FIGURE = "specs_time_against_minimum.png"


def _limit_figure(docs: Sequence[dict[str, Any]], figure_dir: Path) -> Path | None:
    """``figure_dir/LIMIT_FIGURE`` of the documents' depth changes with a shipped minimum
    (:func:`master.studies.specs.limits.figure_rows`), or None where none has one."""
    from master.studies.limit.figure import plot_times
    limits.add_minima(docs)     # a document saved before specs read the tables
    rows = limits.figure_rows(docs)
    if not rows:
        return None
    figure_dir.mkdir(parents=True, exist_ok=True)
    return plot_times(figure_dir, {"rows": rows}, LIMIT_FIGURE)


def specs_section(docs: Sequence[dict[str, Any]], figure_dir: Path | None) -> tuple[list[str], dict[str, Any]]:
    """The Markdown lines of the section and its JSON part (the documents as saved)."""
    if not docs:
        return [], {}
    header, body = table.rows(docs)
    md = ["## Specification suite: the compensators side by side", "",
          "From saved `python -m master specs --json` results (not rerun here): "
          + "; ".join(f"{d['compensator']}: {d['passed']}/{d['runs']} runs pass (planes {d['planes']})"
                      for d in docs) + ". Each run judged by `master.studies.criteria` (the judgement of the "
          "table above): the compensator's plane commands, not the clamped plane angles.", "",
          "| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    md += ["| " + " | ".join(str(c) for c in line) + " |" for line in body] + ["", table.legend(), ""]
    figures = {}
    if figure_dir is not None:
        minimum = _limit_figure(docs, figure_dir)
        figures["time_against_minimum"] = minimum.name if minimum else None
        md += ([f"- time to depth against speed, each compensator beside the minimum time of `python -m master "
                f"limit` and section III's required time: [figure]({figure_dir.name}/{minimum.name})", ""]
               if minimum else [f"- time to depth against the minimum time: no depth change of these runs has a "
                                f"minimum in the shipped tables ({limits.NO_MINIMUM})", ""])
        for run in telling_runs(docs):
            path = plot_run(docs, run, figure_dir / f"specs_{run}.png")
            figures[run] = path.name if path else None
            md.append(f"- {run}: " + (f"[depth, pitch, planes]({figure_dir.name}/{path.name}) (commands solid, "
                                      "plane angles dashed)" if path else "no saved run folders (specs --out DIR)"))
        md.append("")
    return md, {"documents": [{k: v for k, v in d.items() if k != "_base"} for d in docs], "figures": figures}
