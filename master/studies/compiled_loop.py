"""The limit of co-simulation on the native units: a scenario's closed loop integrated by
one compiled C function at the master's steps (``fmus/native/whole_loop.py``), against
which ``bench`` measures the master.

:func:`limit_run` lets the master do everything up to the first step (load the native
FMUs, set their parameters, initialize them in its order, the exchange at t0, generate and
compile its step), then hands each unit's FMU state (``fmi2GetFMUstate``) to a new
instance of the same unit inside the whole loop's library, copies the master's buffers
(the outputs, the inputs last given, the hold's history), tabulates what the master
computes in Python between its steps (the external signals at each step's sampling
times, the midpoint hold's jump flags: the same calls, before the loop), and times the
one C call that runs every step: the master's generated step, its FMI calls going
straight to each unit's ``model_step`` and outputs, the master's loop around it, the
outputs recorded at the record interval.  The trajectory is the native co-simulation's:
the same C operations in the same order (``tests/subpilot/test_whole_loop.py`` holds them
equal bit for bit).
"""
from __future__ import annotations

import ctypes
import importlib.util
import math
import sys
import time
from ctypes import c_double, c_int, c_long, c_uint
from dataclasses import dataclass
from typing import Any

import numpy as np

from master.cosim import codegen
from master.cosim.execution import Execution
from master.cosim.observers import Observer
from master.errors import SimulationError
from master.scenario.document import ROOT, build_system, fmu_dir
from master.scenario.schema import check_timing
from master.scenario.units import NATIVE_SUFFIX, describe, use_units

WHOLE_LOOP = ROOT / "fmus" / "native" / "whole_loop.py"


def whole_loop():
    """``fmus/native/whole_loop.py`` (the build side of the limit; not a package)."""
    key = "subpilot_native_whole_loop"
    if key not in sys.modules:
        spec = importlib.util.spec_from_file_location(key, WHOLE_LOOP)
        module = importlib.util.module_from_spec(spec)
        sys.modules[key] = module
        spec.loader.exec_module(module)
    return sys.modules[key]


def cache_dir():
    """Where the whole loops' libraries are kept (beside the master's compiled steps)."""
    return codegen.cache_dir() / "whole-loops"


@dataclass
class LimitRun:
    """The limit's run: the outputs at the record points (``data[:, i]`` is ``names[i]``),
    the wall and CPU time of the one C call, its steps, and the units it ran."""
    time: np.ndarray
    names: list[str]
    data: np.ndarray
    wall_s: float
    cpu_s: float
    steps: int
    units: str


class _Handover(Observer):
    """At the start of the run (every unit initialized, the exchange at t0 made): the whole
    loop built and given the units' states and the master's buffers."""

    def __init__(self) -> None:
        self.loop: _Loop | None = None
        self.error: BaseException | None = None

    def simulation_started(self, execution: Any) -> None:
        try:
            self.loop = _Loop(execution)
        except BaseException as exc:   # raised again by limit_run, not as a failed co-simulation
            self.error = exc


def _copy(array, ctype=c_double):
    return (ctype * len(array)).from_buffer_copy(array)


class _Loop:
    """The whole loop of one execution: its library, its units' instances, its buffers."""

    def __init__(self, execution: Execution):
        bus, step = execution.bus, execution.algorithm.step
        if step.c_source is None:
            raise RuntimeError("the master's step did not compile (no C compiler?): no whole loop")
        wl = whole_loop()
        self.ports = list(bus.ports.values())
        models = {execution.slaves[p.name].model_description.coSimulation.modelIdentifier:
                  execution.slaves[p.name].fmu_path for p in self.ports}
        self.lib = wl.load(wl.build_library(models, step.c_source, cache_dir()))
        self.names, self.n_y, self.y0 = list(bus.output_names), bus.n_y, np.array(bus.y)
        self.buffers = {name: _copy(getattr(bus, name)) for name in ("U", "Y", "Y0", "Ym", "S", "S_mid", "C", "W")}
        self.buffers.update(hist=(c_double * 2)(1.0 if bus.has_history else 0.0, bus.h_previous),
                            A=(c_double * 4)(), E=(c_int * 4)())
        b = self.buffers
        self.context = codegen.Context(*(ctypes.addressof(b[n]) for n in (
            "U", "Y", "Y0", "Ym", "S", "S_mid", "A", "hist", "C", "W", "E")), ctypes.sizeof(b["Y"]))
        self.instances, self.tables = [], []
        self.table = (codegen.Port * len(self.ports))()
        self.kept = []   # the value-reference arrays the table points at
        for k, p in enumerate(self.ports):
            self.table[k] = self._port(wl, execution.slaves[p.name], p)
        self.signals = _Signals(bus, execution.algorithm.plan)

    def _port(self, wl, slave, p) -> codegen.Port:
        """Port ``p``'s entry: a new instance of its unit holding the FMU's state."""
        unit = wl.unit_table(self.lib, slave.model_description.coSimulation.modelIdentifier)
        state = slave.get_fmu_state()
        try:
            instance = unit.make(p.name.encode(), state)
        finally:
            slave.free_fmu_state(state)
        if not instance:
            raise RuntimeError(f"whole loop: unit '{p.name}': the FMU's state is not of this build of its runtime")
        self.instances.append(instance)
        self.tables.append(unit)
        ivr, ovr = _copy(p.in_vr, c_uint), _copy(p.out_vr, c_uint)
        self.kept += [ivr, ovr]
        base_u, base_y = ctypes.addressof(self.buffers["U"]), ctypes.addressof(self.buffers["Y"])
        return codegen.Port(instance, unit.set, unit.get, unit.dostep, ctypes.addressof(ivr), p.n_in,
                            base_u + 8 * p.in_offset if p.n_in else None, ctypes.addressof(ovr), p.n_out,
                            base_y + 8 * p.out_offset if p.n_out else None)

    def release(self) -> None:
        for unit, instance in zip(self.tables, self.instances):
            unit.release(instance)
        self.instances, self.tables = [], []


