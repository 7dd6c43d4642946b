"""Plots of a run in the thesis's style (matplotlib, Agg backend, PNG).

The thesis draws one quantity per figure against time ("TIME - 80 SEC PER
INCH"), captioned with the manoeuvre ("100 FT DEPTH CHANGE, 11 KN"): depth
going down the page, pitch, the plane deflections (bow = fairwater and stern
planes together), and for the turns the track.  :func:`plot_results` writes one
PNG per quantity (what ``python -m master run`` leaves); :func:`plot_overview`
puts the same panels on one sheet (one PNG per run, for ``report``).

Closed-loop runs plot the signals named by :data:`master.metrics.CLOSED_LOOP_DEFAULTS`;
the open-loop comparison runs (Tables 01-05) plot the non-linear and the linear
plant on the same axes.  The caller may add :class:`Guide` s (the specification
bands of section III, which :mod:`master.studies.report.bands` makes: this layer
knows no specification) and, to :func:`plot_results`, the monolithic reference's
results, drawn beside the co-simulation's.  A run's PNGs are :data:`DPI` (150),
the report's sheets :data:`SHEET_DPI`.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np

from master.outputs.manoeuvres import plot_jam, plot_manoeuvre
from master.outputs.metrics import CLOSED_LOOP_DEFAULTS, PLANE_SETTLE_S, manoeuvre_metrics, signal_of_role


#: dots per inch of the PNGs of a run (``run``, ``compare``): sharp on screen and in print
DPI = 150
#: dots per inch of the report's overview sheets (136 of them, embedded in report.html:
#: 10 in wide, 900 px; at 150 dpi a sheet takes about twice as long to write)
SHEET_DPI = 90
#: zlib level of the PNGs (a run's and the overview sheets): level 1 writes them in
#: about two thirds of the time of PIL's default 6, for files about 7 % larger
PNG_COMPRESS_LEVEL = 1


#: the rudder angle, by the first of these names recorded (the combined
#: ``actuators`` unit, or the former separate ``rudder_actuator``)
RUDDER_SIGNALS = ("actuators.rudder_deg", "rudder_actuator.angle_deg")


#: the thesis's axis labels, by the closed-loop role of the signal
#: (:data:`master.outputs.metrics.CLOSED_LOOP_DEFAULTS`): ``run``'s plots and ``compare``
AXIS_LABELS = {"depth": "DEPTH (FT)", "ordered_depth": "ORDERED DEPTH (FT)", "pitch": "PITCH (DEG)",
               "ordered_pitch": "ORDERED PITCH (DEG)", "bow_plane": "FAIRWATER (BOW) PLANE (DEG)",
               "stern_plane": "STERN PLANE (DEG)", "speed": "SPEED (KN)", "yaw": "YAW (DEG)"}
TIME_LABEL = "TIME (S)"


def axis_label_of(signal: str) -> str | None:
    """The thesis's axis label of a recorded signal of the default closed-loop names
    (``plant.depth_ft``: ``DEPTH (FT)``), or None."""
    role = next((r for r, name in CLOSED_LOOP_DEFAULTS.items() if name == signal), None)
    return AXIS_LABELS.get(role) if role is not None else None


@dataclass
class Series:
    name: str          #: recorded signal
    label: str
    style: str = "-"
    color: str = "k"
    #: (x, y) to draw instead of the run's own signal (the monolithic reference's)
    data: tuple | None = None


@dataclass
class Guide:
    """A specification drawn on a panel (:mod:`master.studies.report.bands` makes
    them from section III): a shaded band between ``lower`` and ``upper``, or
    (``dashed``) the two bounds as dashed lines; values in the panel's unit."""
    panel: str                     #: the key of the panel it goes on (depth, pitch, planes)
    label: str                     #: its legend entry
    time: np.ndarray               #: s
    lower: np.ndarray
    upper: np.ndarray
    dashed: bool = False


