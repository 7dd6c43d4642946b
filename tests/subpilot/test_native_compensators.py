"""The native compensators against their Python twins: the runtime's matrix exponential and
solve (runtime/numerics.c) against scipy's and numpy's over many random matrices, the
filter matrices traced through subpilot.lti's object arrays equal to its float arrays, and
SteadyStateDecouplingNative, TotalDecouplingNative driven beside SteadyStateDecoupling,
TotalDecoupling to 1e-9 x max(1, |value|) (random parameters, inputs, step sizes, the error
limits active); their model descriptions, validation and binaries are test_native_units.py's,
as for every native twin."""
from __future__ import annotations

import ctypes
import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg

from subpilot import compensators
from subpilot.compensators import SteadyStateDecoupling, TotalDecoupling
from tests.subpilot.test_native_plant import agreement, numerics  # noqa: F401  (the fixture)
from tests.subpilot.test_native_units import Driven

ROOT = Path(__file__).resolve().parents[2]
_POINTER = ctypes.POINTER(ctypes.c_double)


def _as_pointer(a: np.ndarray):
    return a.ctypes.data_as(_POINTER)


def _native_expm(numerics, a: np.ndarray) -> np.ndarray:  # noqa: F811
    numerics.expm.restype = ctypes.c_int
    numerics.expm.argtypes = [ctypes.c_int, _POINTER, _POINTER]
    a = np.ascontiguousarray(a, dtype=float)
    out = np.empty_like(a)
    assert numerics.expm(a.shape[0], _as_pointer(a), _as_pointer(out)) == 1
    return out


def _random_matrix(rng, n: int) -> np.ndarray:
    """A random n x n matrix of 1-norm from 1e-4 to 30 (every Pade degree and many squarings), now and
    then of the ZOH's augmented shape [[A h, B h], [0, 0]] or with exact zeros."""
    a = rng.normal(size=(n, n)) * rng.choice([1.0, 1.0, 0.01, 100.0], size=(n, n))
    if rng.random() < 0.3:
        a[rng.random((n, n)) < 0.4] = 0.0
    if n > 2 and rng.random() < 0.3:
        a[-2:, :] = 0.0
    norm = np.abs(a).sum(axis=0).max()
    return a * (10.0 ** rng.uniform(-4.0, np.log10(30.0)) / norm) if norm > 0 else a


def test_the_runtimes_expm_is_scipys_to_rounding_over_many_random_matrices(numerics):  # noqa: F811
    """runtime/numerics.c's Pade scaling and squaring (Higham 2005) against scipy.linalg.expm
    (Al-Mohy and Higham 2009): 3000 random matrices of 1 to 12 rows, norms from 1e-4 to 30.  The two
    choose other degrees and scalings, so they differ by rounding grown with the norm: the largest
    difference over the largest entry, per unit of 1-norm above 1, was 1.5e-13 (8.5e-16 below norm 1)."""
    rng = np.random.default_rng(2024)
    worst = 0.0
    for _ in range(3000):
        a = _random_matrix(rng, int(rng.integers(1, 13)))
        expected = scipy.linalg.expm(a)
        error = np.abs(_native_expm(numerics, a) - expected).max() / max(1.0, np.abs(expected).max())
        worst = max(worst, error / max(1.0, np.abs(a).sum(axis=0).max()))
    assert worst <= 3e-13, worst


def test_the_runtimes_expm_of_the_compensators_zoh_matrices_is_scipys(numerics):  # noqa: F811
    """The augmented matrices both compensators exponentiate, at steps from 1 ms to 20 s."""
    worst = 0.0
    for system in (compensators.steady_state_system(1.5, 60.0, 0.4, 4.0, 0.5, 10.0),
                   compensators.total_decoupling_system()):
        n, m = system.B.shape
        for h in (0.001, 0.01, 0.05, 0.1, 0.37, 1.0, 3.0, 20.0):
            augmented = np.zeros((n + m, n + m))
            augmented[:n, :n], augmented[:n, n:] = system.A * h, system.B * h
            expected = scipy.linalg.expm(augmented)
            worst = max(worst, agreement(_native_expm(numerics, augmented), expected))
    assert worst <= 1e-13, worst


def test_the_runtimes_expm_refuses_a_non_finite_matrix(numerics):  # noqa: F811
    a = np.array([[np.nan, 0.0], [0.0, 1.0]])
    out = np.empty_like(a)
    assert numerics.expm(2, _as_pointer(a), _as_pointer(out)) == 0


