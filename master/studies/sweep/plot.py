"""``sweep.png`` and the summary lines of a sweep's metrics."""
from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any, Mapping, Sequence

from master.errors import nearest
from master.outputs.metrics import CLOSED_LOOP_KEYS, OPEN_LOOP_KEYS
from master.outputs.plots import DPI
from master.studies.sweep.design import Design, SweepError, canonical_value
from master.studies.sweep.store import UNDEFINED, csv_cell


#: the unit of a metric or parameter by the end of its name (the project's naming rule)
UNIT_SUFFIXES = (("_ft_s", "ft s"), ("_deg_s", "deg/s"), ("_rad_s", "rad/s"), ("_fps", "ft/s"), ("_ft", "ft"),
                 ("_deg", "deg"), ("_kn", "kn"), ("_lb", "lb"), ("_pct", "%"), ("_s", "s"))


def axis_label(name: str) -> str:
    """An axis label of a metric or parameter: its name and, from the end of the
    name, its unit (``overshoot_ft`` -> ``overshoot_ft (ft)``)."""
    leaf = name.rsplit(".", 1)[-1]
    unit = next((u for suffix, u in UNIT_SUFFIXES if leaf.endswith(suffix)), None)
    return f"{name} ({unit})" if unit else name


def _legend(ax) -> None:
    """The legend right of the axes, off the data."""
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False, borderaxespad=0.0)


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def undefined_runs(rows: Sequence[Mapping[str, Any]], metric: str) -> dict[str, list[Mapping[str, Any]]]:
    """The ok runs without a value of ``metric``, by the reason their row gives."""
    out: dict[str, list] = {}
    for r in rows:
        if r.get("status") == "ok" and not _is_number(r.get(metric)):
            why = (r.get(UNDEFINED) or {}).get(metric, "no reason recorded")
            out.setdefault(why, []).append(r)
    return out


def undefined_lines(rows: Sequence[Mapping[str, Any]], design: Design, metrics: Sequence[str]) -> list[str]:
    """One line per metric and reason: which ok runs have no value of the metric
    (by their design values) and why (``depth_reached_s undefined for 4 of 4 runs
    (speed_kn = 5, 7, 9, 11): the ordered depth was never reached in the run (20 s)``)."""
    ok = [r for r in rows if r.get("status") == "ok"]
    lines = []
    for m in metrics:
        for why, rs in undefined_runs(ok, m).items():
            lines.append(f"{m} undefined for {len(rs)} of {len(ok)} runs ({_which(rs, design)}): {why}")
    return lines


def _which(rows: Sequence[Mapping[str, Any]], design: Design, most: int = 8) -> str:
    """The runs by their design values: ``speed_kn = 5, 7`` for one key, else one
    ``k = v, k = v`` per run; at most ``most`` of them."""
    keys = design.keys
    if design.random:
        text = "samples " + ", ".join(str(r.get("sample")) for r in rows[:most])
    elif len(keys) == 1:
        text = f"{keys[0]} = " + ", ".join(csv_cell(r.get(keys[0])) for r in rows[:most])
    else:
        text = "; ".join(", ".join(f"{k} = {csv_cell(r.get(k))}" for k in keys) for r in rows[:most])
    return text + (f" and {len(rows) - most} more" if len(rows) > most else "")