@dataclass
class Panel:
    """One quantity: a PNG of its own or a panel of the overview."""
    key: str                       #: file stem
    ylabel: str
    series: list[Series]
    x: str | None = None           #: signal on the x axis (None: time)
    xlabel: str = TIME_LABEL
    invert_y: bool = False         #: depth grows downwards, as in the thesis
    equal: bool = False            #: equal axis scales (the track)
    ylim: tuple[float, float] | None = None
    notes: list[str] = field(default_factory=list)  #: written in the corner
    guides: list[Guide] = field(default_factory=list)  #: specification bands


def with_guides(ps: list[Panel], guides: Sequence[Guide] | None) -> list[Panel]:
    """``ps`` with each guide on the panel its key names (guides of absent panels dropped)."""
    for g in guides or ():
        for p in ps:
            if p.key == g.panel and p.x is None:
                p.guides.append(g)
    return ps


#: the line style of a signal's reference by the style of its co-simulation line: each
#: of a panel's references (bow, stern, rudder) in a style of its own, all orange
REFERENCE_STYLES = {"-": ":", "--": "-.", "-.": "--", ":": "-"}


def with_reference(ps: list[Panel], reference) -> list[Panel]:
    """``ps`` with the monolithic reference's run of each time series it recorded
    beside the co-simulation's (orange, :data:`REFERENCE_STYLES`)."""
    if reference is None:
        return ps
    for p in ps:
        if p.x is not None:
            continue
        p.series += [Series(s.name, f"{s.label} (REFERENCE)", REFERENCE_STYLES[s.style], "tab:orange",
                            (reference.time, reference[s.name]))
                     for s in list(p.series) if s.data is None and s.name in reference
                     and not s.name.endswith(("ordered_depth_ft", "ordered_pitch_deg"))]
    return ps


