"""Neutral trim and out-of-trim tank loads (section V; coefficients.md, section 5).

"In trim" at command speed u_c (zero planes, level, constant depth) means the three
tanks cancel the residual force and moment Z'* and M'* of the hull:

    total tank weight  W_t = -rho/2 L^2 Z'* u_c^2          (auxiliary tank)
    forward = -aft         = rho/2 L^3 M'* u_c^2 / (x_F - x_A)

This closed form replaces the lost Fig. 108 and reproduces the DSL's 11 kn tank
contents within about 1 %.  :func:`solve_neutral_trim` finds the same load
numerically from the non-linear equations, as a check.  Out-of-trim runs start
from the neutral load and add a weight error to the auxiliary tank (+ = heavy) or a
forward-trim error (+ lb forward, the same lb taken from aft).

Every function takes the coefficients it trims (default: the data file's), so a
perturbed boat (a robustness draw, :func:`subpilot.coefficients.perturbed_coefficients`)
is trimmed with its own Z'* and M'*: the closed form is exact for the non-linear
equations (at u = u_c, level, at rest, only Z'* u^2, M'* u^2 and the tanks act), so the
perturbed boat starts in equilibrium.
"""
from __future__ import annotations

from dataclasses import dataclass

from .coefficients import load_coefficients
from .sixdof_compiled import SixDofModel


@dataclass(frozen=True)
class TankLoad:
    """Tank contents in lb (+ = water in the tank: heavy)."""
    aux_lb: float
    forward_lb: float
    aft_lb: float

    def normalised(self, coefficients=None) -> tuple[float, float, float]:
        """(auxiliary, forward, aft) / (rho/2 L^3): the DSL's AU, FT, AT."""
        c = load_coefficients() if coefficients is None else coefficients
        scale = 0.5 * c.rho * c.L ** 3
        return self.aux_lb / scale, self.forward_lb / scale, self.aft_lb / scale

    def out_of_trim(self, weight_error_lb: float = 0.0, forward_trim_lb: float = 0.0) -> "TankLoad":
        """This load plus a weight error (auxiliary tank, + heavy) and a forward-trim
        error (+ lb forward, the same taken from aft)."""
        return TankLoad(self.aux_lb + weight_error_lb,
                        self.forward_lb + forward_trim_lb,
                        self.aft_lb - forward_trim_lb)


def neutral_trim(command_speed_fps: float, coefficients=None) -> TankLoad:
    """Closed-form neutral trim at command speed u_c (ft/s)."""
    c = load_coefficients() if coefficients is None else coefficients
    half_rho = 0.5 * c.rho
    uc2 = command_speed_fps * command_speed_fps
    total = -half_rho * c.L ** 2 * c.Zstar * uc2
    forward = half_rho * c.L ** 3 * c.Mstar * uc2 / (c.x_F - c.x_A)
    return TankLoad(aux_lb=total, forward_lb=forward, aft_lb=-forward)


def solve_neutral_trim(command_speed_fps: float, coefficients=None) -> TankLoad:
    """Numerical neutral trim: the auxiliary and forward-tank weights (aft = -forward)
    that zero w_dot and q_dot of the non-linear model at u = u_c, all else zero."""
    c = load_coefficients() if coefficients is None else coefficients
    state = [command_speed_fps] + [0.0] * 11
    scale = 0.5 * c.rho * c.L ** 3   # solve in DSL units for a well-scaled problem

    def residual(z):
        load = TankLoad(z[0] * scale, z[1] * scale, -z[1] * scale)
        d = SixDofModel(command_speed_fps, load, c).derivatives(state, 0.0, 0.0, 0.0)
        return [d[2], d[4] * c.L]

    from scipy.optimize import fsolve  # here, not at import: an FMU's start-up would pay 0.6 s for it

    solution, info, ier, msg = fsolve(residual, [0.0, 0.0], full_output=True, xtol=1e-13)
    if ier != 1:
        raise RuntimeError(f"neutral trim at {command_speed_fps} ft/s did not converge: {msg}")
    aux, forward = float(solution[0]) * scale, float(solution[1]) * scale
    return TankLoad(aux, forward, -forward)
