"""``python -m master analyze``: the design's linear analysis, in python-control.

The loop of a compensator at one speed, linear and with no limit active:

    plant P(s)      (stern_plane_deg, bow_plane_deg) -> (depth_ft, pitch_deg), the
                    vertical-plane model: ``linear`` = equation (7) with the printed
                    A11...B22 (:func:`subpilot.linear.state_matrices`, the model of the
                    thesis's design and of Tables 06-10), or ``linearized`` = the
                    non-linear 6-DOF plant linearised about its trim
                    (:func:`subpilot.analysis.linearize`); depth = integral of z_dot
    actuators       1/(0.667 s + 1) on each plane (:class:`subpilot.actuator.PlaneActuator`'s
                    default time constant), command -> angle
    compensator     ``feedback_lti(speed_kn, **parameters)`` of the compensator's unit
                    class: (depth_ft, pitch_deg) -> (stern_plane_command_deg,
                    bow_plane_command_deg), the orders at zero; u = K(s) y

and what it computes (python-control, :mod:`control`):

* the thesis's root-locus studies of section IV.B.4 (diagonal compensators; the
  plant alone, no actuator, as the thesis drew them; rad, ft as the thesis):
  ``gp11``: 1 + gp11 gc11 = 0 (Figs. 70, 71 with gc11 = K1, Fig. 74 compensated),
  ``det_gp22``: 1 + det(Gp)/gp22 gc11 = 0 (Figs. 72, 73; Fig. 75 compensated),
  ``geq``: 1 + Geq gc22 = 0, Geq = (gp22 + det(Gp) gc11)/(1 + gp11 gc11), the pitch
  response to the stern plane with the bow loop closed (Fig. 77 with gc22 = K2,
  Fig. 79 compensated).  gp11 = depth/bow, gp12 = depth/stern, gp21 = pitch/bow,
  gp22 = pitch/stern; gc11 and gc22 in the thesis's sign (u = gc (ordered -
  measured)), so gc11 = -K[bow, depth], gc22 = -K[stern, pitch];
* each loop's transfer with the other loop closed, actuators included: ``L_i`` =
  -(the compensator's plane-i command per unit plane-i command injected at the
  actuator's input), so the loop closes as 1 + L_i = 0; its Bode plot, gain and
  phase margins (:func:`control.stability_margins`) and its root locus 1 + k L_i = 0;
* the closed-loop poles (:func:`control.feedback`, actuators included) and the
  dominant ones (largest real part);
* the margins and dominant poles over 3-20 kn.

python-control stays out of ``subpilot`` (the FMUs never import it): the
compensators give :class:`subpilot.lti.StateSpace`, converted here.
"""
from __future__ import annotations

import inspect
import math
import warnings
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from subpilot.registry import COMPENSATORS  # compensator name -> model name, the one table (for the CLI too)

PLANTS = ("linear", "linearized")
DESIGN_SPEED_KN = 9.0
TABLE_SPEEDS_KN = tuple(float(v) for v in range(3, 21))
#: the loops by the plane whose command is broken open (plant input order: stern, bow)
LOOPS = ("stern", "bow")
#: the thesis's root loci: name -> (equation, figures uncompensated, figure compensated)
THESIS_LOCI = {
    "gp11": ("1 + gp11 gc11 = 0", "Figs. 70 (K1 < 0), 71 (K1 > 0)", "Fig. 74"),
    "det_gp22": ("1 + det(Gp)/gp22 gc11 = 0", "Figs. 72 (K1 < 0), 73 (K1 > 0)", "Fig. 75"),
    "geq": ("1 + Geq gc22 = 0", "Fig. 77 (gc22 = K2)", "Fig. 79"),
}
#: relative size below which a computed polynomial coefficient is rounding (a structural zero)
_COEFFICIENT_REL_TOL = 1e-9


class AnalysisError(ValueError):
    """An analysis that cannot be made (an unknown or absent compensator, a bad speed)."""


def _control():
    import control   # imported here: the rest of the master runs without it
    return control


# -- the units -------------------------------------------------------------------------
def compensator_class(name: str) -> type:
    """The unit class of compensator ``name``: its model's row of
    :data:`subpilot.registry.FMUS` (names: :data:`COMPENSATORS`)."""
    if name not in COMPENSATORS:
        raise AnalysisError(f"--compensator {name!r}: must be one of {', '.join(COMPENSATORS)}")
    from subpilot.registry import FMUS
    row = FMUS.get(COMPENSATORS[name])
    if row is None:
        raise AnalysisError(f"--compensator {name}: this build has no {COMPENSATORS[name]} (no row in "
                            f"subpilot.registry.FMUS; available: {', '.join(available_compensators())})")
    if not callable(getattr(row.unit, "feedback_lti", None)):
        raise AnalysisError(f"--compensator {name}: {row.unit.__name__} has no feedback_lti(speed_kn, **parameters)")
    return row.unit


