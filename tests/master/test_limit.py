"""``python -m master limit``: the minimum-time depth change (issue 29).

A test-sized run (the table is a documented command): the 100 ft change at 3 kn on
the 6-DOF plant, once for the module (about 8 s of CPU: the mesh, the mesh
halved, the backed-off problem and its replay through the FMUs), and small
changes elsewhere.  What is asserted is physics: the traced equations are the
plant's; on the linear model the optimum agrees with an independent search (a
linear program on an exact zero-order-hold discretisation, bisected on the time
to the order); the minimum at 3 kn is below the designed compensator's time and
below the bang-bang evidence of benchmarks/low_speed_limit.py (its best dive,
run here); the replay at two speeds reaches the order within the optimizer's
time plus the mesh error, breaking no constraint as the specs judge them; the
mesh refinement moves the optimum by less than its bound; the exit codes.
"""
from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("casadi")

from scipy.linalg import expm
from scipy.optimize import linprog
from scipy.sparse import coo_matrix, csr_matrix

from subpilot import sixdof
from subpilot.compensators import error_limit_ft
from subpilot.conversions import RAD_PER_DEG, kn_to_fps
from subpilot.linear import state_matrices
from subpilot.plant import SixDofPlant

from master.cli import main
from master.studies import criteria
from master.studies.limit import MESH_TOLERANCE, Mesh, limit_case, table
from master.studies.limit.figure import DPI, FIGSIZE_IN
from master.studies.limit.problem import FABS_SMOOTHING, REPLAY_MARGINS, SQRT_SMOOTHING, Boat, replay_margins
from master.studies.specs import limits
from tests.helpers import assert_png

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def three_knots(built_fmus):
    """The 100 ft change at 3 kn on the 6-DOF plant, refined and replayed."""
    return limit_case(3.0, 100.0)


# -- the equations are the plant's --------------------------------------------------------
def test_the_traced_equations_are_the_plants_own():
    """The CasADi rhs of the vertical plane, evaluated, equals subpilot.sixdof.derivatives
    on floats (the lateral states 0) where |w| and |q| are far above the smoothing."""
    import casadi as ca
    boat = Boat(7.0, "sixdof")
    unit = SixDofPlant(command_speed_kn=7.0)
    rng = np.random.default_rng(29)
    worst = 0.0
    for _ in range(20):
        u = boat.u_c * rng.uniform(0.8, 1.1)
        w, q = rng.choice([-1, 1]) * rng.uniform(0.05, 1.5), rng.choice([-1, 1]) * rng.uniform(1e-3, 1e-2)
        theta, z = rng.uniform(-0.05, 0.05), rng.uniform(-50, 50)
        ds, db = rng.uniform(-30, 30, 2)
        x12 = [u, 0.0, w, 0.0, q, 0.0, 0.0, theta, 0.0, 0.0, 0.0, z]
        exact = sixdof.derivatives(unit.model.coef, unit.model.ship, x12, ds * RAD_PER_DEG, db * RAD_PER_DEG, 0.0)
        traced = np.asarray(boat.rhs([u, w, q, theta, z], [ds, db])).ravel()
        want = np.array([exact[i] for i in (sixdof.U, sixdof.W, sixdof.Q, sixdof.THETA, sixdof.Z0)])
        worst = max(worst, float(np.max(np.abs(traced - want) / (np.abs(want) + 1e-12))))
        # the lateral accelerations vanish on the vertical plane: it is an invariant
        assert exact[sixdof.V] == exact[sixdof.P] == exact[sixdof.R] == 0.0
    # the smoothing moves |w| by SQRT_SMOOTHING^2 / (2|w|) and |q| by FABS_SMOOTHING^2 / (2|q|): 1e-5 relative here
    assert worst < 1e-4, worst
    assert FABS_SMOOTHING <= 1e-5 and SQRT_SMOOTHING <= 1e-3


