"""Metrics of the standard manoeuvres naval architects judge a submarine by.

Plain numpy on recorded time series (no FMI, no files): the turning circle
(IMO MSC.137(76), ISO 13643), the horizontal and vertical zig-zags (ISO 13643's
overshoot manoeuvres) and the jammed-stern-plane recovery.  Signs are the plant's:
pitch + bow up, depth + down, rudder + to port (yaw decreasing), stern plane + dive.
Distances and angles are magnitudes unless a name ends in ``_signed``.
"""
from __future__ import annotations

import math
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


def plot_manoeuvre(results, metrics: Mapping[str, Any], kind: str, out_dir, dpi: int = 150):
    """``manoeuvre.png``: for a turning circle the track (x-y, equal axes) with the
    advance, transfer and tactical diameter marked; for a zig-zag the response and the
    surface command with the triggers and reversals.  Returns the path."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from pathlib import Path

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
    title = results.scenario.name if results.scenario else kind
    fig.suptitle(title.replace("_", " "), fontsize=10)
    fig.tight_layout()
    path = Path(out_dir) / "manoeuvre.png"
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path
