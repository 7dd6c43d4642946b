"""Non-linear six-degree-of-freedom submarine model (Appendix A of the thesis).

The "Standard Equations of Motion" of Gertler & Hagen (1967) as Nitsche & Luessow
print them in Appendix A, sections A (axial force) to G (auxiliary equations), with
the corrections of coefficients.md, sections 1-3:

* body axes at the centre of gravity (x_G = y_G = z_G = 0), x forward, y starboard,
  z down; pitch positive bow up; earth axes x, y horizontal, z = depth (down);
* a force term reads rho/2 L^k X' (velocities) with k fixed by dimensions; the
  OCR's powers of L are corrected where they are wrong (lateral force: the Y'vdot,
  Y'wp, ``Y'v|r|`` group and the Y'r, ``Y'|r|dr``, Y'p group take L^3; rolling moment:
  the K'pdot, K'qr, K'rdot, ``K'p|p|`` group takes L^5);
* every (n' - 1) term is zero, the vortex-shedding terms are not used, and the
  "multiplied by u/U near -90 degrees" variants are not used (Note 1 applies: the
  delta-Z'vp and delta-M'rp increments are part of Z'vp and M'rp);
* the ``Y'v|v|r`` line of section B (no coefficient printed, apparently a duplicate
  of the ``Y'v|r|`` term) is omitted;
* propulsion and resistance: (F_x)_P = rho/2 L^2 (a1 u^2 + a2 u u_c + a3 u_c^2);
* weight equals buoyancy except for three tank contents on the centreline at
  z = 0 (auxiliary at the CG, forward at x_F, aft at x_A);
* hydrostatic restoring moments -BG W sin(theta) (pitch) and
  -BG W sin(phi) cos(theta) (roll), BG W = BZB' rho/2 L^4;
* the six acceleration-dependent terms (added mass) are moved to the left and the
  constant 6x6 mass matrix is inverted once.

Terms with ``v/|v|`` use sign(v) with sign(0) = 0.  Planes and rudder are in rad here.

This module is the physics: :func:`forces` (sections A-F), :func:`derivatives`
(the mass matrix and section G) and the constants they read
(:class:`ShipConstants`).  It imports no compiler: their integration on floats,
:class:`subpilot.sixdof_compiled.SixDofModel` and the optional numba compilation
are :mod:`subpilot.sixdof_compiled`.

Backend-neutral: the equations call their elementary functions by the module-level
names of :data:`ELEMENTARY` (``sin``, ``cos``, ``sqrt``, ``fabs``, ``sign``), floats'
here.  A compiler or a tracer runs these very code objects with those names bound
to its own (:func:`subpilot.compiled.rebound`): numba its intrinsics, the native
build (``fmus/native/generate.py``) sympy's, so that one source gives the floats,
the compiled floats and the generated C.
"""
from __future__ import annotations

from math import cos, sin, sqrt
from typing import Sequence

import numpy as np

from .coefficients import load_coefficients

#: names of the 12 states, in the order of the state vector
STATE_NAMES = ("u_fps", "v_fps", "w_fps", "p_rad_s", "q_rad_s", "r_rad_s",
               "roll_rad", "pitch_rad", "yaw_rad", "x_ft", "y_ft", "depth_ft")
U, V, W, P, Q, R, PHI, THETA, PSI, X0, Y0, Z0 = range(12)


fabs = abs   # |x| (the name C and sympy's printer give it)


def sign(x: float) -> float:
    """sign(x) with sign(0) = 0 (the ``v/|v|``, ``w/|w|`` factors of Appendix A)."""
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


#: the elementary functions the equations call, by their module-level names: what a
#: tracer or a compiler binds to its own (subpilot.compiled.rebound)
ELEMENTARY = ("sin", "cos", "sqrt", "fabs", "sign")