def test_the_runtimes_solve_is_numpys_to_rounding(numerics):  # noqa: F811
    numerics.solve.restype = ctypes.c_int
    numerics.solve.argtypes = [ctypes.c_int, ctypes.c_int, _POINTER, _POINTER, _POINTER]
    rng = np.random.default_rng(5)
    for _ in range(500):
        n, m = int(rng.integers(1, 13)), int(rng.integers(1, 13))
        a = rng.normal(size=(n, n)) + n * np.eye(n)
        b = rng.normal(size=(n, m))
        out = np.empty((n, m))
        assert numerics.solve(n, m, _as_pointer(a), _as_pointer(b), _as_pointer(out)) == 1
        np.testing.assert_allclose(out, np.linalg.solve(a, b), rtol=0, atol=1e-12 * np.abs(out).max())
    singular = np.zeros((3, 3))
    assert numerics.solve(3, 1, _as_pointer(singular), _as_pointer(np.ones(3)), _as_pointer(np.empty(3))) == 0


# -- the trace -------------------------------------------------------------------------------------
def test_lti_on_symbols_gives_the_matrices_of_lti_on_floats():
    """subpilot.lti on object arrays (the native build's trace) computes the float matrices of the
    compensator, to rounding, for random parameters."""
    import sympy as sp   # here, not at collection (every pytest-xdist worker's): about 1 s
    names = ("K1", "K2", "z1", "p1", "z2", "p2")
    symbols = [sp.Symbol(n, real=True) for n in names]
    traced = compensators.steady_state_system(*symbols)
    rng = np.random.default_rng(3)
    for _ in range(20):
        values = rng.uniform(0.1, 80.0, 6)
        floats = compensators.steady_state_system(*values)
        for matrix in ("A", "B", "C", "D"):
            f = getattr(floats, matrix)
            assert f.dtype == float
            g = np.array(sp.lambdify(symbols, sp.Matrix(getattr(traced, matrix)))(*values), dtype=float)
            assert agreement(g, f) <= 1e-14, matrix


