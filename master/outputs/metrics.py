"""The figures of merit of the thesis's tables, measured from recorded signals.

Closed loop (section III design specifications, Tables 06-13 and section V),
measured from the order (the depth step at ``order_time_s``):

* ``depth_reached_s``: first time after the order at which the depth reaches the
  ordered depth, linearly interpolated between samples, less the order time; null
  without a depth change or if never reached;
* ``overshoot_ft``: largest excursion beyond the ordered depth after it is reached
  (0 if none); null without a depth change or if never reached;
* ``max_pitch_deg``: largest ``|pitch - ordered pitch|`` over the run;
* ``max_bow_plane_deg``: largest ``|bow plane angle|`` from 5 s after the order on;
* ``max_stern_plane_deg``: the same for the stern planes (as the thesis's tables quote);
* ``peak_bow_plane_deg``, ``peak_stern_plane_deg``: the same over the whole run;
* ``max_speed_loss_kn``: largest (command speed - speed), at least 0;
* ``max_depth_deviation_ft``: largest ``|depth - ordered depth(t)|`` over the run;
* ``final_yaw_deg``: heading change at the end, unwrapped, signed;
* ``final_pitch_error_deg``, ``final_depth_error_ft``: value minus order at the end.

Open loop (Tables 01-05: the non-linear and the linear plant on the same inputs):
``max_pitch_difference_deg``, ``max_z_dot_difference_fps``, ``max_depth_difference_ft``
(largest ``|non-linear - linear|`` over the run) and ``max_speed_difference_kn`` (the
non-linear plant's largest ``|speed - command speed|``).
"""
from __future__ import annotations

import math
from typing import Any, Mapping

import numpy as np

from master.outputs.manoeuvres import jam_metrics, plant_limit_reached, turning_circle_metrics, zigzag_metrics
from master.outputs.provenance import provenance

CLOSED_LOOP_KEYS = ("depth_reached_s", "overshoot_ft", "max_pitch_deg", "max_bow_plane_deg",
                    "max_stern_plane_deg", "peak_bow_plane_deg", "peak_stern_plane_deg",
                    "max_speed_loss_kn", "max_depth_deviation_ft", "final_yaw_deg",
                    "final_pitch_error_deg", "final_depth_error_ft",
                    "peak_bow_plane_signed_deg", "peak_stern_plane_signed_deg", "settling_time_s",
                    "rise_time_s", "iae_depth_ft_s", "stern_plane_travel_deg", "bow_plane_travel_deg")

#: what each closed-loop metric is: its window ("run": the whole run; "order": from the
#: order on; "settled": from PLANE_SETTLE_S after the order) and whether it is a
#: magnitude; written into metrics.json as "definitions" and tabled in the README
DEFINITIONS = {
    "depth_reached_s": ("order", False, "time from the order to the first time the ordered depth is reached, s"),
    "overshoot_ft": ("order", True, "largest excursion beyond the ordered depth once reached, ft"),
    "max_pitch_deg": ("run", True, "largest |pitch - ordered pitch|, deg"),
    "max_bow_plane_deg": ("settled", True, "largest |bow plane angle| from 5 s after the order, deg"),
    "max_stern_plane_deg": ("settled", True, "largest |stern plane angle| from 5 s after the order, deg"),
    "peak_bow_plane_deg": ("run", True, "largest |bow plane angle|, deg"),
    "peak_stern_plane_deg": ("run", True, "largest |stern plane angle|, deg"),
    "peak_bow_plane_signed_deg": ("run", False, "the bow plane angle of largest magnitude, with its sign, deg"),
    "peak_stern_plane_signed_deg": ("run", False, "the stern plane angle of largest magnitude, with its sign, deg"),
    "max_speed_loss_kn": ("run", True, "largest command speed - speed, kn (0 if never below)"),
    "max_depth_deviation_ft": ("run", True, "largest |depth - ordered depth|, ft"),
    "final_yaw_deg": ("run", False, "yaw at the end less yaw at the start (unwrapped), deg"),
    "final_pitch_error_deg": ("run", False, "pitch - ordered pitch at the end, deg"),
    "final_depth_error_ft": ("run", False, "depth - ordered depth at the end, ft"),
    "settling_time_s": ("order", False, "time from the order to the last entry into +-1 % of the ordered change, s"),
    "rise_time_s": ("order", False, "time from 10 % to 90 % of the ordered change, s"),
    "iae_depth_ft_s": ("run", True, "integral of |depth - ordered depth| over the run, ft s"),
    "stern_plane_travel_deg": ("run", True, "total variation of the stern plane angle, deg"),
    "bow_plane_travel_deg": ("run", True, "total variation of the bow plane angle, deg"),
}
OPEN_LOOP_KEYS = ("max_pitch_difference_deg", "max_z_dot_difference_fps", "max_depth_difference_ft",
                  "max_speed_difference_kn")
