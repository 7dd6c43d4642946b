"""The designed compensator (issue 16 item 2): its table, its linear map, its limits,
its stepping, and its place in every closed-loop scenario."""
from __future__ import annotations

import copy
import json
import math
import re

import numpy as np
import pytest

from subpilot.compensators import error_limit_ft
from subpilot.conversions import kn_to_fps
from subpilot.designed import STATES, TABLE_FILE, DesignedCompensator, zoh

CLOSED_LOOP = ("depth_change", "turn", "turn_depth_change", "out_of_trim")


def _schedule_deg(u_fps: float) -> float:
    return min(35.0, math.degrees(0.015 * error_limit_ft(u_fps)))


def test_design_command_reproduces_the_shipped_table():
    from master.studies import design as design_module
    from master.studies.design import design, table_difference
    shipped = json.loads(TABLE_FILE.read_text())
    doc = design(shipped["provenance"]["speeds_kn"], shipped["provenance"]["weights"], shipped["structure"],
                 shipped["provenance"]["reference"])
    assert table_difference(doc, shipped) <= design_module.TABLE_TOLERANCE
    from subpilot.coefficients import coefficient_file_sha256
    assert shipped["provenance"]["coefficients_sha256"] == coefficient_file_sha256()
    assert shipped["provenance"]["speeds_kn"][0] <= 3.0 and shipped["provenance"]["speeds_kn"][-1] >= 20.0


def test_design_cli_writes_the_table_with_provenance(tmp_path, capsys):
    from master.cli import main
    out = tmp_path / "gains.json"
    assert main(["design", "--out", str(out), "--quiet"]) == 0
    doc = json.loads(out.read_text())
    assert set(doc["provenance"]) >= {"coefficients_sha256", "method", "weights", "speeds_kn", "subpilot_version"}
    from master.studies.design import TABLE_TOLERANCE
    printed = capsys.readouterr().out
    match = re.search(r"largest relative difference from the shipped designed_gains.json: (\S+) "
                      r"\(tolerance (\S+): the same table\)", printed)
    assert match, printed
    assert float(match.group(1)) <= TABLE_TOLERANCE == float(match.group(2))


@pytest.mark.parametrize("speed_kn", [3.0, 4.2, 5.0, 9.0, 11.0, 15.0, 20.0])
def test_linear_loop_is_stable_at_every_speed_across_the_critical_speed(speed_kn):
    """Plant (linearised, with depth and the actuator lags) with feedback_lti, observers
    included: every pole in the left half-plane, also at the stern plane's critical
    speed (about 4.2 kn) where its steady effect on depth reverses."""
    from master.studies.design import closed_loop_poles
    poles = closed_loop_poles(speed_kn)
    assert poles.size == 16
    assert poles.real.max() < -1e-3


def test_feedback_lti_is_the_units_law_with_orders_at_zero():
    """Outputs and derivatives of the unit (no limit active, orders zero) equal the
    StateSpace of feedback_lti for any small state and measurement."""
    speed = 9.0
    lti = DesignedCompensator.feedback_lti(speed)
    assert (lti.n_states, lti.n_inputs, lti.n_outputs) == (len(STATES), 2, 2)
    unit = DesignedCompensator(command_limit_on=False)
    rng = np.random.default_rng(16)
    for _ in range(5):
        x = rng.normal(scale=0.01, size=len(STATES))
        x[1] = math.copysign(abs(x[1]), x[0])      # reference rate away from the order: no braking limit
        y = rng.normal(scale=0.1, size=2)            # depth ft, pitch deg
        inputs = [0.0, 0.0, y[0], y[1], kn_to_fps(speed)]
        assert unit.outputs_at(0.0, x, inputs) == pytest.approx(lti.C @ x + lti.D @ y, rel=1e-9, abs=1e-12)
        assert unit.derivatives(0.0, x, inputs) == pytest.approx(lti.A @ x + lti.B @ y, rel=1e-9, abs=1e-12)


