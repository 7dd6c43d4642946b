"""Tables 11-13 and the total-decoupling statements (section IV.C.2), reproduced by
co-simulation of the linear plant from the shipped scenario files with overrides
(``linear_depth_change_thesis.toml``, ``total_decoupling_thesis.toml``: the
thesis's configuration, actuator lag only), at their 0.01 s step.

Tolerances (issue 3): depth reached within 3 %, overshoot within 0.2 ft or 10 %
(the larger), maximum pitch and plane angles within 5 %, plane maxima taken from
5 s after the order (:mod:`master.metrics`).  The printed values that the reading
notes list as off are checked against the corrected value the notes give, and
shown to be off from the printed one (``MISPRINTS``).

Total decoupling, unconstrained, 10 ft at 9 kn (order at t = 2 s as the DSL):

* the depth follows the designed (0.2/(s+0.2))^2 within 0.5 ft (5 % of the change),
  but reaches 99 % of the order at 28.3 s, not at the designed 33.2 s: the thesis's
  simulation, like ours, has the 0.667 s plane actuators in the loop (DSL
  ``REALPL(0.,.667,...)``), which the design neglects; with a 0.001 s actuator the
  co-simulation gives 33.2 s (``test_total_decoupling_designed_response_without_actuator_lag``);
* pitch "of the order of 1e-4 deg" holds with the order at t0 (1.8e-4 deg, as the
  monolithic reference); with the order mid-run at t = 2 s the master's midpoint
  hold averages the compensator's output across the jump for one step, a first-order
  coupling error that gives 2e-3 deg at h = 0.01 s (1e-3 at 0.005 s), asserted
  below 3e-3 deg;
* bow plane peak 117 deg within 3 % (ours 118.8), above 30 deg for 4.5 s within
  0.5 s (ours 4.8 s), stern plane 25 deg within 5 % (24.8);
* at 7 and 11 kn with the 9 kn compensator: overshoot 7.6 % and 1 % within 0.3 and
  0.2 percentage points, pitch amplitude 0.1 and 0.09 deg within 10 %;
* error-limited: the 10 ft change keeps the bow plane below 30 deg (29.9) and the
  100 ft change below the 35 deg mechanical limit (31 deg).

The runs go to two spawned worker processes (:func:`master.report.run_suite`).
"""
from __future__ import annotations

import numpy as np
import pytest

from master.studies import thesis_tables as thesis
from master.studies.report import RunSpec, run_suite, thesis_suite, total_decoupling_figures

COLUMNS = thesis.RUN_COLUMNS


def _extra_specs() -> list[RunSpec]:
    td = (("speed_kn", 9.0), ("depth_change_ft", 10.0), ("compensator.error_limit_on", False),
          ("stop_time_s", 150.0))
    return [
        RunSpec("td_order_at_t0", "total_decoupling", "total_decoupling_thesis", td + (("order_time_s", 0.0),),
                "order at t0"),
        RunSpec("td_fast_actuators", "total_decoupling", "total_decoupling_thesis",
                td + (("actuators.time_constant_s", 0.001),),
                "0.001 s actuators"),
    ]


@pytest.fixture(scope="module")
def runs(built_fmus):
    specs = [s for s in thesis_suite(["table11", "table12", "table13", "total_decoupling"]) if not s.limited]
    specs += _extra_specs()
    results = run_suite(specs, workers=2)
    failed = {k: r["message"] for k, r in results.items() if r["status"] != "ok"}
    assert not failed, failed
    return results


def _within(column: str, ours: float, target: float) -> bool:
    if column == "depth_reached_s":
        return abs(ours - target) <= 0.03 * abs(target)
    if column == "overshoot_ft":
        return abs(ours - target) <= max(0.2, 0.10 * abs(target))
    return abs(ours - target) <= 0.05 * abs(target)


def _cases():
    for run_no, row in thesis.TABLE_11.items():
        yield "11", run_no, f"table11_run{run_no}", row[2:]
    for kn, row in thesis.TABLE_12.items():
        yield "12", kn, f"table12_{kn}kn", row
    for kn, row in thesis.TABLE_13.items():
        yield "13", kn, f"table13_{kn}kn", row


CASES = list(_cases())


@pytest.mark.parametrize("table,row,key,printed", CASES, ids=[c[2] for c in CASES])
def test_tables_11_to_13_reproduced(runs, table, row, key, printed):
    m = runs[key]["metrics"]
    for column, value in zip(COLUMNS, printed):
        if (table, row, column) in thesis.MISPRINTS:
            continue  # test_misprinted_values_match_the_corrections
        assert _within(column, m[column], value), (key, column, m[column], value)


MISPRINT_CASES = [(t, r, c) for (t, r, c) in thesis.MISPRINTS if t in ("11", "12", "13")]