# -- the units, driven ------------------------------------------------------------------------------
def _drive(built_fmus, name: str, unit, params: dict, rng, steps: int) -> float:
    """Step the Python unit and its native twin side by side through random inputs and step
    sizes (0 included); the worst agreement of the outputs."""
    inputs = dict(zip(type(unit).INPUTS, (100.0, 0.0, 100.0, 0.0, 15.0)))
    unit.initialize(0.0, tuple(inputs.values()))
    fmu = Driven(built_fmus / f"{name}Native.fmu", params, inputs, name)
    worst, t = 0.0, 0.0
    try:
        worst = agreement(fmu.slave.getReal(fmu.outputs), unit.outputs(0.0, tuple(inputs.values())))
        depth, pitch = 100.0, 0.0
        for k in range(steps):
            dt = float(rng.choice([0.0, 0.01, 0.05, 0.05, 0.1, 0.37, 1.0]))
            depth += float(rng.normal(0.0, 3.0))
            pitch += float(rng.normal(0.0, 0.5))
            ordered = 100.0 + 60.0 * np.sin(0.01 * k) + (40.0 if (k // 50) % 2 else 0.0)
            inputs = dict(zip(type(unit).INPUTS, (ordered, float(rng.choice([0.0, 2.0])), depth, pitch,
                                                  float(rng.uniform(3.0, 25.0)))))
            values = tuple(inputs.values())
            unit.advance(t, dt, values)
            t += dt
            worst = max(worst, agreement(fmu.step(dt, inputs), unit.outputs(t, values)))
    finally:
        fmu.close()
    return worst


@pytest.mark.parametrize("seed", range(8))
def test_the_native_steady_state_decoupling_agrees_with_the_python_unit(seed, built_fmus):
    rng = np.random.default_rng(300 + seed)
    params = {"K1": float(rng.choice([1.5, rng.uniform(0.0, 3.0)])), "K2": float(rng.choice([60.0, rng.uniform(0, 90)])),
              "depth_zero_rad_s": float(rng.uniform(0.1, 1.0)), "depth_pole_rad_s": float(rng.uniform(1.0, 8.0)),
              "pitch_zero_rad_s": float(rng.uniform(0.1, 1.0)), "pitch_pole_rad_s": float(rng.uniform(5.0, 15.0)),
              "error_limit_on": bool(rng.random() < 0.8),
              "limit_speed_source": str(rng.choice(["measured", "command"])),
              "command_speed_kn": float(rng.uniform(3.0, 15.0))}
    worst = _drive(built_fmus, "SteadyStateDecoupling", SteadyStateDecoupling(**params), params, rng, 400)
    assert worst <= 1e-9, worst


@pytest.mark.parametrize("seed", range(6))
def test_the_native_total_decoupling_agrees_with_the_python_unit(seed, built_fmus):
    rng = np.random.default_rng(400 + seed)
    initial = float(rng.uniform(0.5, 5.0))
    params = {"error_limit_on": bool(rng.random() < 0.8), "limit_initial_ft": initial,
              "limit_ramp_start_s": float(rng.uniform(0.0, 20.0)), "limit_rate_ft_s": float(rng.uniform(0.0, 0.5)),
              "limit_final_ft": initial + float(rng.uniform(0.0, 15.0))}
    worst = _drive(built_fmus, "TotalDecoupling", TotalDecoupling(**params), params, rng, 400)
    assert worst <= 1e-9, worst


def test_the_native_steady_state_decoupling_fails_where_the_error_limit_is_undefined(built_fmus):
    """Above about 21.2 kn LIM(U) <= 0: the step is discarded, in the Python unit's words."""
    from fmpy.fmi1 import FMICallException
    inputs = dict(zip(SteadyStateDecoupling.INPUTS, (100.0, 0.0, 100.0, 0.0, 15.0)))
    fmu = Driven(built_fmus / "SteadyStateDecouplingNative.fmu", {}, inputs, "undefined")
    try:
        fmu.step(0.1, inputs)
        with pytest.raises(FMICallException):
            fmu.step(0.1, {**inputs, "speed_fps": 40.0})
    finally:
        fmu.close()


def test_the_native_total_decoupling_refuses_a_final_limit_below_the_initial(built_fmus):
    from fmpy.fmi1 import FMICallException
    inputs = dict(zip(TotalDecoupling.INPUTS, (100.0, 0.0, 100.0, 0.0, 15.0)))
    with pytest.raises(FMICallException):
        Driven(built_fmus / "TotalDecouplingNative.fmu", {"limit_initial_ft": 5.0, "limit_final_ft": 4.0}, inputs,
               "refused")


@pytest.mark.parametrize("seed", range(8))
def test_the_native_designed_compensator_agrees_with_the_python_unit(seed, built_fmus):
    """Random parameters (the clamp on and off, other plane limits), inputs and step sizes (0 too):
    the speed from 3 to 25 ft/s (1.8 to 14.8 kn: below the table, the end gains, and across its
    bands), the orders jumping 40 ft and the depth wandering, so the commands clamp, the
    reference tracks the order, runs at its rate cap and follows the boat."""
    from subpilot.designed import DesignedCompensator
    rng = np.random.default_rng(800 + seed)
    params = {"command_limit_on": bool(rng.random() < 0.75), "max_angle_deg": float(rng.choice([35.0, rng.uniform(5, 35)])),
              "schedule_gain_rad_per_ft": float(rng.choice([0.015, rng.uniform(0.005, 0.03)]))}
    worst = _drive(built_fmus, "DesignedCompensator", DesignedCompensator(**params), params, rng, 400)
    assert worst <= 1e-9, worst


def test_the_native_designed_compensator_fails_where_the_plane_schedule_is_undefined(built_fmus):
    """Above about 21.2 kn LIM(U) <= 0: the step is discarded and logged in the Python unit's
    words (the instance, the time, the speed), as the Python unit raises."""
    from fmpy.fmi1 import FMICallException
    from subpilot.designed import DesignedCompensator
    from subpilot.unit import ModelError
    from tests.subpilot.test_native_units import _instance
    values = (100.0, 0.0, 100.0, 0.0, 15.0)
    slave, variables, log = _instance(built_fmus / "DesignedCompensatorNative.fmu", "undefined")
    vrs = [variables[n].valueReference for n in DesignedCompensator.INPUTS]
    try:
        slave.setReal(vrs, list(values))
        slave.exitInitializationMode()
        slave.doStep(0.0, 0.1)
        slave.setReal([vrs[-1]], [40.0])
        with pytest.raises(FMICallException):
            slave.doStep(0.1, 0.1)
    finally:
        slave.freeInstance()
    unit = DesignedCompensator()
    unit.initialize(0.0, values)
    with pytest.raises(ModelError) as python:
        unit.advance(0.1, 0.1, (*values[:4], 40.0))
    assert ("DesignedCompensatorNative instance 'undefined' at t = 0.1 s: step of 0.1 s failed: "
            + str(python.value)) in log.text(), (log.text(), str(python.value))
