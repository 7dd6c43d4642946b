"""The coefficient data file: complete, classified as the reading notes say, and
consistent with the linear constants of section II.B."""
import math

import pytest

from subpilot import conversions
from subpilot.coefficients import (COEFFICIENT_FILE, coefficient_file_sha256, entries,
                                   load_coefficients)
from subpilot.linear import LINEAR_CONSTANT_NAMES, linear_constants_from_coefficients, printed_constants

RECONSTRUCTED = {"Xvr": (0.011, -0.011), "Ydr": (0.0062, -0.0062), "Yr": (0.003, -0.003),
                 "Nr": (-0.0037, -0.0002)}
VERIFIED = {"m", "Iy", "BZB", "Zwdot", "Zqdot", "Zw", "Zq", "Zds", "Zdb",
            "Mqdot", "Mwdot", "Mw", "Mq", "Mds", "Mdb"}
NOT_PRINTED = {"Ystar", "Kstar", "Nstar", "Yardr", "Nardr", "Zaqds", "Maqds", "Ypap"}


def test_reconstructed_coefficients_carry_ocr_value_and_reason():
    table = entries()
    reconstructed = {n for n, e in table.items() if e["status"] == "reconstructed"}
    assert reconstructed == set(RECONSTRUCTED)
    for name, (value, ocr) in RECONSTRUCTED.items():
        assert table[name]["value"] == value
        assert table[name]["ocr_value"] == ocr
        assert table[name]["reason"]


def test_verified_set_is_the_vertical_plane_set():
    table = entries()
    assert {n for n, e in table.items() if e["status"] == "verified"} == VERIFIED


def test_not_printed_terms_are_zero():
    table = entries()
    for name in NOT_PRINTED:
        assert table[name]["value"] == 0.0
        assert table[name]["status"].startswith("zero:")


def test_values_of_the_reading_notes():
    c = load_coefficients()
    assert (c.L, c.m, c.Ix, c.Iy, c.Iz) == (415.0, 0.0087445, 7.3114e-6, 5.6867e-4, 5.6867e-4)
    assert (c.a1, c.a2, c.a3) == (-0.001, -0.00095, 0.00195)
    assert c.a1 + c.a2 + c.a3 == pytest.approx(0.0, abs=1e-15)
    assert (c.x_F, c.x_A) == (175.5, -219.5)
    assert (c.AU_11kn, c.FT_11kn, c.AT_11kn) == (8.226e-5, 3.477e-5, -3.477e-5)
    assert c.B22 == 3.190e-6 and entries()["B22"]["dsl_value"] == 3.150e-6
    assert c.rho == conversions.RHO_SLUG_FT3
    assert (c.Kpdot, c.Ndr, c.Navr, c.Mawq, c.Zwaq) == (-3.0e-6, -0.003, -0.0045, -0.002, -0.006)


def test_every_entry_names_a_source():
    allowed = {"DSL PARAM listing, Appendix D", "text, section II.B", "reading notes"}
    for name, e in entries().items():
        assert e["source"] in allowed, name
        assert math.isfinite(e["value"]), name


def test_linear_constants_match_thesis():
    """The closed forms of section II.B applied to the verified coefficients give the
    twelve printed constants A11...B22 within 0.05 %."""
    derived = linear_constants_from_coefficients().as_dict()
    printed = printed_constants().as_dict()
    for name in LINEAR_CONSTANT_NAMES:
        assert derived[name] == pytest.approx(printed[name], rel=5e-4), name


def test_dsl_b22_is_a_slip():
    """B22 from the coefficients is 3.190e-6 (text), not the DSL's 3.150e-6."""
    b22 = linear_constants_from_coefficients().B22
    assert b22 == pytest.approx(3.190e-6, rel=5e-4)
    assert abs(b22 - 3.150e-6) / 3.150e-6 > 0.01


def test_file_digest_is_stable():
    digest = coefficient_file_sha256()
    assert len(digest) == 64 and digest == coefficient_file_sha256(COEFFICIENT_FILE)
