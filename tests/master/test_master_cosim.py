"""The master with small test FMUs (master.testfmus) and the project's FMUs."""
import math
import subprocess
import sys
from functools import partial
from pathlib import Path

import numpy as np
import pytest

from master.scenario.simulate import run
from master.scenario.document import from_document
from master.scenario.loader import load_scenario
from master.cosim.system import SystemCheckError
from tests.helpers import side_by_side

ROOT = Path(__file__).resolve().parents[2]



def decay_doc(fmus, **extra):
    doc = {
        "parameters": {"k": -1.0, "stop_time_s": 2.0, "step_s": 0.01},
        "simulation": {"algorithm": "jacobi", "record_interval_s": 0.01},
        "units": {"integ": {"fmu": str(fmus["MasterIntegrator"]), "parameters": {"x0": 1.0}},
                  "gain": {"fmu": str(fmus["MasterGain"]), "parameters": {"k": "= k"}}},
        "connections": {"gain.u": "integ.x", "integ.u": "gain.y"},
    }
    doc.update(extra)
    return doc


def test_jacobi_and_gauss_seidel_integrate_decay(master_test_fmus):
    """x' = -x through an Euler integrator FMU and a gain FMU.  With the zero-order
    hold the loop is explicit Euler; with the midpoint hold the integrator's input
    is extrapolated to the middle of the step, which makes the loop the
    second-order Adams-Bashforth method (its first step Euler)."""
    sc = from_document(decay_doc(master_test_fmus))
    h = 0.01
    ab2 = [1.0, 1.0 - h]
    for _ in range(199):
        ab2.append(ab2[-1] - h * (1.5 * ab2[-1] - 0.5 * ab2[-2]))
    for alg in ("jacobi", "gauss-seidel"):
        r = run(sc, algorithm=alg, coupling="zoh")
        assert r.status == "ok"
        assert r["integ.x"][-1] == pytest.approx(0.99 ** 200, rel=1e-12)  # explicit Euler of x' = -x
        r = run(sc, algorithm=alg, coupling="midpoint")
        assert r.status == "ok"
        assert r["integ.x"][-1] == pytest.approx(ab2[-1], rel=1e-12)
        assert abs(ab2[-1] - math.exp(-2.0)) < 1e-2 * abs(0.99 ** 200 - math.exp(-2.0))


def test_adaptive_step_doubling_runs_with_rollback(master_test_fmus):
    doc = decay_doc(master_test_fmus)
    doc["simulation"]["record_interval_s"] = 0.5
    r = run(from_document(doc), adaptive=True, step_s=0.001)
    assert r.status == "ok" and r.info["accepted_steps"] > 0
    assert r["integ.x"][-1] == pytest.approx(math.exp(-2), rel=1e-2)


@pytest.mark.parametrize("change, match", [
    ({"connections": {"gain.u": "integ.xx", "integ.u": "gain.y"}}, "has no variable 'xx'"),
    ({"connections": {"gain.u": "integ.u", "integ.u": "gain.y"}}, "source is an input"),
    ({"connections": {"integ.u": "gain.y"}}, "'gain.u' is not connected"),
    ({"connections": {"gain.u": "integ.x", "integ.u": "gain.y", "integ.x0": "gain.y"}}, "target is an parameter"),
])
def test_graph_errors_are_named(master_test_fmus, change, match):
    with pytest.raises(SystemCheckError, match=match):
        run(from_document(decay_doc(master_test_fmus, **change)))


def test_algebraic_loop_is_named(master_test_fmus):
    doc = {"units": {"a": {"fmu": str(master_test_fmus["MasterGain"])}, "b": {"fmu": str(master_test_fmus["MasterGain"])}},
           "parameters": {"stop_time_s": 1.0, "step_s": 0.1},
           "connections": {"a.u": "b.y", "b.u": "a.y"}}
    with pytest.raises(SystemCheckError, match=r"algebraic loop: a\.u -> a\.y -> b\.u -> b\.y -> a\.u"):
        run(from_document(doc))


