"""The native C actuator ``PlaneActuatorNative`` against the pythonfmu ``PlaneActuator``.

Both FMUs are driven through fmpy, step by step, with the same parameters and the
same held inputs; the native FMU (a C port of :class:`subpilot.actuator.PlaneActuator`)
must give the same angles within 1e-9 deg, fail where the Python one fails, roll
back exactly, and report its errors through the FMI logger.
"""
from __future__ import annotations

import importlib.util
from ctypes import byref
from pathlib import Path

import numpy as np
import pytest
from tests.helpers import free_instance, load_build_native, time_to_full_deflection_s  # noqa: F401
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
from fmpy.validation import validate_fmu

ROOT = Path(__file__).resolve().parents[2]
NATIVE = "PlaneActuatorNative"
FMI2_DISCARD, FMI2_ERROR = 2, 3


class LogCapture:
    """FMI callbacks whose logger records ``(status, message)``; keep it alive with the slave.

    fmpy's ``addLoggerProxy`` (which formats the variadic message in C) keeps one logger
    for the whole process, in a C global: every FMU instantiated with fmpy's default
    callbacks logs through it too.  Registering each capture's own logger there sent
    later tests' messages into a dead capture (empty logs, then a crash once its ctypes
    callback was freed).  So one permanent dispatcher is registered, once; it finds
    the capture by the ``componentEnvironment`` the FMU passes back, and hands every
    other message to fmpy's own printer."""

    _by_env: dict[int, "LogCapture"] = {}
    _proxy = None

    def __init__(self) -> None:
        self.messages: list[tuple[int, str]] = []
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = self._dispatcher()
        from fmpy import calloc, free
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self.callbacks.componentEnvironment = id(self)
        LogCapture._by_env[id(self)] = self

    @classmethod
    def _dispatcher(cls):
        if cls._proxy is None:
            from fmpy.fmi2 import printLogMessage
            from fmpy.logging import addLoggerProxy

            def dispatch(env, instance, status, category, message):
                capture = cls._by_env.get(env or 0)
                if capture is None:
                    printLogMessage(env, instance, status, category, message)
                else:
                    capture.messages.append((status, message.decode("utf-8", "replace")))

            cls._dispatch = fmi2CallbackLoggerTYPE(dispatch)   # kept for the life of the process
            holder = fmi2CallbackFunctions()
            holder.logger = cls._dispatch
            addLoggerProxy(byref(holder))
            cls._proxy = holder.logger                        # the proxy, which calls dispatch
        return cls._proxy

    def text(self) -> str:
        return "\n".join(m for _, m in self.messages)


class Actuator:
    """One actuator FMU instance driven through fmpy, by variable name."""

    def __init__(self, path: Path, params: dict, speed_fps: float = 0.0, instance: str = "act",
                 unzip: str | None = None, initialize: bool = True) -> None:
        md = read_model_description(str(path))
        self.generation_tool = md.generationTool
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.types = {v.name: v.type for v in md.modelVariables}
        self.log = LogCapture()
        self.slave = FMU2Slave(guid=md.guid, unzipDirectory=unzip or extract(str(path)),
                               modelIdentifier=md.coSimulation.modelIdentifier, instanceName=instance)
        self.slave.instantiate(callbacks=self.log.callbacks)
        self.slave.setupExperiment(startTime=0.0)
        self.slave.enterInitializationMode()
        for name, value in params.items():
            if self.types[name] == "Boolean":
                self.slave.setBoolean([self.vr[name]], [bool(value)])
            else:
                self.slave.setReal([self.vr[name]], [float(value)])
        self.slave.setReal([self.vr["speed_fps"]], [speed_fps])
        self.t = 0.0
        if initialize:
            self.slave.exitInitializationMode()

    def angle(self) -> float:
        return self.slave.getReal([self.vr["angle_deg"]])[0]

    def step(self, dt: float, command_deg: float, speed_fps: float) -> float:
        self.slave.setReal([self.vr["command_deg"], self.vr["speed_fps"]], [command_deg, speed_fps])
        self.slave.doStep(self.t, dt)
        self.t += dt
        return self.angle()

    def run(self, sequence) -> np.ndarray:
        return np.array([self.angle()] + [self.step(*row) for row in sequence])

    def close(self, terminate: bool = True) -> None:
        if terminate:
            self.slave.terminate()
        free_instance(self.slave, self.generation_tool)


