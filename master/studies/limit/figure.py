"""The figure of a limit table (``limit --plot``): for each depth change, the
minimum time against speed beside each compensator's time to depth (``--compensator``)
and section III's required time."""
from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping

#: the figure's size, in, and resolution
FIGSIZE_IN, DPI = (6.4, 3.6), 120
#: its file in the out folder
FIGURE_NAME = "limit_times.png"


def plot_times(out: Path, doc: Mapping[str, Any], name: str = FIGURE_NAME) -> Path:
    """``out/limit_times.png`` (or ``out/NAME``): one panel per depth change of ``doc``'s rows
    (each: ``speed_kn``, ``depth_change_ft``, ``minimum_time_s``, ``required_time_s``,
    ``compensators``: name -> ``{"depth_reached_s": s}``)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = doc["rows"]
    changes = sorted({r["depth_change_ft"] for r in rows})
    names = sorted({n for r in rows for n in r.get("compensators", {})})
    fig, axes = plt.subplots(1, len(changes), figsize=FIGSIZE_IN, squeeze=False)
    for ax, ft in zip(axes[0], changes):
        mine = sorted((r for r in rows if r["depth_change_ft"] == ft), key=lambda r: r["speed_kn"])
        kn = [r["speed_kn"] for r in mine]
        ax.plot(kn, [r["minimum_time_s"] for r in mine], "o-", color="k", label="minimum (limit)")
        for n in names:
            pts = [(r["speed_kn"], (r["compensators"].get(n) or {}).get("depth_reached_s")) for r in mine]
            pts = [p for p in pts if p[1] is not None]
            if pts:
                ax.plot(*zip(*pts), "s--", label=n)
        required = [(r["speed_kn"], r["required_time_s"]) for r in mine if r.get("required_time_s") is not None]
        if required:
            ax.step(*zip(*required), where="post", color="0.6", label="required (section III)")
        ax.set_title(f"{ft:g} ft", fontsize=9)
        ax.set_xlabel("speed, kn")
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("time to depth, s")
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    path = Path(out) / name
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path
