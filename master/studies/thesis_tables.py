"""The thesis's printed numbers that this copy gives, and its design specifications.

Nitsche & Luessow (1976): Tables 06-10 (linear model: roots, zeros and gains over
1-15 kn), Tables 11-13 (the compensated linear model), the total-decoupling
statements of section IV.C.2, and the design specifications of section III.
Tables 01-05 and 14-18 (the non-linear runs) are withheld from this copy: nothing
here stands for them, and nothing may be tuned to them.

``MISPRINTS`` lists the printed values that the reading notes
(``shared/seed/READING-NOTES.md``, section 3) found off, with the corrected value
and the reason; the report flags them and compares ours with the correction.
"""
from __future__ import annotations

# -- Tables 06-10 (linear model, section II.B) ---------------------------------------------
#: Table 06, characteristic roots: speed kn -> (real root, complex pair real part, ``|imag|``)
TABLE_06 = {
    1: (-0.2774e-2, -0.5452e-2, 0.4978e-1), 2: (-0.5650e-2, -0.1085e-1, 0.4841e-1),
    3: (-0.8768e-2, -0.1613e-1, 0.4604e-1), 4: (-0.1235e-1, -0.2114e-1, 0.94245e-1),
    5: (-0.1705e-1, -0.2563e-1, 0.3716e-1), 6: (-0.2527e-1, -0.2835e-1, 0.2908e-1),
    7: (-0.4872e-1, -0.2347e-1, 0.2116e-1), 8: (-0.7068e-1, -0.1933e-1, 0.2032e-1),
    9: (-0.8812e-1, -0.1744e-1, 0.2014e-1), 10: (-0.1038, -0.1643e-1, 0.1999e-1),
    11: (-0.1186, -0.1586e-1, 0.1982e-1), 12: (-0.1328, -0.1557e-1, 0.1963e-1),
    13: (-0.1467, -0.1546e-1, 0.1940e-1), 14: (-0.1603, -0.1549e-1, 0.1915e-1),
    15: (-0.1738, -0.1562e-1, 0.1887e-1),
}
#: Table 07, pitch/ds: speed -> (gain, zero)
TABLE_07 = {
    1: (-0.4184e-4, -0.4370e-2), 2: (-0.1674e-3, -0.8739e-2), 3: (-0.3766e-3, -0.1311e-1),
    4: (-0.6675e-3, -0.1745e-1), 5: (-0.1044e-2, -0.2182e-1), 6: (-0.1503e-2, -0.2619e-1),
    7: (-0.2047e-2, -0.3056e-1), 8: (-0.2674e-2, -0.3493e-1), 9: (-0.3385e-2, -0.3929e-1),
    10: (-0.4179e-2, -0.4367e-1), 11: (-0.5057e-2, -0.4804e-1), 12: (-0.6013e-2, -0.5238e-1),
    13: (-0.7058e-2, -0.5675e-1), 14: (-0.8187e-2, -0.6112e-1), 15: (-0.9400e-2, -0.6549e-1),
}
#: Table 08, pitch/db: speed -> (gain, zero)
TABLE_08 = {
    1: (0.9111e-5, 0.9434e-3), 2: (0.3644e-4, 0.1887e-2), 3: (0.8200e-4, 0.2831e-2),
    4: (0.1453e-3, 0.3768e-2), 5: (0.2272e-3, 0.4713e-2), 6: (0.3274e-3, 0.5654e-2),
    7: (0.4457e-3, 0.6599e-2), 8: (0.5822e-3, 0.7542e-2), 9: (0.7370e-3, 0.8484e-2),
    10: (0.9100e-3, 0.9428e-2), 11: (0.1101e-2, 0.1037e-1), 12: (0.1309e-2, 0.1131e-1),
    13: (0.1537e-2, 0.1225e-1), 14: (0.1783e-2, 0.1319e-1), 15: (0.2047e-2, 0.1414e-1),
}
#: Table 09, depth/ds: speed -> (gain, zeros); ``("c", re, |im|)`` is a complex pair,
#: otherwise the two real zeros in the printed order
TABLE_09 = {
    1: (-0.1904e-2, ("c", -0.7732e-2, 0.5083e-1)), 2: (-0.7618e-2, ("c", -0.1546e-1, 0.4378e-1)),
    3: (-0.1714e-1, ("c", -0.2320e-1, 0.2841e-1)), 4: (-0.3038e-1, (0.5803e-1, -0.3740e-2)),
    5: (-0.4749e-1, (0.9089e-1, -0.1366e-1)), 6: (-0.6843e-1, (0.1183, -0.2557e-1)),
    7: (-0.9316e-1, (0.1438, -0.3567e-1)), 8: (-0.1217, (0.1685, -0.4489e-1)),
    9: (-0.1541, (0.1926, -0.5356e-1)), 10: (-0.1902, (0.2165, -0.6190e-1)),
    11: (-0.2302, (0.2400, -0.7001e-1)), 12: (-0.2737, (0.2633, -0.7790e-1)),
    13: (-0.3213, (0.2866, -0.8572e-1)), 14: (-0.3726, (0.3097, -0.9343e-1)),
    15: (-0.94278, (0.3329, -0.1011)),
}
#: Table 10, depth/db: as Table 09
TABLE_10 = {
    1: (-0.1106e-2, ("c", -0.1030e-1, 0.4792e-1)), 2: (-0.4422e-2, ("c", -0.2059e-1, 0.4404e-1)),
    3: (-0.9950e-2, ("c", -0.3089e-1, 0.3665e-1)), 4: (-0.1764e-1, ("c", -0.4112e-1, 0.2269e-1)),
    5: (-0.2757e-1, (-0.7499e-1, -0.2784e-1)), 6: (-0.3972e-1, (-0.1049, -0.1853e-1)),
    7: (-0.5408e-1, (-0.1304, -0.1359e-1)), 8: (-0.7065e-1, (-0.1544, -0.1020e-1)),
    9: (-0.8944e-1, (-0.1775, -0.7620e-2)), 10: (-0.1104, (-0.2003, -0.5510e-2)),
    11: (-0.1336, (-0.2227, -0.3718e-2)), 12: (-0.1589, (-0.2447, -0.2156e-2)),
    13: (-0.1865, (-0.2667, -0.7480e-3)), 14: (-0.2163, (-0.2886, 0.5368e-3)),
    15: (-0.2484, (-0.3088, 0.1734e-3)),
}

