"""The fast paths compute what the plain paths compute (issue 6).

Timings are not asserted anywhere: they are figures of ``python -m master bench``.
Here the fast paths are held to their plain twins:

* the compiled (numba) 6-DOF right-hand side and RK4 against the same functions
  run as Python, and the plant's float RK4 against the generic numpy RK4;
* the linear plant's closed-form RK4 map against the generic numpy RK4;
* the compensators' float arithmetic against numpy's;
* the master's generated step, Python and compiled, with and without skipping
  unchanged inputs, against the per-unit loop, call for call (identical
  results, bit for bit), also through a unit's failure;
* ``bench --json --quick`` prints the keys issue 6 asks for.
"""
from __future__ import annotations

import json
import re
import math
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from subpilot import compiled, sixdof, sixdof_compiled
from subpilot.integrate import rk4_advance
from subpilot.lti import ZohStepper, affine, affine_function, rows
from subpilot.plant import SixDofPlant
from tests.helpers import selected

ROOT = Path(__file__).resolve().parents[2]

RAD = math.pi / 180.0


def _states(n: int, seed: int = 6) -> list[list[float]]:
    """Plausible states: 11 kn, small velocities and rates, some attitude."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        x = [18.58 + rng.normal(0, 1.0), rng.normal(0, 0.5), rng.normal(0, 0.5),
             rng.normal(0, 0.01), rng.normal(0, 0.01), rng.normal(0, 0.01),
             rng.normal(0, 0.1), rng.normal(0, 0.2), rng.normal(0, 1.0),
             rng.normal(0, 100.0), rng.normal(0, 100.0), rng.normal(100.0, 50.0)]
        out.append(x)
    return out


def _relative(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b) / np.maximum(np.maximum(np.abs(a), np.abs(b)), 1e-300)))


@pytest.fixture(scope="module", autouse=True)
def bench_quick(request, tmp_path_factory):
    """``python -m master bench --json --quick`` (some 10 s, four processes of its
    own), started with this module's first test so that it runs beside the
    in-process tests before test_bench_json_has_the_issue_keys, which waits for it
    (its timings are never asserted): (the process, its stdout file, its stderr
    file).  Not started when that test is not selected."""
    if not selected(request, "test_bench_json_has_the_issue_keys"):
        yield None
        return
    request.getfixturevalue("built_fmus")
    folder = tmp_path_factory.mktemp("bench_quick")
    stdout, stderr = folder / "stdout.json", folder / "stderr.txt"
    with open(stdout, "wb") as out, open(stderr, "wb") as err:
        proc = subprocess.Popen([sys.executable, "-m", "master", "bench", "--json", "--quick"], cwd=ROOT,
                                stdout=out, stderr=err)
    try:
        yield proc, stdout, stderr
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait()


@pytest.fixture(scope="module")
def numba_functions():
    pytest.importorskip("numba")
    ok, why = compiled._numba_usable()
    if not ok:
        pytest.skip(why)
    return sixdof_compiled.compiled()


def test_compiled_rhs_agrees_with_python_rhs(numba_functions):
    model = SixDofPlant(command_speed_kn=11.0, weight_error_lb=1000.0).model
    c_rec = sixdof_compiled.coefficient_record(model.coef)
    s_rec = compiled.record(model.ship.as_dict())
    for x in _states(50):
        planes = (5.0 * RAD, -3.0 * RAD, 10.0 * RAD)
        plain = sixdof.derivatives(model.coef, model.ship, x, *planes)
        fast = numba_functions["derivatives_records"](c_rec, s_rec, tuple(x), *planes)
        assert _relative(fast, plain) <= 1e-9


def test_compiled_rk4_agrees_with_python_rk4(numba_functions):
    model = SixDofPlant(command_speed_kn=9.0).model
    c_rec = sixdof_compiled.coefficient_record(model.coef)
    s_rec = compiled.record(model.ship.as_dict())
    for x in _states(10, seed=7):
        plain = sixdof_compiled.advance(model.coef, model.ship, x, 10, 0.01, 0.1, -0.05, 0.2)
        fast = numba_functions["advance_records"](c_rec, s_rec, tuple(x), 10, 0.01, 0.1, -0.05, 0.2)
        assert _relative(fast, plain) <= 1e-9


def test_plant_float_rk4_is_the_generic_rk4():
    """The plant's RK4 on floats (sixdof_compiled.advance) against integrate.rk4_advance,
    the numpy RK4 the linear plant uses, on the plant's own right-hand side."""
    plant = SixDofPlant(command_speed_kn=11.0)
    inputs = [4.0, -2.0, 15.0]
    for x in _states(5, seed=8):
        # the plant's continuous state is the 12 rigid-body states and the blown mass (none)
        generic = rk4_advance(plant.derivatives, 0.0, np.array(list(x) + [0.0]), 0.1, inputs, plant.max_substep_s)
        plain = sixdof_compiled.advance(plant.model.coef, plant.model.ship, x, 10, 0.01,
                               *(v * RAD for v in inputs))
        assert generic[12] == 0.0 and _relative(plain, generic[:12]) <= 1e-12