@pytest.mark.parametrize("mode, match", [("error", "injected failure"), ("nan", "not finite")])
def test_failing_unit_keeps_partial_results(master_test_fmus, mode, match):
    doc = {"units": {"src": {"fmu": str(master_test_fmus["MasterIntegrator"]), "start": {"u": 1.0}},
                     "bad": {"fmu": str(master_test_fmus["MasterFaulty"]),
                             "parameters": {"fail_time_s": 0.5, "mode": mode}}},
           "parameters": {"stop_time_s": 1.0, "step_s": 0.01},
           "simulation": {"record_interval_s": 0.01},
           "connections": {"bad.u": "src.x"}}
    r = run(from_document(doc))
    assert r.status == "failed" and "bad" in r.message and match in r.message
    assert 0.4 < r.time[-1] < 0.55


def test_every_shipped_scenario_runs(built_fmus):
    for path in sorted((ROOT / "scenarios").glob("*.toml")):
        r = run(load_scenario(path, ["stop_time_s=3"]))
        assert r.status == "ok", (path.name, r.message)
        assert np.isfinite(r.data).all(), path.name


def test_gauss_seidel_and_jacobi_agree_on_depth_change(built_fmus):
    sc = load_scenario("depth_change", ["stop_time_s=60"])
    gs, jac = run(sc, algorithm="gauss-seidel"), run(sc, algorithm="jacobi")
    assert abs(gs.at("plant.depth_ft", 60) - jac.at("plant.depth_ft", 60)) < 1.0


def test_cli_exit_codes(built_fmus, tmp_path):
    def cli(*args):
        return subprocess.run([sys.executable, "-m", "master", *args], cwd=ROOT, capture_output=True, text=True)
    ok, bad = side_by_side(
        partial(cli, "run", "linear_depth_change", "--set", "stop_time_s=5", "--out", str(tmp_path / "a"), "--no-plots"),
        partial(cli, "run", "linear_depth_change", "--set", "speed_kn=-1", "--out", str(tmp_path / "b")))
    assert ok.returncode == 0, ok.stderr
    assert (tmp_path / "a" / "results.csv").exists() and (tmp_path / "a" / "metrics.json").exists()
    again, usage = side_by_side(partial(cli, "run", "linear_depth_change", "--out", str(tmp_path / "a")),
                                partial(cli, "run", "--help"))
    assert again.returncode == 2 and "--force" in again.stderr and "Traceback" not in again.stderr
    assert bad.returncode == 2 and "speed_kn" in bad.stderr and "Traceback" not in bad.stderr
    assert usage.returncode == 0


def test_cosimulation_converges_to_reference_as_step_shrinks(built_fmus):
    """Coupling error of the 100 ft change at 11 kn (first 200 s: the transient,
    depth reached and overshoot) against the monolithic reference (same model
    code, RK4 at 0.01 s).  With the midpoint hold it is of second order and below
    0.05 ft at 0.01 s; with the zero-order hold, of first order.  The thesis's
    configuration (no plane limit): the orders hold for smooth inputs, and a
    clamped plane is not smooth."""
    from master.studies.reference import compare, run_reference
    sc = load_scenario("depth_change_thesis", ["stop_time_s=200"])
    ref = run_reference(sc)
    assert ref.status == "ok", ref.message
    steps = (0.1, 0.05, 0.02, 0.01)
    for alg in ("jacobi", "gauss-seidel"):
        errs = {c: [compare(run(sc, algorithm=alg, step_s=h, coupling=c), ref)["max_abs_difference"]["plant.depth_ft"]
                    for h in steps] for c in ("midpoint", "zoh")}
        mid, zoh = errs["midpoint"], errs["zoh"]
        assert all(a > b for a, b in zip(mid, mid[1:])), (alg, mid)
        assert all(a > b for a, b in zip(zoh, zoh[1:])), (alg, zoh)
        assert mid[-1] < 0.05, (alg, mid)
        assert mid[-2] / mid[-1] > 3.0, (alg, mid)          # 0.02 -> 0.01: second order (4x)
        assert 1.5 < zoh[-2] / zoh[-1] < 2.5, (alg, zoh)   # first order (2x)