# -- Tables 11-13 (compensated linear model, section IV.B) -----------------------------------
#: the columns of Tables 11-13, as our metric keys (see :mod:`master.metrics`)
RUN_COLUMNS = ("depth_reached_s", "overshoot_ft", "max_pitch_deg", "max_bow_plane_deg",
               "max_stern_plane_deg")

#: Table 11, 10 ft at 9 kn: run -> (K1, K2, depth reached s, overshoot ft, max pitch deg,
#: max DB deg, max DS deg)
TABLE_11 = {
    1: (1.0, 15.0, 66.0, 0.09, 0.361, 5.27, 0.27),
    2: (1.5, 15.0, 42.5, 1.41, 0.534, 7.62, 0.4),
    3: (1.5, 40.0, 48.5, 0.50, 0.373, 7.62, 0.76),
    4: (2.0, 40.0, 36.5, 1.33, 0.508, 9.79, 0.957),
    5: (2.0, 60.0, 39.0, 0.94, 0.403, 9.79, 1.24),
    6: (1.5, 60.0, 54.0, 0.36, 0.286, 7.62, 0.975),
}
#: Table 12, 10 ft, K1 = 1.5, K2 = 60: speed kn -> (reached, overshoot, pitch, DB, DS)
TABLE_12 = {
    3: (169.0, 1.88, 0.192, 8.46, 0.58), 5: (100.5, 1.16, 0.203, 8.26, 0.815),
    7: (70.0, 0.66, 0.303, 7.97, 0.921), 9: (54.0, 0.36, 0.286, 7.62, 0.975),
    11: (44.5, 0.20, 0.328, 7.19, 1.01), 13: (39.5, 0.13, 0.335, 6.71, 1.04),
    15: (39.0, 0.10, 0.342, 6.17, 1.08),
}
#: Table 13, 100 ft, K1 = 1.5, K2 = 60: speed kn -> (reached, overshoot, pitch, DB, DS)
TABLE_13 = {
    7: (105.5, 5.30, 1.41, 34.4, 4.26), 9: (91.0, 3.0, 1.30, 29.5, 3.94),
    11: (86.0, 1.71, 1.16, 24.7, 3.50), 13: (87.0, 0.80, 0.97, 19.9, 2.96),
    15: (97.0, 0.31, 0.75, 15.0, 2.28),
}