def test_linear_plant_closed_form_rk4_is_the_generic_rk4():
    """The linear plant's closed-form RK4 map (LinearPlant.rk4_map) against
    integrate.rk4_advance on the plant's own right-hand side, over a 400 s run
    with moving planes at several speeds and communication steps (sub-steps
    included), and its state matrices against the right-hand side."""
    from subpilot.plant import LinearPlant
    rng = np.random.default_rng(12)
    for kn, dt in ((3.0, 0.01), (9.0, 0.01), (15.0, 0.05), (11.0, 0.013)):
        plant = LinearPlant(command_speed_kn=kn, initial_pitch_deg=2.5, max_substep_s=0.01)
        plant.initialize(0.0, [0.0, 0.0, 0.0])
        A, B = plant.system_matrices()
        x = np.array(plant.get_state())
        u = [3.0, -2.0, 0.0]
        assert _relative(A @ x + B @ (np.array(u[:2]) * RAD), plant.derivatives(0.0, x, u)) <= 1e-14
        worst = 0.0
        n = int(round(400.0 / dt))
        for k in range(n):
            if k % 100 == 0:
                u = [float(v) for v in rng.normal(0.0, 10.0, 3)]
            generic = rk4_advance(plant.derivatives, k * dt, np.array(x), dt, u, plant.max_substep_s)
            plant.advance(k * dt, dt, u)
            x = np.array(plant.get_state())
            worst = max(worst, _relative(x, generic))
        assert worst <= 1e-12, (kn, dt, worst)


def test_compensator_float_arithmetic_matches_numpy():
    from subpilot.compensators import SteadyStateDecoupling, TotalDecoupling
    rng = np.random.default_rng(9)
    for unit in (SteadyStateDecoupling(), TotalDecoupling()):
        system = unit.system
        stepper = ZohStepper(system)
        for _ in range(20):
            x = rng.normal(0, 1, system.n_states)
            u = rng.normal(0, 1, system.n_inputs)
            assert _relative(stepper.step_floats(x.tolist(), u.tolist(), 0.01), stepper.step(x, u, 0.01)) <= 1e-12
            y = affine(rows(system.C, system.D), x.tolist(), u.tolist())
            assert _relative(y, system.C @ x + system.D @ u) <= 1e-12
            generated = affine_function(rows(system.C, system.D), system.n_states)
            assert generated(x.tolist(), u.tolist()) == y      # the same products and sums
            assert unit._output_map(x.tolist(), u.tolist()) == y


# -- the master's step ---------------------------------------------------------------------
def _run_with(step, scenario, **kwargs):
    """Run with the plain loop over the step plan, or the plan rendered as a
    generated step, Python or compiled (skipped without a C compiler)."""
    from master.cosim import codegen
    from master.scenario.simulate import run
    if step == "native" and codegen.compiler() is None:
        pytest.skip("no C compiler: the compiled master step is not available")
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)   # a fallback to Python would fail the test
        res = run(scenario, step=step, **kwargs)
    assert res.status == "ok", res.message
    assert res.info.get("master_step") == step
    return res


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
@pytest.mark.parametrize("coupling", ["midpoint", "zoh"])
def test_generated_steps_give_the_plain_results(built_fmus, algorithm, coupling):
    from master.scenario.loader import load_scenario
    sc = load_scenario("depth_change", ["stop_time_s=5"])
    plain = _run_with("plain", sc, algorithm=algorithm, coupling=coupling)
    for step in ("python", "native"):
        res = _run_with(step, sc, algorithm=algorithm, coupling=coupling)
        assert np.array_equal(res.data, plain.data, equal_nan=True), step