class ShipConstants:
    """The dimensional constants of one ship (one command speed, one tank load) that
    the equations read besides the coefficients: ``k2 ... k5`` (rho/2 L^k), ``mass``
    (slug), ``Ix``, ``Iy``, ``Iz`` (slug ft^2), ``BGW`` (lb ft), the tank weight ``W_t``
    (lb) and moment ``W_m`` (lb ft), the command speed ``u_c`` (ft/s) and
    ``mass_inverse``, the inverse of the 6x6 mass matrix (rows of floats)."""

    __slots__ = ("k2", "k3", "k4", "k5", "mass", "Ix", "Iy", "Iz", "BGW", "W_t", "W_m", "u_c",
                 "mass_inverse")

    def __init__(self, **values):
        for name in self.__slots__:
            setattr(self, name, values[name])

    @classmethod
    def of(cls, coef, command_speed_fps: float, tanks) -> "ShipConstants":
        """The constants for the coefficients ``coef``, the command speed u_c (ft/s)
        and the tank load ``tanks`` (``aux_lb``, ``forward_lb``, ``aft_lb``, lb)."""
        ship = cls(**dimensional_constants(coef, float(command_speed_fps), tanks), mass_inverse=())
        inverse = np.linalg.inv(mass_matrix(coef, ship))
        ship.mass_inverse = tuple(tuple(float(a) for a in row) for row in inverse)
        return ship

    def as_dict(self) -> dict:
        return {name: getattr(self, name) for name in self.__slots__}


def dimensional_constants(coef, command_speed_fps: float, tanks) -> dict:
    """The constants of :class:`ShipConstants` but the inverse mass matrix, by name:
    the scales rho/2 L^k, mass and inertias, BG W, the tanks' weight and moment, u_c."""
    L, half_rho = coef.L, 0.5 * coef.rho
    k2, k3, k4, k5 = (half_rho * L ** k for k in (2, 3, 4, 5))   # rho/2 L^k: force and moment scales
    return dict(k2=k2, k3=k3, k4=k4, k5=k5,
                mass=coef.m * k3,                                  # m = m' rho/2 L^3 (slug)
                Ix=coef.Ix * k5, Iy=coef.Iy * k5, Iz=coef.Iz * k5,
                BGW=coef.BZB * k4,                                 # BG W (lb ft)
                # tanks: total weight W_t and moment W_m about the CG
                W_t=tanks.aux_lb + tanks.forward_lb + tanks.aft_lb,
                W_m=coef.x_aux * tanks.aux_lb + coef.x_F * tanks.forward_lb + coef.x_A * tanks.aft_lb,
                u_c=command_speed_fps)


def mass_matrix(coef, ship: ShipConstants) -> list[list[float]]:
    """Rigid-body mass and inertia plus the added-mass terms of Appendix A,
    rows X, Y, Z, K, M, N; columns u_dot, v_dot, w_dot, p_dot, q_dot, r_dot
    (nested lists: the same code builds the floats and the generated C)."""
    k3, k4, k5, m = ship.k3, ship.k4, ship.k5, ship.mass
    M = [[0.0] * 6 for _ in range(6)]
    M[0][U] = m - k3 * coef.Xudot
    M[1][V] = m - k3 * coef.Yvdot
    M[1][P] = -k4 * coef.Ypdot
    M[1][R] = -k4 * coef.Yrdot
    M[2][W] = m - k3 * coef.Zwdot
    M[2][Q] = -k4 * coef.Zqdot
    M[3][V] = -k4 * coef.Kvdot
    M[3][P] = ship.Ix - k5 * coef.Kpdot
    M[3][R] = -k5 * coef.Krdot
    M[4][W] = -k4 * coef.Mwdot
    M[4][Q] = ship.Iy - k5 * coef.Mqdot
    M[5][V] = -k4 * coef.Nvdot
    M[5][P] = -k5 * coef.Npdot
    M[5][R] = ship.Iz - k5 * coef.Nrdot
    return M


# -- the equations ----------------------------------------------------------------------
# Plain functions of (coefficients, ship constants, state, planes), so that the
# compiled path (subpilot.sixdof_compiled) compiles this very code and the native
# build traces it (fmus/native/generate.py); elementary functions by ELEMENTARY's names.