def sequence(seed: int, n: int, *, speeds=(15.2, 15.2), variable_dt: bool = False,
             command_range: float = 60.0) -> list[tuple[float, float, float]]:
    """(dt, command_deg, speed_fps) rows: piecewise-constant commands with large steps,
    a speed ramp between ``speeds``, fixed or varied step sizes (including zero)."""
    rng = np.random.default_rng(seed)
    hold = rng.integers(5, 60, size=n)
    levels = rng.uniform(-command_range, command_range, size=n)
    commands = np.repeat(levels, hold)[:n]
    speed = np.linspace(speeds[0], speeds[1], n)
    dts = rng.choice([0.0, 0.01, 0.05, 0.1, 0.37, 1.0], size=n) if variable_dt else np.full(n, 0.1)
    return [(float(d), float(c), float(u)) for d, c, u in zip(dts, commands, speed)]


#: name -> (parameters, initial speed, input sequence)
CASES = {
    "limiter_on": ({}, 15.2, sequence(1, 400)),
    "limiter_off": ({"limiter_on": False, "initial_angle_deg": 50.0}, 15.2, sequence(2, 400, command_range=80.0)),
    "rate_limit": ({"rate_limit_deg_s": 6.0, "time_constant_s": 0.5}, 15.2, sequence(3, 400, variable_dt=True)),
    "rate_limit_limiter_off": ({"rate_limit_deg_s": 25.0, "limiter_on": False}, 15.2,
                               sequence(4, 300, variable_dt=True, command_range=90.0)),
    "speed_schedule": ({"speed_schedule_on": True, "initial_angle_deg": 30.0}, 30.0,
                       sequence(5, 500, speeds=(30.0, 5.0), variable_dt=True)),
    "speed_schedule_rate_limit": ({"speed_schedule_on": True, "rate_limit_deg_s": 4.0, "max_angle_deg": 25.0,
                                   "schedule_gain_rad_per_ft": 0.02}, 8.0,
                                  sequence(6, 500, speeds=(8.0, 34.0))),
    "command_limit": ({"command_limit_on": True}, 15.2, sequence(7, 400, variable_dt=True, command_range=300.0)),
    "command_limit_limiter_off": ({"command_limit_on": True, "limiter_on": False}, 15.2,
                                  sequence(8, 300, command_range=90.0)),
    # the physical boat's planes (subpilot.actuator.PHYSICAL_ACTUATOR), the speed falling through the schedule
    "physical": ({"command_limit_on": True, "speed_schedule_on": True, "rate_limit_deg_s": 52.5}, 30.0,
                 sequence(9, 500, speeds=(30.0, 5.0), variable_dt=True, command_range=2500.0)),
}


def test_native_fmu_validates_clean(native_fmu):
    assert validate_fmu(str(native_fmu)) == []


def test_native_fmu_has_the_variables_of_the_python_actuator(native_fmu, built_fmus):
    def variables(path):
        return {v.name: (v.causality, v.variability, v.type, v.unit, v.declaredType.name if v.declaredType else None,
                         v.valueReference, v.start, v.description)
                for v in read_model_description(str(path)).modelVariables}

    assert variables(native_fmu) == variables(built_fmus / "PlaneActuator.fmu")
    md = read_model_description(str(native_fmu))
    assert md.coSimulation.modelIdentifier == NATIVE
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    assert not md.coSimulation.needsExecutionTool
    assert {u.name for u in md.unitDefinitions} == {"deg", "ft/s", "s", "deg/s", "rad/ft"}


def test_native_fmu_runs_under_fmpy_simulate(native_fmu):
    result = simulate_fmu(str(native_fmu), stop_time=5.0, step_size=0.01, output_interval=0.01,
                          start_values={"command_deg": 20.0, "rate_limit_deg_s": 10.0})
    # rate-limited at 10 deg/s until the gap is 6.67 deg, then the lag: 1.333 s, 13.33 deg
    assert result["angle_deg"][0] == 0.0
    assert result["angle_deg"][100] == pytest.approx(10.0, abs=1e-9)
    assert result["angle_deg"][-1] == pytest.approx(20.0 - 6.67 * np.exp(-(5.0 - 1.333) / 0.667), abs=1e-9)