def _figure(figsize: tuple[float, float]):
    """A matplotlib Figure on an Agg canvas, without pyplot (whose import, a tenth
    of a second or more, a run's plots do not need; nothing to close)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    return fig


def _param(results, name, default=None):
    sc = results.scenario
    return sc.parameters.get(name, default) if sc is not None else default


def _fmu_names(results) -> set[str]:
    sc = results.scenario
    return {u.fmu.stem for u in sc.units.values()} if sc is not None else set()


def is_open_loop(results) -> bool:
    sc = results.scenario
    return bool(sc is not None and sc.metrics.get("kind") == "open_loop")


def _num(x) -> str:
    return f"{float(x):g}"


def title_of(results) -> str:
    """The thesis-style caption of a run, e.g. ``100 FT DEPTH CHANGE, 11 KN``."""
    sc = results.scenario
    kn = _param(results, "speed_kn")
    speed = f"{_num(kn)} KN" if kn is not None else ""
    if is_open_loop(results):
        amp = _param(results, "amplitude_deg")
        if amp is not None:
            plane = "STERN PLANES" if _param(results, "plane", "stern") == "stern" else "FAIRWATER PLANES"
            what = f"{plane} {_num(amp)} DEG SIN({_num(_param(results, 'omega_rad_s'))} T)"
        else:
            what = f"INITIAL PITCH {_num(_param(results, 'initial_pitch_deg', 0.0))} DEG"
        return f"OPEN LOOP, {what}, {speed}: NON-LINEAR AND LINEAR MODEL"
    parts = []
    change = float(_param(results, "depth_change_ft", 0.0) or 0.0)
    rudder = float(_param(results, "rudder_deg", 0.0) or 0.0)
    if rudder:
        turn = f"TURN, RUDDER {_num(rudder)} DEG"
        parts.append(f"{turn} DURING {_num(change)} FT DEPTH CHANGE" if change else turn)
    elif change:
        parts.append(f"{_num(change)} FT DEPTH CHANGE")
    else:
        parts.append("DEPTH KEEPING")
    parts.append(speed)
    weight = float(_param(results, "weight_error_lb", 0.0) or 0.0)
    trim = float(_param(results, "forward_trim_lb", 0.0) or 0.0)
    if weight:
        parts.append(f"{_num(abs(weight))} LB {'HEAVY' if weight > 0 else 'LIGHT'}")
    if trim:
        parts.append(f"{_num(abs(trim))} LB {'FORWARD' if trim > 0 else 'AFT'} TRIM")
    title = ", ".join(p for p in parts if p)
    if "TotalDecoupling" in _fmu_names(results):
        title = "TOTAL DECOUPLING\n" + title
    if sc is not None and sc.name.endswith("_thesis"):
        title += " (THESIS: PLANES UNLIMITED)"
    return title


def panels(results) -> list[Panel]:
    """The panels of a run, those whose signals were recorded."""
    have = lambda n: n in results
    out: list[Panel] = []
    if is_open_loop(results):
        nl, lin = results.scenario.metrics.get("plants", ["plant", "linear_plant"])
        pair = lambda var: [s for s in (Series(f"{nl}.{var}", "NON-LINEAR", "-", "k"),
                                        Series(f"{lin}.{var}", "LINEAR", "--", "tab:red")) if have(s.name)]
        out.append(Panel("depth", "DEPTH (FT)", pair("depth_ft"), invert_y=True))
        out.append(Panel("pitch", "PITCH (DEG)", pair("pitch_deg")))
        out.append(Panel("z_dot", "Z DOT (FT/S)", pair("z_dot_fps")))
        out.append(Panel("speed", "SPEED (KN)", [s for s in pair("speed_kn")[:1]]))
        planes = [s for s in (Series(f"{nl}.bow_plane_deg", "FAIRWATER (BOW)", "-", "k"),
                              Series(f"{nl}.stern_plane_deg", "STERN", "--", "tab:blue")) if have(s.name)]
        if planes and any(np.ptp(results[s.name]) > 0 for s in planes):
            out.append(Panel("planes", "PLANE DEFLECTIONS (DEG)", planes))
        return [p for p in out if p.series]
    d = CLOSED_LOOP_DEFAULTS
    depth = [Series(d["depth"], "DEPTH", "-", "k")]
    if have(d["ordered_depth"]):
        depth.append(Series(d["ordered_depth"], "ORDERED", ":", "0.4"))
    out.append(Panel("depth", AXIS_LABELS["depth"], [s for s in depth if have(s.name)], invert_y=True))
    out.append(Panel("pitch", AXIS_LABELS["pitch"], [s for s in [Series(d["pitch"], "PITCH")] if have(s.name)]))
    spec = results.scenario.metrics if results.scenario is not None else {}
    planes = [Series(signal_of_role(results, spec, "bow_plane") or d["bow_plane"], "FAIRWATER (BOW)", "-", "k"),
              Series(signal_of_role(results, spec, "stern_plane") or d["stern_plane"], "STERN", "--", "tab:blue")]
    rudder = next((n for n in RUDDER_SIGNALS if have(n)), None)
    if rudder is not None and np.any(results[rudder] != 0.0):
        planes.append(Series(rudder, "RUDDER", "-.", "tab:green"))
    out.append(_planes_panel(results, [s for s in planes if have(s.name)]))
    if have(d["speed"]) and np.ptp(results[d["speed"]]) > 1e-9:
        out.append(Panel("speed", AXIS_LABELS["speed"], [Series(d["speed"], "SPEED")]))
    if have("plant.x_ft") and have("plant.y_ft") and np.ptp(results["plant.y_ft"]) > 1.0:
        # a chart: the initial heading up the page, starboard to the right
        out.append(Panel("track", "X, NORTH (FT)", [Series("plant.x_ft", "TRACK")], x="plant.y_ft",
                         xlabel="Y, EAST (FT)", equal=True))
    return [p for p in out if p.series]


def _planes_panel(results, series: list[Series]) -> Panel:
    """The plane deflections.  Unclamped, the step order drives the bow plane to
    hundreds of degrees for about a second; the thesis's figures show the plateau
    that follows, so the axis is scaled to the angles from
    :data:`master.metrics.PLANE_SETTLE_S` after the order on, and the peak is noted."""
    panel = Panel("planes", "PLANE DEFLECTIONS (DEG)", series)
    if not series:
        return panel
    order_time = float(results.scenario.metrics.get("order_time_s", 0.0)) if results.scenario else 0.0
    t = results.time
    settled = t >= order_time + PLANE_SETTLE_S
    if not settled.any():
        return panel
    lo = min(float(np.min(results[s.name][settled])) for s in series)
    hi = max(float(np.max(results[s.name][settled])) for s in series)
    peak_series = max(series, key=lambda s: float(np.max(np.abs(results[s.name]))))
    y = results[peak_series.name]
    i = int(np.argmax(np.abs(y)))
    span = max(hi - lo, 1.0)
    if y[i] > hi + 0.5 * span or y[i] < lo - 0.5 * span:
        panel.ylim = (lo - 0.15 * span, hi + 0.15 * span)
        panel.notes.append(f"{peak_series.label} PEAK {y[i]:.0f} DEG AT {t[i]:.1f} S (OFF SCALE)")
    return panel


def _style(ax) -> None:
    """The look of every axes (tick labels, grid): kept by a reused sheet's axes."""
    ax.tick_params(labelsize=7)
    ax.grid(True, lw=0.4, color="0.8")


