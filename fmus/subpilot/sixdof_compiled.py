"""The 6-DOF plant's integration on floats, and its optional numba compilation.

:mod:`subpilot.sixdof` is the physics (Appendix A).  This module is what makes it
fast, and nothing else:

* :func:`advance`, classical RK4 on the 12-tuple state with the planes held: the
  arithmetic of :func:`subpilot.integrate.rk4_step`, on tuples of floats (the one
  sequence that is fast both as Python and compiled, no allocation there), so
  that the compiled path compiles it together with the right-hand side;
* the compiled path (:mod:`subpilot.compiled`): numba compiles the very functions
  of :mod:`subpilot.sixdof` and of this module (:data:`COMPILED_FUNCTIONS`),
  reading the constants from numpy records (:func:`coefficient_record`) through
  the ``*_records`` entry points;
* :func:`run_path`: the constants and functions a :class:`SixDofModel` runs, on the
  backend this process chose, and :class:`SixDofModel`, the model the plant, the
  trim and the analysis use (here, not in :mod:`subpilot.sixdof`: the physics
  imports no compiler).
"""
from __future__ import annotations

import dataclasses
from functools import lru_cache
from typing import Sequence

from . import sixdof
from .coefficients import load_coefficients
from .compiled import backend, compile_functions, record
from .sixdof import ShipConstants, derivatives


def advance(coef, ship, x, n: int, h: float, ds: float, db: float, dr: float) -> tuple[float, ...]:
    """``n`` classical RK4 steps of ``h`` (s) from the state ``x`` (a 12-tuple) with
    planes and rudder held (rad), arguments as :func:`subpilot.sixdof.forces`.
    Returns the new state (a 12-tuple)."""
    half = 0.5 * h
    sixth = h / 6.0
    for _ in range(n):
        k1 = derivatives(coef, ship, x, ds, db, dr)
        k2 = derivatives(coef, ship, _axpy(x, half, k1), ds, db, dr)
        k3 = derivatives(coef, ship, _axpy(x, half, k2), ds, db, dr)
        k4 = derivatives(coef, ship, _axpy(x, h, k3), ds, db, dr)
        x = _rk4_sum(x, sixth, k1, k2, k3, k4)
    return x


# Vector arithmetic on the 12-tuple state, written out.
def _axpy(x, a: float, k) -> tuple[float, ...]:
    """``x + a k``."""
    return (x[0] + a * k[0], x[1] + a * k[1], x[2] + a * k[2], x[3] + a * k[3],
            x[4] + a * k[4], x[5] + a * k[5], x[6] + a * k[6], x[7] + a * k[7],
            x[8] + a * k[8], x[9] + a * k[9], x[10] + a * k[10], x[11] + a * k[11])


def _rk4_sum(x, b: float, k1, k2, k3, k4) -> tuple[float, ...]:
    """``x + b (k1 + 2 k2 + 2 k3 + k4)``."""
    return (x[0] + b * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
            x[1] + b * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
            x[2] + b * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2]),
            x[3] + b * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3]),
            x[4] + b * (k1[4] + 2.0 * k2[4] + 2.0 * k3[4] + k4[4]),
            x[5] + b * (k1[5] + 2.0 * k2[5] + 2.0 * k3[5] + k4[5]),
            x[6] + b * (k1[6] + 2.0 * k2[6] + 2.0 * k3[6] + k4[6]),
            x[7] + b * (k1[7] + 2.0 * k2[7] + 2.0 * k3[7] + k4[7]),
            x[8] + b * (k1[8] + 2.0 * k2[8] + 2.0 * k3[8] + k4[8]),
            x[9] + b * (k1[9] + 2.0 * k2[9] + 2.0 * k3[9] + k4[9]),
            x[10] + b * (k1[10] + 2.0 * k2[10] + 2.0 * k3[10] + k4[10]),
            x[11] + b * (k1[11] + 2.0 * k2[11] + 2.0 * k3[11] + k4[11]))


# -- the compiled path ------------------------------------------------------------------
def advance_records(coef, ship, x, n: int, h: float, ds: float, db: float, dr: float) -> tuple[float, ...]:
    """:func:`advance` with ``coef`` and ``ship`` as one-element record arrays
    (:func:`subpilot.compiled.record`): an entry point of the compiled path."""
    return advance(coef[0], ship[0], x, n, h, ds, db, dr)


def derivatives_records(coef, ship, x, ds: float, db: float, dr: float) -> tuple[float, ...]:
    """:func:`subpilot.sixdof.derivatives` with ``coef`` and ``ship`` as one-element
    record arrays: an entry point of the compiled path."""
    return derivatives(coef[0], ship[0], x, ds, db, dr)