# -- the linear model: an independent search ----------------------------------------------
def lp_minimum_time(speed_kn: float, change_ft: float, dt: float = 0.1, horizon_s: float = 400.0) -> float:
    """The least k dt at which the linear model with the physical actuators can be at
    the ordered depth, every constraint held to ``horizon_s``: a linear program
    (scipy's HiGHS) on the exact zero-order-hold discretisation of (z_dot, q, theta,
    depth, stern, bow) with the commands held on each ``dt``, bisected on k."""
    u_c = kn_to_fps(speed_kn)
    A3, B3 = state_matrices(u_c)
    T = 0.667
    A = np.zeros((6, 6))
    A[0:3, 0:3] = A3
    A[0:3, 4:6] = B3[:, :2] * RAD_PER_DEG
    A[3, 0] = 1.0
    A[4, 4] = A[5, 5] = -1.0 / T
    B = np.zeros((6, 2))
    B[4, 0] = B[5, 1] = 1.0 / T
    S = np.diag([1.0, 1.0 / RAD_PER_DEG, 1.0 / RAD_PER_DEG, 1.0, 1.0, 1.0])   # q, theta in deg: a scaled LP
    A, B = S @ A @ np.linalg.inv(S), S @ B
    M = expm(np.block([[A, B], [np.zeros((2, 8))]]) * dt)
    Ad, Bd = M[:6, :6], M[:6, 6:]
    K = int(round(horizon_s / dt))
    nx, nv = 6 * (K + 1), 6 * (K + 1) + 2 * K
    lim = min(35.0, np.degrees(0.015 * error_limit_ft(u_c)))
    gap = 52.5 * T
    over = criteria.overshoot_requirement_ft(change_ft)
    rows, cols, vals = [], [], []
    r = 0
    for k in range(K):   # x_{k+1} - Ad x_k - Bd c_k = 0
        for i in range(6):
            rows.append(r); cols.append(6 * (k + 1) + i); vals.append(1.0)
            for j in range(6):
                if Ad[i, j] != 0.0:
                    rows.append(r); cols.append(6 * k + j); vals.append(-Ad[i, j])
            for j in range(2):
                if Bd[i, j] != 0.0:
                    rows.append(r); cols.append(nx + 2 * k + j); vals.append(-Bd[i, j])
            r += 1
    A_eq = csr_matrix(coo_matrix((vals, (rows, cols)), shape=(r, nv)))
    b_eq = np.zeros(r)
    # |c_k - a_k| <= rate T: the rate limit as the problem's (and the unit's) own bound
    rows, cols, vals = [], [], []
    r = 0
    for k in range(K):
        for j in range(2):
            for s in (1.0, -1.0):
                rows += [r, r]; cols += [nx + 2 * k + j, 6 * k + 4 + j]; vals += [s, -s]
                r += 1
    A_ub = csr_matrix(coo_matrix((vals, (rows, cols)), shape=(r, nv)))
    b_ub = np.full(r, gap)
    bounds = [(None, None)] * nv
    for k in range(K + 1):
        bounds[6 * k + 2] = (-2.0, 2.0)
        bounds[6 * k + 3] = (None, change_ft + over)
    for i in range(6):
        bounds[i] = (0.0, 0.0)
    for k in range(K):
        bounds[nx + 2 * k] = bounds[nx + 2 * k + 1] = (-lim, lim)

    def feasible(k: int) -> bool:
        b = list(bounds)
        b[6 * k + 3] = (change_ft, change_ft + over)
        res = linprog(np.zeros(nv), A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=b_eq, bounds=b, method="highs")
        return res.status == 0

    lo, hi = 1, K
    assert feasible(hi)
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if feasible(mid):
            hi = mid
        else:
            lo = mid
    return hi * dt


def test_linear_minimum_time_agrees_with_an_independent_linear_program():
    """10 ft at 9 kn on the linear model: IPOPT on the multiple-shooting mesh and the
    bisected LP (0.25 s grid, exact ZOH) agree within the LP's grid step plus the
    mesh's refinement change."""
    horizon = 40.0     # both problems held to 40 s (the LP stays small)
    doc = limit_case(9.0, 10.0, plant="linear", mesh=Mesh(40, 30, horizon, 4, 10, 12), check_replay=False)
    lp = lp_minimum_time(9.0, 10.0, dt=0.25, horizon_s=horizon)
    # the LP's time is the first 0.25 s grid point at the order: within (T - 0.25, T + 0.25] of the optimum
    assert abs(doc["minimum_time_s"] - lp) <= 0.25 + abs(doc["mesh_change_s"]) + 1e-3, (doc["minimum_time_s"], lp)
    assert 10.0 < doc["minimum_time_s"] < 60.0       # well inside section III's 60 s