def forces(coef, ship, x, ds: float, db: float, dr: float) -> tuple[float, ...]:
    """Forces X, Y, Z (lb) and moments K, M, N (lb ft) of Appendix A A-F without
    the acceleration terms (those are in the mass matrix), with the rigid-body
    velocity terms of the left-hand sides moved to the right.

    ``coef``: the coefficients (thesis names, :func:`subpilot.coefficients.load_coefficients`);
    ``ship``: the ship's dimensional constants (:class:`ShipConstants`); ``x``: the 12
    states (:data:`STATE_NAMES`); ``ds``, ``db``, ``dr``: stern plane, bow plane,
    rudder (rad)."""
    k2, k3, k4, k5 = ship.k2, ship.k3, ship.k4, ship.k5
    m = ship.mass
    u, v, w, p, q, r, phi, theta = x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7]
    uu = u * u
    cross_flow = sqrt(v * v + w * w)          # (v^2 + w^2)^(1/2), the cross-flow speed
    s_th, c_th = sin(theta), cos(theta)
    s_ph, c_ph = sin(phi), cos(phi)
    W_t, W_m = ship.W_t, ship.W_m

    # A. AXIAL FORCE:  m (u_dot - v r + w q) = ...
    X = (k4 * (coef.Xqq * q * q + coef.Xrr * r * r + coef.Xrp * r * p)
         + k3 * (coef.Xvr * v * r + coef.Xwq * w * q)
         + k2 * (coef.Xuu * uu + coef.Xvv * v * v + coef.Xww * w * w)
         + k2 * uu * (coef.Xdrdr * dr * dr + coef.Xdsds * ds * ds + coef.Xdbdb * db * db)
         - W_t * s_th
         + k2 * (coef.a1 * uu + coef.a2 * u * ship.u_c + coef.a3 * ship.u_c * ship.u_c))  # (F_x)_P
    X += m * (v * r - w * q)

    # B. LATERAL FORCE:  m (v_dot - w p + u r) = ...
    Y = (k4 * (coef.Ypq * p * q + coef.Ypap * p * fabs(p))
         + k3 * (coef.Ywp * w * p + coef.Yvar * sign(v) * cross_flow * fabs(r))
         + k3 * (coef.Yr * u * r + coef.Yardr * u * fabs(r) * dr + coef.Yp * u * p)
         + k2 * (coef.Ystar * uu + coef.Yv * u * v + coef.Yvav * v * cross_flow)
         + k2 * uu * coef.Ydr * dr
         + k2 * coef.Ywv * w * v
         + W_t * c_th * s_ph)
    Y += m * (w * p - u * r)

    # C. NORMAL FORCE:  m (w_dot - u q + v p) = ...
    Z = (k4 * (coef.Zrr * r * r + coef.Zrp * r * p)
         + k3 * (coef.Zvr * v * r + coef.Zvp * v * p)
         + k3 * (coef.Zq * u * q + coef.Zaqds * u * fabs(q) * ds + coef.Zwaq * sign(w) * cross_flow * fabs(q))
         + k2 * (coef.Zstar * uu + coef.Zw * u * w + coef.Zwaw * w * cross_flow)
         + k2 * (coef.Zaw * u * fabs(w) + coef.Zww * fabs(w * cross_flow) + coef.Zvv * v * v)
         + k2 * uu * (coef.Zds * ds + coef.Zdb * db)
         + W_t * c_th * c_ph)
    Z += m * (u * q - v * p)

    # D. ROLLING MOMENT:  I_x p_dot + (I_z - I_y) q r = ...
    K = (k5 * (coef.Kqr * q * r + coef.Kpap * p * fabs(p))
         + k4 * (coef.Kp * u * p + coef.Kr * u * r + coef.Kwp * w * p)
         + k3 * (coef.Kstar * uu + coef.Kv * u * v + coef.Kvav * v * cross_flow)
         + k3 * coef.Kvw * v * w
         + k3 * uu * coef.Kdr * dr
         - ship.BGW * s_ph * c_th)                 # hydrostatic: +B z_B, z_B < 0
    K -= (ship.Iz - ship.Iy) * q * r

    # E. PITCHING MOMENT:  I_y q_dot + (I_x - I_z) r p = ...
    M = (k5 * (coef.Mrr * r * r + coef.Mrp * r * p)
         + k4 * (coef.Mq * u * q + coef.Maqds * u * fabs(q) * ds + coef.Mawq * cross_flow * q)
         + k4 * (coef.Mvr * v * r + coef.Mvp * v * p)
         + k3 * (coef.Mstar * uu + coef.Mw * u * w + coef.Mwaw * w * cross_flow)
         + k3 * (coef.Maw * u * fabs(w) + coef.Mww * fabs(w * cross_flow) + coef.Mvv * v * v)
         + k3 * uu * (coef.Mds * ds + coef.Mdb * db)
         - ship.BGW * s_th                         # hydrostatic: +B z_B sin(theta)
         - W_m * c_th * c_ph)
    M -= (ship.Ix - ship.Iz) * r * p

    # F. YAWING MOMENT:  I_z r_dot + (I_y - I_x) p q = ...
    N = (k5 * coef.Npq * p * q
         + k4 * (coef.Nr * u * r + coef.Nardr * u * fabs(r) * dr + coef.Navr * cross_flow * r)
         + k4 * (coef.Np * u * p + coef.Nwp * w * p)
         + k3 * (coef.Nstar * uu + coef.Nv * u * v + coef.Nvav * v * cross_flow)
         + k3 * uu * coef.Ndr * dr
         + k3 * coef.Nwv * w * v
         + W_m * c_th * s_ph)
    N -= (ship.Iy - ship.Ix) * p * q
    return X, Y, Z, K, M, N

