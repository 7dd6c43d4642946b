"""The submarine plant as units: the non-linear 6-DOF model and the linear model.

:class:`SixDofPlant` wraps :class:`subpilot.sixdof_compiled.SixDofModel` (Appendix A) with
the tank load of :mod:`subpilot.trim`; :class:`LinearPlant` integrates the linear
vertical-plane model of section II.B (:mod:`subpilot.linear`) as the DSL does, with
the printed constants A11...B22.  Inputs are plane and rudder angles in degrees;
both integrate with classical RK4 in equal sub-steps: the linear plant with
the closed form of RK4 on a linear system (:meth:`LinearPlant.rk4_map`), the 6-DOF plant with
:func:`subpilot.sixdof_compiled.advance`, the same arithmetic on floats, which the
compiled path (:mod:`subpilot.compiled`) compiles together with the right-hand
side.  The state is a sequence of floats.
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from .checks import Range, all_finite, check_finite, check_positive
from .coefficients import check_draw, perturbed_coefficients
from .conversions import DEG_PER_RAD, RAD_PER_DEG, fps_to_kn, kn_to_fps
from .integrate import rk4_advance, substeps
from .linear import state_matrices
from .sixdof import PSI, STATE_NAMES, THETA, U, Z0, depth_rate
from .sixdof_compiled import SixDofModel
from .trim import TankLoad, neutral_trim
from .unit import ModelError, Unit

#: beyond this pitch the Euler-angle kinematics approach their singularity
MAX_PITCH_DEG = 85.0
TRIM_MODES = ("neutral", "explicit")


# -- what the plants expose (their FMUs' descriptions) --------------------------------
#: the plane and rudder inputs, with their sign conventions (tests/test_signs.py)
PLANE_INPUT_DOCS = {
    "stern_plane_deg": "Stern plane angle delta_s, deg; positive dives the boat: trailing edge down, an upward "
                       "normal force at the stern (Z'ds < 0) and a bow-down pitching moment (M'ds < 0), so the "
                       "boat pitches bow down and goes deeper; negative rises it",
    "bow_plane_deg": "Bow (fairwater) plane angle delta_b, deg; positive rises the boat: an upward force and a "
                     "bow-up pitching moment (Z'db < 0, M'db > 0); negative dives it",
    "rudder_deg": "Rudder angle delta_r, deg; positive turns the boat to port (yaw decreasing; Y'dr > 0, "
                  "N'dr < 0); negative to starboard",
}

#: the 6-DOF plant's recovery inputs (optional: left unconnected, each keeps its default)
RECOVERY_INPUT_DOCS = {
    "speed_command_kn": "Command speed u_c of the propulsion law, kn, >= 0 (0: propulsion stopped; the boat's own "
                        "forward speed must stay above 0). Optional: unconnected, it is the parameter "
                        "command_speed_kn (the tanks stay trimmed for that parameter)",
    "blow_lb_s": "Ballast blow, lb/s >= 0, of water removed from the auxiliary tank until it is empty (the blown "
                 "mass is a state of the plant). Optional: unconnected, 0",
}

#: the outputs of either plant (the linear plant has some of them)
PLANT_OUTPUT_DOCS = {
    "depth_ft": "Depth z_0 of the centre of gravity, ft, positive down",
    "pitch_deg": "Pitch angle theta, deg, positive bow up",
    "roll_deg": "Roll angle phi, deg, positive starboard down",
    "yaw_deg": "Heading psi, deg (unwrapped), positive to starboard",
    "speed_kn": "Forward speed u, kn (6080 ft nautical mile)",
    "u_fps": "Forward speed u (body x), ft/s",
    "v_fps": "Sway speed v (body y, starboard), ft/s",
    "w_fps": "Heave speed w (body z, down), ft/s",
    "p_deg_s": "Roll rate p, deg/s",
    "q_deg_s": "Pitch rate q, deg/s",
    "r_deg_s": "Yaw rate r, deg/s",
    "z_dot_fps": "Rate of change of depth dz_0/dt, ft/s, positive sinking",
    "x_ft": "Earth-fixed x position (north, initial heading 0), ft",
    "y_ft": "Earth-fixed y position (east), ft",
}

#: the parameters both plants have
_COMMON_PARAMETERS = {
    "command_speed_kn": "Command speed u_c, kn: the plants start at u = u_c, w = 0 (the linear model's "
                        "constant speed); the error limiter uses it when limit_speed_source = 'command'",
    "initial_depth_ft": "Initial depth, ft",
    "initial_pitch_deg": "Initial pitch angle theta_0, deg (z_dot(0) = -u_c sin theta_0)",
    "max_substep_s": "Largest internal RK4 sub-step, s; each communication step is split into equal sub-steps",
}


def _check_pitch(initial_pitch_deg: float) -> float:
    pitch = check_finite("initial_pitch_deg", initial_pitch_deg)
    if abs(pitch) >= MAX_PITCH_DEG:
        raise ValueError(f"initial_pitch_deg={pitch!r}; allowed: |pitch| < {MAX_PITCH_DEG}")
    return pitch


class _PlantUnit(Unit):
    """State handling common to both plants: the state is ``self._x`` (a list or
    tuple of floats, order ``STATE_NAMES``), set by :meth:`_initial_state` and
    checked after every :meth:`advance` by :meth:`_check`."""

    #: the real parameters' ranges (checked by check_positive in the constructors,
    #: declared as min/max in the FMUs; tests/test_fmus.py holds the two together)
    RANGES = {"command_speed_kn": Range(0.0, exclusive_minimum=True),
              "max_substep_s": Range(0.0, exclusive_minimum=True)}

    STATE_NAMES: tuple[str, ...] = ()
    max_substep_s: float
    _last_dt, _last_n = math.nan, 0   # substeps() of the last step size (set per instance by _substeps)

    def _substeps(self, dt: float) -> int:
        """:func:`subpilot.integrate.substeps` of ``dt``, kept for the next step of the same size."""
        if dt != self._last_dt:
            self._last_n, self._last_dt = substeps(dt, self.max_substep_s), dt
        return self._last_n

    def _initial_state(self) -> list[float]:
        raise NotImplementedError

    def _check(self, t: float, x: Sequence[float]) -> None:
        """Raise :class:`ModelError` if ``x`` (at time ``t``) cannot go on."""
        if all_finite(x):
            return
        for name, value in zip(self.STATE_NAMES, x):
            if not math.isfinite(value):
                raise ModelError(f"{type(self).__name__} at t={t:.6g} s: state {name} is {value}")

    def initialize(self, t0: float, inputs: Sequence[float]) -> None:
        self._x = self._initial_state()

    def outputs(self, t: float, inputs: Sequence[float]) -> list[float]:
        return self.outputs_at(t, self._x, inputs)

    def advance(self, t: float, dt: float, inputs: Sequence[float]) -> None:
        x = rk4_advance(self.derivatives, t, np.array(self._x), dt, inputs, self.max_substep_s).tolist()
        self._check(t + dt, x)
        self._x = x

    def get_state(self) -> list[float]:
        return list(self._x)

    def set_state(self, state: Sequence[float]) -> None:
        n = len(self.STATE_NAMES)
        if len(state) != n:
            raise ValueError(f"state of length {len(state)}; allowed: {n} values {self.STATE_NAMES}")
        self._x = [float(v) for v in state]

    def state_vector(self) -> np.ndarray:
        return np.array(self._x, dtype=float)


class SixDofPlant(_PlantUnit):
    """Non-linear 6-DOF submarine (Appendix A), speed held by the propulsion law.

    Parameters
    ----------
    command_speed_kn:
        command speed u_c (kn) of the propulsion law; also the initial forward speed.
    initial_depth_ft, initial_pitch_deg, initial_yaw_deg:
        initial depth (ft, down), pitch (deg, bow up) and heading (deg).  The other
        states start at u = u_c, v = w = p = q = r = 0, roll = 0, x = y = 0, so
        z_dot(0) = -u_c sin(theta_0) (section II.C).
    trim_mode:
        "neutral": tanks in neutral trim for u_c (:func:`subpilot.trim.neutral_trim`);
        "explicit": tanks ``aux_tank_lb``, ``forward_tank_lb``, ``aft_tank_lb`` (lb).
    weight_error_lb:
        added to the auxiliary tank (+ = heavy), section V.
    forward_trim_lb:
        added to the forward tank and taken from the aft tank (+ = bow heavy).
    max_substep_s:
        largest RK4 sub-step (s).
    derivative_seed, derivative_spread:
        a robustness draw (:func:`subpilot.coefficients.perturbed_coefficients`): seed 0
        (default) is the nominal boat; a seed n > 0 scales each hydrodynamic derivative
        by its own factor, uniform in 1 +- spread (0.2), and the neutral trim is the
        perturbed boat's.  Mass, inertias, BG and the propulsion law are never scaled.

    Inputs: stern plane, bow plane, rudder (deg), and the two recovery inputs
    ``speed_command_kn`` (the propulsion's command speed, default the parameter
    ``command_speed_kn``) and ``blow_lb_s`` (ballast blow from the auxiliary tank,
    default 0), which may be left out of ``inputs`` (then their defaults).

    State (13): the 12 of :data:`subpilot.sixdof.STATE_NAMES`, u, v, w (ft/s), p, q,
    r (rad/s), roll, pitch, yaw (rad), x, y, depth (ft), and ``blown_lb``, the water
    blown from the auxiliary tank so far (lb, at most its contents ``blowable_lb``).
    """

    INPUTS = ("stern_plane_deg", "bow_plane_deg", "rudder_deg", "speed_command_kn", "blow_lb_s")
    OUTPUTS = ("depth_ft", "pitch_deg", "roll_deg", "yaw_deg", "speed_kn", "u_fps", "v_fps",
               "w_fps", "p_deg_s", "q_deg_s", "r_deg_s", "z_dot_fps", "x_ft", "y_ft")
    FEEDTHROUGH = {}
    VARIABLES = {**PLANE_INPUT_DOCS, **RECOVERY_INPUT_DOCS, **PLANT_OUTPUT_DOCS}
    INPUT_DEFAULTS = {"speed_command_kn": "command_speed_kn", "blow_lb_s": 0.0}
    PARAMETERS = {
        "command_speed_kn": _COMMON_PARAMETERS["command_speed_kn"],
        "initial_depth_ft": _COMMON_PARAMETERS["initial_depth_ft"],
        "initial_pitch_deg": _COMMON_PARAMETERS["initial_pitch_deg"],
        "initial_yaw_deg": "Initial heading, deg",
        "trim_mode": "'neutral': tanks in neutral trim for the command speed; 'explicit': aux/forward/aft tank lb "
                     "given",
        "aux_tank_lb": "Auxiliary (depth-control) tank content, lb, at the centre of gravity (explicit trim)",
        "forward_tank_lb": "Forward trim tank content, lb, at x = +175.5 ft (explicit trim)",
        "aft_tank_lb": "Aft trim tank content, lb, at x = -219.5 ft (explicit trim)",
        "weight_error_lb": "Overall weight error, lb, added to the auxiliary tank (+ heavy)",
        "forward_trim_lb": "Forward-trim error, lb moved from the aft to the forward tank (+ bow heavy)",
        "max_substep_s": _COMMON_PARAMETERS["max_substep_s"],
        "derivative_seed": "Robustness draw: 0 = the nominal boat; n > 0 scales every hydrodynamic derivative "
                           "(X', Y', Z', K', M', N' of coefficients.toml) by its own factor drawn uniformly in "
                           "1 +- derivative_spread (numpy default_rng(n), derivatives in name order); neutral "
                           "trim is that of the perturbed boat",
        "derivative_spread": "Half-width of the robustness draw's factors (0.2: uniform 0.8-1.2); unused with "
                             "derivative_seed = 0",
    }
    UNITS_OF = {"derivative_seed": "1", "derivative_spread": "1"}
    CHOICES = {"trim_mode": TRIM_MODES}
    RANGES = {**_PlantUnit.RANGES, "derivative_seed": Range(0.0, 2.0 ** 32 - 1.0),
              "derivative_spread": Range(0.0, 1.0)}
    STATE_NAMES = STATE_NAMES + ("blown_lb",)

    def __init__(self, *, command_speed_kn: float = 11.0, initial_depth_ft: float = 0.0,
                 initial_pitch_deg: float = 0.0, initial_yaw_deg: float = 0.0,
                 trim_mode: str = "neutral", aux_tank_lb: float = 0.0,
                 forward_tank_lb: float = 0.0, aft_tank_lb: float = 0.0,
                 weight_error_lb: float = 0.0, forward_trim_lb: float = 0.0,
                 max_substep_s: float = 0.01, derivative_seed: int = 0, derivative_spread: float = 0.2):
        self.derivative_seed, self.derivative_spread = check_draw(derivative_seed, derivative_spread)
        #: the coefficients of this boat: the data file's, or those of the robustness draw
        self.coefficients = perturbed_coefficients(self.derivative_seed, self.derivative_spread)
        self.command_speed_kn = check_positive("command_speed_kn", command_speed_kn, " (ahead motion)")
        self.initial_depth_ft = check_finite("initial_depth_ft", initial_depth_ft)
        self.initial_pitch_deg = _check_pitch(initial_pitch_deg)
        self.initial_yaw_deg = check_finite("initial_yaw_deg", initial_yaw_deg)
        self.max_substep_s = check_positive("max_substep_s", max_substep_s)
        if trim_mode not in TRIM_MODES:
            raise ValueError(f"trim_mode={trim_mode!r}; allowed: {TRIM_MODES}")
        self.u_c = kn_to_fps(self.command_speed_kn)
        tanks = {"aux_tank_lb": aux_tank_lb, "forward_tank_lb": forward_tank_lb,
                 "aft_tank_lb": aft_tank_lb}
        if trim_mode == "neutral":
            given = [name for name, value in tanks.items() if value != 0.0]
            if given:
                raise ValueError(f"{given[0]}={tanks[given[0]]!r}; allowed: only with "
                                 f"trim_mode='explicit' (trim_mode is 'neutral')")
            base = neutral_trim(self.u_c, self.coefficients)
        else:
            for name, value in tanks.items():
                check_finite(name, value)
            base = TankLoad(float(aux_tank_lb), float(forward_tank_lb), float(aft_tank_lb))
        self.trim_mode = trim_mode
        self.tanks = base.out_of_trim(check_finite("weight_error_lb", weight_error_lb),
                                      check_finite("forward_trim_lb", forward_trim_lb))
        self.model = SixDofModel(self.u_c, self.tanks, self.coefficients)
        #: what the blow can remove: the auxiliary tank's contents (lb, none if it is not full of water)
        self.blowable_lb = max(self.tanks.aux_lb, 0.0)
        self._base_tanks = (self.model.ship.W_t, self.model.ship.W_m)
        self._operating = (self.u_c, 0.0)   # (u_c ft/s, blown lb) the model's constants hold
        self._x = self._initial_state()
        self._blown = 0.0

    def initialize(self, t0: float, inputs: Sequence[float]) -> None:
        super().initialize(t0, inputs)
        self._blown = 0.0
        self._hold(self.u_c, 0.0)

    def _initial_state(self) -> list[float]:
        x = [0.0] * 12
        x[U] = self.u_c
        x[THETA] = self.initial_pitch_deg * RAD_PER_DEG
        x[PSI] = self.initial_yaw_deg * RAD_PER_DEG
        x[Z0] = self.initial_depth_ft
        return x

    def _check(self, t: float, x: Sequence[float]) -> None:
        if x[U] > 0.0 and abs(x[THETA] * DEG_PER_RAD) < MAX_PITCH_DEG and all_finite(x):
            return  # the usual case, in one test
        super()._check(t, x)
        pitch_deg = x[THETA] * DEG_PER_RAD
        if abs(pitch_deg) >= MAX_PITCH_DEG:
            raise ModelError(f"SixDofPlant at t={t:.6g} s: state pitch_rad is {x[THETA]:.6g} rad "
                             f"({pitch_deg:.6g} deg), |pitch| >= {MAX_PITCH_DEG} deg "
                             f"(Euler-angle singularity)")
        if x[U] <= 0.0:
            raise ModelError(f"SixDofPlant at t={t:.6g} s: state u_fps is {x[U]:.6g} ft/s "
                             f"(forward speed <= 0: the model is for ahead motion)")

    # -- the recovery inputs: command speed and ballast blow ---------------------------
    def _recovery_inputs(self, t: float, inputs: Sequence[float]) -> tuple[float, float]:
        """(u_c ft/s, blow lb/s) of the inputs; their defaults when ``inputs`` holds only
        the three surfaces (the Python API of the planes-only plant)."""
        if len(inputs) < 5:
            return self.u_c, 0.0
        speed_kn, blow = inputs[3], inputs[4]
        if speed_kn == self.command_speed_kn and blow == 0.0:
            return self.u_c, 0.0   # the usual case: the parameter's command speed, no blow
        for name, value in (("speed_command_kn", speed_kn), ("blow_lb_s", blow)):
            if not value >= 0.0 or not math.isfinite(value):
                raise ModelError(f"SixDofPlant at t={t:.6g} s: input {name} = {value!r}; allowed: a finite "
                                 f"value >= 0")
        return kn_to_fps(speed_kn), blow

    def _hold(self, u_c: float, blown_lb: float) -> None:
        """The model's constants for command speed ``u_c`` (ft/s) and ``blown_lb`` blown
        from the auxiliary tank (at x_aux), if they changed."""
        if (u_c, blown_lb) != self._operating:
            weight, moment = self._base_tanks
            self.model.set_operating_point(u_c, weight - blown_lb,
                                           moment - self.model.coef.x_aux * blown_lb)
            self._operating = (u_c, blown_lb)

    def advance(self, t: float, dt: float, inputs: Sequence[float]) -> None:
        # RK4 in equal sub-steps, as subpilot.integrate.rk4_advance, on the
        # model's (possibly compiled) path; the blown mass grows at the blow rate
        # until the tank is empty (exactly), the equations holding its mid-step value
        n = self._substeps(dt)
        if n == 0:
            return
        u_c, blow = self._recovery_inputs(t, inputs)
        blown = self._blown
        if blow != 0.0 or blown != 0.0:
            cap = self.blowable_lb
            self._hold(u_c, min(blown + 0.5 * blow * dt, cap))
            blown = min(blown + blow * dt, cap)
        else:
            self._hold(u_c, 0.0)
        x = self.model.advance(self._x, n, dt / n, inputs[0] * RAD_PER_DEG, inputs[1] * RAD_PER_DEG,
                               inputs[2] * RAD_PER_DEG)
        self._check(t + dt, x)
        self._x, self._blown = x, blown

    def get_state(self) -> list[float]:
        return list(self._x) + [self._blown]

    def set_state(self, state: Sequence[float]) -> None:
        super().set_state(state)
        *x, blown = self._x
        if not 0.0 <= blown <= self.blowable_lb:
            raise ValueError(f"state blown_lb = {blown!r}; allowed: 0 to {self.blowable_lb!r} lb "
                             f"(the auxiliary tank's contents)")
        self._x, self._blown = x, blown

    def state_vector(self) -> np.ndarray:
        return np.array(list(self._x) + [self._blown], dtype=float)

    # -- continuous-time form ---------------------------------------------------
    def derivatives(self, t: float, x: np.ndarray, inputs: Sequence[float]) -> np.ndarray:
        """d/dt of the 12 rigid-body states and of the blown mass (lb/s: the blow
        rate until the tank is empty)."""
        *rigid, blown = x.tolist()
        u_c, blow = self._recovery_inputs(t, inputs)
        self._hold(u_c, blown)
        d = self.model.derivatives(rigid, inputs[0] * RAD_PER_DEG, inputs[1] * RAD_PER_DEG,
                                   inputs[2] * RAD_PER_DEG)
        return np.array(list(d) + [blow if blown < self.blowable_lb else 0.0])

    def project(self, t: float, x: np.ndarray, inputs: Sequence[float]) -> np.ndarray:
        if x[12] > self.blowable_lb:   # the tank is empty
            x = x.copy()
            x[12] = self.blowable_lb
        return x

    def outputs_at(self, t: float, x: Sequence[float], inputs: Sequence[float]) -> list[float]:
        u, v, w, p, q, r, phi, theta, psi, x0, y0, z0 = (x.tolist() if isinstance(x, np.ndarray) else x)[:12]
        return [z0, theta * DEG_PER_RAD, phi * DEG_PER_RAD, psi * DEG_PER_RAD, fps_to_kn(u),
                u, v, w, p * DEG_PER_RAD, q * DEG_PER_RAD, r * DEG_PER_RAD,
                depth_rate(u, v, w, phi, theta), x0, y0]


class LinearPlant(_PlantUnit):
    """Linear vertical-plane model of section II.B at a constant command speed.

    Parameters
    ----------
    command_speed_kn:
        command speed UC (kn), constant.
    initial_depth_ft, initial_pitch_deg:
        initial depth (ft) and pitch (deg); z_dot(0) = -UC sin(theta_0) and q(0) = 0,
        as the thesis starts its linear model (section II.C).
    max_substep_s:
        largest RK4 sub-step (s).

    Inputs as :class:`SixDofPlant`; ``rudder_deg`` is accepted for a common interface
    but unused: the linear model is the vertical plane only.
    State: z_dot (ft/s), q (rad/s), theta (rad), depth (ft).
    Outputs: speed_kn and u_fps are the constant command speed; w_fps is the
    linearised z_dot + UC theta.
    """

    INPUTS = ("stern_plane_deg", "bow_plane_deg", "rudder_deg")
    OUTPUTS = ("depth_ft", "pitch_deg", "speed_kn", "u_fps", "w_fps", "q_deg_s", "z_dot_fps")
    FEEDTHROUGH = {}
    VARIABLES = {**{name: PLANT_OUTPUT_DOCS.get(name) or PLANE_INPUT_DOCS[name] for name in INPUTS + OUTPUTS},
                 "rudder_deg": "Rudder angle, deg: accepted so that this unit can replace SubmarinePlant; "
                               "the vertical-plane model does not use it"}
    PARAMETERS = _COMMON_PARAMETERS
    STATE_NAMES = ("z_dot_fps", "q_rad_s", "pitch_rad", "depth_ft")

    def __init__(self, *, command_speed_kn: float = 11.0, initial_depth_ft: float = 0.0,
                 initial_pitch_deg: float = 0.0, max_substep_s: float = 0.01):
        self.command_speed_kn = check_positive("command_speed_kn", command_speed_kn, " (ahead motion)")
        self.initial_depth_ft = check_finite("initial_depth_ft", initial_depth_ft)
        self.initial_pitch_deg = _check_pitch(initial_pitch_deg)
        self.max_substep_s = check_positive("max_substep_s", max_substep_s)
        self.u_c = kn_to_fps(self.command_speed_kn)
        A, B = state_matrices(self.u_c)
        self._a = tuple(tuple(float(a) for a in row) for row in A[:2])
        self._b = tuple(tuple(float(b) for b in row) for row in B[:2])
        self._rk4_maps: dict[float, tuple[tuple[tuple[float, ...], ...], tuple[tuple[float, ...], ...]]] = {}
        self._x = self._initial_state()

    def _initial_state(self) -> list[float]:
        theta0 = self.initial_pitch_deg * RAD_PER_DEG
        return [-self.u_c * math.sin(theta0), 0.0, theta0, self.initial_depth_ft]

    def system_matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """(A 4x4, B 4x2): ``x' = A x + B (stern, bow)`` in rad, the states of
        :data:`STATE_NAMES` (what :meth:`derivatives` evaluates)."""
        (a11, a12, a13), (a21, a22, a23) = self._a
        (b11, b12), (b21, b22) = self._b
        A = np.array([[a11, a12, a13, 0.0], [a21, a22, a23, 0.0], [0.0, 1.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]])
        B = np.array([[b11, b12], [b21, b22], [0.0, 0.0], [0.0, 0.0]])
        return A, B

    def rk4_map(self, h: float) -> tuple[tuple[tuple[float, ...], ...], tuple[tuple[float, ...], ...]]:
        """(Phi, Gamma) of one classical RK4 step of ``h`` s on this linear model with
        the planes held: RK4 applied to ``x' = A x + B u`` *is* the affine map
        ``x + (Phi - I) x + Gamma u`` with ``Phi = I + M + M^2/2 + M^3/6 + M^4/24``
        and ``Gamma = (I + M/2 + M^2/6 + M^3/24) h B`` (``M = h A``), an identity of
        the four stages, not an approximation of them: the same integrator as
        :func:`subpilot.integrate.rk4_step` of :meth:`derivatives`, evaluated in
        closed form (agreement to rounding: tests/test_performance_paths.py).
        Returned as rows of floats, cached per step size."""
        maps = self._rk4_maps.get(h)
        if maps is None:
            A, B = self.system_matrices()
            M = h * A
            M2 = M @ M
            M3 = M2 @ M
            eye = np.eye(4)
            phi = eye + M + M2 / 2.0 + M3 / 6.0 + (M3 @ M) / 24.0
            gamma = (eye + M / 2.0 + M2 / 6.0 + M3 / 24.0) @ (h * B)
            if len(self._rk4_maps) >= 32:
                self._rk4_maps.clear()
            maps = self._rk4_maps[h] = (tuple(tuple(float(v) for v in row) for row in phi),
                                        tuple(tuple(float(v) for v in row) for row in gamma))
        return maps

    def advance(self, t: float, dt: float, inputs: Sequence[float]) -> None:
        # RK4 in equal sub-steps (subpilot.integrate.rk4_advance), each the
        # closed-form map of rk4_map
        n = self._substeps(dt)
        if n == 0:
            return
        (p0, p1, p2, p3), (g0, g1, g2, g3) = self.rk4_map(dt / n)
        ds, db = inputs[0] * RAD_PER_DEG, inputs[1] * RAD_PER_DEG
        x0, x1, x2, x3 = self._x
        for _ in range(n):
            x0, x1, x2, x3 = (p0[0] * x0 + p0[1] * x1 + p0[2] * x2 + p0[3] * x3 + g0[0] * ds + g0[1] * db,
                              p1[0] * x0 + p1[1] * x1 + p1[2] * x2 + p1[3] * x3 + g1[0] * ds + g1[1] * db,
                              p2[0] * x0 + p2[1] * x1 + p2[2] * x2 + p2[3] * x3 + g2[0] * ds + g2[1] * db,
                              p3[0] * x0 + p3[1] * x1 + p3[2] * x2 + p3[3] * x3 + g3[0] * ds + g3[1] * db)
        x = [x0, x1, x2, x3]
        self._check(t + dt, x)
        self._x = x

    def derivatives(self, t: float, x: np.ndarray, inputs: Sequence[float]) -> np.ndarray:
        z_dot, q, theta, _ = x.tolist()
        ds, db = inputs[0] * RAD_PER_DEG, inputs[1] * RAD_PER_DEG
        (a11, a12, a13), (a21, a22, a23) = self._a
        (b11, b12), (b21, b22) = self._b
        return np.array([a11 * z_dot + a12 * q + a13 * theta + b11 * ds + b12 * db,
                         a21 * z_dot + a22 * q + a23 * theta + b21 * ds + b22 * db,
                         q,
                         z_dot])

    def outputs_at(self, t: float, x: Sequence[float], inputs: Sequence[float]) -> list[float]:
        z_dot, q, theta, depth = x.tolist() if isinstance(x, np.ndarray) else x
        return [depth, theta * DEG_PER_RAD, self.command_speed_kn, self.u_c, z_dot + self.u_c * theta,
                q * DEG_PER_RAD, z_dot]