#: seconds after the order from which the "max" plane angles are taken
PLANE_SETTLE_S = 5.0

#: default signal names of a closed-loop scenario (the [metrics] table overrides)
CLOSED_LOOP_DEFAULTS = {
    "depth": "plant.depth_ft", "ordered_depth": "compensator.ordered_depth_ft",
    "pitch": "plant.pitch_deg", "ordered_pitch": "compensator.ordered_pitch_deg",
    "bow_plane": "actuators.bow_plane_deg", "stern_plane": "actuators.stern_plane_deg",
    "speed": "plant.speed_kn", "yaw": "plant.yaw_deg",
}


def _f(x) -> float | None:
    return None if x is None or not math.isfinite(float(x)) else float(x)


def _absmax(x: np.ndarray) -> float | None:
    return float(np.max(np.abs(x))) if x.size else None


def first_crossing(t: np.ndarray, e: np.ndarray) -> float | None:
    """First time at which ``e`` (signed so that the target is at 0 from below)
    reaches 0, linearly interpolated; None if never."""
    idx = np.flatnonzero(e >= 0.0)
    if idx.size == 0:
        return None
    i = int(idx[0])
    if i == 0:
        return float(t[0])
    e0, e1 = e[i - 1], e[i]
    return float(t[i - 1] + (t[i] - t[i - 1]) * (-e0) / (e1 - e0))


def _signed_peak(x: np.ndarray) -> float | None:
    """The value of largest magnitude, with its sign (-313 where the plot says -313)."""
    return float(x[int(np.argmax(np.abs(x)))]) if x.size else None


def _response_times(t: np.ndarray, progress: np.ndarray, change: float, order_time_s: float) -> dict:
    """Settling time (last entry into +-1 % of the change) and rise time (10 % to 90 %)
    of a response ``progress`` (0 at the order, ``change`` at the ordered value)."""
    out = {"settling_time_s": None, "rise_time_s": None}
    outside = np.nonzero(np.abs(progress - change) > 0.01 * change)[0]
    if outside.size == 0:
        out["settling_time_s"] = 0.0
    elif outside[-1] + 1 < t.size:
        out["settling_time_s"] = float(t[outside[-1] + 1] - order_time_s)
    t10 = first_crossing(t, progress - 0.1 * change)
    t90 = first_crossing(t, progress - 0.9 * change)
    if t10 is not None and t90 is not None:
        out["rise_time_s"] = t90 - t10
    return out


