"""Metrics of the standard manoeuvres naval architects judge a submarine by.

Plain numpy on recorded time series (no FMI, no files): the turning circle
(IMO MSC.137(76), ISO 13643), the horizontal and vertical zig-zags (ISO 13643's
overshoot manoeuvres) and the jammed-stern-plane recovery.  Signs are the plant's:
pitch + bow up, depth + down, rudder + to port (yaw decreasing), stern plane + dive.
Distances and angles are magnitudes unless a name ends in ``_signed``.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

Metrics = dict[str, Any]


def _f(x) -> float | None:
    return None if x is None or not np.isfinite(x) else float(x)


def _crossing_time(t: np.ndarray, x: np.ndarray, level: float) -> tuple[float, int] | None:
    """The first time ``x`` reaches ``level`` from below (linear interpolation) and the
    index of the sample at or after it; None if it never does."""
    above = np.nonzero(x >= level)[0]
    if above.size == 0:
        return None
    k = int(above[0])
    if k == 0:
        return float(t[0]), 0
    x0, x1 = x[k - 1], x[k]
    frac = (level - x0) / (x1 - x0) if x1 != x0 else 1.0
    return float(t[k - 1] + frac * (t[k] - t[k - 1])), k


def _interp_at(t: np.ndarray, y: np.ndarray, time: float) -> float:
    return float(np.interp(time, t, y))


def fit_circle(x: np.ndarray, y: np.ndarray) -> tuple[float, float, float]:
    """Least-squares circle through points (Kasa's algebraic fit, then the radius as
    the mean distance to the centre): ``(xc, yc, radius)``."""
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    xm, ym = x.mean(), y.mean()
    u, v = x - xm, y - ym
    a = np.array([[np.sum(u * u), np.sum(u * v)], [np.sum(u * v), np.sum(v * v)]])
    b = 0.5 * np.array([np.sum(u ** 3 + u * v * v), np.sum(v ** 3 + v * u * u)])
    uc, vc = np.linalg.solve(a, b)
    xc, yc = xm + uc, ym + vc
    radius = float(np.mean(np.hypot(x - xc, y - yc)))
    return float(xc), float(yc), radius


def turning_circle_metrics(t, x_ft, y_ft, yaw_deg, *, order_time_s: float, speed_kn=None, roll_deg=None,
                           pitch_deg=None, depth_ft=None, yaw_rate_deg_s=None) -> tuple[Metrics, list[str]]:
    """Turning-circle figures from a run whose rudder was ordered at ``order_time_s``.

    Distances are from the position at the order, along (advance) and across
    (transfer, tactical diameter) the original course, interpolated at the exact
    heading change; the steady turn is a least-squares circle fitted to the track
    between 360 and 540 deg of heading change (or to the last 180 deg reached, then
    flagged in ``steady_window``).  Returns ``(metrics, notes)``: a metric whose heading
    change is never reached is None, and a note says why.
    """
    t = np.asarray(t, float)
    x, y, yaw = (np.asarray(a, float) for a in (x_ft, y_ft, yaw_deg))
    notes: list[str] = []
    k0 = int(np.searchsorted(t, order_time_s))
    t, x, y, yaw = t[k0:], x[k0:], y[k0:], yaw[k0:]
    if t.size < 3:
        raise ValueError(f"no samples after the rudder order at {order_time_s} s")
    psi0 = math.radians(yaw[0])
    along = np.array([math.cos(psi0), math.sin(psi0)])
    across = np.array([-math.sin(psi0), math.cos(psi0)])
    dx, dy = x - x[0], y - y[0]
    a_dist = dx * along[0] + dy * along[1]
    c_dist = dx * across[0] + dy * across[1]
    change = np.abs(yaw - yaw[0])   # yaw is continuous (not wrapped) in the plant's output
    direction = "port" if yaw[min(len(yaw) - 1, np.argmax(change))] < yaw[0] else "starboard"
    out: Metrics = {"turn_direction": direction}
    for deg, name in ((90.0, "90"), (180.0, "180")):
        hit = _crossing_time(t, change, deg)
        if hit is None:
            notes.append(f"the heading never changed by {deg:g} deg (largest change {change.max():.1f} deg)")
            out[f"time_to_{name}_deg_s"] = None
            if deg == 90.0:
                out["advance_ft"] = out["transfer_ft"] = None
            else:
                out["tactical_diameter_ft"] = None
            continue
        when, _ = hit
        out[f"time_to_{name}_deg_s"] = when - order_time_s
        if deg == 90.0:
            out["advance_ft"] = abs(_interp_at(t, a_dist, when))
            out["transfer_ft"] = abs(_interp_at(t, c_dist, when))
        else:
            out["tactical_diameter_ft"] = abs(_interp_at(t, c_dist, when))
    top = change.max()
    if top >= 540.0:
        lo, hi, window = 360.0, 540.0, "360-540 deg"
    elif top >= 180.0:
        lo, hi = top - 180.0, top
        window = f"last 180 deg reached ({lo:.0f}-{hi:.0f} deg): the run ended before 540 deg"
        notes.append(f"steady turn fitted to {window}")
    else:
        lo = hi = None
        window = None
        notes.append(f"no steady turn: the heading changed by {top:.1f} deg, less than 180")
    out["steady_window"] = window
    keys = ("steady_turning_diameter_ft", "steady_speed_kn", "steady_yaw_rate_deg_s", "steady_roll_deg")
    if lo is None:
        out.update({k: None for k in keys})
    else:
        sel = (change >= lo) & (change <= hi)
        _, _, radius = fit_circle(x[sel], y[sel])
        out["steady_turning_diameter_ft"] = 2.0 * radius
        out["steady_speed_kn"] = _f(np.mean(np.asarray(speed_kn, float)[k0:][sel])) if speed_kn is not None else None
        if yaw_rate_deg_s is not None:
            out["steady_yaw_rate_deg_s"] = _f(np.mean(np.abs(np.asarray(yaw_rate_deg_s, float)[k0:][sel])))
        else:
            ts = t[sel]
            out["steady_yaw_rate_deg_s"] = _f(abs(np.polyfit(ts, yaw[sel], 1)[0])) if ts.size > 1 else None
        out["steady_roll_deg"] = _f(np.mean(np.abs(np.asarray(roll_deg, float)[k0:][sel]))) if roll_deg is not None else None
    out["max_roll_deg"] = _f(np.max(np.abs(np.asarray(roll_deg, float)[k0:]))) if roll_deg is not None else None
    out["max_pitch_deg"] = _f(np.max(np.abs(np.asarray(pitch_deg, float)[k0:]))) if pitch_deg is not None else None
    if depth_ft is not None:
        d = np.asarray(depth_ft, float)[k0:]
        out["max_depth_deviation_ft"] = _f(np.max(np.abs(d - d[0])))
    else:
        out["max_depth_deviation_ft"] = None
    return out, notes


def reversal_times(t, response, *, first_execute_s: float, trigger: float, first_sign: float,
                   count: int = 4) -> list[float]:
    """Times of the zig-zag's reversals: the response (yaw or pitch change from the
    first execute, signed so that the first command drives it towards
    ``first_sign * trigger``) reaches the trigger on alternate sides."""
    t = np.asarray(t, float)
    r = np.asarray(response, float)
    times: list[float] = []
    side = first_sign
    k = int(np.searchsorted(t, first_execute_s))
    while len(times) < count:
        seg = side * r[k:]
        hit = _crossing_time(t[k:], seg, trigger)
        if hit is None:
            break
        when, kk = hit
        times.append(when)
        k += max(kk, 1)
        side = -side
    return times


def zigzag_metrics(t, response, *, first_execute_s: float, trigger: float, first_sign: float,
                   name: str) -> tuple[Metrics, list[str]]:
    """Overshoot-manoeuvre figures: ``time_to_first_reversal_s`` (first to second
    execute), ``first_overshoot_<name>`` and ``second_overshoot_<name>`` (how far the
    response goes beyond the trigger after the first and second reversals, magnitudes),
    ``period_s`` (first reversal to third).  ``response`` is the yaw (or pitch) change
    from its value at the first execute, deg."""
    t = np.asarray(t, float)
    r = np.asarray(response, float)
    notes: list[str] = []
    rev = reversal_times(t, r, first_execute_s=first_execute_s, trigger=trigger, first_sign=first_sign)
    out: Metrics = {"time_to_first_reversal_s": _f(rev[0] - first_execute_s) if rev else None}
    for i, label in ((0, "first"), (1, "second")):
        key = f"{label}_overshoot_{name}"
        if len(rev) <= i:
            notes.append(f"no {label} reversal: the response never reached the trigger {trigger:g}")
            out[key] = None
            continue
        end = rev[i + 1] if len(rev) > i + 1 else t[-1]
        sel = (t >= rev[i]) & (t <= end)
        side = first_sign if i % 2 == 0 else -first_sign
        out[key] = _f(np.max(side * r[sel]) - trigger)
    out["period_s"] = _f(rev[2] - rev[0]) if len(rev) >= 3 else None
    if len(rev) < 3:
        notes.append("no period: fewer than three reversals")
    out["reversal_times_s"] = rev
    return out, notes


#: what the plant's ModelError says when the boat leaves what it can represent
#: (subpilot.plant.SixDofPlant._check; tests/master/test_jam.py holds the two together)
PLANT_LIMIT_MARKERS = ("Euler-angle singularity", "forward speed <= 0")


def plant_limit_reached(status: str, message: str) -> bool:
    """Whether a run ended because the plant reached its limits (pitch 85 deg, or
    forward speed 0), not by an error of the command or a bug."""
    return status == "failed" and any(marker in (message or "") for marker in PLANT_LIMIT_MARKERS)


def jam_metrics(t, depth_ft, pitch_deg, z_dot_fps, *, jam_time_s: float) -> tuple[Metrics, list[str]]:
    """Figures of a jammed-stern-plane run (the jam at ``jam_time_s``):

    * ``max_depth_excursion_ft``: the deepest point below the depth at the start (0 if
      the boat never went below it), ft;
    * ``max_pitch_deg``: the largest ``|pitch|`` from the jam on, deg;
    * ``time_to_arrest_s``: from the jam to the first time, after the boat has begun
      to sink (depth rate > 0), that the depth rate is back to zero (interpolated), s;
      0 if it never sank after the jam; None if it is still sinking at the end (a
      note says so);
    * ``depth_at_arrest_ft``: the depth below the start at that time, ft."""
    t = np.asarray(t, float)
    depth = np.asarray(depth_ft, float)
    pitch = np.asarray(pitch_deg, float)
    rate = np.asarray(z_dot_fps, float)
    notes: list[str] = []
    after = t >= jam_time_s - 1e-9
    out: Metrics = {"max_depth_excursion_ft": float(max(np.max(depth - depth[0]), 0.0)),
                    "max_pitch_deg": float(np.max(np.abs(pitch[after]))) if after.any() else None,
                    "time_to_arrest_s": None, "depth_at_arrest_ft": None}
    k0 = int(np.searchsorted(t, jam_time_s - 1e-9))
    sinking = np.nonzero(rate[k0:] > 0.0)[0]
    if sinking.size == 0:   # never sank: the depth rate was never above zero after the jam
        notes.append("time_to_arrest_s: 0, the boat never sank after the jam")
        out["time_to_arrest_s"], out["depth_at_arrest_ft"] = 0.0, float(depth[k0] - depth[0])
        return out, notes
    ks = k0 + int(sinking[0])
    hit = _crossing_time(t[ks:], -rate[ks:], 0.0)
    if hit is None:
        notes.append(f"time_to_arrest_s: the boat was still sinking at the end (t = {t[-1]:g} s)")
        return out, notes
    when, _ = hit
    out["time_to_arrest_s"] = when - jam_time_s
    out["depth_at_arrest_ft"] = _interp_at(t, depth, when) - float(depth[0])
    return out, notes


def _save_manoeuvre(fig, results, kind: str, out_dir, dpi: int) -> Path:
    """Title ``fig`` with the scenario's name (``kind`` without one), write it as
    ``out_dir/manoeuvre.png`` and close it."""
    import matplotlib.pyplot as plt
    title = results.scenario.name if results.scenario else kind
    fig.suptitle(title.replace("_", " "), fontsize=10)
    fig.tight_layout()
    path = Path(out_dir) / "manoeuvre.png"
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def plot_manoeuvre(results, metrics: Mapping[str, Any], kind: str, out_dir, dpi: int = 150):
    """``manoeuvre.png``: for a turning circle the track (x-y, equal axes) with the
    advance, transfer and tactical diameter marked; for a zig-zag the response and the
    surface command with the triggers and reversals.  Returns the path."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    spec = results.scenario.metrics if results.scenario else {}
    t = results.time
    fig, axes = plt.subplots(1, 2, figsize=(11.0, 5.0), gridspec_kw={"width_ratios": [1.1, 1.0]})
    if kind == "turning_circle":
        x, y, yaw = (np.asarray(results[spec.get(k, d)], float) for k, d in
                     (("x", "plant.x_ft"), ("y", "plant.y_ft"), ("yaw", "plant.yaw_deg")))
        ax = axes[0]
        ax.plot(y, x, color="k", lw=1.0)
        k0 = int(np.searchsorted(t, float(spec.get("order_time_s", 0.0))))
        ax.plot([y[k0]], [x[k0]], "o", color="tab:blue", label="rudder order")
        change = np.abs(yaw - yaw[k0])
        for deg, label in ((90.0, "90 deg: advance, transfer"), (180.0, "180 deg: tactical diameter")):
            hit = _crossing_time(t[k0:], change[k0:], deg)
            if hit is not None:
                when, _ = hit
                px, py = np.interp(when, t, x), np.interp(when, t, y)
                ax.plot([py], [px], "s", label=label)
                ax.plot([y[k0], py], [px, px], ":", color="grey", lw=0.8)
                ax.plot([y[k0], y[k0]], [x[k0], px], ":", color="grey", lw=0.8)
        text = "\n".join(f"{name} {metrics.get(key):.0f} ft" for name, key in
                         (("advance", "advance_ft"), ("transfer", "transfer_ft"),
                          ("tactical diameter", "tactical_diameter_ft"),
                          ("steady diameter", "steady_turning_diameter_ft")) if metrics.get(key) is not None)
        ax.text(0.02, 0.02, text, transform=ax.transAxes, fontsize=8, va="bottom")
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("y, east (ft)")
        ax.set_ylabel("x, north (ft)")
        ax.legend(fontsize=7, loc="upper right")
        ax2 = axes[1]
        ax2.plot(t, yaw - yaw[k0], label="heading change (deg)")
        for key, label in (("roll", "roll (deg)"), ("pitch", "pitch (deg)"), ("speed", "speed (kn)")):
            name = spec.get(key, {"roll": "plant.roll_deg", "pitch": "plant.pitch_deg", "speed": "plant.speed_kn"}[key])
            if name in results:
                ax2.plot(t, results[name], label=label, lw=0.9)
        ax2.set_xlabel("time (s)")
    else:
        response = np.asarray(results[spec["response"]], float)
        execute = float(spec["execute_time_s"])
        k0 = int(np.searchsorted(t, execute))
        ax = axes[0]
        ax.plot(t, response - response[k0], color="k", lw=1.0, label=f"{spec['response_name']} change")
        trig = float(spec["trigger_deg"])
        for level in (trig, -trig):
            ax.axhline(level, color="grey", ls="--", lw=0.8)
        for r in metrics.get("reversal_times_s") or []:
            ax.axvline(r, color="tab:red", ls=":", lw=0.8)
        ax.set_xlabel("time (s)")
        ax.set_ylabel("deg")
        ax.legend(fontsize=7, loc="upper right")
        ax2 = axes[1]
        for name in results.names:
            if name.endswith("command_deg") or name.endswith("plane_deg") or name.endswith("rudder_deg"):
                if name.startswith("actuators.") or name.startswith("zigzag."):
                    ax2.plot(t, results[name], label=name, lw=0.9)
        ax2.set_xlabel("time (s)")
        ax2.set_ylabel("deg")
    ax2.legend(fontsize=7, loc="best")
    for a in axes:
        a.grid(True, lw=0.3)
    return _save_manoeuvre(fig, results, kind, out_dir, dpi)