#: the colour of the specification bands and lines (the rudder is green)
GUIDE_COLOR = "tab:purple"


def _draw_guides(ax, panel: Panel) -> list[tuple[Guide, list]]:
    """Draw the panel's guides; returns each with its artists."""
    drawn = []
    for g in panel.guides:
        if g.dashed:
            artists = [ax.plot(g.time, g.upper, "--", color=GUIDE_COLOR, lw=0.9, label=g.label)[0],
                       ax.plot(g.time, g.lower, "--", color=GUIDE_COLOR, lw=0.9, label="_nolegend_")[0]]
        else:
            artists = [ax.fill_between(g.time, g.lower, g.upper, color=GUIDE_COLOR, alpha=0.15, lw=0,
                                       label=g.label)]
        drawn.append((g, artists))
    return drawn


def _on_scale(ax, guide: Guide) -> bool:
    """Whether any of ``guide`` shows within the y limits of ``ax`` (final): a dashed
    guide's lines, a band's area."""
    lo, hi = sorted(ax.get_ylim())
    if guide.dashed:
        return bool(any(np.any((y >= lo) & (y <= hi)) for y in (guide.lower, guide.upper)))
    top, bottom = np.maximum(guide.lower, guide.upper), np.minimum(guide.lower, guide.upper)
    return bool(np.any((top >= lo) & (bottom <= hi)))


#: the corners a sheet's legend may take, in order of preference, and the share of the
#: axes (width, height) a legend of a few entries covers there (when no legend is drawn
#: to measure)
CORNERS = ("upper right", "upper left", "lower left", "lower right")
LEGEND_BOX = (0.42, 0.34)
#: at most this many points of each line are looked at to place the legend
LEGEND_SAMPLES = 600
#: the most of a panel's height given to room for its legend above the lines, when
#: every corner of the lines' own limits holds some of them
LEGEND_HEADROOM_MAX = 0.45


def _legend_box(ax) -> tuple[float, float]:
    """The share of ``ax`` (width, height) its legend covers, its pad to the axes included."""
    legend = ax.get_legend()
    if legend is None:
        return LEGEND_BOX
    renderer = ax.get_figure().canvas.get_renderer()
    box, frame = legend.get_window_extent(renderer), ax.get_window_extent(renderer)
    pad = legend.borderaxespad * legend.prop.get_size_in_points() * ax.get_figure().dpi / 72.0
    return (min(1.0, (box.width + pad) / frame.width), min(1.0, (box.height + pad) / frame.height))


def _corner_points(ax, results, panel: Panel) -> tuple[np.ndarray, np.ndarray]:
    """A sample of the points of the panel's lines and shown bands, in axes fractions."""
    x0, x1 = ax.get_xlim()
    y0, y1 = ax.get_ylim()
    fx, fy = [], []
    t = results.time if panel.x is None else results[panel.x]
    take = np.unique(np.linspace(0, t.size - 1, min(t.size, LEGEND_SAMPLES)).astype(int)) if t.size else []
    curves = [(t[take], results[s.name][take]) if s.data is None else s.data for s in panel.series]
    curves += [(g.time, y) for g in panel.guides for y in (g.lower, g.upper)]
    for xs, ys in curves:
        fx.append((np.asarray(xs, float) - x0) / ((x1 - x0) or 1.0))
        fy.append((np.asarray(ys, float) - y0) / ((y1 - y0) or 1.0))
    if not fx:
        return np.zeros(0), np.zeros(0)
    return np.concatenate(fx), np.concatenate(fy)


