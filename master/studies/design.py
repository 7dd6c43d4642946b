"""``python -m master design``: the gain tables of the designed compensator
(:mod:`subpilot.designed`), from the linearisation of the non-linear plant at each
speed (:func:`subpilot.analysis.linearize`, the coefficient file's plant).

Method: LQI (linear-quadratic regulator with integral action) at each speed, on the
deviations from the reference trajectory (:data:`subpilot.designed.ERRORS`): depth
error, depth-rate error, pitch rate, pitch error, the two plane angles (the actuator
lag, T = 0.667 s, is in the design model) and the integrals of the depth and pitch
errors.  Weights by Bryson's rule: each state by the inverse square of its tolerated
size, each plane command by the inverse square of a fraction of the plane schedule at
that speed, so the gains shrink where the schedule does (above 11.82 ft/s).  At each
speed also the reference trajectory: the steady plane angles per ft/s of depth rate
(pitch rate zero, pitch at its reference) and the reference rate limit, the largest
depth rate the planes hold with ``rate_plane_fraction`` of the schedule, the pitch
reference being at most ``theta_use_deg``.
"""
from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path
from typing import Any, Sequence

import numpy as np

#: the table's speeds, kn
DEFAULT_SPEEDS_KN = tuple(float(s) for s in range(3, 21))
#: the speed-independent dynamics of the compensator
DEFAULT_STRUCTURE = {"observer_omega_rad_s": 2.0,
                     "observer_damping": 0.8, "actuator_time_constant_s": 0.667}
#: the reference generator's bandwidth: omega_high from full_speed_kn on, omega_low at 3 kn
#: and below, linear in between (the heave responds ever more slowly below about 7 kn)
DEFAULT_REFERENCE = {"omega_high_rad_s": 0.12, "omega_low_rad_s": 0.07, "full_speed_kn": 7.0,
                     "damping_high": 0.9, "damping_low": 1.1, "damping_full_speed_kn": 4.0}
#: Bryson weights: tolerated sizes of the deviations, and the command fraction of the schedule
DEFAULT_WEIGHTS = {"depth_error_ft": 1.0, "depth_rate_error_fps": 0.5, "pitch_rate_deg_s": 0.3,
                   "pitch_error_deg": 0.5, "depth_integral_ft_s": 150.0, "pitch_integral_deg_s": 10.0,
                   "command_fraction": 0.5, "rate_plane_fraction": 0.8, "braking_plane_fraction": 0.5,
                   "theta_use_deg": 1.3}
METHOD = ("LQI per speed (scipy.linalg.solve_continuous_are) on the linearised plant with the actuator lag, "
          "Bryson weights, commands weighted by the plane schedule; kinematic observers of depth and pitch "
          "rate; reference generator with rate limit; conditional-integration anti-windup")


def plane_schedule_rad(speed_kn: float) -> float:
    """0.015 rad/ft x LIM(U), at most 35 deg, at ``speed_kn``."""
    from subpilot.compensators import error_limit_ft
    from subpilot.conversions import kn_to_fps
    return min(math.radians(35.0), 0.015 * error_limit_ft(kn_to_fps(speed_kn)))