def available_compensators() -> list[str]:
    """The names of :data:`COMPENSATORS` whose model this build has, with a ``feedback_lti``."""
    from subpilot.registry import FMUS
    return [n for n, model in COMPENSATORS.items()
            if model in FMUS and callable(getattr(FMUS[model].unit, "feedback_lti", None))]


def actuator_lag_s() -> float:
    """The plane actuators' time constant: :class:`subpilot.actuator.PlaneActuator`'s default (0.667 s)."""
    from subpilot.actuator import PlaneActuator
    return float(inspect.signature(PlaneActuator.__init__).parameters["time_constant_s"].default)


def to_control(system) -> Any:
    """A :class:`subpilot.lti.StateSpace` as a :class:`control.StateSpace`."""
    return _control().ss(np.array(system.A), np.array(system.B), np.array(system.C), np.array(system.D))


def check_speed(speed_kn: float) -> float:
    if not (isinstance(speed_kn, (int, float)) and math.isfinite(speed_kn) and 0.0 < speed_kn <= 20.0):
        raise AnalysisError(f"--speed-kn {speed_kn!r}: must be above 0 and at most 20 kn")
    return float(speed_kn)


def plant_matrices(speed_kn: float, plant: str = "linear") -> tuple[np.ndarray, np.ndarray]:
    """(A 3x3, B 3x2) of the vertical plane at ``speed_kn``, states (z_dot ft/s, q rad/s,
    theta rad), inputs (stern, bow) rad: ``plant`` "linear" or "linearized"."""
    if plant == "linear":
        from subpilot.conversions import kn_to_fps
        from subpilot.linear import state_matrices
        return state_matrices(kn_to_fps(speed_kn))
    if plant == "linearized":
        from subpilot.analysis import linearize
        lin = linearize(speed_kn)
        return np.array(lin["A"]), np.array(lin["B"])
    raise AnalysisError(f"--plant {plant!r}: must be one of {', '.join(PLANTS)}")


def plant_ss(speed_kn: float, plant: str = "linear", degrees: bool = True):
    """The plant as a control.StateSpace: states (z_dot, q, theta, depth), inputs (stern,
    bow), outputs (depth_ft, pitch); in deg (``degrees``) or in rad, as the thesis."""
    a3, b3 = plant_matrices(speed_kn, plant)
    a = np.zeros((4, 4))
    a[:3, :3], a[3, 0] = a3, 1.0
    b = np.zeros((4, 2))
    b[:3] = b3
    c = np.array([[0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 1.0, 0.0]])
    if degrees:
        b, c = b * math.pi / 180.0, np.diag([1.0, 180.0 / math.pi]) @ c
    return _control().ss(a, b, c, np.zeros((2, 2)), inputs=["stern_deg", "bow_deg"] if degrees else
                         ["stern_rad", "bow_rad"], outputs=["depth_ft", "pitch_deg" if degrees else "pitch_rad"])


def actuators_ss(lag_s: float):
    """The two plane actuators, linear: 1/(lag_s s + 1) each, command -> angle (deg)."""
    control = _control()
    lag = control.ss([[-1.0 / lag_s]], [[1.0 / lag_s]], [[1.0]], [[0.0]])
    return control.append(lag, lag)


def compensator_ss(name: str, speed_kn: float, parameters: Mapping[str, Any] | None = None):
    """``feedback_lti`` of compensator ``name`` at ``speed_kn`` as a control.StateSpace."""
    cls = compensator_class(name)
    try:
        lti = cls.feedback_lti(speed_kn, **dict(parameters or {}))
    except (TypeError, ValueError) as exc:
        raise AnalysisError(f"--compensator {name}: {exc}") from None
    if (lti.n_inputs, lti.n_outputs) != (2, 2):
        raise AnalysisError(f"{cls.__name__}.feedback_lti gives {lti.n_outputs}x{lti.n_inputs}; the analysis "
                            f"needs 2 outputs (stern, bow command deg) of 2 inputs (depth ft, pitch deg)")
    return to_control(lti)


# -- polynomials (the thesis's loci) -------------------------------------------------------
def _clean(coefficients) -> np.ndarray:
    """Polynomial coefficients with rounding-size ones set to zero and leading zeros cut."""
    c = np.real_if_close(np.asarray(coefficients, dtype=complex)).astype(float)
    big = float(np.max(np.abs(c))) if c.size else 0.0
    c = np.where(np.abs(c) <= _COEFFICIENT_REL_TOL * big, 0.0, c)
    c = np.trim_zeros(c, "f")
    return c if c.size else np.zeros(1)