#: printed values known to be off (READING-NOTES section 3): (table, row, column) ->
#: (corrected value, or None for a sign misprint, reason).  Rows are speeds (kn) for Tables 06-10, 12, 13
#: and run numbers for Table 11.
MISPRINTS: dict[tuple[str, int, str], tuple[float | None, str]] = {
    ("06", 4, "pair im"): (0.0424, "printed 0.94245e-1; the roots of the printed constants give 0.0424"),
    ("09", 1, "pair re"): (None, "the true zeros are a right-half-plane complex pair; printed with negative real part"),
    ("09", 2, "pair re"): (None, "the true zeros are a right-half-plane complex pair; printed with negative real part"),
    ("09", 3, "pair re"): (None, "the true zeros are a right-half-plane complex pair; printed with negative real part"),
    ("09", 4, "zero 2"): (None, "two positive real zeros; the small one is printed negative"),
    ("09", 15, "gain"): (-0.4279, "printed -0.94278; B11 UC^2 = -0.4279"),
    ("10", 15, "zero 2"): (1.728e-3, "printed 0.1734e-3; the model gives 1.728e-3"),
    ("11", 6, "max_pitch_deg"): (0.32, "0.286 is the positive peak; the largest magnitude is 0.32"),
    ("12", 9, "max_pitch_deg"): (0.32, "the same run as Table 11 run 6: 0.286 is the positive peak, "
                                       "the largest magnitude is 0.32"),
    ("12", 5, "max_pitch_deg"): (0.27, "0.203 is the positive peak; the largest magnitude is 0.27"),
    ("11", 4, "max_stern_plane_deg"): (1.03, "printed 0.957; the run gives 1.03"),
    ("12", 15, "depth_reached_s"): (53.0, "39.0 s: the depth creeps within 0.013 ft of the order "
                                          "by then and first reaches it at 53 s"),
}

# -- total decoupling, section IV.C.2 --------------------------------------------------------
#: the designed response t11 = (alpha/(s + alpha))^2, alpha in rad/s
TOTAL_DECOUPLING_ALPHA = 0.2
#: 1 - exp(-a t)(1 + a t) = 0.99 at a t = 6.6384: 33.2 s for a = 0.2
TOTAL_DECOUPLING_T99_S = 6.638352067 / TOTAL_DECOUPLING_ALPHA
TOTAL_DECOUPLING_STATEMENTS = {
    "peak_bow_plane_deg": 117.0,       # "the fairwater plane angle increased initially to 117 deg"
    "bow_above_30_deg_s": 4.5,         # "exceeded the limit of 30 deg for about 4.5 sec"
    "peak_stern_plane_deg": 25.0,      # "the max. stern plane angle was about 25 deg"
    "overshoot_7kn_pct": 7.6,          # "for 7 kn ... an overshoot of 7.6 %"
    "pitch_7kn_deg": 0.1,              # "the pitch oscillated with an amplitude of .1 deg"
    "overshoot_11kn_pct": 1.0,         # "for 11 kn ... an overshoot of 1 %"
    "pitch_11kn_deg": 0.09,            # "... with an amplitude of .09 deg"
    "limited_10ft_bow_deg": 30.0,      # error-limited: "the initial fairwater plane angle stays within"
    "limited_100ft_bow_deg": 35.0,     # the mechanical limit
}

# -- section III: design specifications ------------------------------------------------------
MECHANICAL_PLANE_LIMIT_DEG = 35.0
PITCH_DEVIATION_LIMIT_DEG = 2.0
#: "plane angle limits according to diagram": 0.015 rad/ft x LIM(U), at most 35 deg
PLANE_SCHEDULE_RAD_PER_FT = 0.015

# the time and overshoot requirements, and the judgement of a run: master.studies.criteria