def derivatives(coef, ship, x, ds: float, db: float, dr: float) -> tuple[float, ...]:
    """d/dt of the 12 states (order :data:`STATE_NAMES`), arguments as :func:`forces`:
    the accelerations from the forces through the inverse mass matrix, then the
    kinematics."""
    X, Y, Z, K, M, N = forces(coef, ship, x, ds, db, dr)
    rows = ship.mass_inverse
    u_dot = _dot6(rows[0], X, Y, Z, K, M, N)
    v_dot = _dot6(rows[1], X, Y, Z, K, M, N)
    w_dot = _dot6(rows[2], X, Y, Z, K, M, N)
    p_dot = _dot6(rows[3], X, Y, Z, K, M, N)
    q_dot = _dot6(rows[4], X, Y, Z, K, M, N)
    r_dot = _dot6(rows[5], X, Y, Z, K, M, N)

    # G. AUXILIARY EQUATIONS (standard Euler-angle kinematics)
    u, v, w, p, q, r, phi, theta, psi = x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7], x[8]
    s_ph, c_ph = sin(phi), cos(phi)
    s_th, c_th = sin(theta), cos(theta)
    s_ps, c_ps = sin(psi), cos(psi)
    q_sin_r_cos = q * s_ph + r * c_ph
    phi_dot = p + q_sin_r_cos * s_th / c_th
    theta_dot = q * c_ph - r * s_ph
    psi_dot = q_sin_r_cos / c_th
    x_dot = (u * c_th * c_ps + v * (s_ph * s_th * c_ps - c_ph * s_ps)
             + w * (s_ph * s_ps + c_ph * s_th * c_ps))
    y_dot = (u * c_th * s_ps + v * (c_ph * c_ps + s_ph * s_th * s_ps)
             + w * (c_ph * s_th * s_ps - s_ph * c_ps))
    z_dot = depth_rate(u, v, w, phi, theta)
    return (u_dot, v_dot, w_dot, p_dot, q_dot, r_dot,
            phi_dot, theta_dot, psi_dot, x_dot, y_dot, z_dot)


def _dot6(row, X: float, Y: float, Z: float, K: float, M: float, N: float) -> float:
    """One row of the inverse mass matrix times (X, Y, Z, K, M, N)."""
    return row[0] * X + row[1] * Y + row[2] * Z + row[3] * K + row[4] * M + row[5] * N


def depth_rate(u: float, v: float, w: float, phi: float, theta: float) -> float:
    """z_dot_0 of Appendix A, G (ft/s, positive down)."""
    c_th = cos(theta)
    return -u * sin(theta) + v * c_th * sin(phi) + w * c_th * cos(phi)