def element_polynomials(p_rad) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """(a, {"11": n11, "12": n12, "21": n21, "22": n22}): gp_ij = n_ij / a over the
    common characteristic polynomial a (the thesis's s gamma), gp11 = depth/bow,
    gp12 = depth/stern, gp21 = pitch/bow, gp22 = pitch/stern (rad, ft)."""
    control = _control()
    index = {"11": (0, 1), "12": (0, 0), "21": (1, 1), "22": (1, 0)}
    a = _clean(np.poly(p_rad.A))
    nums = {}
    for key, (i, j) in index.items():
        tf = control.ss2tf(p_rad[i, j])
        den = np.asarray(tf.den[0][0], dtype=float)
        nums[key] = _clean(np.asarray(tf.num[0][0], dtype=float) * (a[0] / den[0]))
    return a, nums


def det_over_gp22(a: np.ndarray, nums: Mapping[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """(numerator, denominator) of det(Gp)/gp22 = m / n22, where n11 n22 - n12 n21 = a m
    (the determinant of the 2x2 transfer matrix of one 4-state system has the one
    denominator a)."""
    cross = np.polysub(np.polymul(nums["11"], nums["22"]), np.polymul(nums["12"], nums["21"]))
    m, remainder = np.polydiv(cross, a)
    if np.max(np.abs(remainder), initial=0.0) > 1e-6 * max(np.max(np.abs(cross)), 1e-300):
        raise AnalysisError("det(Gp): n11 n22 - n12 n21 is not a multiple of the characteristic polynomial")
    return _clean(m), nums["22"]


def _tf(num, den):
    return _control().tf(*minimal(num, den))


#: a zero and a pole closer than this (relative to the pole's magnitude, at least 1e-3
#: rad/s) are the same root of a non-minimal realisation, and cancel
_CANCEL_REL_TOL = 1e-6


def minimal(num, den) -> tuple[np.ndarray, np.ndarray]:
    """num/den with the pole-zero pairs of a non-minimal realisation cancelled (a pole
    and a zero within :data:`_CANCEL_REL_TOL`): the polynomials rebuilt from the
    remaining roots with the same leading coefficients."""
    num, den = _clean(num), _clean(den)
    zeros, poles = list(np.roots(num)), list(np.roots(den))
    cancelled = False
    for z in list(zeros):
        near = [p for p in poles if abs(p - z) <= _CANCEL_REL_TOL * max(1e-3, abs(p))]
        if near:
            zeros.remove(z)
            poles.remove(min(near, key=lambda p: abs(p - z)))
            cancelled = True
    if not cancelled:
        return num, den
    return num[0] * np.real(np.poly(zeros)), den[0] * np.real(np.poly(poles))


def thesis_elements(k_rad) -> dict[str, Any] | None:
    """(gc11, gc22) of a diagonal compensator, in the thesis's sign and units (rad, ft),
    or None when the compensator is not diagonal (its off-diagonal paths not zero)."""
    control = _control()
    off = [k_rad[0, 0], k_rad[1, 1]]   # stern from depth, bow from pitch
    if any(np.max(np.abs(control.frequency_response(s, [1e-3, 0.1, 10.0]).magnitude)) > 1e-12 for s in off):
        return None
    return {"gc11": -control.tf(k_rad[1, 0]), "gc22": -control.tf(k_rad[0, 1])}


def compensator_rad(k_deg):
    """The compensator in the thesis's units: (depth ft, pitch rad) -> (stern, bow) rad."""
    control = _control()
    r = math.pi / 180.0
    return control.ss(k_deg.A, k_deg.B @ np.diag([1.0, 1.0 / r]), r * k_deg.C, r * k_deg.D @ np.diag([1.0, 1.0 / r]))


def _tf_of(sys):
    control = _control()
    tf = control.ss2tf(sys) if isinstance(sys, control.StateSpace) else sys
    return _tf(tf.num[0][0], tf.den[0][0])


def embed(siso, output: int, input: int):
    """A SISO control.StateSpace as the (output, input) element of a 2x2 system (the
    other elements zero)."""
    control = _control()
    siso = control.ss(siso)
    b = np.zeros((siso.nstates, 2))
    b[:, input] = siso.B[:, 0]
    c = np.zeros((2, siso.nstates))
    c[output, :] = siso.C[0, :]
    d = np.zeros((2, 2))
    d[output, input] = siso.D[0, 0]
    return control.ss(siso.A, b, c, d)


def geq_ss(p_rad, gc11_thesis):
    """Geq: pitch per stern plane (rad/rad) with the bow loop closed by gc11 (thesis sign:
    bow = gc11 (0 - depth)), the plant alone (no actuator)."""
    control = _control()
    closed = control.feedback(p_rad, embed(gc11_thesis, output=1, input=0), sign=-1)
    return closed[1, 0]


# -- root loci -------------------------------------------------------------------------------
def _complex_list(values) -> list[list[float]]:
    return [[float(np.real(z)), float(np.imag(z))] for z in np.atleast_1d(values)]


def _gains(reference: float, both_signs: bool, n: int = 240) -> np.ndarray:
    k = np.concatenate([[0.0], np.logspace(-3, 3, n) * reference])
    return np.concatenate([-k[::-1], k[1:]]) if both_signs else k


def locus(num, den, gains: np.ndarray, design_gain: float | None) -> dict[str, Any]:
    """The root locus 1 + k num/den = 0 over ``gains`` (:func:`control.root_locus_map`):
    open-loop poles and zeros, the loci, and the roots at ``design_gain`` (None: none)."""
    control = _control()
    num, den = minimal(num, den)
    tf = control.tf(num, den)
    data = control.root_locus_map(tf, gains=np.asarray(gains, dtype=float))
    out = {"open_loop_poles": _complex_list(control.poles(tf)), "open_loop_zeros": _complex_list(control.zeros(tf)),
           "leading_gain": float(num[0] / den[0]),
           "gains": [float(g) for g in data.gains], "loci": np.asarray(data.loci)}
    if design_gain is not None:
        out["design_gain"] = float(design_gain)
        out["roots_at_design"] = _complex_list(np.roots(np.polyadd(den, design_gain * num)))
    return out


def thesis_loci(p_rad, k_rad) -> dict[str, Any] | None:
    """The root-locus studies of section IV.B.4 for a diagonal compensator (None
    otherwise): for each of :data:`THESIS_LOCI` the uncompensated study (gc = a gain,
    both signs, the thesis's units: K1 rad/ft, K2 rad/rad) and the compensated one
    (k times the compensator's own element, k = 1 the design)."""
    elements = thesis_elements(k_rad)
    if elements is None:
        return None
    control = _control()
    a, nums = element_polynomials(p_rad)
    m, n22 = det_over_gp22(a, nums)
    gc11, gc22 = elements["gc11"], elements["gc22"]
    c11, c22 = minimal(gc11.num[0][0], gc11.den[0][0]), minimal(gc22.num[0][0], gc22.den[0][0])
    g_num, g_den = _num_den(geq_ss(p_rad, control.ss(_tf(*c11))))
    plain = {"gp11": (nums["11"], a), "det_gp22": (m, n22), "geq": (g_num, g_den)}
    element = {"gp11": c11, "det_gp22": c11, "geq": c22}
    out = {}
    for name, (num, den) in plain.items():
        e_num, e_den = element[name]
        reference = abs(e_num[0] / e_den[0])   # the element's high-frequency gain (K1, K2 of the text form)
        equation, figs, fig_c = THESIS_LOCI[name]
        out[name] = {"equation": equation,
                     "uncompensated": {"figures": figs, **locus(num, den, _gains(reference, True), None)},
                     "compensated": {"figures": fig_c, **locus(np.polymul(num, e_num), np.polymul(den, e_den),
                                                               _gains(1.0, False), 1.0)}}
    out["K_eq"] = float(g_num[0] / g_den[0])
    return out


# -- the loops with actuators ---------------------------------------------------------------
def loop_systems(speed_kn: float, compensator: str, parameters=None, plant: str = "linear",
                 lag_s: float | None = None) -> dict[str, Any]:
    """The control systems of one operating point: ``plant`` (deg), ``actuated`` (the
    plant behind the actuators), ``K`` (the compensator), ``closed`` (the loop, input
    an added plane command, output depth and pitch) and ``L`` (loop -> L_i)."""
    control = _control()
    lag = actuator_lag_s() if lag_s is None else lag_s
    p = plant_ss(speed_kn, plant)
    actuated = control.series(actuators_ss(lag), p)
    k = compensator_ss(compensator, speed_kn, parameters)
    closed = control.feedback(actuated, k, sign=1)   # u = r + K y
    g = control.series(actuated, k)                   # plane commands in -> compensator's commands out
    loops = {}
    for i, name in enumerate(LOOPS):
        other = np.zeros((2, 2))
        other[1 - i, 1 - i] = 1.0
        t = control.feedback(g, _static(other), sign=1)[i, i]
        loops[name] = -t
    return {"plant": p, "actuated": actuated, "K": k, "closed": closed, "L": loops, "lag_s": lag}


_NEGLIGIBLE_GAIN = 1e-6


def margins(loop) -> dict[str, Any]:
    """Gain margin (ratio and dB), phase margin (deg), their crossover frequencies
    (rad/s) and the open-loop right-half-plane poles of a loop transfer (1 + L = 0)."""
    control = _control()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gm, pm, sm, wpc, wgc, wms = control.stability_margins(loop)
        gms, _, _, wpcs, _, _ = control.stability_margins(loop, returnall=True)
    unstable = int(np.sum(np.real(control.poles(loop)) > 1e-9))

    def num(x):
        x = float(x)
        return None if not math.isfinite(x) else x

    def db(x):
        return None if x is None or not (math.isfinite(x) and x > 0) else 20.0 * math.log10(x)
    up = min((float(g) for g in gms if g > 1.0), default=None)      # the gain may grow by this factor
    # ... and shrink by this one (a crossing below -120 dB is a near-cancelled hidden mode's rounding)
    down = max((float(g) for g in gms if _NEGLIGIBLE_GAIN < g < 1.0), default=None)
    return {"gain_margin": num(gm), "gain_margin_db": db(num(gm)), "phase_margin_deg": num(pm),
            "phase_crossover_rad_s": num(wpc), "gain_crossover_rad_s": num(wgc), "stability_margin": num(sm),
            "gain_increase_margin_db": db(up), "gain_reduction_margin_db": db(down),
            "phase_crossovers_rad_s": [float(w) for w in np.atleast_1d(wpcs)], "open_loop_rhp_poles": unstable}


def pole_entry(p: complex) -> dict[str, float]:
    wn = abs(p)
    return {"re": float(p.real), "im": float(p.imag), "wn_rad_s": float(wn),
            "damping": float(-p.real / wn) if wn > 0 else 1.0,
            "time_constant_s": float(-1.0 / p.real) if p.real < 0 else None}


#: a mode whose PBH rank test matrix has a smallest singular value below this (relative
#: to its largest) is hidden: uncontrollable or unobservable, no pole of the transfer matrix
_HIDDEN_REL_TOL = 1e-12


def modes(sys) -> tuple[np.ndarray, np.ndarray]:
    """(poles, hidden): the eigenvalues of a state-space system that are controllable and
    observable (the poles of its transfer matrix, by the Popov-Belevitch-Hautus test), and
    those that are not (a non-minimal compensator's realisation, such as the two
    integrators of total decoupling fed by one error, leaves some)."""
    a, b, c = np.asarray(sys.A), np.asarray(sys.B), np.asarray(sys.C)
    n = a.shape[0]
    shown, hidden = [], []
    for lam in np.linalg.eigvals(a):
        shifted = a - lam * np.eye(n)
        tests = (np.hstack([shifted, b.astype(complex)]), np.vstack([shifted, c.astype(complex)]))
        ranks = [np.linalg.svd(m, compute_uv=False) for m in tests]
        ok = all(sv[n - 1] > _HIDDEN_REL_TOL * max(sv[0], 1.0) for sv in ranks)
        (shown if ok else hidden).append(lam)
    return np.array(shown), np.array(hidden)


def dominant(sys) -> dict[str, Any]:
    """The closed-loop poles (:func:`modes`) sorted slowest first (largest real part), the
    dominant one (upper half plane of a pair), stability, the least damping of the
    complex ones, and the hidden modes."""
    poles, hidden = modes(sys)
    poles = sorted(np.atleast_1d(poles), key=lambda z: (-z.real, -z.imag))
    complex_ = [p for p in poles if abs(p.imag) > 1e-9]
    return {"stable": bool(all(p.real < 0 for p in poles)), "dominant": pole_entry(complex(poles[0])),
            "least_damping": min((pole_entry(p)["damping"] for p in complex_), default=None),
            "poles": [pole_entry(complex(p)) for p in poles], "hidden_modes": _complex_list(hidden)}


def operating_point(speed_kn: float, compensator: str, parameters=None, plant: str = "linear") -> dict[str, Any]:
    """Margins of each loop, closed-loop poles and the thesis's loci at one speed."""
    control = _control()
    s = loop_systems(speed_kn, compensator, parameters, plant)
    loops = {name: {**margins(loop), "locus": locus(*_num_den(loop), _gains(1.0, False), 1.0)}
             for name, loop in s["L"].items()}
    p_rad = plant_ss(speed_kn, plant, degrees=False)
    return {"speed_kn": speed_kn, "loops": loops, "closed_loop": dominant(s["closed"]),
            "thesis_loci": thesis_loci(p_rad, compensator_rad(s["K"])), "systems": s}


def _num_den(sys) -> tuple[np.ndarray, np.ndarray]:
    """(numerator, denominator) of a SISO system, minimal (:func:`minimal`)."""
    tf = _tf_of(sys)
    return minimal(tf.num[0][0], tf.den[0][0])


def speed_table(compensator: str, parameters=None, plant: str = "linear",
                speeds: Sequence[float] = TABLE_SPEEDS_KN) -> list[dict[str, Any]]:
    """Margins of both loops and the dominant closed-loop pole at each speed."""
    control = _control()
    rows = []
    for v in speeds:
        s = loop_systems(v, compensator, parameters, plant)
        cl = dominant(s["closed"])
        rows.append({"speed_kn": float(v), "stable": cl["stable"], "dominant_pole": cl["dominant"],
                     "least_damping": cl["least_damping"],
                     **{f"{name}_loop": margins(loop) for name, loop in s["L"].items()}})
    return rows


def plant_roots_table(speeds: Sequence[float], plant: str = "linear") -> list[dict[str, Any]]:
    """Tables 06-10 from the analysis's own plant (python-control): the rows of
    :func:`subpilot.analysis.roots_table` (characteristic roots: the plant's poles less
    the depth integrator; gain and zeros of pitch/ds, pitch/db, depth/ds, depth/db)."""
    control = _control()
    rows = []
    for v in speeds:
        p = plant_ss(v, plant, degrees=False)
        poles = control.poles(p)
        poles = np.delete(poles, int(np.argmin(np.abs(poles))))
        a, nums = element_polynomials(p)
        row = {"speed_kn": v, "characteristic_roots": [complex(z) for z in poles[np.lexsort((poles.imag, poles.real))]]}
        for key, element in (("pitch_ds", "22"), ("pitch_db", "21"), ("depth_ds", "12"), ("depth_db", "11")):
            n, d = minimal(nums[element], a)   # pitch does not see the depth integrator: s cancels
            row[key] = {"gain": float(n[0] / d[0]), "zeros": [complex(z) for z in control.zeros(control.tf(n, d))]}
        rows.append(row)
    return rows


def _static(d: np.ndarray):
    """A static gain matrix as a control.StateSpace."""
    d = np.atleast_2d(np.asarray(d, dtype=float))
    return _control().ss(np.zeros((0, 0)), np.zeros((0, d.shape[1])), np.zeros((d.shape[0], 0)), d)


# -- figures and the command ------------------------------------------------------------------
def _pyplot():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


#: the view of the root-locus figures near the origin (rad/s), about the thesis's scale
LOCUS_VIEW = (-0.3, 0.1, -0.2, 0.2)


def _draw_locus(ax, data: Mapping[str, Any], title: str) -> None:
    loci, gains = np.asarray(data["loci"]), np.asarray(data["gains"])
    for sign, style, label in ((1.0, "-", "k > 0"), (-1.0, "--", "k < 0")):
        rows = gains * sign >= 0.0
        if rows.sum() > 1:
            part = loci[rows]
            for j in range(part.shape[1]):   # one legend entry per sign, not per branch
                ax.plot(part[:, j].real, part[:, j].imag, style, lw=0.9, color="C0" if sign > 0 else "C1",
                        label=label if j == 0 else "_nolegend_")
    for key, marker, label in (("open_loop_poles", "x", "open-loop poles"), ("open_loop_zeros", "o", "zeros")):
        pts = np.array(data[key]).reshape(-1, 2)
        if pts.size:
            ax.plot(pts[:, 0], pts[:, 1], marker, color="k", mfc="none", ms=6, label=label)
    if "roots_at_design" in data:
        pts = np.array(data["roots_at_design"]).reshape(-1, 2)
        ax.plot(pts[:, 0], pts[:, 1], "s", color="C3", ms=4, label="design (k = 1)")
    ax.legend(fontsize=7, loc="lower left")
    x0, x1, y0, y1 = LOCUS_VIEW
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.axhline(0.0, color="0.7", lw=0.5)
    ax.axvline(0.0, color="0.7", lw=0.5)
    ax.set_title(title, fontsize=8)
    ax.set_xlabel("real, rad/s", fontsize=7)
    ax.set_ylabel("imag, rad/s", fontsize=7)
    ax.tick_params(labelsize=7)


def plot_root_loci(point: Mapping[str, Any], name: str, path: Path) -> Path:
    """The thesis's loci (diagonal compensators; solid: gain k > 0, dashed: k < 0; the
    uncompensated studies' k is K1 or K2 in the thesis's sign and units) or, otherwise,
    the loci 1 + k L_i = 0 of each loop; x open-loop poles, o zeros, squares the roots at
    the design (k = 1)."""
    plt = _pyplot()
    loci = point["thesis_loci"]
    if loci is not None:
        fig, axes = plt.subplots(2, 3, figsize=(13.0, 8.4))
        for col, key in enumerate(THESIS_LOCI):
            for row, kind in enumerate(("uncompensated", "compensated")):
                d = loci[key][kind]
                _draw_locus(axes[row, col], d, f"{loci[key]['equation']}, {kind} ({d['figures']})")
    else:
        fig, axes = plt.subplots(1, 2, figsize=(10.0, 4.8))
        for ax, loop in zip(axes, LOOPS):
            _draw_locus(ax, point["loops"][loop]["locus"], f"1 + k L_{loop} = 0 (actuators in, other loop closed)")
    fig.suptitle(f"{name}: root loci at {point['speed_kn']:g} kn", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_bode(point: Mapping[str, Any], name: str, path: Path) -> Path:
    """Bode plot of each loop transfer L_i (the other loop closed), margins marked."""
    control, plt = _control(), _pyplot()
    omega = np.logspace(-4, 2, 600)
    fig, axes = plt.subplots(2, 2, figsize=(11.0, 6.8), sharex=True)
    for col, loop in enumerate(LOOPS):
        response = control.frequency_response(point["systems"]["L"][loop], omega)
        mag_db = 20.0 * np.log10(np.abs(response.magnitude).ravel())
        phase = np.degrees(np.unwrap(np.asarray(response.phase).ravel()))
        m = point["loops"][loop]
        axes[0, col].semilogx(omega, mag_db)
        axes[1, col].semilogx(omega, phase)
        axes[0, col].axhline(0.0, color="0.5", lw=0.6)
        for k in (-180.0, -540.0, 180.0):
            if phase.min() <= k <= phase.max():
                axes[1, col].axhline(k, color="0.5", lw=0.6)
        if m["gain_crossover_rad_s"]:
            for ax in axes[:, col]:
                ax.axvline(m["gain_crossover_rad_s"], color="C2", lw=0.8, ls=":")
        if m["phase_crossover_rad_s"]:
            for ax in axes[:, col]:
                ax.axvline(m["phase_crossover_rad_s"], color="C3", lw=0.8, ls=":")
        gm = _num(m["gain_increase_margin_db"]) + " dB" + ("" if m["gain_reduction_margin_db"] is None else
                                                          f" (reduction {m['gain_reduction_margin_db']:.1f} dB)")
        pm = "inf" if m["phase_margin_deg"] is None else f"{m['phase_margin_deg']:.1f} deg"
        axes[0, col].set_title(f"{loop} loop, L_{loop} (other loop closed): GM {gm}, PM {pm}", fontsize=9)
        axes[0, col].set_ylabel("|L|, dB")
        axes[1, col].set_ylabel("phase, deg")
        axes[1, col].set_xlabel("frequency, rad/s")
    fig.suptitle(f"{name} at {point['speed_kn']:g} kn, actuators 1/({point['systems']['lag_s']:g} s + 1)",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_poles(point: Mapping[str, Any], name: str, path: Path) -> Path:
    """The closed-loop poles at the speed (actuators in): all of them, and near the origin."""
    plt = _pyplot()
    cl = point["closed_loop"]
    poles = np.array([[p["re"], p["im"]] for p in cl["poles"]])
    hidden = np.array(cl["hidden_modes"]).reshape(-1, 2)
    fig, axes = plt.subplots(1, 2, figsize=(11.0, 4.6))
    for ax, view in zip(axes, (None, LOCUS_VIEW)):
        ax.plot(poles[:, 0], poles[:, 1], "x", color="C0", ms=7, label="closed-loop poles")
        if hidden.size:
            ax.plot(hidden[:, 0], hidden[:, 1], "+", color="0.5", ms=7, label="hidden modes (not poles)")
        d = cl["dominant"]
        ax.plot([d["re"]], [d["im"]], "o", mfc="none", color="C3", ms=11,
                label=f"dominant: damping {d['damping']:.2f}, {d['wn_rad_s']:.3g} rad/s")
        if view is not None:
            ax.set_xlim(view[0], view[1])
            ax.set_ylim(view[2], view[3])
        ax.axhline(0.0, color="0.7", lw=0.5)
        ax.axvline(0.0, color="0.7", lw=0.5)
        ax.set_xlabel("real, rad/s")
        ax.set_ylabel("imag, rad/s")
        ax.legend(fontsize=7)
    axes[0].set_title("all", fontsize=9)
    axes[1].set_title("near the origin", fontsize=9)
    fig.suptitle(f"{name}: closed-loop poles at {point['speed_kn']:g} kn (actuators in)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_speed_table(tables: Mapping[str, Sequence[Mapping[str, Any]]], path: Path) -> Path:
    """Gain and phase margins of each loop and the dominant pole's real part over speed."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(14.0, 4.2))
    for ci, (name, rows) in enumerate(tables.items()):
        v = [r["speed_kn"] for r in rows]
        for loop, style in zip(LOOPS, ("-", "--")):
            gm = [np.nan if r[f"{loop}_loop"]["gain_increase_margin_db"] is None
                  else r[f"{loop}_loop"]["gain_increase_margin_db"] for r in rows]
            pm = [np.nan if r[f"{loop}_loop"]["phase_margin_deg"] is None else r[f"{loop}_loop"]["phase_margin_deg"]
                  for r in rows]
            axes[0].plot(v, gm, style, marker=".", color=f"C{ci}", label=f"{name}, {loop}")
            axes[1].plot(v, pm, style, marker=".", color=f"C{ci}", label=f"{name}, {loop}")
        axes[2].plot(v, [r["dominant_pole"]["re"] for r in rows], marker=".", color=f"C{ci}", label=name)
    for ax, label in zip(axes, ("gain (increase) margin, dB", "phase margin, deg", "dominant closed-loop pole, real part, 1/s")):
        ax.set_xlabel("speed, kn")
        ax.set_ylabel(label)
        ax.axhline(0.0, color="0.5", lw=0.6)
        ax.legend(fontsize=7)
        ax.grid(True, lw=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _public(point: Mapping[str, Any]) -> dict[str, Any]:
    """An operating point for JSON: without the control systems and the loci's sample arrays."""
    def strip(d):
        if isinstance(d, Mapping):
            return {k: strip(v) for k, v in d.items() if k not in ("systems", "loci", "gains")}
        return d
    return strip(point)


def analyze(out: Path, compensators: Sequence[str], speed_kn: float = DESIGN_SPEED_KN, plant: str = "linear",
            speeds: Sequence[float] = TABLE_SPEEDS_KN, parameters: Mapping[str, Mapping[str, Any]] | None = None,
            figures: bool = True) -> dict[str, Any]:
    """The whole analysis into ``out``: analysis.json and, with ``figures``, for each
    compensator ``<name>_root_locus.png``, ``<name>_bode.png`` and ``<name>_poles.png``,
    and ``margins_vs_speed.png``.  Returns the JSON document."""
    check_speed(speed_kn)
    for v in speeds:
        check_speed(v)
    if plant not in PLANTS:
        raise AnalysisError(f"--plant {plant!r}: must be one of {', '.join(PLANTS)}")
    for name in compensators:
        compensator_class(name)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    doc: dict[str, Any] = {"speed_kn": speed_kn, "plant": plant, "actuator_lag_s": actuator_lag_s(),
                           "plant_roots": plant_roots_table([speed_kn], plant), "compensators": {}}
    tables, files = {}, []
    for name in compensators:
        params = dict((parameters or {}).get(name, {}))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")   # scipy's conditioning notes on the loci's polynomials
            point = operating_point(speed_kn, name, params, plant)
            tables[name] = speed_table(name, params, plant, speeds)
            if figures:
                files += [plot_root_loci(point, name, out / f"{name}_root_locus.png"),
                          plot_bode(point, name, out / f"{name}_bode.png"),
                          plot_poles(point, name, out / f"{name}_poles.png")]
        doc["compensators"][name] = {"parameters": params, "at_speed": _public(point), "speed_table": tables[name]}
    if figures:
        files.append(plot_speed_table(tables, out / "margins_vs_speed.png"))
    doc["figures"] = [f.name for f in files]
    from master.outputs.files import write_json
    write_json(out / "analysis.json", _jsonable(doc))
    return doc


def _jsonable(x):
    if isinstance(x, Mapping):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, complex):
        return [x.real, x.imag]
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    return x


def summary_lines(doc: Mapping[str, Any]) -> list[str]:
    """What ``analyze`` prints: per compensator the margins and dominant pole at the
    speed, then the speed table."""
    lines = [f"linear analysis at {doc['speed_kn']:g} kn, plant {doc['plant']}, actuators {doc['actuator_lag_s']:g} s"]
    for name, c in doc["compensators"].items():
        p = c["at_speed"]
        cl = p["closed_loop"]
        lines.append(f"{name}: closed loop {'stable' if cl['stable'] else 'UNSTABLE'}, dominant pole "
                     f"{cl['dominant']['re']:.4g} +- j{abs(cl['dominant']['im']):.4g} 1/s "
                     f"(damping {cl['dominant']['damping']:.3f})")
        for loop in LOOPS:
            lines.append(f"  {loop:5s} loop: " + _margin_text(p["loops"][loop]))
        if p["thesis_loci"]:
            lines.append(f"  K_eq (Geq's gain) = {p['thesis_loci']['K_eq']:.4e}")
        lines.append(f"  {'kn':>4s}  {'stable':6s}  {'stern GM+/GM- dB':>16s} {'PM deg':>6s} {'RHP':>3s}  "
                     f"{'bow GM+/GM- dB':>14s} {'PM deg':>6s} {'RHP':>3s}  dominant pole")
        for r in c["speed_table"]:
            d = r["dominant_pole"]
            cells = [f"{_num(m['gain_increase_margin_db']) + '/' + _num(m['gain_reduction_margin_db'], '-'):>{w}s} "
                     f"{_num(m['phase_margin_deg']):>6s} {m['open_loop_rhp_poles']:>3d}"
                     for m, w in ((r["stern_loop"], 16), (r["bow_loop"], 14))]
            lines.append(f"  {r['speed_kn']:4g}  {str(r['stable']):6s}  {cells[0]}  {cells[1]}  "
                         f"{d['re']:.4g} +- j{abs(d['im']):.4g}")
    return lines


def _num(x, none: str = "inf") -> str:
    return none if x is None else f"{x:.1f}"


def _margin_text(m: Mapping[str, Any]) -> str:
    reduction = m["gain_reduction_margin_db"]
    return (f"gain margin {_num(m['gain_increase_margin_db'])} dB"
            + ("" if reduction is None else f" (and a gain-reduction margin of {reduction:.1f} dB)")
            + ", phase margin "
            f"{_num(m['phase_margin_deg'])} deg at {m['gain_crossover_rad_s'] or float('nan'):.4g} rad/s"
            + (f", {m['open_loop_rhp_poles']} open-loop RHP poles" if m["open_loop_rhp_poles"] else ""))