@pytest.mark.parametrize("case", sorted(CASES))
def test_native_and_python_actuators_agree(case, native_fmu, built_fmus):
    params, speed0, seq = CASES[case]
    native = Actuator(native_fmu, params, speed0, instance=f"native_{case}")
    python = Actuator(built_fmus / "PlaneActuator.fmu", params, speed0, instance=f"python_{case}")
    a, b = native.run(seq), python.run(seq)
    native.close()
    python.close()
    assert np.ptp(b) > 10.0  # the sequence moves the actuator
    np.testing.assert_allclose(a, b, rtol=0.0, atol=1e-9)


def test_native_full_command_from_rest_reaches_full_deflection_in_five_time_constants(native_fmu):
    """The physical rudder (PHYSICAL_ACTUATOR, no schedule) from rest, a 2470 deg command:
    99.3 % of 35 deg in 5 T = 3.335 s, as the Python actuators (tests/subpilot/test_actuator.py)."""
    from subpilot.actuator import PHYSICAL_ACTUATOR
    params = dict(PHYSICAL_ACTUATOR, speed_schedule_on=False)
    act = Actuator(native_fmu, params, 15.2, instance="full_deflection")
    h = 0.001
    angles = act.run([(h, 2470.0, 15.2)] * 6000)
    act.close()
    t = h * np.arange(angles.size)
    np.testing.assert_allclose(angles, 35.0 * (1.0 - np.exp(-t / 0.667)), rtol=0, atol=1e-12)
    assert time_to_full_deflection_s(t, angles, 35.0) == pytest.approx(5.0 * 0.667, abs=1e-5)


def test_undefined_speed_limit_is_a_discard_in_both(native_fmu, built_fmus):
    params = {"speed_schedule_on": True}
    seq = [(0.1, 10.0, u) for u in np.linspace(30.0, 40.0, 50)]
    failures = {}
    for label, path in (("native", native_fmu), ("python", built_fmus / "PlaneActuator.fmu")):
        act = Actuator(path, params, 30.0, instance=f"{label}_discard")
        angles = [act.angle()]
        with pytest.raises(FMICallException) as info:
            for row in seq:
                angles.append(act.step(*row))
        failures[label] = (info.value.status, len(angles), angles, act.log.text())
        act.close()
    assert failures["native"][0] == failures["python"][0] == FMI2_DISCARD
    assert failures["native"][1] == failures["python"][1]
    np.testing.assert_allclose(failures["native"][2], failures["python"][2], rtol=0.0, atol=1e-9)
    assert "LIM(U)" in failures["native"][3] and "undefined" in failures["native"][3]


def test_native_state_rollback_and_serialization_give_identical_outputs(native_fmu):
    params, speed0, seq = CASES["speed_schedule_rate_limit"]
    act = Actuator(native_fmu, params, speed0, instance="rollback")
    for row in seq[:100]:
        act.step(*row)
    t_saved = act.t
    state = act.slave.getFMUstate()
    first = [act.step(*row) for row in seq[100:200]]
    act.slave.setFMUstate(state)
    act.t = t_saved
    again = [act.step(*row) for row in seq[100:200]]
    assert again == first

    blob = act.slave.serializeFMUstate(state)
    act.slave.freeFMUstate(state)
    restored = act.slave.deSerializeFMUstate(blob)
    act.slave.setFMUstate(restored)
    act.t = t_saved
    assert [act.step(*row) for row in seq[100:200]] == first
    act.slave.freeFMUstate(restored)

    # a second, fresh instance continues from the serialized state
    other = Actuator(native_fmu, {}, 0.0, instance="rollback_other")
    other.slave.setFMUstate(other.slave.deSerializeFMUstate(blob))
    other.t = t_saved
    assert [other.step(*row) for row in seq[100:200]] == first
    act.close()
    other.close()


def test_native_output_is_valid_after_initialization(native_fmu):
    act = Actuator(native_fmu, {"initial_angle_deg": 12.5}, 15.2)
    assert act.angle() == 12.5
    act.close()
    # speed schedule at 30 ft/s: 0.015 * 180/pi * (59.6875 - 1.6655 * 30) deg
    act = Actuator(native_fmu, {"speed_schedule_on": True, "initial_angle_deg": -35.0}, 30.0)
    assert act.angle() == pytest.approx(-0.015 * 180.0 / np.pi * (59.6875 - 1.6655 * 30.0), abs=1e-12)
    act.close()


