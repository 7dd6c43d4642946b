"""Analysis of the plant: numerical linearisation and the root tables.

:func:`linearize` differentiates the *non-linear* 6-DOF model (Appendix A) about
neutral trim at a command speed, with the forward speed held at u_c as section
II.B assumes, and returns the state matrices in the thesis's coordinates
(z_dot, q, theta); they are to reproduce equation (7) with the printed A11...B22.
:func:`roots_table` gives the rows of Tables 06-10 from the linear model.
"""
from __future__ import annotations

from typing import Iterable

import numpy as np

from .conversions import kn_to_fps
from .linear import characteristic_roots, transfer_function
from .sixdof import Q, THETA, U, W
from .sixdof_compiled import SixDofModel
from .trim import neutral_trim


def linearize(speed_kn: float, relative_step: float = 1e-6) -> dict:
    """Central-difference Jacobian of the non-linear model about neutral trim at
    ``speed_kn``, u held at u_c, in state (z_dot, q, theta) and input (ds, db) (rad).

    The Jacobian is taken in (w, q, theta) and transformed with the thesis's
    operator M (z_dot = w - u_c theta, linearised): A = M J M^-1, B = M J_u.
    """
    u_c = kn_to_fps(speed_kn)
    model = SixDofModel(u_c, neutral_trim(u_c))
    trim_state = [0.0] * 12
    trim_state[U] = u_c
    rows = (W, Q, THETA)
    scales = (u_c, u_c / model.coef.L, 1.0)   # typical w, q, theta magnitudes

    def f(state_delta, planes):
        x = list(trim_state)
        for i, d in zip(rows, state_delta):
            x[i] += float(d)
        d = model.derivatives(x, float(planes[0]), float(planes[1]), 0.0)
        return np.array([d[i] for i in rows])

    J = np.zeros((3, 3))
    for j, scale in enumerate(scales):
        h = relative_step * scale
        e = np.zeros(3)
        e[j] = h
        J[:, j] = (f(e, (0.0, 0.0)) - f(-e, (0.0, 0.0))) / (2.0 * h)
    Ju = np.zeros((3, 2))
    for j in range(2):
        h = relative_step
        e = np.zeros(2)
        e[j] = h
        Ju[:, j] = (f(np.zeros(3), e) - f(np.zeros(3), -e)) / (2.0 * h)
    M = np.array([[1.0, 0.0, -u_c], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    A = M @ J @ np.linalg.inv(M)
    B = M @ Ju
    return {"speed_kn": speed_kn, "state": ["z_dot_fps", "q_rad_s", "theta_rad"],
            "input": ["stern_rad", "bow_rad"], "A": A.tolist(), "B": B.tolist()}


def _zero_entry(tf) -> dict:
    return {"gain": tf.gain, "zeros": [complex(z) for z in tf.zeros]}


def roots_table(speeds: Iterable[float] = range(1, 16)) -> list[dict]:
    """Rows of Tables 06-10 (linear model, printed constants) for ``speeds`` (kn):
    characteristic roots (06) and gain and zeros of pitch/ds (07), pitch/db (08),
    depth/ds (09), depth/db (10), gain as in :mod:`subpilot.linear`."""
    rows = []
    for speed_kn in speeds:
        u_c = kn_to_fps(speed_kn)
        rows.append({
            "speed_kn": speed_kn,
            "characteristic_roots": [complex(r) for r in characteristic_roots(u_c)],
            "pitch_ds": _zero_entry(transfer_function(u_c, "pitch", "ds")),
            "pitch_db": _zero_entry(transfer_function(u_c, "pitch", "db")),
            "depth_ds": _zero_entry(transfer_function(u_c, "depth", "ds")),
            "depth_db": _zero_entry(transfer_function(u_c, "depth", "db")),
        })
    return rows


#: the planes of :func:`steady_depth_rate_gain`, in the order of linearize's inputs
PLANES = ("stern", "bow")


def steady_depth_rate_gain(speed_kn: float, plane: str) -> float:
    """The steady (DC) gain of depth rate to a plane, ft/s per rad, pitch free and
    the other plane at zero, in the linear model of the non-linear plant at
    ``speed_kn`` (:func:`linearize`): ``(-A^-1 B)[z_dot, plane]``.  Positive: the
    plane held at a positive angle makes the boat go deeper at the steady state."""
    if plane not in PLANES:
        raise ValueError(f"plane = {plane!r}: must be one of {PLANES}")
    lin = linearize(speed_kn)
    gains = -np.linalg.solve(np.array(lin["A"]), np.array(lin["B"]))
    return float(gains[0, PLANES.index(plane)])


def critical_speed_kn(plane: str, low_kn: float = 0.5, high_kn: float = 20.0, grid: int = 40) -> dict:
    """The critical speed of ``plane``: where :func:`steady_depth_rate_gain` crosses
    zero, between ``low_kn`` and ``high_kn`` (bracketed on a grid of ``grid`` speeds,
    then to 1e-6 kn by Brent's method).  Below and above it a plane held over moves the
    boat in opposite directions at the steady state: at low speed the plane's own force
    wins, at high speed the pitch it causes.  Returns ``{"plane", "speed_kn",
    "gain_below", "gain_above"}`` (``speed_kn`` None if the gain keeps its sign)."""
    from scipy.optimize import brentq

    speeds = np.linspace(low_kn, high_kn, grid)
    gains = [steady_depth_rate_gain(s, plane) for s in speeds]
    for (s0, g0), (s1, g1) in zip(zip(speeds, gains), zip(speeds[1:], gains[1:])):
        if g0 == 0.0 or g0 * g1 < 0.0:
            speed = float(brentq(lambda s: steady_depth_rate_gain(s, plane), s0, s1, xtol=1e-6))
            return {"plane": plane, "speed_kn": speed, "gain_below": float(g0), "gain_above": float(g1)}
    return {"plane": plane, "speed_kn": None, "gain_below": float(gains[0]), "gain_above": float(gains[-1])}


def held_plane_depth_rate(speed_kn: float, plane: str, plane_deg: float = 5.0, duration_s: float = 300.0,
                          step_s: float = 0.05) -> float:
    """The depth rate (ft/s, + = deeper) of the non-linear plant after ``plane`` has been
    held at ``plane_deg`` for ``duration_s`` from trim at ``speed_kn``, pitch free, the
    other plane and the rudder at zero: a simulation of what
    :func:`steady_depth_rate_gain` predicts (its sign)."""
    from .plant import SixDofPlant

    if plane not in PLANES:
        raise ValueError(f"plane = {plane!r}: must be one of {PLANES}")
    unit = SixDofPlant(command_speed_kn=speed_kn)
    inputs = [plane_deg, 0.0, 0.0] if plane == "stern" else [0.0, plane_deg, 0.0]
    unit.initialize(0.0, inputs)
    n = int(round(duration_s / step_s))
    for k in range(n):
        unit.advance(k * step_s, step_s, inputs)
    outs = dict(zip(SixDofPlant.OUTPUTS, unit.outputs(duration_s, inputs)))
    return float(outs["z_dot_fps"])


def simulated_critical_speed(plane: str, around_kn: float, plane_deg: float = 5.0, span_kn: float = 4.0,
                             tol_kn: float = 0.05) -> dict:
    """The critical speed the non-linear plant shows: where the sign of
    :func:`held_plane_depth_rate` (``plane`` held at ``plane_deg`` for 300 s) changes,
    found by bisection within ``around_kn`` +- ``span_kn`` (to ``tol_kn``).  Returns
    ``{"speed_kn", "bracket"}``: the middle of the last interval, and that interval's
    two ends, ``[{"speed_kn", "depth_rate_fps"}, ...]`` in order of speed, the evidence
    (rates of opposite signs); if the sign does not change within the span, ``speed_kn``
    is None and the bracket the span's ends (rates of one sign)."""
    lo, hi = max(0.5, around_kn - span_kn), min(20.0, around_kn + span_kn)
    f_lo = held_plane_depth_rate(lo, plane, plane_deg)
    f_hi = held_plane_depth_rate(hi, plane, plane_deg)
    found = f_lo * f_hi <= 0.0
    while found and hi - lo > tol_kn:
        mid = 0.5 * (lo + hi)
        f_mid = held_plane_depth_rate(mid, plane, plane_deg)
        if f_mid * f_lo > 0.0:
            lo, f_lo = mid, f_mid
        else:
            hi, f_hi = mid, f_mid
    return {"speed_kn": 0.5 * (lo + hi) if found else None,
            "bracket": [{"speed_kn": lo, "depth_rate_fps": f_lo}, {"speed_kn": hi, "depth_rate_fps": f_hi}]}
