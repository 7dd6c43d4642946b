"""Descriptions of the FMUs' variables, shared by the FMU scripts.

Parameter defaults are not repeated here: :func:`parameters_of` reads them from the
unit class's constructor, the one place they are defined.
"""
from __future__ import annotations

import inspect

from subpilot.fmi_adapter import Parameter

PLANE_INPUT_DOCS = {
    "stern_plane_deg": "Stern plane angle delta_s, deg; positive dives the boat: trailing edge down, an upward "
                       "normal force at the stern (Z'ds < 0) and a bow-down pitching moment (M'ds < 0), so the "
                       "boat pitches bow down and goes deeper; negative rises it",
    "bow_plane_deg": "Bow (fairwater) plane angle delta_b, deg; positive rises the boat: an upward force and a "
                     "bow-up pitching moment (Z'db < 0, M'db > 0); negative dives it",
    "rudder_deg": "Rudder angle delta_r, deg; positive turns the boat to port (yaw decreasing; Y'dr > 0, "
                  "N'dr < 0); negative to starboard",
}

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

COMPENSATOR_DOCS = {
    "ordered_depth_ft": "Ordered depth, ft, positive down",
    "ordered_pitch_deg": "Ordered pitch angle, deg, positive bow up",
    "depth_ft": "Measured depth, ft",
    "pitch_deg": "Measured pitch angle, deg",
    "speed_fps": "Speed used by the error limiter LIM(U), ft/s: the measured forward speed u (non-linear runs)",
    "stern_plane_command_deg": "Stern plane command to the stern-plane actuator, deg",
    "bow_plane_command_deg": "Bow plane command to the bow-plane actuator, deg",
}

ACTUATOR_DOCS = {
    "command_deg": "Commanded plane or rudder angle, deg",
    "speed_fps": "Measured forward speed, ft/s, for the speed-dependent limit schedule",
    "angle_deg": "Actual plane or rudder angle, deg (lagged, limited)",
}

ACTUATORS_DOCS = {
    "stern_plane_command_deg": "Commanded stern plane angle, deg",
    "bow_plane_command_deg": "Commanded bow plane angle, deg",
    "rudder_command_deg": "Commanded rudder angle, deg",
    "speed_fps": "Measured forward speed, ft/s, for the speed-dependent limit schedule of the planes",
    "stern_plane_deg": "Actual stern plane angle delta_s, deg (lagged, limited)",
    "bow_plane_deg": "Actual bow plane angle delta_b, deg (lagged, limited)",
    "rudder_deg": "Actual rudder angle delta_r, deg (lagged, limited)",
}

PARAMETER_DOCS = {
    # plants
    "command_speed_kn": "Command speed u_c, kn: the plants start at u = u_c, w = 0 (the linear model's "
                        "constant speed); the error limiter uses it when limit_speed_source = 'command'",
    "initial_depth_ft": "Initial depth, ft",
    "initial_pitch_deg": "Initial pitch angle theta_0, deg (z_dot(0) = -u_c sin theta_0)",
    "initial_yaw_deg": "Initial heading, deg",
    "trim_mode": "'neutral': tanks in neutral trim for the command speed; 'explicit': aux/forward/aft tank lb given",
    "aux_tank_lb": "Auxiliary (depth-control) tank content, lb, at the centre of gravity (explicit trim)",
    "forward_tank_lb": "Forward trim tank content, lb, at x = +175.5 ft (explicit trim)",
    "aft_tank_lb": "Aft trim tank content, lb, at x = -219.5 ft (explicit trim)",
    "weight_error_lb": "Overall weight error, lb, added to the auxiliary tank (+ heavy)",
    "forward_trim_lb": "Forward-trim error, lb moved from the aft to the forward tank (+ bow heavy)",
    "max_substep_s": "Largest internal RK4 sub-step, s; each communication step is split into equal sub-steps",
    # steady-state decoupling
    "K1": "Gain of gc11 = K1 (s+z1)^2/(s+p1)^2 on the limited depth error, rad/ft (text form; 1.5 = DSL 0.015)",
    "K2": "Gain of gc22 = K2 (s+z2)/(s+p2) on the pitch error, rad/rad (text form; 60 = DSL 3)",
    "depth_zero_rad_s": "Double zero z1 of gc11, rad/s",
    "depth_pole_rad_s": "Double pole p1 of gc11, rad/s",
    "pitch_zero_rad_s": "Zero z2 of gc22, rad/s",
    "pitch_pole_rad_s": "Pole p2 of gc22, rad/s",
    "error_limit_on": "Limit the depth error (LIM(U) for steady-state decoupling; the time schedule for total decoupling)",
    "limit_speed_source": "Speed U of the error limiter: 'measured' (input speed_fps) or 'command' (command_speed_kn)",
    # total decoupling
    "limit_initial_ft": "Depth-error limit before the ramp, ft",
    "limit_ramp_start_s": "Absolute time at which the depth-error limit starts to rise, s",
    "limit_rate_ft_s": "Rise rate of the depth-error limit, ft/s",
    "limit_final_ft": "Final depth-error limit, ft",
    # actuator
    "time_constant_s": "Time constant of the first-order actuator lag, s (DSL REALPL(0.667))",
    "limiter_on": "Apply the position (and rate) limits; off reproduces the thesis's unclamped runs",
    "max_angle_deg": "Mechanical position limit, deg",
    "speed_schedule_on": "Use the speed-dependent limit min(max_angle, gain * LIM(U)) on the measured speed",
    "schedule_gain_rad_per_ft": "Design gain of the speed-dependent plane limit, rad/ft (0.015)",
    "rate_limit_deg_s": "Rate limit, deg/s (0: none)",
    "initial_angle_deg": "Initial angle, deg",
    "initial_stern_plane_deg": "Initial stern plane angle, deg",
    "initial_bow_plane_deg": "Initial bow plane angle, deg",
    "initial_rudder_deg": "Initial rudder angle, deg",
}

#: PlaneActuators: the schedule applies to the planes, not the rudder
ACTUATORS_PARAMETER_DOCS = dict(
    PARAMETER_DOCS,
    speed_schedule_on="Stern and bow planes: use the speed-dependent limit min(max_angle, gain * LIM(U)) on the "
                      "measured speed (the rudder keeps max_angle_deg)")

PARAMETER_UNITS = {"K1": "rad/ft", "K2": "1"}


def parameters_of(unit_cls: type, exclude: tuple[str, ...] = (),
                  docs: dict[str, str] | None = None) -> tuple[Parameter, ...]:
    """FMU parameters from a unit class's constructor keywords and their defaults
    (descriptions from ``docs``, default :data:`PARAMETER_DOCS`)."""
    docs = PARAMETER_DOCS if docs is None else docs
    params = []
    for name, p in inspect.signature(unit_cls.__init__).parameters.items():
        if name == "self" or name in exclude or p.kind in (p.VAR_KEYWORD, p.VAR_POSITIONAL):
            continue
        if p.default is inspect.Parameter.empty:
            raise TypeError(f"{unit_cls.__name__}.{name} has no default")
        default = p.default
        if isinstance(default, int) and not isinstance(default, bool):
            default = float(default)
        if default is None:
            raise TypeError(f"{unit_cls.__name__}.{name}: default None cannot be an FMU parameter")
        params.append(Parameter(name, default, docs[name], PARAMETER_UNITS.get(name)))
    return tuple(params)
