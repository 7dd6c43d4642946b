"""The depth-and-pitch compensators of the thesis (sections IV.B, IV.C, Appendix D).

Two interchangeable units with the same inputs and outputs, so a scenario picks one:

* :class:`SteadyStateDecoupling`, the design the thesis keeps (section IV.B, DSL
  "compensated linear/non-linear model (steady-state decoupling)"): a diagonal
  compensator, bow planes from the limited depth error, stern planes from the
  pitch error;
* :class:`TotalDecoupling` (section IV.C, DSL "total decoupling"): the full 2x2
  compensator ``C = G [I - T]^-1`` computed for 9 kn, with a time-scheduled depth
  error limit.

Both compute the errors as *ordered minus measured* (DSL ``LCZER = LCZOR - LDEPTH``,
``LCPER = LCPOR - LPITCH``) and give the plane *commands*, in degrees.  The DSL's
``REALPL(0., .667, ...)`` after each compensator is the plane actuator and is not
here: it is :class:`subpilot.actuator.PlaneActuator`.

The compensator states start at zero (the DSL's ``LEDLAG(0., ...)``, ``INTGRL(0.,
...)``): an error present at ``t0`` acts as a step applied at ``t0``.  The errors
(limited with the limit of the step's start time) are held over a communication
step and the linear filters are stepped with their exact zero-order-hold
discretisation (:mod:`subpilot.lti`), so the result does not depend on the step
size for inputs held over the step.
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from .checks import Range, all_finite, check_bool, check_number, check_range
from .conversions import DEG_PER_RAD, RAD_PER_DEG, fps_to_kn, kn_to_fps
from .lti import StateSpace, ZohStepper, affine_function, block_diagonal, from_transfer_matrix, gain, rows, \
    series, transfer_function
from .unit import ModelError, Unit

# -- the speed-dependent error limit of the steady-state decoupling (IV.B.c) -------
LIMIT_BREAK_SPEED_FPS = 11.82   #: below it LIM = 40 ft (DSL ``IF(UC.LT.11.82)``)
LIMIT_LOW_SPEED_FT = 40.0
LIMIT_SLOPE_S = -1.6655          #: ft per ft/s
LIMIT_INTERCEPT_FT = 59.6875
#: the speed at which LIM(U) reaches zero (about 35.84 ft/s = 21.2 kn); above it the
#: limiter of the thesis is undefined (its design covers 1-15 kn)
LIMIT_ZERO_SPEED_FPS = -LIMIT_INTERCEPT_FT / LIMIT_SLOPE_S
#: the speeds U the error limiter LIM(U) may read (SteadyStateDecoupling's limit_speed_source)
LIMIT_SPEED_SOURCES = ("measured", "command")


def error_limit_ft(speed_fps: float) -> float:
    """The depth-error limit LIM(U) of section IV.B.c, ft, for the speed U (ft/s):
    40 ft below 11.82 ft/s, else ``-1.6655 U + 59.6875`` (DSL).

    Returned as computed, so it is <= 0 above :data:`LIMIT_ZERO_SPEED_FPS`; callers
    treat that as an error.  The same straight line, times 0.015 rad/ft, is the
    speed-dependent plane limit (:class:`subpilot.actuator.PlaneActuator`).
    """
    if speed_fps < LIMIT_BREAK_SPEED_FPS:
        return LIMIT_LOW_SPEED_FT
    return limit_line_ft(speed_fps)


def limit_line_ft(speed_fps: float) -> float:
    """The straight line of LIM(U) above :data:`LIMIT_BREAK_SPEED_FPS`, ft (traced into
    the native units, fmus/native/generate.py)."""
    return LIMIT_SLOPE_S * speed_fps + LIMIT_INTERCEPT_FT


def positive_error_limit_ft(speed_fps: float, t: float, who: str) -> float:
    """:func:`error_limit_ft`, raising :class:`ModelError` (saying who, when and at
    which speed) where the limit is undefined (<= 0) or the speed is not finite."""
    if not math.isfinite(speed_fps):
        raise ModelError(f"{who}: speed_fps = {speed_fps!r} at t = {t:g} s is not finite")
    lim = error_limit_ft(speed_fps)
    if lim <= 0.0:
        raise ModelError(
            f"{who}: the error limit LIM(U) = {lim:.4g} ft is undefined (<= 0) at U = "
            f"{speed_fps:.4g} ft/s ({fps_to_kn(speed_fps):.3g} kn), t = {t:g} s; the "
            f"thesis's limiter is defined below {LIMIT_ZERO_SPEED_FPS:.4g} ft/s "
            f"({fps_to_kn(LIMIT_ZERO_SPEED_FPS):.3g} kn)")
    return lim


# -- transfer functions -----------------------------------------------------------
def depth_compensator(K1: float = 1.5, zero_rad_s: float = 0.4, pole_rad_s: float = 4.0) -> StateSpace:
    """gc11 = K1 (s + z1)^2 / (s + p1)^2, rad of bow plane per ft of depth error
    (text form of IV.B; the DSL's 0.015 (1 + 2.5 s)^2/(1 + 0.25 s)^2)."""
    section = transfer_function([1.0, zero_rad_s], [1.0, pole_rad_s])
    return series(gain(K1), section, section)


def pitch_compensator(K2: float = 60.0, zero_rad_s: float = 0.5, pole_rad_s: float = 10.0) -> StateSpace:
    """gc22 = K2 (s + z2) / (s + p2), rad of stern plane per rad of pitch error (text
    form of IV.B; the DSL's 3 (1 + 2 s)/(1 + 0.1 s))."""
    return series(gain(K2), transfer_function([1.0, zero_rad_s], [1.0, pole_rad_s]))


def total_decoupling_elements() -> dict[str, StateSpace]:
    """c11, c12, c21, c22 of section IV.C.2 as printed for 9 kn (``t11 = t22 =
    0.2^2/(s + 0.2)^2``): c11, c21 per ft of depth error, c12, c22 per rad of pitch
    error, all in rad of plane angle; bow = c11 e_z + c12 e_th, stern = c21 e_z +
    c22 e_th.  The DSL's factorisation (``LCCB = -.031945 LC11 + 1.9831 LC12C``,
    ``LCCS = .0015017 LC21 - .1637 LC22C``) is the same to the printed digits."""
    def poly(*factors: Sequence[float]) -> np.ndarray:
        out = np.ones(1)
        for f in factors:
            out = np.polymul(out, f)
        return out

    lag = [2.5, 1.0]
    integ_lag = poly([1.0, 0.0], lag)
    return {
        "c11": transfer_function(-0.031945 * poly([25.452, 1.0]), lag),
        "c12": transfer_function(-0.38194 * poly([-5.1921, 1.0], [18.671, 1.0]), integ_lag),
        "c21": transfer_function(0.0015017 * poly([-117.87, 1.0]), lag),
        "c22": transfer_function(-0.029056 * poly([5.6338, 1.0], [131.23, 1.0]), integ_lag),
    }


def steady_state_system(K1: float, K2: float, depth_zero_rad_s: float, depth_pole_rad_s: float,
                        pitch_zero_rad_s: float, pitch_pole_rad_s: float) -> StateSpace:
    """The filter of :class:`SteadyStateDecoupling`: errors (e_th rad, e_z ft) -> plane
    commands (stern, bow) in deg, the signs of the DSL (traced into the native unit,
    fmus/native/generate.py)."""
    gc11 = depth_compensator(K1, depth_zero_rad_s, depth_pole_rad_s)
    gc22 = pitch_compensator(K2, pitch_zero_rad_s, pitch_pole_rad_s)
    return block_diagonal(gc22, gc11).scaled(-DEG_PER_RAD)


def total_decoupling_system(elements: dict[str, StateSpace] | None = None) -> StateSpace:
    """The filter of :class:`TotalDecoupling`: errors (e_z ft, e_th rad) -> plane commands
    (stern, bow) in deg, from :func:`total_decoupling_elements`."""
    e = total_decoupling_elements() if elements is None else elements
    return from_transfer_matrix([[e["c21"], e["c22"]], [e["c11"], e["c12"]]]).scaled(DEG_PER_RAD)


def ordered_minus_measured(ordered_depth_ft: float, ordered_pitch_deg: float, depth_ft: float,
                           pitch_deg: float) -> tuple[float, float]:
    """(depth error ft, pitch error rad), ordered minus measured, unlimited (DSL ``LCZER``,
    ``LCPER``; traced into the native units)."""
    return ordered_depth_ft - depth_ft, (ordered_pitch_deg - pitch_deg) * RAD_PER_DEG


def ramp_limit_ft(limit_initial_ft: float, limit_rate_ft_s: float, limit_ramp_start_s: float, t: float) -> float:
    """The rising part of total decoupling's depth-error limit, ft, at absolute time ``t``
    (s) (traced into the native unit)."""
    return limit_initial_ft + limit_rate_ft_s * (t - limit_ramp_start_s)


# -- the units ----------------------------------------------------------------------
#: the error limiter's switch, a parameter of either compensator
_ERROR_LIMIT_ON_DOC = ("Limit the depth error (LIM(U) for steady-state decoupling; the time schedule for total "
                       "decoupling)")


class _LinearCompensator(Unit):
    """A linear filter ``errors -> plane commands`` (deg) stepped with exact ZOH.

    Subclasses set ``self._system`` (inputs: the error vector of :meth:`_errors`;
    outputs: stern, bow command in deg) and implement :meth:`_errors`.
    """

    INPUTS = ("ordered_depth_ft", "ordered_pitch_deg", "depth_ft", "pitch_deg", "speed_fps")
    OUTPUTS = ("stern_plane_command_deg", "bow_plane_command_deg")
    VARIABLES = {
        "ordered_depth_ft": "Ordered depth, ft, positive down",
        "ordered_pitch_deg": "Ordered pitch angle, deg, positive bow up",
        "depth_ft": "Measured depth, ft",
        "pitch_deg": "Measured pitch angle, deg",
        "speed_fps": "Speed used by the error limiter LIM(U), ft/s: the measured forward speed u (non-linear runs)",
        "stern_plane_command_deg": "Stern plane command to the stern-plane actuator, deg",
        "bow_plane_command_deg": "Bow plane command to the bow-plane actuator, deg",
    }

    def _setup(self, system: StateSpace) -> None:
        self._system = system
        self._stepper = ZohStepper(system)
        self._c, self._d = system.C, system.D
        # the hot path works on floats: the state as a list, [C | D] as rows
        self._cd_rows = rows(system.C, system.D)
        self._output_map = affine_function(self._cd_rows, system.n_states)
        self._x = [0.0] * system.n_states
        self._step_dt, self._step_map = math.nan, None

    @property
    def system(self) -> StateSpace:
        """The continuous filter, error vector -> (stern, bow) command in deg."""
        return self._system

    #: the error vector of :meth:`_errors` as a linear map of the measured (depth_ft,
    #: pitch_deg) with the orders at zero (subclasses: the order of their errors)
    _MEASURED_TO_ERRORS: np.ndarray

    @classmethod
    def feedback_lti(cls, speed_kn: float, **parameters) -> StateSpace:
        """The compensator's linear map from the measured outputs (depth_ft, pitch_deg)
        to (stern_plane_command_deg, bow_plane_command_deg), the orders held at zero and
        no limit active (errors within the depth-error limit): the unit built with
        ``parameters`` (its constructor's keywords), its filter fed by the errors
        ``0 - measured``.  ``speed_kn`` (> 0) is the speed of the operating point;
        these two compensators are not scheduled on speed, so it does not change the
        map.  The interface of the linear analysis (``python -m master analyze``)."""
        check_number("speed_kn", speed_kn, minimum=0.0, exclusive_minimum=True)
        unit = cls(**parameters)
        return series(StateSpace(np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((2, 0)), cls._MEASURED_TO_ERRORS),
                      unit.system)

    def _errors(self, t: float, inputs: Sequence[float]) -> tuple[float, float]:
        raise NotImplementedError

    def _raw_errors(self, t: float, inputs: Sequence[float]) -> tuple[float, float]:
        """(depth error ft, pitch error rad), ordered minus measured, unlimited."""
        e_z, e_th = ordered_minus_measured(inputs[0], inputs[1], inputs[2], inputs[3])
        if not (math.isfinite(e_z) and math.isfinite(e_th)):
            raise ModelError(f"{type(self).__name__}: non-finite input at t = {t:g} s: "
                             f"{dict(zip(self.INPUTS, inputs))}")
        return e_z, e_th

    # -- co-simulation form ------------------------------------------------------
    def initialize(self, t0: float, inputs: Sequence[float]) -> None:
        self._x = [0.0] * self._system.n_states

    def outputs(self, t: float, inputs: Sequence[float]) -> list[float]:
        return self._output_map(self._x, self._errors(t, inputs))

    def advance(self, t: float, dt: float, inputs: Sequence[float]) -> None:
        if not dt > 0.0:
            if not dt >= 0.0:
                raise ModelError(f"{type(self).__name__}: step dt = {dt!r} at t = {t:g} s must be >= 0")
            return
        # inputs are held over the step; a time-varying error limit (total
        # decoupling's schedule) is taken at the middle of the step, the value
        # that keeps the held limited error second-order accurate
        if dt != self._step_dt:   # the stepper's map for dt, kept for the next steps of the same size
            self._step_map, self._step_dt = self._stepper.step_function(dt), dt
        x = self._step_map(self._x, self._errors(t + 0.5 * dt, inputs))
        if not all_finite(x):
            raise ModelError(f"{type(self).__name__}: non-finite state at t = {t + dt:g} s")
        self._x = x

    def get_state(self) -> list[float]:
        return list(self._x)

    def set_state(self, state: Sequence[float]) -> None:
        x = np.array(state, dtype=float)
        if x.shape != (self._system.n_states,) or not np.isfinite(x).all():
            raise ModelError(f"{type(self).__name__}: set_state needs {self._system.n_states} "
                             f"finite floats, got {list(state)!r}")
        self._x = x.tolist()

    # -- continuous form ---------------------------------------------------------
    def state_vector(self) -> np.ndarray:
        return np.array(self._x, dtype=float)

    def derivatives(self, t: float, x: np.ndarray, inputs: Sequence[float]) -> np.ndarray:
        return self._system.A @ x + self._system.B @ np.array(self._errors(t, inputs))

    def outputs_at(self, t: float, x: np.ndarray, inputs: Sequence[float]) -> list[float]:
        return (self._c @ x + self._d @ np.array(self._errors(t, inputs))).tolist()


class SteadyStateDecoupling(_LinearCompensator):
    """Steady-state decoupling compensator, section IV.B and the DSL of Appendix D:

        e_z  = LIMIT(-LIM, LIM, z_ordered - z)                        ft
        bow  = -gc11 e_z,   gc11 = K1 (s + z1)^2 / (s + p1)^2          rad/ft
        e_th = theta_ordered - theta                                   rad
        stern = -gc22 e_th, gc22 = K2 (s + z2) / (s + p2)              rad/rad

    (DSL ``LC1A = -K1*LCZERR``, ``LC2A = -K2*LCPER``, two ``LEDLAG(0.,2.5,.25)`` and
    one ``LEDLAG(0.,2.,.1)``; with the defaults gc11 = 0.015 (1 + 2.5 s)^2/(1 +
    0.25 s)^2, gc22 = 3 (1 + 2 s)/(1 + 0.1 s)).  Outputs are the plane *commands* in
    degrees; the plane actuator (the DSL's REALPL(0.667)) is a separate unit.

    Parameters
    ----------
    K1 : float
        gain of gc11 in the text's pole-zero form (1.5; Table 11 varies it), >= 0.
    K2 : float
        gain of gc22 in pole-zero form (60.0), >= 0.
    depth_zero_rad_s, depth_pole_rad_s : float
        z1 = 0.4, p1 = 4.0 rad/s (double zero and double pole of gc11), > 0.
    pitch_zero_rad_s, pitch_pole_rad_s : float
        z2 = 0.5, p2 = 10.0 rad/s, > 0.
    error_limit_on : bool
        apply the depth-error limit LIM(U) (:func:`error_limit_ft`), default True.
    limit_speed_source : "measured" or "command"
        U for LIM: the input ``speed_fps`` (the actual forward speed, non-linear
        runs, section V.A.2) or ``command_speed_kn`` (the linear runs' UC).
    command_speed_kn : float
        the command speed for ``limit_speed_source="command"`` (9.0 kn), > 0 and
        below the speed (about 21.2 kn) at which LIM(U) reaches zero.

    A measured speed at which LIM(U) <= 0 raises :class:`ModelError` at run time.
    """

    FEEDTHROUGH = {
        "stern_plane_command_deg": ("ordered_pitch_deg", "pitch_deg"),
        "bow_plane_command_deg": ("ordered_depth_ft", "depth_ft", "speed_fps"),
    }
    PARAMETERS = {
        "K1": "Gain of gc11 = K1 (s+z1)^2/(s+p1)^2 on the limited depth error, rad/ft (text form; 1.5 = DSL 0.015)",
        "K2": "Gain of gc22 = K2 (s+z2)/(s+p2) on the pitch error, rad/rad (text form; 60 = DSL 3)",
        "depth_zero_rad_s": "Double zero z1 of gc11, rad/s",
        "depth_pole_rad_s": "Double pole p1 of gc11, rad/s",
        "pitch_zero_rad_s": "Zero z2 of gc22, rad/s",
        "pitch_pole_rad_s": "Pole p2 of gc22, rad/s",
        "error_limit_on": _ERROR_LIMIT_ON_DOC,
        "limit_speed_source": "Speed U of the error limiter: 'measured' (input speed_fps) or 'command' "
                              "(command_speed_kn)",
        "command_speed_kn": "Command speed u_c, kn: the plants start at u = u_c, w = 0 (the linear model's "
                            "constant speed); the error limiter uses it when limit_speed_source = 'command'",
    }
    UNITS_OF = {"K1": "rad/ft", "K2": "1"}
    CHOICES = {"limit_speed_source": LIMIT_SPEED_SOURCES}
    #: errors (e_th rad, e_z ft) = (-pitch_deg in rad, -depth_ft) with the orders at zero
    _MEASURED_TO_ERRORS = np.array([[0.0, -RAD_PER_DEG], [-1.0, 0.0]])
    RANGES = {"K1": Range(0.0), "K2": Range(0.0),
              **{n: Range(0.0, exclusive_minimum=True) for n in ("depth_zero_rad_s", "depth_pole_rad_s",
                                                                   "pitch_zero_rad_s", "pitch_pole_rad_s",
                                                                   "command_speed_kn")}}

    def __init__(self, *, K1: float = 1.5, K2: float = 60.0,
                 depth_zero_rad_s: float = 0.4, depth_pole_rad_s: float = 4.0,
                 pitch_zero_rad_s: float = 0.5, pitch_pole_rad_s: float = 10.0,
                 error_limit_on: bool = True, limit_speed_source: str = "measured",
                 command_speed_kn: float = 9.0) -> None:
        r = self.RANGES
        self.K1 = check_range("K1", K1, r["K1"])
        self.K2 = check_range("K2", K2, r["K2"])
        self.depth_zero_rad_s = check_range("depth_zero_rad_s", depth_zero_rad_s, r["depth_zero_rad_s"])
        self.depth_pole_rad_s = check_range("depth_pole_rad_s", depth_pole_rad_s, r["depth_pole_rad_s"])
        self.pitch_zero_rad_s = check_range("pitch_zero_rad_s", pitch_zero_rad_s, r["pitch_zero_rad_s"])
        self.pitch_pole_rad_s = check_range("pitch_pole_rad_s", pitch_pole_rad_s, r["pitch_pole_rad_s"])
        self.error_limit_on = check_bool("error_limit_on", error_limit_on)
        if limit_speed_source not in LIMIT_SPEED_SOURCES:
            raise ValueError(f"limit_speed_source = {limit_speed_source!r}: must be "
                             f"'measured' or 'command'")
        self.limit_speed_source = limit_speed_source
        max_kn = fps_to_kn(LIMIT_ZERO_SPEED_FPS)
        self.command_speed_kn = check_range("command_speed_kn", command_speed_kn, r["command_speed_kn"])
        self._command_limit_ft = error_limit_ft(kn_to_fps(self.command_speed_kn))
        if self.error_limit_on and limit_speed_source == "command" and self._command_limit_ft <= 0.0:
            raise ValueError(f"command_speed_kn = {command_speed_kn!r}: must be > 0 and < "
                             f"{max_kn:.4g} kn, where the error limit LIM(U) is defined")
        self._use_measured_speed = limit_speed_source == "measured"

        self.gc11 = depth_compensator(self.K1, self.depth_zero_rad_s, self.depth_pole_rad_s)
        self.gc22 = pitch_compensator(self.K2, self.pitch_zero_rad_s, self.pitch_pole_rad_s)
        self._setup(steady_state_system(self.K1, self.K2, self.depth_zero_rad_s, self.depth_pole_rad_s,
                                        self.pitch_zero_rad_s, self.pitch_pole_rad_s))

    def error_limit_at(self, t: float, speed_fps: float) -> float:
        """The depth-error limit (ft) in force at time ``t`` for the measured speed
        ``speed_fps`` (inf with the limiter off)."""
        if not self.error_limit_on:
            return math.inf
        if self._use_measured_speed:
            lim = error_limit_ft(speed_fps)
            if lim > 0.0 and speed_fps - speed_fps == 0.0:   # defined, at a finite speed
                return lim
            return positive_error_limit_ft(speed_fps, t, type(self).__name__)  # says why it is not
        return self._command_limit_ft

    def _errors(self, t: float, inputs: Sequence[float]) -> tuple[float, float]:
        e_z, e_th = self._raw_errors(t, inputs)
        if self.error_limit_on:
            lim = self.error_limit_at(t, inputs[4])
            e_z = -lim if e_z < -lim else (lim if e_z > lim else e_z)
        return (e_th, e_z)


class TotalDecoupling(_LinearCompensator):
    """Total-decoupling compensator for 9 kn, section IV.C and Appendix D.B:

        e_z  = LIMIT(-LIM(t), LIM(t), z_ordered - z)          ft
        e_th = theta_ordered - theta                          rad
        bow   = c11 e_z + c12 e_th
        stern = c21 e_z + c22 e_th

    with the c_ij as printed (:func:`total_decoupling_elements`; c12 and c22 hold a
    free integrator).  The depth-error limit is scheduled in *absolute* simulation
    time (DSL, the order being ``STEP(2.)``): ``limit_initial_ft`` until
    ``limit_ramp_start_s``, then rising at ``limit_rate_ft_s`` up to
    ``limit_final_ft`` (2.5 ft to 3.5 s, 0.2 ft/s, 12.5 ft from 53.5 s; the text's
    1.5 s is inconsistent with its own 53.5 s, the DSL's 3.5 s is used).  The limit
    of the step's start time is held over a communication step.

    The input ``speed_fps`` is accepted, so this unit replaces
    :class:`SteadyStateDecoupling` one for one, and not used: the compensator is
    computed for one speed.

    Parameters
    ----------
    error_limit_on : bool
        apply the scheduled limit (default True; False: the thesis's
        "unconstrained trials").
    limit_initial_ft : float
        2.5 ft, > 0.
    limit_ramp_start_s : float
        3.5 s, >= 0.
    limit_rate_ft_s : float
        0.2 ft/s, >= 0.
    limit_final_ft : float
        12.5 ft, >= ``limit_initial_ft``.
    """

    FEEDTHROUGH = {
        "stern_plane_command_deg": ("ordered_depth_ft", "ordered_pitch_deg", "depth_ft", "pitch_deg"),
        "bow_plane_command_deg": ("ordered_depth_ft", "ordered_pitch_deg", "depth_ft", "pitch_deg"),
    }
    VARIABLES = {**_LinearCompensator.VARIABLES,
                 "speed_fps": "Measured forward speed, ft/s: accepted so that this unit can replace "
                              "SteadyStateDecoupling; the time-scheduled limit does not use it"}
    #: errors (e_z ft, e_th rad) = (-depth_ft, -pitch_deg in rad) with the orders at zero
    _MEASURED_TO_ERRORS = np.array([[-1.0, 0.0], [0.0, -RAD_PER_DEG]])
    RANGES = {"limit_initial_ft": Range(0.0, exclusive_minimum=True), "limit_ramp_start_s": Range(0.0),
              "limit_rate_ft_s": Range(0.0), "limit_final_ft": Range(0.0, exclusive_minimum=True)}
    PARAMETERS = {
        "error_limit_on": _ERROR_LIMIT_ON_DOC,
        "limit_initial_ft": "Depth-error limit before the ramp, ft",
        "limit_ramp_start_s": "Absolute time at which the depth-error limit starts to rise, s",
        "limit_rate_ft_s": "Rise rate of the depth-error limit, ft/s",
        "limit_final_ft": "Final depth-error limit, ft",
    }

    def __init__(self, *, error_limit_on: bool = True, limit_initial_ft: float = 2.5,
                 limit_ramp_start_s: float = 3.5, limit_rate_ft_s: float = 0.2,
                 limit_final_ft: float = 12.5) -> None:
        self.error_limit_on = check_bool("error_limit_on", error_limit_on)
        r = self.RANGES
        self.limit_initial_ft = check_range("limit_initial_ft", limit_initial_ft, r["limit_initial_ft"])
        self.limit_ramp_start_s = check_range("limit_ramp_start_s", limit_ramp_start_s, r["limit_ramp_start_s"])
        self.limit_rate_ft_s = check_range("limit_rate_ft_s", limit_rate_ft_s, r["limit_rate_ft_s"])
        self.limit_final_ft = check_number("limit_final_ft", limit_final_ft,
                                           minimum=self.limit_initial_ft)
        self.elements = total_decoupling_elements()
        self._setup(total_decoupling_system(self.elements))

    def error_limit_at(self, t: float) -> float:
        """The depth-error limit (ft) at absolute time ``t`` (s); inf if off."""
        if not self.error_limit_on:
            return math.inf
        if t < self.limit_ramp_start_s:
            return self.limit_initial_ft
        return min(self.limit_final_ft,
                   ramp_limit_ft(self.limit_initial_ft, self.limit_rate_ft_s, self.limit_ramp_start_s, t))

    def _errors(self, t: float, inputs: Sequence[float]) -> tuple[float, float]:
        e_z, e_th = self._raw_errors(t, inputs)
        if self.error_limit_on:
            lim = self.error_limit_at(t)
            e_z = -lim if e_z < -lim else (lim if e_z > lim else e_z)
        return (e_z, e_th)
