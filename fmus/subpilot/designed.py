"""A designed depth-and-pitch compensator: LQI gains scheduled over speed, measuring
depth, pitch and speed only (issue 16, item 2).

The thesis's constraint (section III): the only states fed back are depth, pitch and
speed.  Whatever else the control law needs is estimated here:

* depth rate and pitch rate by two kinematic observers (``x_hat' = v_hat + l1 (y -
  x_hat)``, ``v_hat' = l2 (y - x_hat)``, ``l1 = 2 zeta_f omega_f``, ``l2 = omega_f^2``),
  unbiased for a ramp;
* the plane angles by a model of the actuators (the lag ``T = 0.667 s``) driven by the
  compensator's own commands, which it clamps itself at the plane schedule, so that the
  model and the real actuators see the same, unclamped-by-them, command.

The depth order is shaped by a reference generator inside the compensator (a
reference-governor-like error limit, as the thesis's LIM(U)):

    z_r'' = omega_r^2 LIMIT(-L(U), L(U), z_order - z_r) - 2 zeta_r omega_r z_r'

so the reference depth rate never exceeds ``v_max(U) = omega_r L(U) / (2 zeta_r)``, the
rate the planes can sustain at speed U with a fraction of their schedule (the design
command chooses it); toward the order it brakes: its rate is at most ``sqrt(2 a_max(U)
|z_order - z_r|)``, ``a_max`` the depth acceleration a fraction of the schedule gives.
The bandwidth ``omega_r(U)`` is lower at low speed, where the heave responds slowly
(constant over each band between two speeds of the table).  The reference starts at
the measured depth.  At rate ``v_r`` the
planes are fed forward with their steady value ``delta_ff(U) v_r`` and the pitch
reference is ``theta_order + c_theta(U) v_r`` (at most ``theta_use`` deg).  The
deviations from that reference trajectory,

    e = (z - z_r, z_dot_hat - v_r, q_hat, theta - theta_ref, delta_s_hat - delta_ff_s v_r,
         delta_b_hat - delta_ff_b v_r, I_z, I_theta),     I_z' = z - z_r, I_theta' = theta - theta_ref,

are fed back with the LQI gains K(U) (2 x 8), designed by ``python -m master design``
from the linearisation of the non-linear plant at each speed of the table
(``designed_gains.json``, linear interpolation in speed, held at the end speeds):

    command = delta_ff(U) v_r - K(U) e,   clamped at the plane schedule 0.015 rad/ft x LIM(U)
                                           (at most 35 deg) of the measured speed.

Anti-windup: while either command is clamped the two integrators hold (conditional
integration) and the reference rate is driven toward the estimated depth rate of the
boat instead of the order (``v_r' = 2 zeta_r omega_r (v_g - v_r)``), so the reference
never runs away from a boat whose planes are at their limit.  The governor's rate
``v_g`` is the boat's rate toward the order only, within the same braking limit:
``v_g = s min(max(s z_dot_hat, 0), min(v_max, sqrt(2 a_max |z_order - z_r|)))``,
``s`` the sign of ``z_order - z_r``.  So the reference stops at the order even if the
clamp never lets go (following the boat's rate unbraked, it went on past the order
with a boat whose planes could not hold the designed rate within the schedule: the
feedforward of that rate and the reference's lead kept the command on its limit, and
the boat dived on).

The compensator's dynamics (reference, observers, actuator model, integrators: ten
states) are linear and depend on speed only through the reference bandwidth of the
speed band; the gains are interpolated in speed.  Over a communication step
the inputs, the pitch reference, the clamped commands, the integrators' switch and
the reference's regime (tracking the order within its limit, at the limit, or
following the boat) are held and the linear dynamics are stepped with their
exact zero-order-hold discretisation (a matrix exponential computed with numpy here,
cached per step size), so a step of any size is exact for inputs held over it.
"""
from __future__ import annotations

import bisect
import json
import math
from dataclasses import dataclass
from math import copysign, fabs, sqrt
from functools import lru_cache
from pathlib import Path
from typing import Sequence

import numpy as np