@pytest.mark.parametrize("native", [False, True])
def test_generated_step_under_step_doubling_gives_the_plain_results(built_fmus, native):
    """Rollbacks (adaptive step: every step of H is rolled back before its two
    half steps; states restored, inputs forgotten, the midpoint history saved and
    put back) with the generated step, Python or compiled, and skipping: as plain."""
    from master.scenario.loader import load_scenario
    sc = load_scenario("depth_change", ["stop_time_s=3"])
    plain = _run_with("plain", sc, adaptive=True)
    fast = _run_with("native" if native else "python", sc, adaptive=True)
    assert np.array_equal(fast.data, plain.data, equal_nan=True)
    assert fast.info["accepted_steps"] == plain.info["accepted_steps"]
    assert fast.info["rejected_steps"] == plain.info["rejected_steps"]


def test_generated_sources_are_in_linecache_and_in_the_results(built_fmus):
    import linecache
    from master.scenario.loader import load_scenario
    res = _run_with("python", load_scenario("depth_change", ["stop_time_s=1"]))
    assert res.sources["step.py"].startswith("def step(t, h):")
    names = [n for n in linecache.cache if n.startswith("<generated ") and n.endswith("gauss-seidel step>")]
    assert names and "def step(t, h):" in "".join(linecache.getlines(names[-1]))



@pytest.fixture(scope="module")
def integrator_fmu(master_test_fmus) -> Path:
    return master_test_fmus["MasterIntegrator"]


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
@pytest.mark.parametrize("mode", ["error", "nan"])
def test_a_failing_unit_ends_the_run_alike_with_either_step(master_test_fmus, monkeypatch, algorithm, mode):
    """A unit refusing fmi2DoStep (or giving NaN) at t = 0.5 s: the compiled step
    reports the same unit, function, time and message as the Python step and the
    plain loop, with the same rows recorded before it."""
    from master.cosim import codegen as native_step
    from master.scenario.simulate import run
    from master.scenario.document import from_document
    if native_step.compiler() is None:
        pytest.skip("no C compiler: the compiled master step is not available")
    doc = {"parameters": {"stop_time_s": 1.0, "step_s": 0.01},
           "simulation": {"algorithm": algorithm, "record_interval_s": 0.01},
           "units": {"a": {"fmu": str(master_test_fmus["MasterIntegrator"])},
                     "bad": {"fmu": str(master_test_fmus["MasterFaulty"]),
                             "parameters": {"fail_time_s": 0.5, "mode": mode}},
                     "c": {"fmu": str(master_test_fmus["MasterIntegrator"])}},
           "connections": {"bad.u": "a.x", "c.u": "bad.y"},
           "signals": {"a.u": {"kind": "sine", "amplitude": 1.0, "omega_rad_s": 2.0}}}
    sc = from_document(doc)
    results = {}
    for label in ("plain", "python", "native"):
        res = run(sc, step=label)
        assert res.status == "failed" and "unit 'bad'" in res.message, (label, res.message)
        results[label] = res
    assert results["native"].info["master_step"] == "native"
    for label in ("python", "native"):
        assert results[label].message == results["plain"].message, label
        assert results[label].info["failure"] == results["plain"].info["failure"], label
        assert np.array_equal(results[label].data, results["plain"].data, equal_nan=True), label


