"""``python -m master compare RUN_DIR...``: several runs on one figure.

Each ``RUN_DIR`` is a folder ``python -m master run`` wrote (``results.csv``, and
``metrics.json`` for the scenario's name and parameters).  The figure has one
axes per signal (default depth, pitch, bow and stern plane, those recorded), every
run on each, against time; the legend, right of the axes, names each run by its
scenario and the parameters in which the runs differ (``depth_change, speed_kn =
7``).  Written at :data:`master.outputs.plots.DPI`.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from master.errors import UsageError, nearest
from master.outputs.files import read_csv
from master.outputs.plots import DPI, TIME_LABEL, axis_label_of

#: the signals drawn by default, those recorded by at least one of the runs
DEFAULT_SIGNALS = ("plant.depth_ft", "plant.pitch_deg", "actuators.bow_plane_deg", "actuators.stern_plane_deg")


@dataclass
class RunFolderData:
    """One run folder's signals and scenario."""
    path: Path
    name: str                                        #: the scenario's name
    parameters: dict[str, Any] = field(default_factory=dict)
    time: np.ndarray = field(default_factory=lambda: np.zeros(0))   #: s
    signals: dict[str, np.ndarray] = field(default_factory=dict)
    units: dict[str, str] = field(default_factory=dict)


def load_run(path: str | Path) -> RunFolderData:
    """The results and scenario of a run folder; a folder that does not exist or
    holds no ``results.csv`` is a :class:`master.errors.UsageError` naming it."""
    path = Path(path)
    csv = path / "results.csv"
    if not path.is_dir():
        what = "is not a folder" if path.exists() else "folder does not exist"
        raise UsageError(f"compare: {path}: {what} (give folders written by python -m master run)")
    if not csv.is_file():
        raise UsageError(f"compare: {path}: no results.csv (give folders written by python -m master run)")
    header, data = read_csv(csv)
    if data.shape[0] < 1 or not header or not header[0].startswith("time"):
        raise UsageError(f"compare: {csv}: no recorded rows")
    name, parameters = path.name, {}
    try:
        doc = json.loads((path / "metrics.json").read_text(encoding="utf-8"))
        scenario = doc.get("provenance", {}).get("scenario", {})
        name, parameters = scenario.get("name", name), dict(scenario.get("parameters", {}))
    except (OSError, ValueError, AttributeError):
        pass  # a folder without metrics.json is named by its folder
    run = RunFolderData(path, name, parameters, data[:, 0])
    for k, column in enumerate(header[1:], 1):
        signal, _, unit = column.partition(" [")
        run.signals[signal] = data[:, k]
        run.units[signal] = unit.rstrip("]")
    return run


def labels(runs: Sequence[RunFolderData]) -> list[str]:
    """Each run's legend entry: its scenario's name and the parameters whose values
    differ between the runs (all of none differs, for a single run none)."""
    keys = sorted({k for r in runs for k in r.parameters})
    differ = [k for k in keys if len({json.dumps(r.parameters.get(k), sort_keys=True) for r in runs}) > 1]
    out = []
    for r in runs:
        shown = ", ".join(f"{k} = {_value(r.parameters[k])}" for k in differ if k in r.parameters)
        out.append(f"{r.name}, {shown}" if shown else r.name)
    if len(set(out)) < len(out):  # the same scenario and parameters: tell them by their folders
        out = [f"{text} ({r.path})" for text, r in zip(out, runs)]
    return out


def _value(v) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def _axis_label(signal: str, unit: str) -> str:
    """The thesis's label, as ``run``'s plots write it (``DEPTH (FT)``), or the
    signal's name and unit."""
    return axis_label_of(signal) or (f"{signal} ({unit})" if unit else signal)


def plot_compare(runs: Sequence[RunFolderData], out: str | Path, signals: Sequence[str] | None = None,
                 title: str | None = None) -> Path:
    """Write the comparison figure of ``runs`` to ``out`` (PNG); ``signals`` default
    :data:`DEFAULT_SIGNALS` (those recorded); a signal no run recorded is a
    :class:`master.errors.UsageError`."""
    if not runs:
        raise UsageError("compare: give at least one run folder")
    if signals:
        missing = [s for s in signals if not any(s in r.signals for r in runs)]
        if missing:
            known = sorted({s for r in runs for s in r.signals})
            raise UsageError(f"compare: --signal {missing[0]}: not recorded by any run" + nearest(missing[0], known))
    else:
        signals = [s for s in DEFAULT_SIGNALS if any(s in r.signals for r in runs)]
        if not signals:
            raise UsageError(f"compare: the runs record none of {', '.join(DEFAULT_SIGNALS)}; name one with --signal")
    import matplotlib
    matplotlib.use("Agg")
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    fig = Figure(figsize=(10.0, 0.6 + 2.4 * len(signals)))
    FigureCanvasAgg(fig)
    axes = fig.subplots(len(signals), 1, sharex=True, squeeze=False)[:, 0]
    names = labels(runs)
    colors = matplotlib.colormaps["viridis" if len(runs) > 10 else "tab10"]
    for ax, signal in zip(axes, signals):
        for k, (r, label) in enumerate(zip(runs, names)):
            if signal in r.signals:
                color = colors(k / max(1, len(runs) - 1)) if len(runs) > 10 else colors(k)
                ax.plot(r.time, r.signals[signal], lw=1.2, color=color, label=label)
        unit = next((r.units[signal] for r in runs if signal in r.units), "")
        ax.set_ylabel(_axis_label(signal, unit), fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(True, lw=0.4, color="0.8")
        if signal.endswith("depth_ft"):
            ax.invert_yaxis()  # depth grows downwards, as in the thesis
    axes[-1].set_xlabel(TIME_LABEL, fontsize=8)
    axes[-1].set_xlim(min(float(r.time[0]) for r in runs), max(float(r.time[-1]) for r in runs))
    axes[0].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False, borderaxespad=0.0)
    fig.suptitle(title or f"{len(runs)} runs: " + ", ".join(sorted({r.name for r in runs})), fontsize=9)
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=DPI)
    return out
