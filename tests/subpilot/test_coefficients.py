"""The coefficient data file: complete, classified as the reading notes say, and
consistent with the linear constants of section II.B."""
import dataclasses
import math

import numpy as np

import pytest

from subpilot import conversions
from subpilot.coefficients import (COEFFICIENT_FILE, coefficient_file_sha256, entries,
                                   load_coefficients)
from subpilot.linear import LINEAR_CONSTANT_NAMES, linear_constants_from_coefficients, printed_constants

RECONSTRUCTED = {"Xvr": (0.011, -0.011), "Ydr": (0.0062, -0.0062), "Yr": (0.003, -0.003),
                 "Nr": (-0.0037, -0.0002), "Xrr": (-0.00009, -0.0009), "Zrp": (-0.00009, -0.0009)}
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


def test_sign_of_xrr_is_an_open_question():
    """X'rr keeps the OCR's negative sign; potential flow would give it the other."""
    xrr = entries()["Xrr"]
    assert xrr["value"] < 0.0 and "sign" in xrr["open_question"]
    assert {n for n, e in entries().items() if "open_question" in e} == {"Xrr"}


# -- the added-mass relations (coefficients.md, section 3) -----------------------------------
# Potential flow (the added-mass Coriolis and centripetal forces -C_A(nu) nu; C_A's force
# rows take Y'pdot, Y'rdot, Z'qdot, its moment rows K'vdot, M'wdot, N'vdot) gives each of
# these coefficients as a sum of added-mass terms, {term: factor}; the last four rows are
# the symmetry of the added-mass matrix.
ADDED_MASS_RELATIONS = {
    "Xwq": {"Zwdot": 1.0}, "Xqq": {"Zqdot": 1.0}, "Xvr": {"Yvdot": -1.0}, "Xrr": {"Yrdot": -1.0},
    "Xrp": {"Ypdot": -1.0},
    "Ywp": {"Zwdot": -1.0}, "Ypq": {"Zqdot": -1.0},
    "Zvp": {"Yvdot": 1.0}, "Zrp": {"Yrdot": 1.0},
    "Kvw": {"Zwdot": 1.0, "Yvdot": -1.0}, "Kwp": {"Ypdot": -1.0}, "Kqr": {"Nrdot": 1.0, "Mqdot": -1.0},
    "Mvp": {"Nvdot": -1.0}, "Mvr": {"Kvdot": 1.0}, "Mrr": {"Krdot": 1.0}, "Mrp": {"Kpdot": 1.0, "Nrdot": -1.0},
    "Nwp": {"Mwdot": 1.0}, "Npq": {"Mqdot": 1.0, "Kpdot": -1.0},
    "Zqdot": {"Mwdot": 1.0}, "Krdot": {"Npdot": 1.0}, "Yrdot": {"Nvdot": 1.0}, "Ypdot": {"Kvdot": 1.0},
}
#: the relations that hold (coefficient = its potential-flow value, to 1 %: N'pq is
#: printed -0.0004 for -0.000397), those that hold in size with the opposite sign, and
#: the exceptions with their ratio coefficient / potential-flow value
HOLD = {"Xwq", "Xqq", "Xvr", "Zrp", "Kqr", "Nwp", "Npq", "Zqdot", "Krdot"}
HOLD_OPPOSITE_SIGN = {"Xrr", "Ywp", "Ypq", "Kvw"}
EXCEPTIONS = {"Xrp": -0.00025 / 0.00003, "Kwp": 0.00025 / 0.00003, "Zvp": 0.007 / 0.011,
              "Mvp": 3.0, "Mvr": 16.0, "Mrr": 0.00055 / 7.0e-6, "Mrp": -0.0015 / 0.000497,
              "Yrdot": 0.3, "Ypdot": 0.12}


def potential_flow_value(name: str, coefficients=None) -> float:
    c = load_coefficients() if coefficients is None else coefficients
    return sum(factor * getattr(c, term) for term, factor in ADDED_MASS_RELATIONS[name].items())


@pytest.mark.parametrize("name", sorted(ADDED_MASS_RELATIONS))
def test_added_mass_relation_holds_or_is_a_named_exception(name):
    """Each relation of coefficients.md's table against coefficients.toml: a re-reading
    that breaks one (or mends an exception) fails here."""
    expected = 1.0 if name in HOLD else -1.0 if name in HOLD_OPPOSITE_SIGN else EXCEPTIONS[name]
    ratio = getattr(load_coefficients(), name) / potential_flow_value(name)
    assert ratio == pytest.approx(expected, rel=0.01)


def test_added_mass_relations_are_classified_once():
    groups = (HOLD, HOLD_OPPOSITE_SIGN, set(EXCEPTIONS))
    assert set.union(*groups) == set(ADDED_MASS_RELATIONS)
    assert sum(map(len, groups)) == len(ADDED_MASS_RELATIONS)
    assert all(abs(abs(r) - 1.0) > 0.1 for r in EXCEPTIONS.values())


def test_xrr_and_zrp_were_ten_times_their_partner_in_the_listing():
    """The reason for their reconstruction: with the OCR values both are ten times
    Y'rdot's potential-flow value (X'rr with the OCR's sign, opposite to it)."""
    table = entries()
    assert table["Xrr"]["ocr_value"] / potential_flow_value("Xrr") == pytest.approx(-10.0)
    assert table["Zrp"]["ocr_value"] / potential_flow_value("Zrp") == pytest.approx(10.0)


