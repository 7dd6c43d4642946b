"""The plant's robustness draws natively: ``derivative_seed`` n > 0 draws one factor per
hydrodynamic derivative from ``numpy.random.default_rng(n).uniform(1 - spread, 1 + spread)``
(subpilot.coefficients.derivative_factors).  The native runtime has numpy's generator itself
(runtime/numerics.c: SeedSequence, PCG64, the uniform transform), held here equal to numpy bit
for bit over many seeds; and SubmarinePlantNative with a seed agrees with SubmarinePlant."""
from __future__ import annotations

import ctypes

import numpy as np
import pytest
from fmpy import simulate_fmu

from subpilot.coefficients import derivative_factors, hydrodynamic_derivatives
from tests.subpilot.test_native_plant import agreement, numerics  # noqa: F401  (the fixture)


class Pcg64(ctypes.Structure):
    """runtime/numerics.h's Pcg64: the 128-bit state and increment as (high, low) halves."""
    _fields_ = [(n, ctypes.c_uint64) for n in ("state_high", "state_low", "inc_high", "inc_low")]


@pytest.fixture(scope="module")
def rng_c(numerics):  # noqa: F811
    numerics.pcg64_seed.argtypes = [ctypes.POINTER(Pcg64), ctypes.c_uint32]
    numerics.pcg64_next64.restype = ctypes.c_uint64
    numerics.pcg64_next64.argtypes = [ctypes.POINTER(Pcg64)]
    numerics.pcg64_uniform.restype = ctypes.c_double
    numerics.pcg64_uniform.argtypes = [ctypes.POINTER(Pcg64), ctypes.c_double, ctypes.c_double]
    return numerics


def _seeded(lib, seed: int) -> Pcg64:
    g = Pcg64()
    lib.pcg64_seed(ctypes.byref(g), seed)
    return g


def _seeds(n: int) -> list[int]:
    """0, 1, the largest seed a plant takes and n - 3 others spread over 0 .. 2**32 - 1."""
    return [0, 1, 2 ** 32 - 1, *np.random.default_rng(99).integers(2, 2 ** 32 - 1, n - 3).tolist()]


def test_the_runtimes_pcg64_is_numpys_seed_sequence_and_generator_bit_for_bit(rng_c):
    """State and increment after seeding, and 50 raw 64-bit outputs, for 500 seeds."""
    for seed in _seeds(500):
        g = _seeded(rng_c, seed)
        bits = np.random.PCG64(seed)
        state = bits.state["state"]
        assert ((g.state_high << 64) | g.state_low, (g.inc_high << 64) | g.inc_low) == (state["state"], state["inc"])
        assert [rng_c.pcg64_next64(ctypes.byref(g)) for _ in range(50)] == [int(x) for x in bits.random_raw(50)], seed


def test_the_runtimes_uniform_draws_are_numpys_bit_for_bit(rng_c):
    """The plant's 88 factors (and 400 draws more) of default_rng(seed).uniform(low, high) for 2000
    seeds and spreads from 0 to 0.99."""
    spreads = np.random.default_rng(5).uniform(0.0, 0.99, 2000)
    for seed, spread in zip(_seeds(2000), spreads):
        low, high = 1.0 - spread, 1.0 + spread
        g = _seeded(rng_c, seed)
        native = [rng_c.pcg64_uniform(ctypes.byref(g), low, high) for _ in range(488)]
        assert native == np.random.default_rng(seed).uniform(low, high, 488).tolist(), (seed, spread)
    assert len(hydrodynamic_derivatives()) == 88


def _open_loop(path, seed: int, spread: float) -> np.ndarray:
    t = np.arange(0.0, 40.01, 0.5)
    signals = np.array([(ti, 6 * np.sin(0.1 * ti), -4 * np.cos(0.07 * ti), 8 * np.sin(0.05 * ti)) for ti in t],
                       dtype=[("time", float), ("stern_plane_deg", float), ("bow_plane_deg", float),
                              ("rudder_deg", float)])
    return simulate_fmu(str(path), stop_time=40.0, step_size=0.05, output_interval=0.05, input=signals,
                        start_values={"derivative_seed": float(seed), "derivative_spread": spread,
                                      "initial_depth_ft": 100.0, "weight_error_lb": 1500.0})


@pytest.mark.parametrize("seed, spread", [(1, 0.2), (7, 0.2), (4294967295, 0.5)])
def test_the_native_plant_with_a_draw_agrees_with_the_python_plant(seed, spread, built_fmus):
    """40 s open loop of a perturbed boat: SubmarinePlantNative within 1e-9 x max(1, |value|) of
    SubmarinePlant, and the draw moved the boat (against the nominal one)."""
    native, python = (_open_loop(built_fmus / f"{name}.fmu", seed, spread)
                      for name in ("SubmarinePlantNative", "SubmarinePlant"))
    worst = {n: agreement(native[n], python[n]) for n in python.dtype.names}
    assert max(worst.values()) <= 1e-9, worst
    nominal = _open_loop(built_fmus / "SubmarinePlantNative.fmu", 0, spread)
    assert np.max(np.abs(nominal["depth_ft"] - native["depth_ft"])) > 0.1
    assert len(set(derivative_factors(seed, spread).values())) == 88