def test_zoh_matches_scipy_and_one_long_step_equals_ten_short_ones():
    import scipy.linalg
    from subpilot.designed import dynamics, load_table
    a, b = dynamics(load_table().structure, 0.1, 0.9)
    ad, bd = zoh(a, b, 0.37)
    aug = np.zeros((16, 16))
    aug[:10, :10], aug[:10, 10:] = a * 0.37, b * 0.37
    ref = scipy.linalg.expm(aug)
    assert np.allclose(ad, ref[:10, :10], rtol=1e-12, atol=1e-14)
    assert np.allclose(bd, ref[:10, 10:], rtol=1e-12, atol=1e-14)
    # in the linear regime (small order, no clamp) the step is exact for held inputs
    inputs = [1.0, 0.0, 0.2, 0.05, kn_to_fps(11.0)]
    one, ten = DesignedCompensator(), DesignedCompensator()
    one.initialize(0.0, inputs)
    ten.initialize(0.0, inputs)
    one.advance(0.0, 0.5, inputs)
    for k in range(10):
        ten.advance(0.05 * k, 0.05, inputs)
    # reference, observers and depth integral are exact for held inputs; the actuator
    # model (and the pitch integral, through the pitch reference) see the command held
    # over each communication step, as the actuators do
    exact = [0, 1, 2, 3, 4, 5, 8]
    assert [one.get_state()[i] for i in exact] == pytest.approx([ten.get_state()[i] for i in exact],
                                                                rel=1e-9, abs=1e-12)


def test_commands_never_exceed_the_schedule_for_any_drive():
    """Large orders, wild measurements, speeds 2-20 kn: both commands stay within
    0.015 rad/ft x LIM(u) (at most 35 deg) of the measured speed."""
    unit = DesignedCompensator()
    rng = np.random.default_rng(3)
    unit.initialize(0.0, [0.0, 0.0, 0.0, 0.0, kn_to_fps(11.0)])
    worst = -math.inf
    for k in range(3000):
        t = 0.1 * k
        u = kn_to_fps(2.0 + 18.0 * (0.5 + 0.5 * math.sin(0.003 * t)))
        inputs = [300.0 * math.sin(0.002 * t), 5.0 * math.sin(0.01 * t), rng.normal(scale=30.0),
                  rng.normal(scale=5.0), u]
        out = unit.outputs(t, inputs)
        worst = max(worst, max(abs(c) for c in out) - _schedule_deg(u))
        unit.advance(t, 0.1, inputs)
    assert worst <= 1e-9


def test_get_set_state_holds_every_internal_state():
    unit = DesignedCompensator()
    inputs = [100.0, 0.0, 3.0, 0.5, kn_to_fps(7.0)]
    unit.initialize(0.0, inputs)
    for k in range(50):
        unit.advance(0.1 * k, 0.1, inputs)
    saved = unit.get_state()
    assert len(saved) == len(STATES)
    after = [unit.advance(5.0 + 0.1 * k, 0.1, inputs) or unit.outputs(5.1 + 0.1 * k, inputs) for k in range(20)]
    other = DesignedCompensator()
    other.initialize(0.0, [0.0] * 4 + [kn_to_fps(7.0)])
    other.set_state(saved)
    again = [other.advance(5.0 + 0.1 * k, 0.1, inputs) or other.outputs(5.1 + 0.1 * k, inputs) for k in range(20)]
    assert again == after


def _swapped(name: str, **overrides):
    from master.scenario.document import from_document
    from master.scenario.loader import load_scenario
    sc = load_scenario(name, overrides)
    doc = copy.deepcopy(sc.document)
    doc["units"]["compensator"] = {"fmu": "DesignedCompensator", "parameters": {}}
    return from_document(doc, sc.path, sc.overrides)


@pytest.mark.parametrize("name", [n + tail for n in CLOSED_LOOP for tail in ("", "_thesis")])
def test_swaps_into_every_closed_loop_scenario(built_fmus, name):
    from master import run
    res = run(_swapped(name, stop_time_s=60.0))
    assert res.status == "ok"
    assert np.all(np.isfinite(res["compensator.bow_plane_command_deg"]))
    assert np.max(np.abs(res["plant.pitch_deg"])) < 2.0


def test_no_wind_up_a_long_saturated_run_recovers(built_fmus):
    """300 ft at 11 kn: the bow plane command sits at the schedule for over 20 s; the
    depth is reached with under 5 ft overshoot (section III), pitch within 2 deg, the
    commands within the schedule of the measured speed throughout."""
    from master import run
    from master.outputs.metrics import scenario_metrics
    res = run(_swapped("depth_change", speed_kn=11.0, depth_change_ft=300.0))
    m = scenario_metrics(res)
    bow = np.abs(res["compensator.bow_plane_command_deg"])
    sched = np.array([_schedule_deg(float(u)) for u in res["plant.u_fps"]])
    assert np.count_nonzero(bow >= sched - 1e-6) * 0.1 > 20.0        # clamped at the schedule over 20 s
    assert m["depth_reached_s"] is not None and m["overshoot_ft"] < 5.0
    assert m["max_pitch_deg"] < 2.0
    assert np.max(bow - sched) <= 1e-6