def test_coefficients_md_tables_every_relation():
    """The doc's relation table has one row per relation here, by the thesis symbol."""
    text = (COEFFICIENT_FILE.parent / "coefficients.md").read_text()
    section = text.split("### The added-mass relations", 1)[1].split("\n#", 1)[0]
    rows = [line.split("|")[1].strip() for line in section.splitlines() if line.startswith("| ") and "=" in line]
    symbols = [row.split(" = ")[0] for row in rows]
    assert sorted(symbols) == sorted(entries()[n]["symbol"] for n in ADDED_MASS_RELATIONS)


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


# -- robustness draws (derivative_seed, derivative_spread) ---------------------------------------
from subpilot.coefficients import (derivative_factors, entries, hydrodynamic_derivatives,  # noqa: E402
                                   load_coefficients, perturbed_coefficients)


def test_hydrodynamic_derivatives_are_the_force_and_moment_coefficients():
    """Chosen by the data file's own symbols: X', Y', Z', K', M', N' entries, which are
    exactly the axial ... yaw groups; nothing of mass, constants, propulsion, tanks or the
    linear constants."""
    names = hydrodynamic_derivatives()
    groups = {entries()[n]["group"] for n in names}
    assert groups == {"axial", "lateral", "normal", "roll", "pitch", "yaw"}
    in_groups = {n for n, e in entries().items() if e["group"] in groups}
    assert set(names) == in_groups
    assert {"Zw", "Mq", "Zstar", "Mstar", "Xvr", "Ndr", "Kpdot"} <= set(names)
    assert not {"m", "Ix", "Iy", "Iz", "BZB", "a1", "a2", "a3", "L", "rho", "x_F", "A11", "B22"} & set(names)
    assert list(names) == sorted(names)


def test_seed_zero_is_the_nominal_boat_exactly():
    assert perturbed_coefficients(0) is load_coefficients()
    assert set(derivative_factors(0, 0.2).values()) == {1.0}


def test_same_seed_same_coefficients_and_factors_within_the_spread():
    a, b, c = perturbed_coefficients(7), perturbed_coefficients(7, 0.2), perturbed_coefficients(8)
    nominal = load_coefficients()
    names = hydrodynamic_derivatives()
    assert a == b and a != c
    factors = derivative_factors(7, 0.2)
    assert list(factors) == list(names) and len(set(factors.values())) == len(names)
    for n, f in factors.items():
        assert 0.8 <= f <= 1.2
        assert getattr(a, n) == getattr(nominal, n) * f
    # the draw is numpy's default_rng(seed).uniform in the documented order
    assert list(factors.values()) == np.random.default_rng(7).uniform(0.8, 1.2, size=len(names)).tolist()
    narrow = derivative_factors(7, 0.05)
    assert all(0.95 <= f <= 1.05 for f in narrow.values())


def test_mass_inertia_bg_propulsion_untouched():
    a, nominal = perturbed_coefficients(11), load_coefficients()
    hydro = set(hydrodynamic_derivatives())
    for f in dataclasses.fields(nominal):
        if f.name not in hydro:
            assert getattr(a, f.name) == getattr(nominal, f.name), f.name
    for name in ("m", "Ix", "Iy", "Iz", "BZB", "a1", "a2", "a3"):
        assert getattr(a, name) == getattr(nominal, name)


@pytest.mark.parametrize("bad", [-1, 1.5, math.nan, 2 ** 32, True, "x"])
def test_bad_seed_is_refused(bad):
    with pytest.raises(ValueError, match="derivative_seed"):
        perturbed_coefficients(bad)


def test_perturbed_plant_starts_in_trim():
    """The trim is recomputed for the perturbed boat: at the start every rate is zero
    (but the forward motion), and 60 s with the planes at zero keep depth and pitch."""
    from subpilot.plant import SixDofPlant
    from subpilot.sixdof import X0
    from subpilot.trim import neutral_trim
    nominal = SixDofPlant(command_speed_kn=11.0)
    plant = SixDofPlant(command_speed_kn=11.0, derivative_seed=3.0)
    assert plant.model.coef == perturbed_coefficients(3) and plant.tanks != nominal.tanks
    assert plant.tanks == neutral_trim(plant.u_c, perturbed_coefficients(3))
    d = plant.derivatives(0.0, plant.state_vector(), [0.0, 0.0, 0.0])
    assert d[X0] == pytest.approx(plant.u_c)
    assert np.max(np.abs(np.delete(d, X0))) < 1e-12
    plant.initialize(0.0, [0.0, 0.0, 0.0])
    for k in range(600):
        plant.advance(k * 0.1, 0.1, [0.0, 0.0, 0.0])
    out = dict(zip(SixDofPlant.OUTPUTS, plant.outputs(60.0, [0.0, 0.0, 0.0])))
    assert abs(out["depth_ft"]) < 1e-9 and abs(out["pitch_deg"]) < 1e-9
    # without the recomputed trim the perturbed boat would not hold its depth
    assert SixDofPlant(command_speed_kn=11.0, derivative_seed=0).model.coef is load_coefficients()