from .checks import Range, all_finite, check_bool, check_range
from .compensators import positive_error_limit_ft
from .conversions import DEG_PER_RAD, RAD_PER_DEG, fps_to_kn
from .interpolation import blend, fraction
from .lti import affine_function, rows
from .unit import ModelError, Unit

#: the gain tables the FMU ships (written by ``python -m master design --out``)
TABLE_FILE = Path(__file__).resolve().parent / "designed_gains.json"

#: the compensator's states, in the order of get_state
STATES = ("reference_depth_ft", "reference_rate_fps", "depth_estimate_ft", "depth_rate_estimate_fps",
          "pitch_estimate_rad", "pitch_rate_estimate_rad_s", "stern_plane_estimate_rad",
          "bow_plane_estimate_rad", "depth_integral_ft_s", "pitch_integral_rad_s")
#: the held inputs of the linear dynamics over a step
HELD = ("order_or_limited_reference_error_ft", "depth_ft", "pitch_rad", "pitch_reference_rad",
        "stern_plane_command_rad", "bow_plane_command_rad")
#: the deviations e fed back through K(U), in the order of K's columns
ERRORS = ("depth_error_ft", "depth_rate_error_fps", "pitch_rate_rad_s", "pitch_error_rad",
          "stern_plane_error_rad", "bow_plane_error_rad", "depth_integral_ft_s", "pitch_integral_rad_s")
#: the keys of the table's "structure": the speed-independent dynamics
STRUCTURE_KEYS = ("observer_omega_rad_s", "observer_damping", "actuator_time_constant_s")


@dataclass(frozen=True)
class GainTable:
    """The design tables: per speed (kn) the gains K (2 x 8: stern, bow rows; columns
    :data:`ERRORS`), the plane feedforward (rad per ft/s of reference rate), the pitch
    reference per ft/s (rad s/ft), the reference rate limit v_max (ft/s) and the
    reference generator's bandwidth omega_r (rad/s)."""

    speeds_kn: tuple[float, ...]
    gains: tuple            #: per speed, 2 rows of 8
    plane_per_rate: tuple   #: per speed, (stern, bow) rad per ft/s
    pitch_per_rate: tuple   #: per speed, rad per ft/s
    rate_limit_fps: tuple   #: per speed, ft/s
    reference_omega_rad_s: tuple   #: per speed, the reference generator's bandwidth, rad/s
    reference_damping: tuple       #: per speed, its damping ratio
    deceleration_fps2: tuple       #: per speed, the reference's braking limit, ft/s^2
    structure: dict
    provenance: dict

    @classmethod
    def from_dict(cls, doc: dict) -> "GainTable":
        try:
            rows_ = doc["speeds"]
            table = cls(tuple(float(r["speed_kn"]) for r in rows_),
                        tuple(tuple(tuple(float(v) for v in k) for k in r["K"]) for r in rows_),
                        tuple(tuple(float(v) for v in r["plane_feedforward_rad_per_fps"]) for r in rows_),
                        tuple(float(r["pitch_feedforward_rad_per_fps"]) for r in rows_),
                        tuple(float(r["rate_limit_fps"]) for r in rows_),
                        tuple(float(r["reference_omega_rad_s"]) for r in rows_),
                        tuple(float(r["reference_damping"]) for r in rows_),
                        tuple(float(r["deceleration_limit_fps2"]) for r in rows_),
                        {k: float(doc["structure"][k]) for k in STRUCTURE_KEYS}, dict(doc.get("provenance", {})))
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"gain table: missing or malformed entry ({exc!r})") from None
        s = table.speeds_kn
        if len(s) < 2 or any(b <= a for a, b in zip(s, s[1:])):
            raise ValueError(f"gain table: speeds_kn = {s}: need at least two, increasing")
        if any(len(k) != 2 or any(len(r) != len(ERRORS) for r in k) for k in table.gains):
            raise ValueError(f"gain table: each K must be 2 x {len(ERRORS)}")
        return table

    def flat_rows(self) -> list[list[float]]:
        """Per speed the 21 scheduled numbers: K (16, row by row), feedforward (2),
        pitch per rate, rate limit, braking limit."""
        return [[*k[0], *k[1], *ff, c, v, a] for k, ff, c, v, a in
                zip(self.gains, self.plane_per_rate, self.pitch_per_rate, self.rate_limit_fps,
                    self.deceleration_fps2)]