def design_model(a3: np.ndarray, b3: np.ndarray, time_constant_s: float) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of the deviations :data:`subpilot.designed.ERRORS` with the plane commands
    as inputs: the plant (z_dot, q, theta) of :func:`linearize`, depth, the actuator
    lags and the two integrators."""
    A = np.zeros((8, 8))
    B = np.zeros((8, 2))
    A[0, 1] = 1.0
    A[1:4, 1:4] = a3
    A[1:4, 4:6] = b3
    A[4, 4] = A[5, 5] = -1.0 / time_constant_s
    B[4, 0] = B[5, 1] = 1.0 / time_constant_s
    A[6, 0] = 1.0
    A[7, 3] = 1.0
    return A, B


def reference_feedforward(a3: np.ndarray, b3: np.ndarray, limit_rad: float, weights: dict) -> dict:
    """The steady plane angles per ft/s of depth rate, the pitch per ft/s and the
    rate limit: at rate v and pitch theta = c v (q = 0) the planes are
    ``-B2^-1 (A[:, z_dot] v + A[:, theta] c v)``; c is chosen on a grid of pitch
    references (``|c v_max| <= theta_use``) to maximise v_max with every plane within
    ``rate_plane_fraction`` of the schedule; and the braking limit of the reference,
    the depth acceleration (pitch rate steady) that ``braking_plane_fraction`` of the
    schedule gives."""
    b2 = b3[:2]
    per_rate = -np.linalg.solve(b2, a3[:2, 0])
    per_pitch = -np.linalg.solve(b2, a3[:2, 2])
    margin = weights["rate_plane_fraction"] * limit_rad
    theta_use = math.radians(weights["theta_use_deg"])
    best = (-1.0, 0.0)
    for frac in np.linspace(-1.0, 1.0, 81):
        bias = per_pitch * frac * theta_use          # plane angles of the pitch at v_max
        if np.any(np.abs(bias) > margin):
            continue
        bounds = [((margin - b) if f > 0 else (margin + b)) / abs(f) for f, b in zip(per_rate, bias) if f != 0.0]
        v = min(bounds) if bounds else math.inf
        if v > best[0] + 1e-12:
            best = (v, frac)
    v_max, frac = best
    c_theta = frac * theta_use / v_max
    per_acceleration = np.linalg.solve(b2, [1.0, 0.0])   # planes per ft/s^2 of depth acceleration, q' = 0
    braking = weights["braking_plane_fraction"] * limit_rad / float(np.max(np.abs(per_acceleration)))
    return {"plane_feedforward_rad_per_fps": (per_rate + per_pitch * c_theta).tolist(),
            "deceleration_limit_fps2": float(braking),
            "pitch_feedforward_rad_per_fps": float(c_theta), "rate_limit_fps": float(v_max)}


def reference_dynamics(speed_kn: float, reference: dict) -> tuple[float, float]:
    """The reference generator's bandwidth (rad/s) and damping at ``speed_kn``: the low
    values at 3 kn and below, the high ones from ``full_speed_kn`` (bandwidth) and
    ``damping_full_speed_kn`` (damping) on, linear between."""
    r = reference
    f = min(1.0, max(0.0, (speed_kn - 3.0) / (r["full_speed_kn"] - 3.0)))
    g = min(1.0, max(0.0, (speed_kn - 3.0) / (r["damping_full_speed_kn"] - 3.0)))
    return (r["omega_low_rad_s"] + f * (r["omega_high_rad_s"] - r["omega_low_rad_s"]),
            r["damping_low"] + g * (r["damping_high"] - r["damping_low"]))


def design_speed(speed_kn: float, weights: dict | None = None, structure: dict | None = None,
                 reference: dict | None = None) -> dict:
    """The table's row at ``speed_kn``: K (2 x 8), the reference feedforward and rate
    limit, and the closed-loop poles of the design model."""
    import scipy.linalg
    from subpilot.analysis import linearize
    w = {**DEFAULT_WEIGHTS, **(weights or {})}
    st = {**DEFAULT_STRUCTURE, **(structure or {})}
    lin = linearize(speed_kn)
    a3, b3 = np.array(lin["A"]), np.array(lin["B"])
    A, B = design_model(a3, b3, st["actuator_time_constant_s"])
    limit = plane_schedule_rad(speed_kn)
    sizes = [w["depth_error_ft"], w["depth_rate_error_fps"], math.radians(w["pitch_rate_deg_s"]),
             math.radians(w["pitch_error_deg"]), math.inf, math.inf, w["depth_integral_ft_s"],
             math.radians(w["pitch_integral_deg_s"])]
    Q = np.diag([1.0 / s ** 2 for s in sizes])
    R = np.eye(2) / (w["command_fraction"] * limit) ** 2
    P = scipy.linalg.solve_continuous_are(A, B, Q, R)
    K = np.linalg.solve(R, B.T @ P)
    poles = np.linalg.eigvals(A - B @ K)
    ref = {**DEFAULT_REFERENCE, **(reference or {})}
    return {"speed_kn": float(speed_kn), "plane_schedule_deg": math.degrees(limit), "K": K.tolist(),
            **dict(zip(("reference_omega_rad_s", "reference_damping"), reference_dynamics(speed_kn, ref))),
            **reference_feedforward(a3, b3, limit, w),
            "design_poles": sorted([[float(p.real), float(p.imag)] for p in poles])}


def design(speeds_kn: Sequence[float] = DEFAULT_SPEEDS_KN, weights: dict | None = None,
           structure: dict | None = None, reference: dict | None = None) -> dict[str, Any]:
    """The whole table with its provenance (what :func:`write_table` writes)."""
    import scipy
    import subpilot
    from subpilot.coefficients import COEFFICIENT_FILE, coefficient_file_sha256
    w = {**DEFAULT_WEIGHTS, **(weights or {})}
    st = {**DEFAULT_STRUCTURE, **(structure or {})}
    ref = {**DEFAULT_REFERENCE, **(reference or {})}
    speeds = [float(s) for s in speeds_kn]
    if len(speeds) < 2 or any(b <= a for a, b in zip(speeds, speeds[1:])):
        raise ValueError(f"speeds_kn = {speeds}: need at least two, increasing")
    return {
        "provenance": {"coefficients_file": COEFFICIENT_FILE.name,
                       "coefficients_sha256": coefficient_file_sha256(), "method": METHOD,
                       "weights": w, "reference": ref, "speeds_kn": speeds, "subpilot_version": subpilot.__version__,
                       "numpy_version": np.__version__, "scipy_version": scipy.__version__,
                       "command": "python -m master design --out FILE"},
        "structure": st,
        "speeds": [design_speed(s, w, st, ref) for s in speeds],
    }


def write_table(doc: dict, path: str | Path) -> str:
    """Write ``doc`` as JSON (sorted keys, 2 spaces), return its SHA-256."""
    text = json.dumps(doc, indent=2, sort_keys=True) + "\n"
    Path(path).write_text(text, encoding="utf-8")
    return hashlib.sha256(text.encode()).hexdigest()


#: how far a table designed on another machine may be from the shipped one and still be
#: the same design: the largest relative difference measured under every OpenBLAS core
#: type of an AVX-512 machine (Haswell 1.61e-12, Sandybridge 4.9e-12, Nehalem 5.12e-12,
#: Katmai 4.81e-12; numpy's SIMD groups and glibc's libm paths change nothing: ``python
#: -m master design --quiet`` under the settings of ``benchmarks/cpu_paths.py``), times 1000
TABLE_TOLERANCE = 5e-9


def table_difference(a: dict, b: dict) -> float:
    """The largest relative difference (scale: ``max(|x|, 1e-12)``) between the numbers
    of two tables' speed rows (structure and speeds must agree)."""
    if a["structure"] != b["structure"] or [r["speed_kn"] for r in a["speeds"]] != [r["speed_kn"] for r in b["speeds"]]:
        return math.inf
    worst = 0.0
    for ra, rb in zip(a["speeds"], b["speeds"]):
        for key in ("K", "plane_feedforward_rad_per_fps", "pitch_feedforward_rad_per_fps", "rate_limit_fps",
                    "reference_omega_rad_s", "reference_damping", "deceleration_limit_fps2"):
            x, y = np.ravel(ra[key]).astype(float), np.ravel(rb[key]).astype(float)
            worst = max(worst, float(np.max(np.abs(x - y) / np.maximum(np.abs(x), 1e-12))))
    return worst