def test_reference_rk4_and_adaptive_solver_agree(built_fmus):
    from master.studies.reference import compare, run_reference
    sc = load_scenario("linear_depth_change", ["stop_time_s=20"])
    a, b = run_reference(sc), run_reference(sc, method="DOP853")
    assert a.status == b.status == "ok"
    assert compare(a, b)["max_abs_difference"]["plant.depth_ft"] < 1e-3


def test_midpoint_hold_stays_second_order_with_an_order_in_mid_run(built_fmus):
    """Total decoupling: the depth order steps at t = 2 s (the DSL's STEP(2.)) and
    the error limit ramps with time.  The midpoint hold neither extrapolates nor
    averages across the jump (master.algorithm.SignalJumps) and the compensator
    takes its time-scheduled limit at the step's middle, so the pitch error
    against the reference still falls about fourfold per halving of the step.  The
    actuators' command limit is off here: the compensator's 46.6 deg commands clamped at
    the 29.6 deg schedule are a kink in the actuators' input, which leaves errors of about
    1e-6 deg in the reference at 0.005 s and in the co-simulation, and not the jump under
    test (with it on, the ratio at 0.02 / 0.01 s is 1.9; against a reference at 0.001 s,
    4.2 for Jacobi, 2.2 for Gauss-Seidel)."""
    from master.studies.reference import compare, run_reference
    sc = load_scenario("total_decoupling", ["stop_time_s=60", "actuators.command_limit_on=false"])
    ref = run_reference(sc, step_s=0.005)
    for alg in ("jacobi", "gauss-seidel"):
        errs = [compare(run(sc, algorithm=alg, step_s=h), ref)["max_abs_difference"]["plant.pitch_deg"]
                for h in (0.02, 0.01)]
        assert errs[0] / errs[1] > 3.0, (alg, errs)
        assert errs[1] < 1e-5, (alg, errs)


def test_a_set_the_fmu_would_refuse_is_a_usage_error_before_anything_runs(tmp_path):
    """Issue 13 item 3: a value outside the min/max the FMU declares (K2 min 0) is
    exit 2, one line naming the value, the variable and the allowed range, and no
    run folder; a value inside is unchanged."""
    root = Path(__file__).resolve().parents[2]
    out = tmp_path / "k2"
    proc = subprocess.run([sys.executable, "-m", "master", "run", "depth_change", "--set", "compensator.K2=-60",
                           "--out", str(out), "--no-plots", "--quiet"], cwd=root, capture_output=True, text=True)
    assert proc.returncode == 2, proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if "compensator.K2" in ln]
    assert len(lines) == 1 and "-60" in lines[0] and "allowed: [0, inf)" in lines[0], proc.stderr
    assert not out.exists()
    with pytest.raises(SystemCheckError, match=r"compensator.K1' = -1.5 is outside .*allowed: \[0, inf\)"):
        run(load_scenario("depth_change", ["compensator.K1=-1.5", "stop_time_s=1"]))
    assert run(load_scenario("depth_change", ["compensator.K2=0", "stop_time_s=0.5"])).status == "ok"


def test_system_check_refuses_values_outside_the_declared_range():
    from master.cosim.system import Variable, range_problem, range_text
    v = Variable("K", 0, "parameter", "fixed", "Real", None, 1.0, "", 0.0, 10.0)
    assert range_problem(v, 5.0) is None and range_problem(v, 0.0) is None and range_problem(v, 10) is None
    assert "allowed: [0, 10]" in range_problem(v, -1e-9) and range_problem(v, 11.0)
    assert range_text(Variable("x", 0, "input", "continuous", "Real", None, 0.0)) == "(-inf, inf)"