def _covered(fx: np.ndarray, fy: np.ndarray, corner: str, box: tuple[float, float]) -> int:
    w, h = box
    in_x = fx >= 1.0 - w if "right" in corner else fx <= w
    in_y = fy >= 1.0 - h if "upper" in corner else fy <= h
    return int(np.count_nonzero(in_x & in_y & (fx >= 0) & (fx <= 1) & (fy >= 0) & (fy <= 1)))


def _corners(panel: Panel) -> tuple[str, ...]:
    """The corners open to a legend: the upper ones when notes take the bottom."""
    return tuple(c for c in CORNERS if "upper" in c) if panel.notes else CORNERS


def legend_corner(ax, results, panel: Panel) -> str:
    """The corner of ``ax`` (its limits final) whose legend-sized box (the legend's
    own, if drawn) holds the fewest points of the panel's lines and bands, never a
    corner the notes take: matplotlib's ``loc="best"`` in effect, from a sample of
    each line instead of every vertex (``best`` over 40 000-point lines costs more
    than drawing them)."""
    fx, fy = _corner_points(ax, results, panel)
    box = _legend_box(ax)
    return min(_corners(panel), key=lambda corner: _covered(fx, fy, corner, box))


def _make_legend_room(ax, results, panel: Panel) -> None:
    """When every open corner of ``ax`` holds some of the lines, raise the top of
    the axes so that the legend's height above the lines is free (the y limits
    widened, not the lines moved)."""
    fx, fy = _corner_points(ax, results, panel)
    box = _legend_box(ax)
    if min(_covered(fx, fy, corner, box) for corner in _corners(panel)) == 0:
        return
    h = min(LEGEND_HEADROOM_MAX, box[1] + 0.02)
    bottom, top = ax.get_ylim()          # (bottom, top) as drawn: inverted for depth
    ax.set_ylim(bottom, bottom + (top - bottom) / (1.0 - h))


def _draw(ax, results, panel: Panel, styled: bool = False, outside: bool = False) -> None:
    """Draw ``panel`` on ``ax``: a fresh axes, or one :func:`_reset` left empty
    (``styled``: :func:`_style` already applied); the legend right of the axes
    (``outside``) or where it covers the fewest lines."""
    x = results.time if panel.x is None else results[panel.x]
    drawn = _draw_guides(ax, panel)
    for s in panel.series:
        xs, ys = s.data if s.data is not None else (x, results[s.name])
        ax.plot(xs, ys, s.style, color=s.color, lw=1.2, label=s.label)
    ax.set_xlabel(panel.xlabel, fontsize=8)
    ax.set_ylabel(panel.ylabel, fontsize=8)
    if not styled:
        _style(ax)
    if panel.x is None and results.time.size:
        ax.set_xlim(results.time[0], results.time[-1])
    if panel.ylim is not None:
        ax.set_ylim(*panel.ylim)
    if panel.invert_y:
        ax.invert_yaxis()
    for k, note in enumerate(panel.notes):
        ax.text(0.99, 0.03 + 0.08 * k, note, transform=ax.transAxes, ha="right", va="bottom", fontsize=7)
    if panel.equal:
        ax.set_aspect("equal", adjustable="datalim")
    shown = 0
    for guide, artists in drawn:   # a band beyond the limits is not listed: it is not there to see
        if _on_scale(ax, guide):
            shown += 1
        else:
            for artist in artists:
                artist.set_label("_nolegend_")
    if len(panel.series) + shown > 1:
        if outside:
            ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False, borderaxespad=0.0)
        else:
            legend = ax.legend(fontsize=7, loc=CORNERS[0], frameon=True, framealpha=0.85, edgecolor="0.8")
            _make_legend_room(ax, results, panel)
            legend.set_loc(legend_corner(ax, results, panel))