def closed_loop_metrics(t, depth, ordered_depth, pitch, ordered_pitch, bow_plane, stern_plane,
                        speed_kn=None, yaw_deg=None, command_speed_kn=None,
                        order_time_s: float = 0.0) -> dict[str, float | None]:
    """The closed-loop metrics from arrays sampled at times ``t`` (see module doc)."""
    t = np.asarray(t, float)
    depth = np.asarray(depth, float)
    ordered_depth = np.broadcast_to(np.asarray(ordered_depth, float), t.shape)
    pitch = np.asarray(pitch, float)
    ordered_pitch = np.broadcast_to(np.asarray(ordered_pitch, float), t.shape)
    out: dict[str, float | None] = dict.fromkeys(CLOSED_LOOP_KEYS)
    if t.size == 0:
        return out
    after = t >= order_time_s - 1e-9
    final_order = float(ordered_depth[-1])
    start_depth = float(depth[after][0]) if after.any() else float(depth[0])
    change = final_order - start_depth
    if abs(change) > 1e-9 and after.any():
        sign = 1.0 if change > 0 else -1.0
        ta, ea = t[after], sign * (depth[after] - final_order)
        reached = first_crossing(ta, ea)
        if reached is not None:
            out["depth_reached_s"] = reached - order_time_s
            beyond = ea[ta >= reached]
            out["overshoot_ft"] = max(0.0, float(np.max(beyond))) if beyond.size else 0.0
        out.update(_response_times(ta, sign * (depth[after] - start_depth), abs(change), order_time_s))
    out["max_pitch_deg"] = _absmax(pitch - ordered_pitch)
    settled = t >= order_time_s + PLANE_SETTLE_S - 1e-9
    for name, plane in (("bow", bow_plane), ("stern", stern_plane)):
        if plane is not None:
            angle = np.asarray(plane, float)
            out[f"max_{name}_plane_deg"] = _absmax(angle[settled])
            out[f"peak_{name}_plane_deg"] = _absmax(angle)
            out[f"peak_{name}_plane_signed_deg"] = _signed_peak(angle)
            out[f"{name}_plane_travel_deg"] = float(np.sum(np.abs(np.diff(angle)))) if angle.size else None
    if speed_kn is not None and command_speed_kn is not None:
        out["max_speed_loss_kn"] = max(0.0, float(np.max(command_speed_kn - np.asarray(speed_kn, float))))
    out["max_depth_deviation_ft"] = _absmax(depth - ordered_depth)
    err = np.abs(depth - ordered_depth)
    out["iae_depth_ft_s"] = float(np.sum(0.5 * (err[1:] + err[:-1]) * np.diff(t))) if t.size > 1 else 0.0
    if yaw_deg is not None:
        yaw = np.degrees(np.unwrap(np.radians(np.asarray(yaw_deg, float))))
        out["final_yaw_deg"] = float(yaw[-1] - yaw[0])
    out["final_pitch_error_deg"] = float(pitch[-1] - ordered_pitch[-1])
    out["final_depth_error_ft"] = float(depth[-1] - ordered_depth[-1])
    return {k: _f(v) for k, v in out.items()}


def open_loop_metrics(nonlinear: Mapping[str, np.ndarray], linear: Mapping[str, np.ndarray],
                      command_speed_kn: float) -> dict[str, float | None]:
    """Tables 01-05 columns from the two plants' ``pitch_deg``, ``z_dot_fps``,
    ``depth_ft`` and (non-linear) ``speed_kn``."""
    def diff(name):
        if name in nonlinear and name in linear:
            return _absmax(np.asarray(nonlinear[name], float) - np.asarray(linear[name], float))
        return None
    out = {
        "max_pitch_difference_deg": diff("pitch_deg"),
        "max_z_dot_difference_fps": diff("z_dot_fps"),
        "max_depth_difference_ft": diff("depth_ft"),
        "max_speed_difference_kn": (_absmax(np.asarray(nonlinear["speed_kn"], float) - command_speed_kn)
                                    if "speed_kn" in nonlinear else None),
    }
    return {k: _f(v) for k, v in out.items()}


#: the plant input a role's signal feeds: a unit swapped for others (three native
#: actuators for PlaneActuators) is found by what its output drives
ROLE_INPUTS = {"bow_plane": "plant.bow_plane_deg", "stern_plane": "plant.stern_plane_deg"}


def signal_of_role(results, spec: Mapping[str, Any], role: str) -> str | None:
    """The recorded signal of ``role`` (depth, bow_plane, ...): the one ``[metrics]``
    names, else the default, else (for the planes) whatever recorded output feeds the
    plant's input of that role; None if none is recorded."""
    name = spec.get(role, CLOSED_LOOP_DEFAULTS[role])
    if name in results:
        return name
    if role in spec or role not in ROLE_INPUTS or results.scenario is None:
        return None
    for source, target in results.scenario.connections:
        if target == ROLE_INPUTS[role] and source in results:
            return source
    return None