def plot_sweep(rows: Sequence[Mapping[str, Any]], design: Design, metrics: Sequence[str],
               path: str | os.PathLike, title: str = "") -> Path:
    """``sweep.png``: each metric against the first varied key, one line per
    combination of the other varied keys; with Monte Carlo, a histogram of each
    metric (one per grid point).  Failed runs leave gaps.  Axes labelled by
    :func:`axis_label` (name and unit), counts in whole runs, legends right of the axes."""
    import matplotlib.pyplot as plt
    fig = sweep_figure(rows, design, metrics, title)
    path = Path(path)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def sweep_figure(rows: Sequence[Mapping[str, Any]], design: Design, metrics: Sequence[str], title: str = ""):
    """The figure :func:`plot_sweep` writes (a pyplot figure: close it)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator
    ok = [r for r in rows if r.get("status") == "ok"]
    fig, axes = plt.subplots(len(metrics), 1, figsize=(9.0, 3.0 * len(metrics)), squeeze=False)
    grid_keys = list(design.grid)

    def group_label(r, keys):
        return ", ".join(f"{k} = {csv_cell(r.get(k))}" for k in keys)

    if design.random:
        groups: dict[str, list] = {}
        for r in ok:
            groups.setdefault(group_label(r, grid_keys), []).append(r)
        for ax, m in zip(axes[:, 0], metrics):
            for label, rs in groups.items():
                vals = [r[m] for r in rs if _is_number(r.get(m))]
                if vals:
                    ax.hist(vals, bins=min(30, max(5, int(math.sqrt(len(vals))) + 1)), alpha=0.6 if len(groups) > 1
                            else 0.9, label=f"{label} ({len(vals)} runs)" if label else f"{len(vals)} runs")
            if ax.get_legend_handles_labels()[0]:
                _legend(ax)
            else:
                ax.text(0.5, 0.5, f"no values of {m}", transform=ax.transAxes, ha="center", va="center")
            ax.set_xlabel(axis_label(m))
            ax.set_ylabel("runs (count)")
            ax.yaxis.set_major_locator(MaxNLocator(integer=True))
            ax.grid(alpha=0.3)
        fig.suptitle(title or f"{design.scenario}: {design.samples} random samples (seed {design.seed})\n"
                     + ", ".join(f"{k} ~ {d}" for k, d in design.random.items()), fontsize=9)
    else:
        if not grid_keys:
            raise SweepError("--plot needs a --vary or a --random key")
        x_key, others = grid_keys[0], grid_keys[1:]
        x_values = design.grid[x_key]
        numeric = all(_is_number(v) for v in x_values)
        position = {canonical_value(v): (float(v) if numeric else i) for i, v in enumerate(x_values)}
        groups = {}
        for r in rows:
            groups.setdefault(group_label(r, others), []).append(r)
        for ax, m in zip(axes[:, 0], metrics):
            for label, rs in groups.items():
                pts = sorted((position[canonical_value(r[x_key])],
                              r[m] if r.get("status") == "ok" and _is_number(r.get(m)) else math.nan) for r in rs)
                ax.plot([p[0] for p in pts], [p[1] for p in pts], marker="o", label=label or None)
            _mark_undefined(ax, ok, m, design, [position[canonical_value(r[x_key])] for r in ok
                                                if not _is_number(r.get(m))])
            _grid_xlim(ax, sorted(position.values()))
            if not numeric:
                ax.set_xticks(range(len(x_values)), [str(v) for v in x_values])
            ax.set_xlabel(axis_label(x_key))
            ax.set_ylabel(axis_label(m))
            if others:
                _legend(ax)
            ax.grid(alpha=0.3)
        fig.suptitle(title or f"{design.scenario}: {', '.join(grid_keys)}", fontsize=9)
    fig.tight_layout()
    return fig


def _grid_xlim(ax, xs: list[float]) -> None:
    """The x axis over the whole grid, whether or not its points have values (an axis
    of no values was -0.04 to 0.04; a missing end point shortened it)."""
    lo, hi = xs[0], xs[-1]
    pad = 0.05 * (hi - lo) if hi > lo else max(0.5, 0.05 * abs(lo))
    ax.set_xlim(lo - pad, hi + pad)


def _mark_undefined(ax, ok: Sequence[Mapping[str, Any]], metric: str, design: Design, xs: list[float]) -> None:
    """A cross at the foot of the axes at each grid point whose ok run has no value
    of ``metric``, and why, written in the axes."""
    if not xs:
        return
    ax.plot(xs, [0.03] * len(xs), "x", color="tab:red", ms=7, mew=1.5, transform=ax.get_xaxis_transform(),
            clip_on=False, label="_nolegend_")
    lines = [line.split(" undefined ", 1)[1] for line in undefined_lines(ok, design, [metric])]
    if len(xs) == len(ok):         # in the empty axes; a scale of no values says nothing
        ax.set_yticks([])
        ax.text(0.5, 0.5, "\n".join([f"no values of {metric}"] + lines), transform=ax.transAxes, ha="center",
                va="center", fontsize=7, color="tab:red")
    else:                          # above the axes, off the line
        ax.set_title("\n".join(f"x: {metric} undefined {line}" for line in lines), loc="left", fontsize=7,
                     color="tab:red")


def metric_names() -> tuple[str, ...]:
    return CLOSED_LOOP_KEYS + OPEN_LOOP_KEYS + ("wall_time_s",)


def parse_plot(text: str | None) -> list[str]:
    if not text:
        return []
    names = [m.strip() for m in text.split(",") if m.strip()]
    known = metric_names()
    for m in names:
        if m not in known:
            raise SweepError(f"--plot {m}: not a metric" + nearest(m, known) + f"; metrics: {', '.join(known)}")
    return names


def summary_lines(rows: Sequence[Mapping[str, Any]], metrics: Sequence[str]) -> list[str]:
    """Mean, standard deviation, min and max of each metric over the ok runs."""
    import numpy as np
    lines = []
    for m in metrics:
        vals = np.array([r[m] for r in rows if r.get("status") == "ok" and _is_number(r.get(m))], float)
        if vals.size:
            lines.append(f"  {m:26s} mean {vals.mean():10.4g}  sd {vals.std(ddof=1) if vals.size > 1 else 0.0:10.4g}"
                         f"  min {vals.min():10.4g}  max {vals.max():10.4g}  ({vals.size} runs)")
    return lines