def test_unchanged_inputs_are_not_set_again_and_nothing_changes(integrator_fmu, monkeypatch):
    """Two integrators, the first driven by a constant: the generated step never
    gives the first its input again after initialization (it never changes), the
    second (fed the first one's ramp) at every step; the results are those of the
    plain loop, which sets every input at every step."""
    import master.cosim.fmi as fmi
    from master.scenario.document import from_document
    doc = {"parameters": {"stop_time_s": 1.0, "step_s": 0.01},
           "units": {"a": {"fmu": str(integrator_fmu)}, "b": {"fmu": str(integrator_fmu)}},
           "connections": {"b.u": "a.x"},
           "signals": {"a.u": {"kind": "constant", "value": 2.0}}}
    sc = from_document(doc)
    calls = {"fmi2SetReal": 0}
    raw = fmi.raw_function

    def counting(function):
        entry = raw(function)
        name = getattr(function, "__name__", "")
        if name != "fmi2SetReal":
            return entry

        def call(*args):
            calls[name] += 1
            return entry(*args)
        return call

    monkeypatch.setattr(fmi, "raw_function", counting)
    always = _run_with("plain", sc, algorithm="gauss-seidel", coupling="zoh")   # sets every input every step
    calls["fmi2SetReal"] = 0
    skipped = _run_with("python", sc, algorithm="gauss-seidel", coupling="zoh")
    assert np.array_equal(always.data, skipped.data)
    assert calls["fmi2SetReal"] == 100  # only b, at each of the 100 steps (a's input never changes)


# -- the bench ------------------------------------------------------------------------------
def test_bench_json_has_the_issue_keys(bench_quick):
    from master.studies.bench import KEYS
    proc, stdout, stderr = bench_quick
    assert proc.wait(timeout=600) == 0, stderr.read_text()
    result = json.loads(stdout.read_text())
    for key in KEYS:
        assert key in result
    for key in ("cosim_wall_s", "reference_wall_s", "reference_best_wall_s", "fmpy_loop_us_per_fmu_step",
                "cosim_to_reference", "cosim_native_units_wall_s", "cosim_native_units_to_cosim"):
        assert isinstance(result[key], float) and result[key] > 0
    # a difference of two short runs: a float, of any sign in quick mode
    assert isinstance(result["master_overhead_us_per_fmu_step"], float)
    assert result["steps"] == 200
    # the native-twin row ran every unit of the scenario native
    assert result["native_units"].startswith("units: native plant (SubmarinePlantNative)")
    assert "Python, no native twin" not in result["native_units"]
    # the FMI 3.0 row: every unit on its FMI 3.0 build, the FMI 2.0 native run's signals bit for bit
    assert result["native_fmi3_units"].startswith("fmi: 3.0 plant (SubmarinePlantNative3), "
                                                  "compensator (SteadyStateDecouplingNative3)")
    assert "FMI 2.0, no FMI 3.0 build" not in result["native_fmi3_units"]
    for key in ("cosim_native_fmi3_wall_s", "cosim_native_fmi3_to_fmi2", "cosim_native_fmi3_cpu_s",
                "cosim_native_fmi3_to_fmi2_cpu"):
        assert isinstance(result[key], float) and result[key] > 0, key
    assert result["fmi3_max_difference"] == 0.0
    assert (result["libcosim_wall_s"] is None) == (result["cosim_to_libcosim"] is None)
    # the limit (one C loop of the same native units) ran, its trajectory the native co-simulation's,
    # and the table prints its rows (no target judged in quick mode)
    for key in ("limit_wall_s", "cosim_native_units_to_limit", "cosim_to_limit", "cosim_native_units_to_limit_cpu"):
        assert isinstance(result[key], float) and result[key] > 0, key
    assert result["limit_max_difference"] == 0.0
    from master.studies.bench import table
    text = table(result)
    for label in ("the limit: one C loop, native units", "native co-simulation / the limit",
                  "native, FMI 3.0 builds (--fmi 3)", "FMI 3.0 / FMI 2.0, CPU time",
                  "Python units / the limit", "limit - native, relative, largest"):
        assert re.search(rf"^ *{re.escape(label)} +[0-9.e+-]+ ", text, re.M), label
    assert re.search(r"the same, CPU time / CPU time .*<= 5 \(issue 23\) +not judged$", text, re.M)
    assert re.search(r"FMI 3.0 / FMI 2.0, CPU time .*<= 1.1 \(issue 28\) +not judged$", text, re.M)


