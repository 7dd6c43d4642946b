"""The native switching units against their Python twins, bit for bit: SignalGeneratorNative,
ZigZagNative and JamRecoveryNative have their arithmetic traced from the Python (the same
operations) and their branches written once in their model.c, line for line the Python's; so
over many random parameter sets, inputs and step sizes they give the Python unit's outputs
exactly.  Their model descriptions, validation and binaries are test_native_units.py's, as for
every native twin; here also their refusals of bad parameters, in the Python's words."""
from __future__ import annotations

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from subpilot.recovery import JamRecovery
from subpilot.signal_generator import KINDS, SignalGenerator, breakpoint_parameters
from subpilot.zigzag import ZigZag
from tests.subpilot.test_native_actuator import LogCapture
from tests.subpilot.test_native_units import Driven


def _steps(rng, n: int) -> list[float]:
    """Step sizes: the scenarios' 0.01 and 0.05 s, others, and 0."""
    return rng.choice([0.0, 0.001, 0.01, 0.05, 0.05, 0.1, 0.37, 1.0], n).tolist()


def _random_signal(rng, kind: str) -> dict:
    if kind == "piecewise":
        n = int(rng.integers(1, 17))
        times = np.sort(rng.choice([rng.uniform(0.0, 40.0), 5.0, 10.0], n)).tolist()   # ties too
        return {"kind": kind, "interpolation": str(rng.choice(["hold", "linear"])),
                **breakpoint_parameters(times, rng.normal(0.0, 10.0, n).tolist())}
    return {"kind": kind, "value": float(rng.normal(0, 5)), "time_s": float(rng.choice([5.0, rng.uniform(0, 40)])),
            "initial": float(rng.normal(0, 5)), "final": float(rng.normal(0, 5)),
            "start_s": float(rng.choice([0.0, 10.0, rng.uniform(0, 40)])), "duration_s": float(rng.uniform(0, 20)),
            "base": float(rng.normal(0, 5)), "amplitude": float(rng.normal(0, 5)),
            "omega_rad_s": float(rng.uniform(0, 2)), "phase_rad": float(rng.uniform(-3, 3)),
            "offset": float(rng.normal(0, 5))}


@pytest.mark.parametrize("seed", range(25))
def test_the_native_signal_generator_is_the_python_signal_bit_for_bit(seed, built_fmus):
    """25 random signals (5 of each kind) x 300 steps of random sizes: every output exact."""
    rng = np.random.default_rng(500 + seed)
    params = _random_signal(rng, KINDS[seed % len(KINDS)])
    unit = SignalGenerator(**params)
    fmu = Driven(built_fmus / "SignalGeneratorNative.fmu", params, {}, f"signal{seed}")
    try:
        assert fmu.slave.getReal(fmu.outputs) == unit.outputs(0.0, ())
        t, values = 0.0, set()
        for dt in _steps(rng, 300):
            t += dt
            out = fmu.step(dt, {})
            assert out == unit.outputs(t, ()), (t, params)
            values.add(out[0])
    finally:
        fmu.close()
    if params["kind"] != "constant" and (params["kind"] != "piecewise" or params["breakpoints"] > 1):
        assert len(values) > 1 or params["kind"] == "sine" and params["amplitude"] == 0.0


def _random_zigzag(rng) -> dict:
    return {"amplitude_deg": float(rng.uniform(1.0, 35.0)), "trigger_deg": float(rng.uniform(0.5, 15.0)),
            "execute_time_s": float(rng.choice([0.0, 10.0, rng.uniform(0.0, 30.0)])),
            "first_sign": float(rng.choice([1.0, -1.0])), "response_sign": float(rng.choice([1.0, -1.0])),
            "reversals": float(rng.integers(1, 8))}


def _zigzag_case(seed: int, built_fmus) -> list[float]:
    """One random manoeuvre of 600 steps, native beside Python, each output asserted equal; the
    Python unit's final state."""
    rng = np.random.default_rng(600 + seed)
    params = _random_zigzag(rng)
    unit = ZigZag(**params)
    response = float(rng.normal(0.0, 5.0))
    unit.initialize(0.0, (response,))
    fmu = Driven(built_fmus / "ZigZagNative.fmu", params, {"response_deg": response}, f"zigzag{seed}")
    gain = -params["response_sign"] * float(rng.uniform(0.5, 3.0))
    try:
        assert fmu.slave.getReal(fmu.outputs) == unit.outputs(0.0, ())
        t = 0.0
        for dt in _steps(rng, 600):
            command = unit.outputs(t, ())[0]
            response += dt * 0.2 * (-gain * command - response) + float(rng.normal(0.0, 0.05))
            unit.advance(t, dt, (response,))
            t += dt
            assert fmu.step(dt, {"response_deg": response}) == unit.outputs(t, ()), (t, params)
    finally:
        fmu.close()
    return unit.get_state()