# -- the 6-DOF plant at 3 kn ----------------------------------------------------------------
def _bang_bang_evidence():
    spec = importlib.util.spec_from_file_location("low_speed_limit", ROOT / "benchmarks" / "low_speed_limit.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.bang_bang(3.0, 100.0, 1.5, 84.0)


def test_the_minimum_at_3_kn_is_below_the_bang_bang_dive_and_the_designed_compensator(three_knots):
    from master.studies.specs import run_specs
    reached, overshoot, pitch = _bang_bang_evidence()       # the benchmark's best dive (README: 253.7 s)
    assert overshoot <= 5.0 and pitch < 2.0 and 240.0 < reached < 260.0
    designed = run_specs(["designed"], only=["depth_change_100ft_3kn"], workers=1)[0]["results"][0]
    assert designed["status"] == "ok" and designed["depth_reached_s"] > 240.0   # the one run it misses
    t = three_knots["minimum_time_s"]
    assert t < reached and t < designed["depth_reached_s"]
    assert 200.0 < t < 240.0        # 100 ft at 3 kn within section III's 240 s is reachable


def test_mesh_refinement_moves_the_optimum_by_less_than_its_bound(three_knots):
    change = three_knots["mesh_change_s"]
    assert three_knots["mesh_within_tolerance"]
    assert abs(change) < MESH_TOLERANCE * three_knots["minimum_time_s"]
    assert three_knots["solves"]["refined"]["intervals"] == 2 * three_knots["solves"]["mesh"]["intervals"]


def _assert_replay_holds(doc):
    rep = doc["replay"]
    assert rep["status"] == "ok"
    assert rep["depth_reached_s"] <= doc["backed_off_time_s"] + abs(doc["mesh_change_s"])
    # the optimizer's time is a real time of the boat: the replay is not much faster either
    assert rep["depth_reached_s"] > doc["minimum_time_s"] - 1.0
    crit = rep["criteria"]
    for name in ("overshoot", "pitch", "plane_schedule", "plane_limit"):
        assert crit[name]["pass"], (name, crit[name])
    assert rep["overshoot_ft"] <= criteria.overshoot_requirement_ft(doc["depth_change_ft"])
    assert rep["max_pitch_deg"] < 2.0
    assert rep["holds"]


def test_the_replay_through_the_fmus_holds_at_3_kn(three_knots):
    _assert_replay_holds(three_knots)
    assert three_knots["backed_off_time_s"] >= three_knots["mesh_time_s"]   # the margins cost time, never save it


def test_the_replay_through_the_fmus_holds_at_15_kn(built_fmus):
    doc = limit_case(15.0, 10.0, refine=True)
    _assert_replay_holds(doc)
    assert doc["minimum_time_s"] < 60.0


# -- the command ----------------------------------------------------------------------------
def test_limit_writes_its_table_and_reads_back(tmp_path, capsys):
    out = tmp_path / "lim"
    assert main(["limit", "--plant", "linear", "--speed-kn", "9", "--depth-change-ft", "10", "--no-replay",
                 "--out", str(out), "--quiet"]) == 0
    doc = table.read_table(out / "limit.json")
    assert doc["provenance"]["solver"].startswith("IPOPT")
    assert len(doc["provenance"]["coefficients_sha256"]) == 64
    (row,) = doc["rows"]
    assert row["speed_kn"] == 9.0 and 10.0 < row["minimum_time_s"] < 60.0 and row["required_time_s"] == 60.0
    lines = (out / "limit.csv").read_text().splitlines()
    assert lines[0].startswith("speed_kn,depth_change_ft") and len(lines) == 2
    assert math.isclose(float(lines[1].split(",")[3]), row["minimum_time_s"])
    assert "| 9 | 10 |" in (out / "limit.md").read_text()


@pytest.mark.parametrize("argv, words", [
    (["--speed-kn", "25"], "speed_kn = 25.0 is out of range"),
    (["--depth-change-ft", "0"], "not a depth change"),
    (["--depth-change-ft", "-500"], "above the surface"),
    (["--speed-kn", "3:15:5"], "not FROM plus a whole number"),
])
def test_out_of_envelope_values_are_exit_2_before_anything_runs(argv, words, capsys):
    assert main(["limit", *argv]) == 2
    assert words in capsys.readouterr().err


def test_a_solver_that_does_not_converge_is_exit_3_with_its_status(capsys):
    assert main(["limit", "--speed-kn", "9", "--depth-change-ft", "10", "--max-iterations", "3", "--quiet"]) == 3
    err = capsys.readouterr().err
    assert "Maximum_Iterations_Exceeded" in err and "largest constraint violation" in err


SHIPPED = {name: ROOT / "master" / "studies" / "limit" / "tables" / name
           for name in ("limit_100ft.json", "limit_10ft.json", "limit_300ft.json")}
#: the speeds each shipped table holds
SHIPPED_SPEEDS = {"limit_100ft.json": (3.0, 5.0, 7.0, 9.0, 11.0, 13.0, 15.0),
                  "limit_10ft.json": (3.0, 5.0, 7.0, 9.0, 11.0, 13.0, 15.0),
                  "limit_300ft.json": (7.0, 9.0, 11.0, 13.0, 15.0)}


def test_the_shipped_tables_are_proven_and_agree_with_this_run(three_knots):
    """The shipped tables (docs/study/limit.md's commands): every case refined within its
    bound and replayed, breaking nothing; the 3 kn, 100 ft case as this run finds it,
    within the refinement's change; the designed compensator beside it slower."""
    rows = []
    for name, path in SHIPPED.items():
        mine = table.read_table(path)["rows"]
        assert tuple(r["speed_kn"] for r in mine) == SHIPPED_SPEEDS[name]
        rows += mine
    for r in rows:
        assert r["mesh_within_tolerance"] and r["replay"]["holds"], r
        designed = r["compensators"].get("designed")
        if designed is not None and designed["depth_reached_s"] is not None:
            assert designed["depth_reached_s"] > r["minimum_time_s"]
    (row,) = [r for r in rows if (r["speed_kn"], r["depth_change_ft"]) == (3.0, 100.0)]
    assert abs(row["minimum_time_s"] - three_knots["minimum_time_s"]) < abs(three_knots["mesh_change_s"])


def test_the_overshoot_margin_grows_with_the_change_and_the_300_ft_replays_hold():
    """0.1 ft up to 100 ft, 0.1 % of the change beyond (0.3 ft on 300 ft: the replay's
    overshoot exceeded the backed-off optimizer's by up to 0.14 ft there); the other
    margins as for every change.  The shipped 300 ft table was solved with it, and its
    replays stay within the 5 ft limit (4.75, 4.77, 4.83, 4.92, 4.68 ft at 7 to 15 kn)."""
    assert [replay_margins(ft).overshoot_ft for ft in (10.0, 100.0, -100.0, 300.0, -300.0)] == \
        [0.1, 0.1, 0.1, pytest.approx(0.3), pytest.approx(0.3)]
    assert {k: v for k, v in replay_margins(300.0).as_dict().items() if k != "overshoot_ft"} == \
        {k: v for k, v in REPLAY_MARGINS.as_dict().items() if k != "overshoot_ft"}
    doc = table.read_table(SHIPPED["limit_300ft.json"])
    assert doc["provenance"]["overshoot_margin_per_ft"] == 0.001
    for r in doc["rows"]:
        assert r["replay_margins"]["overshoot_ft"] == pytest.approx(0.3)
        assert 4.5 < r["replay"]["overshoot_ft"] < 5.0 and r["replay"]["max_pitch_deg"] < 2.0, r
        assert r["replay"]["depth_reached_s"] <= r["replay"]["time_bound_s"]


def test_limit_plot_writes_the_figure_of_time_against_speed(tmp_path, capsys):
    out = tmp_path / "fig"
    assert main(["limit", "--plant", "linear", "--speed-kn", "9", "--speed-kn", "13", "--depth-change-ft", "10",
                 "--no-replay", "--no-refine", "--out", str(out), "--plot", "--quiet"]) == 0
    assert_png(out / "limit_times.png", FIGSIZE_IN, DPI)
    assert main(["limit", "--plot", "--speed-kn", "9"]) == 2
    assert "--plot: needs --out" in capsys.readouterr().err


def test_specs_puts_the_minimum_beside_each_depth_change(built_fmus, tmp_path, capsys):
    """specs reads the shipped tables: 10 ft at 15 kn, the designed compensator 37.3 s
    against the minimum 14.9 s (2.49); a turn has no minimum; a case no table holds
    (here: the tables of a folder without the 10 ft one) is "no minimum known"."""
    out = tmp_path / "specs"
    assert main(["specs", "--compensator", "designed", "--only", "depth_change_10ft_15kn,turn_rudder10",
                 "--out", str(out), "--workers", "2", "--quiet"]) == 0
    doc = json.loads((out / "specs.json").read_text())
    change, turn = doc["results"]
    (shipped,) = [r for r in table.read_table(SHIPPED["limit_10ft.json"])["rows"] if r["speed_kn"] == 15.0]
    assert change["minimum_time_s"] == shipped["minimum_time_s"]
    assert change["minimum_table"] == "master/studies/limit/tables/limit_10ft.json"
    assert change["time_over_minimum"] == pytest.approx(change["depth_reached_s"] / shipped["minimum_time_s"])
    assert 2.3 < change["time_over_minimum"] < 2.7
    assert "minimum_table" not in turn and limits.ratio_cell(turn) == "-"
    assert [t["table"].rsplit("/", 1)[1] for t in doc["limit_tables"]] == sorted(SHIPPED)
    md = (out / "specs.md").read_text()
    assert "designed: time / min" in md and f"| {change['time_over_minimum']:.2f} |" in md
    assert "limit_10ft.json" in md and "nothing interpolated" in md
    only_100 = tmp_path / "tables"
    only_100.mkdir()
    (only_100 / "limit_100ft.json").write_text(SHIPPED["limit_100ft.json"].read_text())
    limits.add_minima([doc], only_100)
    assert (change["minimum_time_s"], change["minimum_table"]) == (None, limits.NO_MINIMUM)
    assert limits.ratio_cell(change) == "no min"