#: a run's PNG: fixed margins (in) for the tick and axis labels and the title's lines
RUN_LEFT_IN, RUN_BOTTOM_IN, RUN_TOP_IN, RUN_TITLE_LINE_IN, RUN_RIGHT_IN = 0.8, 0.55, 0.25, 0.17, 0.2


def _run_layout(fig, ax, title_lines: int) -> None:
    """The margins of a run's PNG, in inches, the right one as wide as the legend
    beside the axes (measured, not drawn): ``tight_layout`` drew each figure once
    more to find them, a tenth of a second a PNG."""
    w, h = fig.get_size_inches()
    right = RUN_RIGHT_IN
    legend = ax.get_legend()
    if legend is not None:
        right += legend.get_window_extent(fig.canvas.get_renderer()).width / fig.dpi + 0.01 * w
    top = RUN_TOP_IN + RUN_TITLE_LINE_IN * title_lines
    fig.subplots_adjust(left=RUN_LEFT_IN / w, right=1.0 - right / w, bottom=RUN_BOTTOM_IN / h, top=1.0 - top / h)


def plot_results(results, out_dir, title: str | None = None, *, reference=None,
                 guides: Sequence[Guide] | None = None) -> list[Path]:
    """Write one PNG per quantity of ``results`` into ``out_dir`` (``depth.png``,
    ``pitch.png``, ``planes.png``, ``speed.png``, ``track.png`` for turns; for the
    open-loop runs both plants on each), at :data:`DPI`, the legend right of the
    axes; with ``reference`` (the monolithic reference's results) its signals
    overlaid, with ``guides`` the specification bands; returns the paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    title = title or title_of(results)
    paths = []
    for panel in with_reference(with_guides(panels(results), guides), reference):
        fig = _figure((8.4, 4.2) if not panel.equal else (7.4, 6.0))
        ax = fig.subplots()
        _draw(ax, results, panel, outside=True)
        ax.set_title(title, fontsize=9)
        _run_layout(fig, ax, title.count("\n") + 1)
        path = out / f"{panel.key}.png"
        fig.savefig(path, dpi=DPI, pil_kwargs={"compress_level": PNG_COMPRESS_LEVEL})
        paths.append(path)
    kind = results.scenario.metrics.get("kind") if results.scenario else None
    if kind in ("turning_circle", "zigzag") and results.status == "ok":
        paths.append(plot_manoeuvre(results, manoeuvre_metrics(results, results.scenario.metrics, kind), kind, out))
    elif kind == "jammed_stern_plane" and results.time.size > 1:   # also a run that ended at the plant's limits
        paths.append(plot_jam(results, manoeuvre_metrics(results, results.scenario.metrics, kind), out))
    return paths


# -- the overview sheet -----------------------------------------------------------------------
# ``report`` draws one sheet per run (136 of them, in a few worker processes).  Making a
# figure, its axes and their ticks, ``tight_layout`` and matplotlib's placing of the axis
# labels (which lays every tick out a second time) cost more than the drawing itself.  So
# each process keeps one sheet per grid shape and redraws it: the axes keep their ticks
# and style, lose their lines, texts and legend and get the next run's; the margins are
# fixed in inches (room for every run of the report); the axis labels are placed where
# matplotlib would place them, computed from the tick strings.  Should a run's labels not
# fit the margins after all, its sheet falls back to ``tight_layout`` (drawn twice).
# The sheets are module state: not for concurrent use from several threads.

#: the sheet: width, height per row of panels and for the title (in)
SHEET_WIDTH_IN = 10.0
ROW_HEIGHT_IN = 2.9
TITLE_HEIGHT_IN = 0.6
#: fixed margins and gaps between the panels (in), for the tick and axis labels
LEFT_IN, RIGHT_IN, BOTTOM_IN = 0.80, 0.25, 0.55
COLUMN_GAP_IN, ROW_GAP_IN = 0.85, 0.66
#: the title's margin at the top: its first line and each further line (in)
TITLE_TOP_IN, TITLE_LINE_IN = 0.25, 0.2


@dataclass
class _Sheet:
    fig: object                   #: matplotlib Figure (Agg canvas)
    axes: list                    #: the Axes, row by row; an odd last one spans its row
    title: object                 #: the suptitle Text
    extents: dict = field(default_factory=dict)  #: tick label (width, height) in pt by axis and text


_SHEETS: dict[tuple[int, int, int], _Sheet] = {}


def _sheet(rows: int, cols: int, n: int) -> _Sheet:
    """The process's sheet of ``n`` panels in ``rows`` x ``cols`` (made on first use):
    an odd last panel takes the whole of its row (no empty panel beside it)."""
    sheet = _SHEETS.get((rows, cols, n))
    if sheet is None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        fig = Figure(figsize=(SHEET_WIDTH_IN, ROW_HEIGHT_IN * rows + TITLE_HEIGHT_IN), dpi=SHEET_DPI)
        FigureCanvasAgg(fig)
        grid = fig.add_gridspec(rows, cols)
        axes = [fig.add_subplot(grid[k // cols, k % cols]) for k in range(n - n % cols if cols > 1 else n)]
        if cols > 1 and n % cols:
            axes.append(fig.add_subplot(grid[rows - 1, :]))
        for ax in axes:
            _style(ax)
        sheet = _SHEETS[(rows, cols, n)] = _Sheet(fig, axes, fig.suptitle("", fontsize=10))
    return sheet


def _layout(fig, rows: int, cols: int, title_lines: int) -> None:
    """The fixed margins (in inches) as the figure's subplot parameters."""
    w, h = fig.get_size_inches()
    top = TITLE_TOP_IN + TITLE_LINE_IN * title_lines
    aw = (w - LEFT_IN - RIGHT_IN - COLUMN_GAP_IN * (cols - 1)) / cols
    ah = (h - top - BOTTOM_IN - ROW_GAP_IN * (rows - 1)) / rows
    fig.subplots_adjust(left=LEFT_IN / w, right=1.0 - RIGHT_IN / w, bottom=BOTTOM_IN / h, top=1.0 - top / h,
                        wspace=COLUMN_GAP_IN / aw, hspace=ROW_GAP_IN / ah)