@pytest.mark.parametrize("name, value, needle", [
    ("time_constant_s", 0.0, "time_constant_s = 0: must be a finite number > 0"),
    ("max_angle_deg", -1.0, "max_angle_deg = -1: must be a finite number > 0"),
    ("rate_limit_deg_s", -2.0, "rate_limit_deg_s = -2: must be a finite number >= 0"),
    ("initial_angle_deg", 40.0, "initial_angle_deg = 40: must be a finite number >= -35 and <= 35"),
])
def test_native_invalid_parameter_is_a_logged_fmi_error(native_fmu, name, value, needle):
    act = Actuator(native_fmu, {name: value}, initialize=False)
    with pytest.raises(FMICallException) as info:
        act.slave.exitInitializationMode()
    assert info.value.status == FMI2_ERROR
    assert needle in act.log.text()
    act.close(terminate=False)


def test_native_non_finite_input_is_a_logged_fmi_error(native_fmu):
    act = Actuator(native_fmu, {})
    with pytest.raises(FMICallException) as info:
        act.step(0.1, float("nan"), 15.2)
    assert info.value.status == FMI2_ERROR
    assert "non-finite value nan for input 'command_deg'" in act.log.text()
    with pytest.raises(FMICallException):  # the instance is in error: no more steps
        act.slave.doStep(0.0, 0.1)
    act.close(terminate=False)


def test_native_unsupported_calls_are_logged_fmi_errors(native_fmu):
    act = Actuator(native_fmu, {})
    with pytest.raises(FMICallException) as info:
        act.slave.getDirectionalDerivative([2], [0], [1.0])
    assert info.value.status == FMI2_ERROR
    assert "fmi2GetDirectionalDerivative is not supported" in act.log.text()
    act.close(terminate=False)


@pytest.mark.parametrize("variant", ["", "_thesis"])
def test_three_native_actuators_swap_for_the_python_actuators_unit(native_fmu, built_fmus, variant):
    """``scenarios/depth_change_native_actuators.toml``: the depth change with the
    PlaneActuators FMU replaced by three PlaneActuatorNative FMUs (C, another
    tool's kind of FMU, one per surface), run by the same master: every shared
    signal is identical, bit for bit, with the physical limits as shipped (the
    rudder's 35 deg included) and in the thesis's configuration (the native units'
    limiter and slew limit off, as depth_change_thesis has the Python unit's, from its 0 ft)."""
    from master.scenario.simulate import run
    from master.scenario.loader import load_scenario
    overrides = ["stop_time_s=120"]
    native_overrides = list(overrides)
    if variant:
        native_overrides += ["initial_depth_ft=0"] + [
            f"{u}.{setting}" for u in ("stern_actuator", "bow_actuator", "rudder_actuator")
            for setting in ("limiter_on=false", "rate_limit_deg_s=0")]
    if native_fmu.parent != built_fmus:
        pytest.skip("PlaneActuatorNative was not built into build/fmus (no C compiler for build.py)")
    python = run(load_scenario("depth_change" + variant, overrides))
    native = run(load_scenario("depth_change_native_actuators", native_overrides))
    assert python.status == native.status == "ok", (python.message, native.message)
    renamed = {"actuators.stern_plane_deg": "stern_actuator.angle_deg", "actuators.bow_plane_deg": "bow_actuator.angle_deg",
               "actuators.rudder_deg": "rudder_actuator.angle_deg",
               "actuators.rudder_command_deg": "rudder_actuator.command_deg"}
    for name in python.names:
        assert np.array_equal(python[name], native[renamed.get(name, name)]), name
    # metrics find the planes by their role, whatever unit provides them (issue 13 item 4)
    from master.outputs.metrics import scenario_metrics
    mp, mn = scenario_metrics(python), scenario_metrics(native)
    assert mn == mp and mn["max_bow_plane_deg"] is not None and mn["max_stern_plane_deg"] is not None
    if not variant:   # the clamp acted: the bow plane sat on the speed schedule
        assert np.max(np.abs(python["actuators.bow_plane_deg"])) < 30.0