def closed_loop_poles(speed_kn: float) -> np.ndarray:
    """Poles of the linear loop at ``speed_kn``: the linearised plant (with depth), the
    actuator lags and :meth:`DesignedCompensator.feedback_lti` (its observers, as
    shipped)."""
    from subpilot.analysis import linearize
    from subpilot.designed import DesignedCompensator, load_table
    lin = linearize(speed_kn)
    a3, b3 = np.array(lin["A"]), np.array(lin["B"])
    T = load_table().structure["actuator_time_constant_s"]
    # plant states: z, z_dot, q, theta, delta_s, delta_b (rad); outputs (z ft, theta deg)
    Ap = np.zeros((6, 6))
    Ap[0, 1] = 1.0
    Ap[1:4, 1:4], Ap[1:4, 4:6] = a3, b3
    Ap[4, 4] = Ap[5, 5] = -1.0 / T
    Bp = np.zeros((6, 2))
    Bp[4, 0] = Bp[5, 1] = math.radians(1.0) / T      # commands in deg
    Cp = np.zeros((2, 6))
    Cp[0, 0], Cp[1, 3] = 1.0, math.degrees(1.0)
    k = DesignedCompensator.feedback_lti(speed_kn)
    top = np.hstack([Ap + Bp @ k.D @ Cp, Bp @ k.C])
    bottom = np.hstack([k.B @ Cp, k.A])
    return np.linalg.eigvals(np.vstack([top, bottom]))


def summary_lines(doc: dict) -> list[str]:
    """One line per speed: schedule, reference rate limit, pitch reference, the
    slowest closed-loop pole of the shipped loop (observers included)."""
    lines = [f"{'kn':>5} {'schedule deg':>12} {'v_max ft/s':>10} {'pitch at v_max deg':>18} "
             f"{'reference rad/s':>15} {'slowest pole 1/s':>16}"]
    for r in doc["speeds"]:
        slow = max(p[0] for p in r["design_poles"])
        lines.append(f"{r['speed_kn']:5.1f} {r['plane_schedule_deg']:12.2f} {r['rate_limit_fps']:10.3f} "
                     f"{math.degrees(r['pitch_feedforward_rad_per_fps'] * r['rate_limit_fps']):18.2f} "
                     f"{r['reference_omega_rad_s']:15.3f} {slow:16.4f}")
    return lines