@lru_cache(maxsize=4)
def load_table(path: str | None = None) -> GainTable:
    """The gain table of ``path`` (default :data:`TABLE_FILE`)."""
    p = Path(path) if path else TABLE_FILE
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise ValueError(f"gain table {p}: cannot read: {exc}") from None
    return GainTable.from_dict(doc)


# -- the speed-independent linear dynamics ----------------------------------------------
def dynamics(structure: dict, omega: float, damping: float, integrating: bool = True, tracking: bool = True
             ) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)`` of the compensator's states :data:`STATES` with the held inputs
    :data:`HELD`, the reference generator's bandwidth ``omega`` (rad/s) and damping
    ``damping``; ``integrating=False``: the integrators held (anti-windup);
    ``tracking=True``: the reference error within its limit, the first held input is
    the order (``v_r' = w^2 (z_order - z_r) - 2 zeta w v_r``, exact for a held order);
    ``False``: the first held input is the limited error (or the governor's), held."""
    w, zeta = omega, damping
    wf, zf = structure["observer_omega_rad_s"], structure["observer_damping"]
    T = structure["actuator_time_constant_s"]
    l1, l2 = 2.0 * zf * wf, wf * wf
    # float arrays; object arrays when traced on symbols (fmus/native/generate.py)
    dtype = np.result_type(float, *(np.asarray(p) for p in (w, zeta, wf, zf, T)))
    A = np.zeros((10, 10), dtype=dtype)
    B = np.zeros((10, 6), dtype=dtype)
    A[0, 1] = 1.0                                   # z_r' = v_r
    A[1, 1], B[1, 0] = -2.0 * zeta * w, w * w        # v_r' = w^2 e - 2 zeta w v_r
    if tracking:
        A[1, 0] = -w * w                             # e = z_order - z_r within the limit
    for i, y in ((2, 1), (4, 2)):                    # kinematic observers of depth and pitch
        A[i, i], A[i, i + 1], B[i, y] = -l1, 1.0, l1
        A[i + 1, i], B[i + 1, y] = -l2, l2
    A[6, 6], B[6, 4] = -1.0 / T, 1.0 / T             # actuator model, stern
    A[7, 7], B[7, 5] = -1.0 / T, 1.0 / T             # bow
    if integrating:
        A[8, 0], B[8, 1] = -1.0, 1.0                 # I_z' = z - z_r
        B[9, 2], B[9, 3] = 1.0, -1.0                 # I_theta' = theta - theta_ref
    return A, B


def expm(m: np.ndarray) -> np.ndarray:
    """The matrix exponential by scaling and squaring of a Taylor series (numpy only):
    scaled to norm <= 1/2, 24 terms (truncation below 1e-30 relative), squared back."""
    norm = float(np.abs(m).sum(axis=1).max()) if m.size else 0.0
    k = max(0, int(math.ceil(math.log2(norm / 0.5)))) if norm > 0.5 else 0
    a = m / (2.0 ** k)
    term = np.eye(m.shape[0])
    out = term.copy()
    for j in range(1, 25):
        term = term @ a / j
        out = out + term
    for _ in range(k):
        out = out @ out
    return out


def zoh(a: np.ndarray, b: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold ``(Ad, Bd)`` of ``x' = A x + B u`` over ``h`` s."""
    n, m = b.shape
    aug = np.zeros((n + m, n + m))
    aug[:n, :n], aug[:n, n:] = a * h, b * h
    with np.errstate(over="ignore", invalid="ignore"):
        phi = expm(aug)
    return phi[:n, :n], phi[:n, n:]


# -- the law's arithmetic, as functions of floats ------------------------------------------
# They call sqrt, fabs, copysign, min and max by their module-level names: the native build
# (fmus/native/generate.py) traces them into C with sympy's; the branches of _law around them
# are fmus/native/designed_compensator/model.c.
ELEMENTARY = ("sqrt", "fabs", "copysign", "min", "max")


def initial_state(depth_ft: float, pitch_deg: float) -> list[float]:
    """The states :data:`STATES` at the start: the reference and the depth estimate at the
    measured depth, the pitch estimate at the measured pitch, the rest 0."""
    z, th = depth_ft, pitch_deg * RAD_PER_DEG
    return [z, 0.0, z, 0.0, th, 0.0, 0.0, 0.0, 0.0, 0.0]


def unclamped_commands(x: Sequence[float], row: Sequence[float], ordered_pitch_deg: float, depth_ft: float,
                       pitch_deg: float) -> tuple[float, float, float, float]:
    """(pitch rad, pitch reference rad, stern command rad, bow command rad) of the state ``x``
    with the scheduled numbers ``row`` (:meth:`GainTable.flat_rows`): the feedforward of the
    reference rate less K(U) times the deviations :data:`ERRORS`, before the plane schedule."""
    th, th_o = pitch_deg * RAD_PER_DEG, ordered_pitch_deg * RAD_PER_DEG
    ff_s, ff_b, c_th = row[16], row[17], row[18]
    z_r, v_r, _, zd, _, q, ds, db, iz, ith = x
    th_ref = th_o + c_th * v_r
    e = (depth_ft - z_r, zd - v_r, q, th - th_ref, ds - ff_s * v_r, db - ff_b * v_r, iz, ith)
    cs = ff_s * v_r - sum(k * v for k, v in zip(row[0:8], e))
    cb = ff_b * v_r - sum(k * v for k, v in zip(row[8:16], e))
    return th, th_ref, cs, cb


def plane_schedule_rad(max_angle_deg: float, schedule_gain_rad_per_ft: float, limit_ft: float) -> float:
    """The plane schedule, rad: min(max_angle, gain x LIM(U))."""
    return min(max_angle_deg * RAD_PER_DEG, schedule_gain_rad_per_ft * limit_ft)


def order_error_and_rate_cap(ordered_depth_ft: float, reference_depth_ft: float, rate_limit_fps: float,
                             deceleration_fps2: float) -> tuple[float, float]:
    """(the order's error from the reference, ft; the reference's rate cap, ft/s): the rate toward
    the order at most ``sqrt(2 a_max |e|)``, the rate from which the planes can still stop the boat at
    the order, and at most v_max."""
    e = ordered_depth_ft - reference_depth_ft
    return e, min(rate_limit_fps, sqrt(2.0 * deceleration_fps2 * fabs(e)))


def governor_error_ft(factor: float, sign: float, depth_rate_fps: float, rate_cap_fps: float) -> float:
    """The reference's error input while the planes are clamped: the boat's rate toward the order
    (``sign``), within the braking cap, as an error (``factor`` = 2 zeta / omega)."""
    return factor * sign * min(max(sign * depth_rate_fps, 0.0), rate_cap_fps)


def error_band_ft(factor: float, rate_limit_fps: float) -> float:
    """The order's error within which the reference tracks the order itself."""
    return factor * rate_limit_fps


def rate_toward_order(reference_rate_fps: float, error_ft: float) -> float:
    """> 0 when the reference moves toward the order."""
    return reference_rate_fps * error_ft


def limited_error_ft(factor: float, rate_cap_fps: float, error_ft: float) -> float:
    """The reference's error input at its rate cap, of the order's sign."""
    return copysign(factor * rate_cap_fps, error_ft)


def reference_error_factor(omega_rad_s: float, damping: float) -> float:
    """2 zeta / omega: the reference's error limit L per ft/s of its rate limit (L = factor v_max)."""
    return 2.0 * damping / omega_rad_s


def commands_deg(stern_rad: float, bow_rad: float) -> list[float]:
    """The two plane commands in deg."""
    return [stern_rad * DEG_PER_RAD, bow_rad * DEG_PER_RAD]


class DesignedCompensator(Unit):
    """LQI compensator scheduled over speed, depth, pitch and speed measured only (see
    the module's documentation for the law).  Same inputs and outputs as
    :class:`subpilot.compensators.SteadyStateDecoupling`.

    Parameters
    ----------
    command_limit_on : bool
        clamp the commands at the plane schedule (default True; False only for linear
        studies: the integrators then never hold).
    max_angle_deg : float
        mechanical plane limit, 35 deg, > 0.
    schedule_gain_rad_per_ft : float
        0.015 rad/ft: the plane schedule is ``min(max_angle, gain x LIM(U))``.

    Below the table's lowest speed (3 kn) and above its highest (20 kn) the end gains
    hold; above about 21.2 kn, where LIM(U) <= 0, it raises :class:`ModelError`.
    """

    INPUTS = ("ordered_depth_ft", "ordered_pitch_deg", "depth_ft", "pitch_deg", "speed_fps")
    OUTPUTS = ("stern_plane_command_deg", "bow_plane_command_deg")
    FEEDTHROUGH = {"stern_plane_command_deg": ("ordered_pitch_deg", "depth_ft", "pitch_deg", "speed_fps"),
                   "bow_plane_command_deg": ("ordered_pitch_deg", "depth_ft", "pitch_deg", "speed_fps")}
    #: the reference generator starts at the measured depth (initialize): the initial depth error,
    #: and so the initial commands, do not depend on it
    INITIAL_FEEDTHROUGH = {name: ("ordered_pitch_deg", "pitch_deg", "speed_fps") for name in FEEDTHROUGH}
    VARIABLES = {
        "ordered_depth_ft": "Ordered depth, ft, positive down (shaped by the internal reference generator)",
        "ordered_pitch_deg": "Ordered pitch angle, deg, positive bow up",
        "depth_ft": "Measured depth, ft",
        "pitch_deg": "Measured pitch angle, deg",
        "speed_fps": "Measured forward speed u, ft/s: schedules the gains and the plane limit",
        "stern_plane_command_deg": "Stern plane command to the stern-plane actuator, deg (within the schedule)",
        "bow_plane_command_deg": "Bow plane command to the bow-plane actuator, deg (within the schedule)",
    }
    PARAMETERS = {
        "command_limit_on": "Clamp the commands at the plane schedule min(max_angle, gain x LIM(U)) of the "
                            "measured speed (integrators hold while clamped)",
        "max_angle_deg": "Mechanical plane limit, deg",
        "schedule_gain_rad_per_ft": "Gain of the speed-dependent plane schedule, rad/ft (0.015)",
    }
    RANGES = {"max_angle_deg": Range(0.0, exclusive_minimum=True),
              "schedule_gain_rad_per_ft": Range(0.0, exclusive_minimum=True)}

    def __init__(self, *, command_limit_on: bool = True, max_angle_deg: float = 35.0,
                 schedule_gain_rad_per_ft: float = 0.015) -> None:
        self.command_limit_on = check_bool("command_limit_on", command_limit_on)
        self.max_angle_deg = check_range("max_angle_deg", max_angle_deg, self.RANGES["max_angle_deg"])
        self.schedule_gain_rad_per_ft = check_range("schedule_gain_rad_per_ft", schedule_gain_rad_per_ft,
                                                    self.RANGES["schedule_gain_rad_per_ft"])
        self.table = load_table()
        self._speeds = list(self.table.speeds_kn)
        self._rows = self.table.flat_rows()
        st = self.table.structure
        # the reference generator's bandwidth is constant over each band [speed_i, speed_i+1)
        bands = list(zip(self.table.reference_omega_rad_s, self.table.reference_damping))
        self._ref_factors = [reference_error_factor(w, zeta) for w, zeta in bands]   # error limit L = factor v_max
        self._a = {(b, g, r): dynamics(st, w, zeta, g, r) for b, (w, zeta) in enumerate(bands)
                   for g in (True, False) for r in (True, False)}
        self._maps: dict[tuple, object] = {}
        self._x = [0.0] * len(STATES)

    # -- the schedule -------------------------------------------------------------------
    def scheduled(self, speed_fps: float) -> list[float]:
        """The 21 scheduled numbers at ``speed_fps`` (:meth:`GainTable.flat_rows`),
        linear in speed (kn) between the table's speeds, held beyond its ends."""
        kn = fps_to_kn(speed_fps)
        s = self._speeds
        if kn <= s[0]:
            return self._rows[0]
        if kn >= s[-1]:
            return self._rows[-1]
        i = bisect.bisect_right(s, kn) - 1
        f = fraction(kn, s[i], s[i + 1])
        return [blend(a, b, f) for a, b in zip(self._rows[i], self._rows[i + 1])]

    def band(self, speed_fps: float) -> int:
        """The index of the table speed at or below ``speed_fps`` (0 below the first):
        the band whose reference bandwidth holds."""
        return max(0, bisect.bisect_right(self._speeds, fps_to_kn(speed_fps)) - 1)

    def plane_limit_rad(self, t: float, speed_fps: float) -> float:
        """The plane schedule (rad) at ``speed_fps``: min(max_angle, gain x LIM(U))."""
        if not self.command_limit_on:
            return math.inf
        lim_ft = positive_error_limit_ft(speed_fps, t, type(self).__name__)
        return plane_schedule_rad(self.max_angle_deg, self.schedule_gain_rad_per_ft, lim_ft)

    # -- the law ------------------------------------------------------------------------
    def _law(self, t: float, x: Sequence[float], inputs: Sequence[float]):
        """(held inputs of the step, clamped commands in rad, mode) at state x; the mode
        is (speed band, integrating, reference tracking the order within its limit)."""
        z_o, th_o, z, th, u = inputs
        if not all_finite(inputs):
            raise ModelError(f"{type(self).__name__}: non-finite input at t = {t:g} s: "
                             f"{dict(zip(self.INPUTS, inputs))}")
        row = self.scheduled(u)
        v_max, a_max = row[19], row[20]
        z_r, v_r, zd = x[0], x[1], x[3]
        th, th_ref, cs, cb = unclamped_commands(x, row, th_o, z, th)
        lim = self.plane_limit_rad(t, u)
        clamped = abs(cs) > lim or abs(cb) > lim
        if clamped:
            cs, cb = max(-lim, min(lim, cs)), max(-lim, min(lim, cb))
        tracking = False
        band = self.band(u)
        factor = self._ref_factors[band]
        # braking: the rate toward the order at most sqrt(2 a_max |e|), the rate from
        # which the planes can still stop the boat at the order
        e, v_cap = order_error_and_rate_cap(z_o, z_r, v_max, a_max)
        if clamped:   # the planes cannot do more: the reference rate follows the boat's (governor),
            # toward the order only and within the braking limit, so it stops at the order
            s = 1.0 if e >= 0.0 else -1.0
            r = governor_error_ft(factor, s, zd, v_cap)
        else:
            tracking = abs(e) <= error_band_ft(factor, v_max) and not (rate_toward_order(v_r, e) > 0.0
                                                                        and abs(v_r) > v_cap)
            r = z_o if tracking else limited_error_ft(factor, v_cap, e)
        return (r, z, th, th_ref, cs, cb), (cs, cb), (band, not clamped, tracking)

    # -- co-simulation form -------------------------------------------------------------
    def initialize(self, t0: float, inputs: Sequence[float]) -> None:
        self._x = initial_state(inputs[2], inputs[3])
        if not all_finite(self._x):
            raise ModelError(f"{type(self).__name__}: non-finite initial depth or pitch {inputs[2:4]!r}")

    def outputs(self, t: float, inputs: Sequence[float]) -> list[float]:
        _, (cs, cb), _ = self._law(t, self._x, inputs)
        return commands_deg(cs, cb)

    def _step_map(self, dt: float, mode: tuple[int, bool, bool]):
        key = (dt, mode)
        f = self._maps.get(key)
        if f is None:
            if len(self._maps) >= 512:
                self._maps.clear()
            ad, bd = zoh(*self._a[mode], dt)
            f = self._maps[key] = affine_function(rows(ad, bd), len(STATES))
        return f

    def advance(self, t: float, dt: float, inputs: Sequence[float]) -> None:
        if not dt > 0.0:
            if not dt >= 0.0:
                raise ModelError(f"{type(self).__name__}: step dt = {dt!r} at t = {t:g} s must be >= 0")
            return
        held, _, mode = self._law(t, self._x, inputs)
        x = self._step_map(dt, mode)(self._x, held)
        if not all_finite(x):
            raise ModelError(f"{type(self).__name__}: non-finite state at t = {t + dt:g} s")
        self._x = x

    def get_state(self) -> list[float]:
        return list(self._x)

    def set_state(self, state: Sequence[float]) -> None:
        x = [float(v) for v in state]
        if len(x) != len(STATES) or not all_finite(x):
            raise ModelError(f"{type(self).__name__}: set_state needs {len(STATES)} finite floats "
                             f"({', '.join(STATES)}), got {list(state)!r}")
        self._x = x

    # -- continuous form ----------------------------------------------------------------
    def state_vector(self) -> np.ndarray:
        return np.array(self._x, dtype=float)

    def derivatives(self, t: float, x: np.ndarray, inputs: Sequence[float]) -> np.ndarray:
        held, _, mode = self._law(t, x.tolist(), inputs)
        a, b = self._a[mode]
        return a @ x + b @ np.array(held)

    def outputs_at(self, t: float, x: np.ndarray, inputs: Sequence[float]) -> list[float]:
        _, (cs, cb), _ = self._law(t, x.tolist(), inputs)
        return commands_deg(cs, cb)

    # -- linear analysis ----------------------------------------------------------------
    @classmethod
    def feedback_lti(cls, speed_kn: float, **parameters):
        """The compensator's linear map at ``speed_kn`` (gains of the table at that
        speed), orders held at zero, no limit active (commands unclamped, the reference
        within its error limit and not braking): a :class:`subpilot.lti.StateSpace`
        from the measured outputs (depth_ft, pitch_deg) to (stern_plane_command_deg,
        bow_plane_command_deg), its ten states :data:`STATES` (SI-like units: ft, rad).
        ``parameters``: the constructor's (they do not change the linear map)."""
        from .conversions import kn_to_fps
        from .lti import StateSpace
        unit = cls(**parameters)
        row = unit.scheduled(kn_to_fps(speed_kn))
        K = np.array(row[:16]).reshape(2, 8)
        ff = np.array(row[16:18])
        c_th = row[18]
        # e = Ex x + Ey y, y = (z ft, theta rad); held inputs h = Hx x + Hy y, commands c = Cx x + Cy y
        Ex, Ey = np.zeros((8, 10)), np.zeros((8, 2))
        Ex[0, 0], Ey[0, 0] = -1.0, 1.0
        Ex[1, 3], Ex[1, 1] = 1.0, -1.0
        Ex[2, 5] = 1.0
        Ey[3, 1], Ex[3, 1] = 1.0, -c_th
        Ex[4, 6], Ex[4, 1] = 1.0, -ff[0]
        Ex[5, 7], Ex[5, 1] = 1.0, -ff[1]
        Ex[6, 8] = Ex[7, 9] = 1.0
        Cx = np.outer(ff, np.eye(10)[1]) - K @ Ex
        Cy = -K @ Ey
        Hx, Hy = np.zeros((6, 10)), np.zeros((6, 2))
        # the first held input is the order (zero): the reference error -z_r is in dynamics(tracking=True)
        Hy[1, 0] = Hy[2, 1] = 1.0
        Hx[3, 1] = c_th
        Hx[4:6], Hy[4:6] = Cx, Cy
        a, b = unit._a[unit.band(kn_to_fps(speed_kn)), True, True]
        y_scale = np.diag([1.0, RAD_PER_DEG])           # inputs in (ft, deg)
        return StateSpace(a + b @ Hx, b @ Hy @ y_scale, DEG_PER_RAD * Cx, DEG_PER_RAD * Cy @ y_scale)