def plot_jam(results, metrics: Mapping[str, Any], out_dir, dpi: int = 150):
    """``manoeuvre.png`` of a jammed-stern-plane run: depth below the start (the
    deepest point and the arrest marked, the end at the plant's limits if reached)
    beside pitch, planes and speed, the jam and the recovery marked.  Returns the path."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    spec = results.scenario.metrics if results.scenario else {}
    t = results.time
    depth = np.asarray(results[spec.get("depth", "plant.depth_ft")], float)
    jam = float(spec["execute_time_s"])
    fig, axes = plt.subplots(1, 2, figsize=(11.0, 5.0))
    ax = axes[0]
    ax.plot(t, depth - depth[0], color="k", lw=1.0, label="depth below the start (ft)")
    k = int(np.argmax(depth))
    ax.plot([t[k]], [depth[k] - depth[0]], "v", color="tab:red",
            label=f"deepest: {metrics.get('max_depth_excursion_ft') or 0.0:.0f} ft")
    if metrics.get("time_to_arrest_s") is not None:
        ax.axvline(jam + metrics["time_to_arrest_s"], color="tab:green", ls=":", lw=1.0,
                   label=f"arrested {metrics['time_to_arrest_s']:.0f} s after the jam")
    if metrics.get("unrecovered"):
        ax.plot([t[-1]], [depth[-1] - depth[0]], "x", color="k", ms=10, mew=2,
                label=f"unrecovered: the plant's limit at {t[-1]:.0f} s")
    ax.invert_yaxis()
    ax.set_ylabel("ft (down)")
    ax2 = axes[1]
    names = [(spec.get("pitch", "plant.pitch_deg"), "pitch (deg)"), (spec.get("stern_plane", "plant.stern_plane_deg"),
             "stern plane (deg, + dive)"), (spec.get("bow_plane", "actuators.bow_plane_deg"), "bow plane (deg, + rise)"),
             ("plant.speed_kn", "speed (kn)")]
    for name, label in names:
        if name in results:
            ax2.plot(t, results[name], lw=0.9, label=label)
    params = results.scenario.parameters if results.scenario else {}
    recovery = jam + float(params["reaction_s"]) if params.get("recovery") and "reaction_s" in params else None
    for a in axes:
        a.axvline(jam, color="tab:red", ls="--", lw=0.8)            # the jam
        if recovery is not None:
            a.axvline(recovery, color="tab:blue", ls="--", lw=0.8)  # the recovery starts
        a.set_xlabel("time (s)  (red dashed: the jam; blue dashed: the recovery)")
        a.grid(True, lw=0.3)
        a.legend(fontsize=7, loc="best")
    return _save_manoeuvre(fig, results, "jammed_stern_plane", out_dir, dpi)