def _reset(ax) -> None:
    """Empty a reused axes back to a fresh one's state (its ticks and style kept)."""
    for artist in [*ax.lines, *ax.texts, *ax.collections]:
        artist.remove()
    if ax.get_legend() is not None:
        ax.get_legend().remove()
    ax.set_aspect("auto", adjustable="box")
    ax.xaxis.set_inverted(False)
    ax.yaxis.set_inverted(False)
    ax.relim()
    ax.set_autoscale_on(True)


def _place_axis_labels(ax, renderer, extents: dict) -> None:
    """Put the axis labels where matplotlib's automatic placement would: the y
    label ``labelpad`` left of the widest tick label shown, the x label below the
    tick labels; from the tick strings and their sizes (cached in ``extents``)
    instead of a layout of the ticks at draw time.  Call with the limits final."""
    from matplotlib.transforms import ScaledTranslation
    fig = ax.get_figure()
    for axis in (ax.xaxis, ax.yaxis):
        lo, hi = sorted(axis.get_view_interval())
        tol = 1e-10 * max(hi - lo, abs(lo), abs(hi), 1e-300)
        locs = [v for v in axis.get_majorticklocs() if lo - tol <= v <= hi + tol]
        tick = axis.get_major_ticks(max(len(locs), 1))[0]
        sizes = []
        for text in axis.get_major_formatter().format_ticks(locs) if locs else []:
            key = (axis.axis_name, text)
            if key not in extents:
                probe = tick.label1
                shown = probe.get_text()
                probe.set_text(text)
                bb = probe.get_window_extent(renderer)
                probe.set_text(shown)
                extents[key] = (bb.width * 72.0 / fig.dpi, bb.height * 72.0 / fig.dpi)
            sizes.append(extents[key])
        pad = tick.get_pad() + tick.get_tick_padding()  # pt from the spine to the tick label
        if axis is ax.yaxis:
            gap = (pad + max(w for w, _ in sizes) if sizes else 0.0) + axis.labelpad
            axis.set_label_coords(0.0, 0.5, transform=ax.transAxes
                                  + ScaledTranslation(-gap / 72.0, 0.0, fig.dpi_scale_trans))
        else:
            gap = (pad + max(h for _, h in sizes) if sizes else 0.0) + axis.labelpad
            axis.set_label_coords(0.5, 0.0, transform=ax.transAxes
                                  + ScaledTranslation(0.0, -gap / 72.0, fig.dpi_scale_trans))