def scenario_metrics(results, spec: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Metrics of a :class:`master.execution.Results` per the scenario's
    ``[metrics]`` table; every key of both kinds is present (null if n/a)."""
    spec = dict(spec if spec is not None else (results.scenario.metrics if results.scenario else {}))
    kind = spec.get("kind", "closed_loop")
    out: dict[str, Any] = dict.fromkeys(CLOSED_LOOP_KEYS + OPEN_LOOP_KEYS)
    if results.time.size == 0:
        return out
    get = lambda key: (results[name] if (name := signal_of_role(results, spec, key)) is not None else None)
    if kind == "closed_loop":
        depth, order = get("depth"), get("ordered_depth")
        pitch, opitch = get("pitch"), get("ordered_pitch")
        if depth is None or pitch is None:
            return out
        out.update(closed_loop_metrics(
            results.time, depth, order if order is not None else depth[0],
            pitch, opitch if opitch is not None else 0.0, get("bow_plane"), get("stern_plane"),
            get("speed"), get("yaw"), spec.get("command_speed_kn"), float(spec.get("order_time_s", 0.0))))
    elif kind in ("turning_circle", "zigzag", "jammed_stern_plane"):
        return manoeuvre_metrics(results, spec, kind)
    elif kind == "open_loop":
        nl, lin = spec.get("plants", ["plant", "linear_plant"])
        pick = lambda unit: {v: results[f"{unit}.{v}"] for v in ("pitch_deg", "z_dot_fps", "depth_ft", "speed_kn")
                             if f"{unit}.{v}" in results}
        out.update(open_loop_metrics(pick(nl), pick(lin), float(spec.get("command_speed_kn", math.nan))))
    return out


#: the closed-loop metrics of a depth change that may be undefined, and why (the run
#: is ``{run_s}`` s long)
UNDEFINED_REASONS = {
    "depth_reached_s": "the ordered depth was never reached in the run ({run_s:g} s)",
    "overshoot_ft": "the ordered depth was never reached in the run ({run_s:g} s)",
    "settling_time_s": "the depth did not stay within +-1 % of the ordered change by the end of the run "
                       "({run_s:g} s)",
    "rise_time_s": "the depth never reached 90 % of the ordered change in the run ({run_s:g} s)",
}


def undefined_reasons(results, metrics: Mapping[str, Any]) -> dict[str, str]:
    """Why each metric of :data:`UNDEFINED_REASONS` is null in ``metrics`` (a
    closed-loop run's), by name: the depth never reached, never settled, or no depth
    change ordered; empty for other runs and for the metrics that have values."""
    spec = results.scenario.metrics if results.scenario is not None else {}
    if spec.get("kind", "closed_loop") != "closed_loop" or results.time.size < 2:
        return {}
    missing = [k for k in UNDEFINED_REASONS if k in metrics and metrics[k] is None]
    depth, order = (signal_of_role(results, spec, r) for r in ("depth", "ordered_depth"))
    if not missing or depth is None:
        return {}
    order_time = float(spec.get("order_time_s", 0.0))
    after = results.time >= order_time - 1e-9
    final = float(results[order][-1]) if order is not None else float(results[depth][0])
    start = float(results[depth][after][0]) if after.any() else float(results[depth][0])
    if abs(final - start) <= 1e-9:
        return {k: "no depth change was ordered" for k in missing}
    run_s = float(results.time[-1] - results.time[0])
    return {k: UNDEFINED_REASONS[k].format(run_s=run_s) for k in missing}


#: default signals of the manoeuvres (the [metrics] table overrides)
MANOEUVRE_DEFAULTS = {"x": "plant.x_ft", "y": "plant.y_ft", "yaw": "plant.yaw_deg", "roll": "plant.roll_deg",
                      "pitch": "plant.pitch_deg", "speed": "plant.speed_kn", "depth": "plant.depth_ft",
                      "depth_rate": "plant.z_dot_fps"}


def manoeuvre_metrics(results, spec: Mapping[str, Any], kind: str) -> dict[str, Any]:
    """The figures of a standard manoeuvre (``kind`` turning_circle or zigzag,
    :mod:`master.outputs.manoeuvres`); ``metric_notes`` says why a figure is null."""
    def get(key):
        name = spec.get(key, MANOEUVRE_DEFAULTS.get(key))
        return results[name] if name is not None and name in results else None

    t = results.time
    if kind == "jammed_stern_plane":
        return _jam_document(results, spec, get)
    if kind == "turning_circle":
        out, notes = turning_circle_metrics(t, get("x"), get("y"), get("yaw"),
                                            order_time_s=float(spec.get("order_time_s", 0.0)),
                                            speed_kn=get("speed"), roll_deg=get("roll"), pitch_deg=get("pitch"),
                                            depth_ft=get("depth"))
        return {**{k: (v if isinstance(v, (str, type(None))) else _f(v)) for k, v in out.items()},
                "metric_notes": notes}
    execute = float(spec["execute_time_s"])
    response = np.asarray(get("response"), float)
    k0 = int(np.searchsorted(t, execute))
    name = spec["response_name"]
    out, notes = zigzag_metrics(t, response - response[min(k0, response.size - 1)], first_execute_s=execute,
                                trigger=float(spec["trigger_deg"]), first_sign=float(spec["first_sign"]), name=name)
    rev = out.pop("reversal_times_s")
    doc = {k: _f(v) if v is not None else None for k, v in out.items()}
    doc["reversal_times_s"] = [float(x) for x in rev]
    doc["first_sign"] = float(spec["first_sign"])
    depth, roll = get("depth"), get("roll")
    after = t >= execute
    if name == "pitch_deg":
        # depth gained from the first reversal to the deepest point after it
        if depth is not None and rev:
            k = int(np.searchsorted(t, rev[0]))
            end = int(np.searchsorted(t, rev[1])) + 1 if len(rev) > 1 else depth.size
            doc["first_overshoot_depth_ft"] = _f(np.max(depth[k:end]) - depth[k])
        else:
            doc["first_overshoot_depth_ft"] = None
    else:
        doc["max_depth_deviation_ft"] = _f(np.max(np.abs(depth[after] - depth[k0]))) if depth is not None else None
        doc["max_roll_deg"] = _f(np.max(np.abs(roll[after]))) if roll is not None else None
    doc["metric_notes"] = notes
    return doc


def _jam_document(results, spec: Mapping[str, Any], get) -> dict[str, Any]:
    """The jammed-stern-plane figures, and whether the run is unrecovered: it ended at
    the plant's limits (``limit_time_s``: when) or the boat was still sinking at the end."""
    out, notes = jam_metrics(results.time, get("depth"), get("pitch"), get("depth_rate"),
                             jam_time_s=float(spec["execute_time_s"]))
    doc = {k: _f(v) if v is not None else None for k, v in out.items()}
    limit = plant_limit_reached(results.status, results.message)
    failure = (results.info or {}).get("failure") or {}
    when = failure.get("time_s") if isinstance(failure.get("time_s"), (int, float)) else results.time[-1]
    doc["limit_time_s"] = float(when) if limit else None
    doc["unrecovered"] = limit                       # the run ended at the plant's limits
    doc["arrested"] = doc["time_to_arrest_s"] is not None
    if limit:
        notes.append(f"unrecovered: the plant's limit at t = {when:g} s: {results.message}")
    doc["metric_notes"] = notes
    return doc


def metrics_document(res, scenario, *, status: str | None = None, message: str | None = None,
                     extra: dict | None = None, debug: bool = False) -> dict:
    """The dictionary of ``metrics.json`` for a (possibly partial) run: every metric
    of :func:`scenario_metrics` (a failure to compute them is noted as
    ``metrics_error``, not fatal: the results stand), then ``extra`` (e.g. the
    comparison with the reference), ``status`` and ``message`` (the run's unless
    given), ``wall_time_s``, ``run`` and ``provenance``.  ``python -m master run``
    and every row of a sweep go through here."""
    try:
        metrics = dict(scenario_metrics(res))
    except Exception as exc:
        if debug:
            import traceback
            traceback.print_exc()
        metrics = {"metrics_error": f"{type(exc).__name__}: {exc}"}
    metrics.update(extra or {})
    metrics.update(status=res.status if status is None else status,
                   message=res.message if message is None else message,
                   wall_time_s=res.wall_time_s)
    metrics["definitions"] = {k: {"window": w, "magnitude": m, "meaning": text}
                              for k, (w, m, text) in DEFINITIONS.items() if k in metrics}
    metrics["run"] = res.info
    metrics["provenance"] = provenance(scenario)
    return metrics