@pytest.mark.parametrize("table,row,column", MISPRINT_CASES, ids=[f"table{t}_{r}_{c}" for t, r, c in MISPRINT_CASES])
def test_misprinted_values_match_the_corrections(runs, table, row, column):
    """Table 11 run 6 and Table 12 at 9 and 5 kn: the printed maximum pitch is the
    positive peak, ours the largest magnitude (0.32, 0.32, 0.27); Table 11 run 4: the
    stern plane 1.03 (printed 0.957); Table 12 at 15 kn: the depth is first reached
    at 53 s (printed 39.0 s)."""
    key = f"table11_run{row}" if table == "11" else f"table{table}_{row}kn"
    printed_row = thesis.TABLE_11[row][2:] if table == "11" else getattr(thesis, f"TABLE_{table}")[row]
    printed = printed_row[COLUMNS.index(column)]
    corrected, _reason = thesis.MISPRINTS[(table, row, column)]
    ours = runs[key]["metrics"][column]
    assert _within(column, ours, corrected), (key, column, ours, corrected)
    assert not _within(column, ours, printed), (key, column, ours, printed)


def test_table_12_15_kn_creeps_within_0013_ft_by_39_s(runs):
    """The printed 39.0 s at 15 kn: by then the depth is within 0.013 ft of the order."""
    sig = runs["table12_15kn"]["signals"]
    depth_at_39 = float(np.interp(39.0, sig["time"], sig["plant.depth_ft"]))
    assert 0.0 < 10.0 - depth_at_39 < 0.02


def _td(runs, key):
    return total_decoupling_figures(runs[key])


def test_total_decoupling_follows_designed_response(runs):
    f = _td(runs, "td_10ft_9kn_unconstrained")
    assert f["max_deviation_from_designed_ft"] < 0.5
    # the actuators in the loop make it faster than the designed 33.2 s
    assert 27.0 < f["t99_after_order_s"] < f["designed_t99_s"]
    assert f["overshoot_pct"] < 0.1


def test_total_decoupling_designed_response_without_actuator_lag(runs):
    f = _td(runs, "td_fast_actuators")
    assert f["t99_after_order_s"] == pytest.approx(thesis.TOTAL_DECOUPLING_T99_S, abs=0.5)
    assert f["max_deviation_from_designed_ft"] < 0.05


def test_total_decoupling_keeps_pitch_near_zero(runs):
    at_t0 = _td(runs, "td_order_at_t0")["max_pitch_deg"]
    assert 3e-5 < at_t0 < 5e-4          # of the order of 1e-4 deg
    mid_run = _td(runs, "td_10ft_9kn_unconstrained")["max_pitch_deg"]
    assert mid_run < 3e-3               # plus the O(h) coupling error of the order step at t = 2 s


def test_total_decoupling_plane_angles(runs):
    f = _td(runs, "td_10ft_9kn_unconstrained")
    st = thesis.TOTAL_DECOUPLING_STATEMENTS
    assert f["peak_bow_plane_deg"] == pytest.approx(st["peak_bow_plane_deg"], rel=0.03)
    assert f["bow_above_30_deg_s"] == pytest.approx(st["bow_above_30_deg_s"], abs=0.5)
    assert f["peak_stern_plane_deg"] == pytest.approx(st["peak_stern_plane_deg"], rel=0.05)


@pytest.mark.parametrize("kn,overshoot_pct,overshoot_tol,pitch_deg",
                         [(7, thesis.TOTAL_DECOUPLING_STATEMENTS["overshoot_7kn_pct"], 0.3,
                           thesis.TOTAL_DECOUPLING_STATEMENTS["pitch_7kn_deg"]),
                          (11, thesis.TOTAL_DECOUPLING_STATEMENTS["overshoot_11kn_pct"], 0.2,
                           thesis.TOTAL_DECOUPLING_STATEMENTS["pitch_11kn_deg"])])
def test_total_decoupling_off_design_speeds(runs, kn, overshoot_pct, overshoot_tol, pitch_deg):
    f = _td(runs, f"td_10ft_{kn}kn_unconstrained")
    assert f["overshoot_pct"] == pytest.approx(overshoot_pct, abs=overshoot_tol)
    assert f["max_pitch_deg"] == pytest.approx(pitch_deg, rel=0.10)


def test_total_decoupling_error_limited_planes(runs):
    st = thesis.TOTAL_DECOUPLING_STATEMENTS
    assert _td(runs, "td_10ft_9kn_error_limited")["peak_bow_plane_deg"] < st["limited_10ft_bow_deg"]
    peak_100 = _td(runs, "td_100ft_9kn_error_limited")["peak_bow_plane_deg"]
    assert 30.0 < peak_100 < st["limited_100ft_bow_deg"]