def test_governor_while_clamped_follows_the_boat_toward_the_order_only_and_brakes():
    """While a command is clamped, the reference rate follows the boat's estimated depth
    rate toward the order, at most the braking rate sqrt(2 a_max |order - z_r|), and not
    past the order nor away from it: with the boat at 1 ft/s and the reference 0.1 ft
    above a 100 ft order (a 20 ft depth error holding the bow plane at the schedule) the
    reference rate falls toward about 0.05 ft/s; at the order and beyond it falls toward
    zero; far above the order it follows the boat.  (It used to follow the boat past the
    order: seed 21 at 7 kn dived on to 380 ft.)"""
    unit = DesignedCompensator()
    u = kn_to_fps(7.0)
    row = unit.scheduled(u)
    v_max, a_max = row[19], row[20]
    w, zeta = unit.table.reference_omega_rad_s[unit.band(u)], unit.table.reference_damping[unit.band(u)]
    for z_r, boat_rate, target in ((99.9, 1.0, math.sqrt(2.0 * a_max * 0.1)), (100.0, 1.0, 0.0),
                                   (100.5, 1.0, 0.0), (50.0, 0.6, 0.6), (50.0, -0.3, 0.0)):
        x = np.array([z_r, 1.0, z_r - 20.0, boat_rate, 0.0, 0.0, 0.0, math.radians(-30.0), 0.0, 0.0])
        inputs = [100.0, 0.0, z_r - 20.0, 0.0, u]
        bow = unit.outputs_at(0.0, x, inputs)[1]
        assert bow == pytest.approx(-_schedule_deg(u), abs=1e-9)          # clamped at the schedule
        assert target <= v_max
        v_dot = unit.derivatives(0.0, x, inputs)[1]
        assert v_dot == pytest.approx(2.0 * zeta * w * (target - 1.0), rel=1e-9, abs=1e-12)
        assert unit.derivatives(0.0, x, inputs)[8:].tolist() == [0.0, 0.0]   # integrators hold


def test_a_perturbed_boat_whose_bow_plane_saturates_stops_at_the_order(built_fmus):
    """The robustness benchmark's seed 21 at 7 kn (hydrodynamic derivatives scaled by
    factors in 0.8-1.2): the bow plane command sits at the schedule from the order on
    for some 90 s, and the boat stops at 100 ft within 5 ft (measured 2.16 ft, reached
    in 130.1 s); before the governor braked while clamped it dived on at about 1 ft/s
    (233 ft at 250 s) with the bow command at the schedule throughout."""
    from master import run
    from master.outputs.metrics import scenario_metrics
    res = run(_swapped("depth_change", speed_kn=7.0, depth_change_ft=100.0, stop_time_s=250.0,
                       **{"plant.derivative_seed": 21}))
    assert res.status == "ok"
    depth = np.asarray(res["plant.depth_ft"]) - res["plant.depth_ft"][0]          # below the start
    bow = np.abs(res["compensator.bow_plane_command_deg"])
    sched = np.array([_schedule_deg(float(u)) for u in res["plant.u_fps"]])
    assert np.count_nonzero(bow >= sched - 1e-6) * 0.1 > 60.0        # the clamp held over a minute
    assert depth.max() < 105.0
    assert abs(depth[-1] - 100.0) < 1.0
    m = scenario_metrics(res)
    assert m["depth_reached_s"] is not None and m["depth_reached_s"] < 240.0 and m["overshoot_ft"] < 5.0


def test_design_cli_refuses_an_unwritable_out_with_exit_2(tmp_path, capsys):
    from master.cli import main
    code = main(["design", "--out", str(tmp_path / "missing" / "gains.json"), "--quiet"])
    assert code == 2
    err = capsys.readouterr().err
    assert "--out" in err and "cannot write" in err and len(err.strip().splitlines()) == 1


def test_monolithic_reference_agrees_with_co_simulation(built_fmus):
    """The unit's continuous form (derivatives, outputs_at) in the monolithic reference
    gives the co-simulation's 100 ft change at 11 kn to 0.05 ft over 150 s (measured
    0.015 ft: the commands held over each 0.01 s step)."""
    from master import run
    from master.studies.reference import compare, run_reference
    sc = _swapped("depth_change", stop_time_s=150.0)
    diff = compare(run(sc), run_reference(sc))["max_abs_difference"]
    assert diff["plant.depth_ft"] < 0.05
    assert diff["plant.pitch_deg"] < 0.01
