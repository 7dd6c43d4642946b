"""Linear vertical-plane model of section II.B (coefficients.md, section 4).

State (z_dot, q, theta) plus depth = integral of z_dot, command speed UC (ft/s),
planes (ds, db) in rad, equation (7) of the thesis:

    z_ddot    = A11 UC z_dot + A12 UC q + (A13 + A14 UC^2) theta + (B11 ds + B12 db) UC^2
    q_dot     = A21 UC z_dot + A22 UC q + (A23 UC^2 + A24) theta + (B21 ds + B22 db) UC^2
    theta_dot = q

The twelve constants are the printed ones (``[linear]`` of ``coefficients.toml``,
B22 = 3.190e-6 as the text prints it, not the DSL's 3.150e-6 slip);
:func:`linear_constants_from_coefficients` derives them from the primed
coefficients with the closed forms of section II.B.

Transfer functions (section IV.A, Tables 06-10).  The thesis prints each input-output
relation as a *gain* and its zeros; the gain is the leading coefficient of the
numerator over a monic denominator, i.e.

    G(s) = gain * prod(s - zero_i) / prod(s - pole_j),

so gain = B21 UC^2 for pitch/ds, B22 UC^2 for pitch/db, B11 UC^2 for depth/ds and
B12 UC^2 for depth/db (the N1 or N2 of the thesis's equation (8)); depth carries an
extra pole at the origin.  This normalisation reproduces the printed gains (the
alternatives gain * prod(1 - s/zero) / prod(1 - s/pole) do not).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from .coefficients import load_coefficients

LINEAR_CONSTANT_NAMES = ("A11", "A12", "A13", "A14", "A21", "A22", "A23", "A24",
                         "B11", "B12", "B21", "B22")


@dataclass(frozen=True)
class LinearConstants:
    """The constants A11...B22 of section II.B."""
    A11: float
    A12: float
    A13: float
    A14: float
    A21: float
    A22: float
    A23: float
    A24: float
    B11: float
    B12: float
    B21: float
    B22: float

    def as_dict(self) -> dict[str, float]:
        return dataclasses.asdict(self)


def printed_constants(coefficients=None) -> LinearConstants:
    """The constants as printed in section II.B (from the data file)."""
    c = load_coefficients() if coefficients is None else coefficients
    return LinearConstants(**{name: getattr(c, name) for name in LINEAR_CONSTANT_NAMES})


def linear_constants_from_coefficients(coefficients=None) -> LinearConstants:
    """A11...B22 from the primed coefficients, the closed forms of section II.B."""
    c = load_coefficients() if coefficients is None else coefficients
    L = c.L
    iy_q = c.Iy - c.Mqdot            # I'y - M'qdot
    m_w = c.m - c.Zwdot              # m' - Z'wdot
    gam = m_w - c.Zqdot * c.Mwdot / iy_q
    eps = iy_q - c.Mwdot * c.Zqdot / m_w
    A11 = (c.Zw + c.Zqdot * c.Mw / iy_q) / (gam * L)
    A21 = (c.Mw + c.Mwdot * c.Zw / m_w) / (eps * L * L)
    return LinearConstants(
        A11=A11,
        A12=(c.Zq + c.m + c.Zqdot * c.Mq / iy_q) / gam - 1.0,
        A13=-c.Zqdot * c.BZB / (iy_q * gam),
        A14=A11,
        A21=A21,
        A22=(c.Mq + c.Mwdot * (c.Zq + c.m) / m_w) / (eps * L),
        A23=A21,
        A24=-c.BZB / (eps * L),
        B11=(c.Zds + c.Zqdot * c.Mds / iy_q) / (gam * L),
        B12=(c.Zdb + c.Zqdot * c.Mdb / iy_q) / (gam * L),
        B21=(c.Mds + c.Mwdot * c.Zds / m_w) / (eps * L * L),
        B22=(c.Mdb + c.Mwdot * c.Zdb / m_w) / (eps * L * L),
    )


def state_matrices(speed_fps: float, constants: LinearConstants | None = None
                   ) -> tuple[np.ndarray, np.ndarray]:
    """(A 3x3, B 3x2) of equation (7) for state (z_dot, q, theta), input (ds, db) in
    rad, at command speed ``speed_fps`` (ft/s)."""
    k = printed_constants() if constants is None else constants
    uc = float(speed_fps)
    A = np.array([
        [k.A11 * uc, k.A12 * uc, k.A13 + k.A14 * uc * uc],
        [k.A21 * uc, k.A22 * uc, k.A23 * uc * uc + k.A24],
        [0.0, 1.0, 0.0],
    ])
    B = uc * uc * np.array([
        [k.B11, k.B12],
        [k.B21, k.B22],
        [0.0, 0.0],
    ])
    return A, B


@dataclass(frozen=True)
class TransferFunction:
    """G(s) = gain * prod(s - zeros) / prod(s - poles)."""
    gain: float
    zeros: np.ndarray
    poles: np.ndarray

    def __call__(self, s: complex) -> complex:
        return self.gain * np.prod(s - self.zeros) / np.prod(s - self.poles)


#: output -> (row of C on (z_dot, q, theta), numerator degree, extra integrator);
#: pitch is two integrations from the planes (relative degree 2), z_dot one
_OUTPUTS = {"pitch": ((0.0, 0.0, 1.0), 1, False), "depth": ((1.0, 0.0, 0.0), 2, True)}
_PLANES = {"ds": 0, "db": 1}


def characteristic_roots(speed_fps: float, constants: LinearConstants | None = None) -> np.ndarray:
    """Roots of det(sI - A) (Table 06), sorted by real part (most negative first)."""
    A, _ = state_matrices(speed_fps, constants)
    roots = np.linalg.eigvals(A)
    return roots[np.lexsort((roots.imag, roots.real))]


def transfer_function(speed_fps: float, output: str, plane: str,
                      constants: LinearConstants | None = None) -> TransferFunction:
    """Transfer function ``output``/``plane`` ("pitch"|"depth", "ds"|"db")."""
    if output not in _OUTPUTS:
        raise ValueError(f"output={output!r}; allowed: {tuple(_OUTPUTS)}")
    if plane not in _PLANES:
        raise ValueError(f"plane={plane!r}; allowed: {tuple(_PLANES)}")
    A, B = state_matrices(speed_fps, constants)
    row, degree, integrate = _OUTPUTS[output]
    b = B[:, _PLANES[plane]]
    c = np.array(row)
    # numerator of c (sI - A)^-1 b = det(sI - A + b c) - det(sI - A)
    # (its leading coefficients vanish identically: keep the known degree)
    num = (np.poly(A - np.outer(b, c)) - np.poly(A))[-(degree + 1):]
    poles = np.linalg.eigvals(A)
    if integrate:
        poles = np.append(poles, 0.0)
    return TransferFunction(gain=float(num[0]), zeros=np.roots(num), poles=poles)