#: the functions the compiled path compiles (they call each other): subpilot.sixdof's, then this module's
COMPILED_FUNCTIONS = ("sign", "depth_rate", "forces", "_dot6", "derivatives", "_axpy", "_rk4_sum", "advance",
                      "advance_records", "derivatives_records")


@lru_cache(maxsize=None)
def compiled() -> dict:
    """The numba-compiled twins of :data:`COMPILED_FUNCTIONS` (compiled or loaded
    from the cache on first use), in one namespace: this module's over
    :mod:`subpilot.sixdof`'s."""
    return compile_functions({**vars(sixdof), **globals()}, COMPILED_FUNCTIONS)


@lru_cache(maxsize=8)
def coefficient_record(coef):
    """The coefficients as a numpy record, one per set of values (the coefficient
    objects are frozen and hashable)."""
    return record({f.name: getattr(coef, f.name) for f in dataclasses.fields(coef)})


def run_path(coef, ship) -> tuple:
    """``(coef, ship, derivatives, advance)`` as this process's backend takes them:
    records and the compiled entry points (numba), or the objects and the plain
    functions (Python)."""
    if backend() == "numba":
        functions = compiled()
        return (coefficient_record(coef), record(ship.as_dict()),
                functions["derivatives_records"], functions["advance_records"])
    return coef, ship, derivatives, advance


class SixDofModel:
    """Right-hand side of Appendix A for one command speed and one tank load.

    Parameters
    ----------
    command_speed_fps:
        u_c, the command speed (ft/s) of the propulsion law.
    tanks:
        object with ``aux_lb``, ``forward_lb``, ``aft_lb`` (lb), e.g.
        :class:`subpilot.trim.TankLoad`.
    coefficients:
        the values of ``coefficients.toml`` (default: the package's data file).

    ``coef`` (the coefficients) and ``ship`` (:class:`ShipConstants`) are what the
    equations read: :func:`subpilot.sixdof.forces` and :func:`subpilot.sixdof.derivatives`,
    integrated by :func:`advance` on the path :func:`subpilot.compiled.backend` chose
    (numba-compiled or pure Python).
    """

    def __init__(self, command_speed_fps: float, tanks, coefficients=None):
        self.coef = load_coefficients() if coefficients is None else coefficients
        self.ship = ShipConstants.of(self.coef, command_speed_fps, tanks)
        self._path = None   # (coef, ship, derivatives, advance) as the backend takes them, made on first use

    def _run_path(self) -> tuple:
        if self._path is None:
            self._path = run_path(self.coef, self.ship)
        return self._path

    def forces(self, x: Sequence[float], ds: float, db: float, dr: float) -> tuple[float, ...]:
        """:func:`subpilot.sixdof.forces` of this model (pure Python)."""
        return sixdof.forces(self.coef, self.ship, x, ds, db, dr)

    def derivatives(self, x: Sequence[float], ds: float, db: float, dr: float) -> list[float]:
        """d/dt of the 12 states (order :data:`subpilot.sixdof.STATE_NAMES`); planes and rudder in rad."""
        coef, ship, rhs, _ = self._run_path()
        return list(rhs(coef, ship, tuple(x), ds, db, dr))

    def set_operating_point(self, command_speed_fps: float, tank_weight_lb: float, tank_moment_lb_ft: float) -> None:
        """Hold the propulsion's command speed u_c (ft/s) and the tanks' weight W_t (lb)
        and moment W_m (lb ft) at these values from now on (constants of the
        equations over a step: the plant changes them between steps when its command
        speed or its ballast blow input changes).  The mass matrix does not depend on
        them."""
        ship = self.ship
        ship.u_c, ship.W_t, ship.W_m = float(command_speed_fps), float(tank_weight_lb), float(tank_moment_lb_ft)
        if self._path is not None and self._path[1] is not ship:   # the compiled path's record
            rec = self._path[1][0]
            rec["u_c"], rec["W_t"], rec["W_m"] = ship.u_c, ship.W_t, ship.W_m

    def advance(self, x: Sequence[float], n: int, h: float, ds: float, db: float, dr: float) -> tuple[float, ...]:
        """``n`` RK4 steps of ``h`` s, planes and rudder held (rad)
        (:func:`advance`); returns the 12 states as a tuple."""
        coef, ship, _, run = self._run_path()
        return run(coef, ship, tuple(x), n, h, ds, db, dr)