def _fits(fig, used: dict, title) -> bool:
    """Whether the labels drawn last stay on the sheet and off the other panels.
    The axis labels lie beyond the tick labels, so checking the y labels against
    the left edge or the panel on the left, the x labels against the bottom edge
    or the panel below (with its offset text, ``1e3``), the title against the top
    row and the last x tick label against the right edge checks the tick labels too."""
    renderer = fig.canvas.get_renderer()
    width, height = fig.bbox.width, fig.bbox.height
    box = {rc: ax.get_position().transformed(fig.transFigure) for rc, ax in used.items()}
    extent = lambda text: text.get_window_extent(renderer)
    tol = 1.0  # px

    def top(rc):  # the panel's top, with its y offset text
        off = used[rc].yaxis.offsetText
        return max(box[rc].y1, extent(off).y1) if off.get_text() else box[rc].y1

    for (r, c), ax in used.items():
        left = box[(r, c - 1)].x1 if (r, c - 1) in box else 0.0
        below = (r + 1, c) if (r + 1, c) in box else (r + 1, 0)   # (r + 1, 0): a panel spanning the row
        floor = top(below) if below in box else 0.0
        if extent(ax.yaxis.label).x0 < left - tol or extent(ax.xaxis.label).y0 < floor - tol:
            return False
        if r == 0 and (extent(title).y0 < top((r, c)) - tol or top((r, c)) > height + tol):
            return False
        xaxis = ax.xaxis
        lo, hi = sorted(xaxis.get_view_interval())
        shown = [t for t, loc in zip(xaxis.get_major_ticks(), xaxis.get_majorticklocs()) if lo <= loc <= hi]
        right = [extent(t.label1).x1 for t in shown[-1:]]
        if xaxis.offsetText.get_text():
            right.append(extent(xaxis.offsetText).x1)
        if right and max(right) > width + tol:
            return False
    return extent(title).y1 <= height + tol


def _overview(results, path, title: str | None = None, guides: Sequence[Guide] | None = None):
    """:func:`plot_overview`, also returning the sheet's Figure (reused: valid
    until the next call)."""
    ps = with_guides(panels(results), guides)
    n = len(ps)
    cols = 2 if n > 1 else 1
    rows = (n + cols - 1) // cols
    sheet = _sheet(rows, cols, n)
    fig = sheet.fig
    text = title or title_of(results)
    sheet.title.set_text(text)
    _layout(fig, rows, cols, text.count("\n") + 1)   # first: the legends are placed in the final axes
    used = {}
    for k, ax in enumerate(sheet.axes):
        _reset(ax)
        _draw(ax, results, ps[k], styled=True)
        used[divmod(k, cols)] = ax
    renderer = fig.canvas.get_renderer()
    for (r, c), ax in used.items():
        if ps[r * cols + c].equal:
            ax.apply_aspect()          # the limits the drawing will use
        _place_axis_labels(ax, renderer, sheet.extents)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=SHEET_DPI, pil_kwargs={"compress_level": PNG_COMPRESS_LEVEL})
    if not _fits(fig, used, sheet.title):
        fig.tight_layout()
        fig.savefig(path, dpi=SHEET_DPI, pil_kwargs={"compress_level": PNG_COMPRESS_LEVEL})
    return path, fig


def plot_overview(results, path, title: str | None = None, guides: Sequence[Guide] | None = None) -> Path:
    """All panels of a run on one sheet (one PNG per run, for the report), with
    ``guides`` (specification bands) on their panels.  The sheet's figure is kept
    for the next call of the same grid shape (see above)."""
    return _overview(results, path, title, guides)[0]


__all__: Sequence[str] = ("plot_results", "plot_overview", "panels", "title_of", "Guide", "Series", "Panel",
                          "with_guides", "with_reference", "DPI", "SHEET_DPI")