def test_the_native_zigzag_switches_bit_for_bit_as_the_python_unit(built_fmus):
    """20 random manoeuvres x 600 steps: the response a first-order lag of the command (so that the
    triggers are reached and the reversals made), the switching and every output exact; most
    reverse, some finish."""
    states = [_zigzag_case(seed, built_fmus) for seed in range(20)]
    counts, finished = [s[2] for s in states], [s[5] for s in states]
    assert sum(c > 0 for c in counts) >= 10 and sum(finished) >= 3, (counts, finished)


@pytest.mark.parametrize("seed", range(12))
def test_the_native_jam_recovery_is_the_python_unit_bit_for_bit(seed, built_fmus):
    """12 random casualties x 300 steps: the angles pass through, jam and recover at the same
    communication points, every output exact."""
    rng = np.random.default_rng(700 + seed)
    params = {"jam_time_s": float(rng.choice([10.0, rng.uniform(0, 30)])),
              "jam_deg": float(rng.uniform(-35, 35)), "reaction_s": float(rng.choice([3.0, 0.0, rng.uniform(0, 20)])),
              "recovery": bool(rng.random() < 0.7), "recovery_bow_deg": float(rng.uniform(-35, 35)),
              "recovery_speed_kn": float(rng.uniform(0, 20)), "recovery_blow_lb_s": float(rng.uniform(0, 500)),
              "command_speed_kn": float(rng.uniform(1, 20))}
    unit = JamRecovery(**params)
    names = JamRecovery.INPUTS
    fmu = Driven(built_fmus / "JamRecoveryNative.fmu", params, dict.fromkeys(names, 0.0), f"jam{seed}")
    phases = set()
    try:
        t = 0.0
        for dt in _steps(rng, 300):
            inputs = tuple(rng.uniform(-35, 35, 2).tolist())
            unit.advance(t, dt, inputs)
            t += dt
            out = fmu.step(dt, dict(zip(names, inputs)))
            assert out == unit.outputs(t, inputs), (t, params)
            phases.add(out[-1])
    finally:
        fmu.close()
    assert len(phases) > 1 or t < params["jam_time_s"]


def _refused(path, params: dict, inputs: dict, integers: dict = {}) -> str:
    """Initialize ``path`` with the Real ``params`` and ``inputs`` and the Integer ``integers``:
    fmi2ExitInitializationMode fails; the log."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    log = LogCapture()
    slave = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="bad")
    slave.instantiate(callbacks=log.callbacks)
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    for name, value in integers.items():
        slave.setInteger([vr[name]], [value])
    for name, value in {**params, **inputs}.items():
        slave.setReal([vr[name]], [value])
    with pytest.raises(FMICallException):
        slave.exitInitializationMode()
    slave.freeInstance()
    return log.text()


@pytest.mark.parametrize("model, params, words", [
    ("ZigZag", {"first_sign": 0.5}, "first_sign = 0.5: must be +1 or -1"),
    ("ZigZag", {"reversals": 2.5}, "reversals = 2.5: must be a whole number"),
    ("ZigZag", {"amplitude_deg": 40.0}, "amplitude_deg = 40: must be a finite number > 0 and <= 35"),
    ("JamRecovery", {"jam_deg": -36.0}, "jam_deg = -36: must be a finite number >= -35 and <= 35"),
])
def test_a_bad_parameter_fails_initialization_naming_instance_variable_and_value(model, params, words, built_fmus):
    inputs = {"response_deg": 0.0} if model == "ZigZag" else {}
    text = _refused(built_fmus / f"{model}Native.fmu", params, inputs)
    assert f"{model}Native instance 'bad' at t = 0 s: invalid parameter: {words}" in text, text


@pytest.mark.parametrize("integers, reals, words", [
    ({"kind": 2}, {"duration_s": -1.0}, "duration_s = -1: must be >= 0"),
    ({"kind": 3, "breakpoints": 3}, {"time_1_s": 0.0, "time_2_s": 5.0, "time_3_s": 4.0},
     "time_1_s ... time_3_s = [0, 5, 4]: must be non-decreasing"),
])
def test_the_native_signal_generator_refuses_a_negative_pulse_and_a_decreasing_table(integers, reals, words,
                                                                                       built_fmus):
    text = _refused(built_fmus / "SignalGeneratorNative.fmu", reals, {}, integers)
    assert f"SignalGeneratorNative instance 'bad' at t = 0 s: invalid parameter: {words}" in text, text
    with pytest.raises(ValueError, match=words.split(": ")[-1]):   # the Python unit refuses it too
        kind = ("pulse", "piecewise")[integers["kind"] - 2]
        SignalGenerator(kind=kind, breakpoints=integers.get("breakpoints", 1), **reals)