class _Signals:
    """What the master computes in Python between its steps, tabulated: the external
    signals as its generated step samples them (:meth:`master.cosim.algorithm.Bus._prelude`;
    a constant one as sampled once) and the midpoint hold's jump flags."""

    def __init__(self, bus, plan):
        self.bus, self.plan = bus, plan
        self.S0, self.S_mid0 = np.array(bus.S), np.array(bus.S_mid)
        self.has_history, self.h_previous = bus.has_history, bus.h_previous

    def tables(self, t0: float, h: float, n_steps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        bus, plan = self.bus, self.plan
        S, S_mid = np.tile(self.S0, (n_steps, 1)), np.tile(self.S_mid0, (n_steps, 1))
        jumps = np.zeros((n_steps, 2))
        varying = [(i, sig.value) for i, sig in enumerate(bus.signals) if not sig.is_constant]
        has_history, h_previous = self.has_history, self.h_previous
        for k in range(n_steps):
            t = t0 + k * h if k else t0        # Execution._loop's t, step by step
            th = t + h
            if plan.midpoint:
                jumps[k] = bus.jumps(t, h, h_previous if has_history else 0.0)
                has_history, h_previous = True, h          # MIDPOINT_HOLD's bookkeeping
                tm = t + 0.5 * h
                for i, value in varying:
                    S_mid[k, i], S[k, i] = value(tm), value(th)
            else:
                at = th if plan.signals_at == "th" else t
                for i, value in varying:
                    S[k, i] = value(at)
        return S, S_mid, jumps


def _prepare(scenario, step_s: float | None) -> tuple[_Loop, float, float, int, int, str]:
    """The units initialized by the master and handed to the whole loop: (loop, t0, h,
    steps, record every, the told list)."""
    choices = use_units(scenario, "native", fmu_dir())
    if any(not c.runs.endswith(NATIVE_SUFFIX) for c in choices):
        raise ValueError(f"{scenario.name}: the limit runs native units only ({describe(choices)})")
    if scenario.stop_when:
        raise ValueError(f"{scenario.name}: stop_when {scenario.stop_when!r}: the limit runs to the stop time")
    h = float(step_s if step_s is not None else scenario.step_s)
    t0, t_end = scenario.start_time_s, scenario.stop_time_s
    n_steps = check_timing(t0, t_end, h, "limit", "step_s")
    every = max(1, int(round(scenario.record_interval_s / h)))
    execution = Execution(build_system(scenario), scenario.signals, t0, t_end, h, scenario.algorithm,
                          scenario.coupling, step="native", every=every)
    handover = execution.add_observer(_Handover())
    execution.run(0)
    if handover.error is not None:
        raise handover.error
    if execution.status != "ok" or handover.loop is None:
        raise SimulationError(f"{scenario.name}: initialization for the limit failed: {execution.message}")
    return handover.loop, t0, h, n_steps, every, describe(choices)


def limit_run(scenario, step_s: float | None = None) -> LimitRun:
    """``scenario`` (every unit on its native twin) by the whole loop: see the module doc."""
    loop, t0, h, n_steps, every, units = _prepare(scenario, step_s)
    try:
        S, S_mid, jumps = loop.signals.tables(t0, h, n_steps)
        ks = [k for k in range(1, n_steps + 1) if k % every == 0 or k == n_steps]
        rec = np.empty((len(ks), max(loop.n_y, 1)))
        done = c_long()
        wall0, cpu0 = time.perf_counter(), time.process_time()
        failed = loop.lib.whole_loop_run(
            ctypes.byref(loop.table), ctypes.byref(loop.context), n_steps, every, t0, h, S.ctypes.data,
            S_mid.ctypes.data, jumps.ctypes.data, loop.signals.S0.size if loop.signals.bus.n_s else 0,
            rec.ctypes.data, loop.n_y, ctypes.byref(done))
        wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
        if failed:
            k, function, status, _ = loop.buffers["E"]
            raise SimulationError(f"{scenario.name}: the whole loop's unit '{loop.ports[k].name}' failed in "
                                  f"{codegen.FUNCTIONS[function]} (status {status}) at t = "
                                  f"{t0 + done.value * h:g} s")
    finally:
        loop.release()
    times = np.array([t0] + [t0 + k * h for k in ks])
    data = np.vstack([loop.y0[None, :loop.n_y], rec[:, :loop.n_y]])
    return LimitRun(times, loop.names, data, wall, cpu, n_steps, units)


def max_relative_difference(a: np.ndarray, b: np.ndarray) -> float:
    """The largest ``|a - b| / max(1, |b|)`` (NaN where the two are not both finite)."""
    if a.shape != b.shape:
        return math.nan
    return float(np.max(np.abs(a - b) / np.maximum(1.0, np.abs(b)))) if a.size else 0.0