def test_without_a_working_compiler_the_python_step_runs(built_fmus, monkeypatch, tmp_path):
    """No compiler on PATH and an empty cache: the run falls back to the Python
    step, with the same results, and says so in its info."""
    from master.cosim import codegen as native_step
    from master.scenario.simulate import run
    from master.scenario.loader import load_scenario
    sc = load_scenario("depth_change", ["stop_time_s=2"])
    monkeypatch.setenv("SUBPILOT_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setenv("CC", "no-such-compiler")
    monkeypatch.setenv("PATH", str(tmp_path))    # neither cc nor gcc
    monkeypatch.setattr(native_step, "_LOADED", {})
    monkeypatch.setattr(native_step, "_FAILED", {})
    fallback = run(sc)
    assert fallback.status == "ok" and fallback.info["master_step"] == "python"
    monkeypatch.undo()
    reference = _run_with("python", sc)
    assert np.array_equal(fallback.data, reference.data, equal_nan=True)


def test_signal_jumps_short_cut_answers_as_the_bisection():
    """SignalJumps answers the usual case (every breakpoint behind or beyond the
    step) without bisecting; over random steps around the breakpoints, its answers
    are those of the three bisections alone."""
    import bisect
    from master.cosim.algorithm import SignalJumps
    from master.cosim.signals import make_signal
    jumps = SignalJumps([make_signal({"kind": "step", "time_s": 2.0, "initial": 0.0, "final": 1.0}),
                         make_signal({"kind": "pulse", "value": 5.0, "start_s": 3.0, "duration_s": 0.5})])
    times, tol = jumps.times, jumps.TOLERANCE_S

    def bisected(t, h, h_previous):
        now = bisect.bisect_right(times, t + tol)
        before = bisect.bisect_right(times, t - h_previous + tol) if h_previous > 0.0 else now
        return now > before, bisect.bisect_right(times, t + h + tol) > now

    rng = np.random.default_rng(3)
    cases = [(k * 0.01, 0.01, 0.01 if k else 0.0) for k in range(500)]
    cases += [(float(rng.uniform(0.0, 5.0)), float(rng.choice([0.01, 0.1, 1.0])), float(rng.choice([0.0, 0.01, 0.5])))
              for _ in range(2000)]
    cases += [(b + d, 0.01, 0.01) for b in times for d in (-0.01, -1e-9, -5e-10, 0.0, 5e-10, 1e-9)]
    assert any(jumps(*c) != (False, False) for c in cases)
    for c in cases:
        assert jumps(*c) == bisected(*c), c


def test_finite_checks_by_sum_accept_overflowing_sums_and_catch_every_non_finite():
    """The hot paths test finiteness by one sum (finite only if every term is);
    a sum that overflows from finite terms takes the long way and passes; a NaN,
    or infinities of either sign (even cancelling ones), never pass."""
    from subpilot.plant import LinearPlant
    from subpilot.unit import ModelError
    plant = LinearPlant()
    plant._check(0.0, [1e308, 1e308, 1e308, 1.0])           # sum overflows, every state finite
    for bad in ([math.nan, 0.0, 0.0, 0.0], [math.inf, -math.inf, 0.0, 0.0], [0.0, 0.0, 0.0, -math.inf]):
        with pytest.raises(ModelError, match="state"):
            plant._check(0.0, bad)


def test_generated_affine_maps_survive_overflowed_matrices():
    """A step far too long for a filter overflows its ZOH matrices: the generated
    map then keeps the generic arithmetic (no literal 'inf' or 'nan' in code), and
    the compensator reports the non-finite state as a ModelError, which the FMU
    adapter turns into a logged error and a discarded step."""
    from subpilot.compensators import SteadyStateDecoupling, TotalDecoupling
    from subpilot.unit import ModelError
    ab = ((1.0, math.inf, 0.0), (math.nan, 0.0, 2.0))
    assert str(affine_function(ab, 1)([1.0], [2.0, 3.0])) == str(affine(ab, [1.0], [2.0, 3.0]))
    inputs = [10.0, 0.0, 0.0, 0.0, 15.0]
    for unit in (SteadyStateDecoupling(), TotalDecoupling()):
        unit.initialize(0.0, inputs)
        with warnings.catch_warnings():
            warnings.simplefilter("error")      # the overflow on the way is quiet: no stray warning
            with pytest.raises(ModelError, match="non-finite state"):
                unit.advance(0.0, 1e300, inputs)
