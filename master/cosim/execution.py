"""An *execution*: the slaves of a checked system, an algorithm, observers and
manipulators (the external signals), after libcosim's separation.  It knows no
scenario file: :func:`master.scenario.simulate.run` builds the system and calls
:func:`simulate`, which builds an :class:`Execution`, adds its observers
(:mod:`master.cosim.observers`: the finiteness check, the recorder, the progress)
and runs it.

A failure of a unit (an FMI error, a non-finite output, an FMU whose binary will
not load) or Ctrl-C ends the run early; the results up to that point are kept
and ``status`` says ``failed`` or ``interrupted`` with a message naming the unit,
the variable and the time (``info["failure"]`` has them as fields).

Ctrl-C during a run (:func:`deferred_sigint`) does not raise inside an FMU: the
pythonfmu FMUs run Python in this interpreter, and a ``KeyboardInterrupt`` raised
in their code would leave an instance half torn down.  The first SIGINT sets a
flag that the master reads after every communication step; only a second one a
second later, if the run has not stopped by then, raises ``KeyboardInterrupt``.
"""
from __future__ import annotations

import contextlib
import math
import os
import signal
import threading
import time as _time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from master.cosim.algorithm import ALGORITHMS, Bus, StepDoubling
from master.cosim.fmi import FmiError, Fmu2Slave, open_slave, real_array, vr_array
from master.cosim.observers import FiniteCheck, Progress, Recorder, non_finite as _non_finite
from master.cosim.signals import Signal
from master.cosim.system import System
from master.errors import SimulationError, nearest


@dataclass
class Results:
    """Recorded signals of a run as arrays: ``results["plant.depth_ft"]``."""

    time: np.ndarray
    names: list[str]
    units: list[str | None]
    data: np.ndarray  #: shape (len(time), len(names))
    status: str = "ok"
    message: str = ""
    wall_time_s: float = 0.0
    scenario: Any = None  #: the scenario that ran (master.scenario.Scenario), if any
    info: dict[str, Any] = field(default_factory=dict)
    #: the exception that ended a failed run (its traceback for ``--debug``)
    error: BaseException | None = field(default=None, repr=False)
    #: the generated step's sources ({"step.py": ..., "step.c": ...}; ``--debug`` writes them)
    sources: dict[str, str] = field(default_factory=dict, repr=False)

    def __post_init__(self):
        self._index = {n: i for i, n in enumerate(self.names)}

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.data[:, self._index[name]]
        except KeyError:
            raise KeyError(f"no recorded signal {name!r}" + nearest(name, self.names)) from None

    def __contains__(self, name: str) -> bool:
        return name in self._index

    def unit_of(self, name: str) -> str | None:
        return self.units[self._index[name]]

    def at(self, name: str, t: float) -> float:
        """Value of a signal at time ``t`` (linear interpolation)."""
        return float(np.interp(t, self.time, self[name]))


def _unit_of(system: System, name: str) -> str | None:
    """The unit of ``'unit.variable'`` in its model description."""
    u, _, v = name.partition(".")
    return system.units[u].info.variables[v].unit


def _set_parameters(slave: Fmu2Slave, system: System, name: str) -> None:
    unit = system.units[name]
    by_type: dict[str, tuple[list[int], list[Any]]] = {}
    for pname, value in list(unit.parameters.items()) + list(unit.start.items()):
        v = unit.info.variables[pname]
        vrs, vals = by_type.setdefault(v.type, ([], []))
        vrs.append(v.value_reference)
        vals.append(v.fmu_value(value))   # a choice's name -> its Integer
    for typ, (vrs, vals) in by_type.items():
        if typ == "Real":
            slave.set_real(vr_array(vrs), len(vrs), real_array(len(vals), [float(x) for x in vals]))
        elif typ in ("Integer", "Enumeration"):
            slave.set_integer(vrs, vals)
        elif typ == "Boolean":
            slave.set_boolean(vrs, vals)
        elif typ == "String":
            slave.set_string(vrs, vals)


# -- Ctrl-C ------------------------------------------------------------------------------
class SigintFlag:
    """What :func:`deferred_sigint` yields: ``requested`` turns True at the first
    SIGINT.  A later one, at least :data:`ESCALATE_AFTER_S` after it (a run that
    does not stop), raises ``KeyboardInterrupt`` while ``escalate`` is True; it is
    False once a run has stopped, and around work that must not be cut short
    (writing the results): pressing Ctrl-C again and again loses nothing."""

    __slots__ = ("requested", "escalate", "requested_at")

    def __init__(self) -> None:
        self.requested = False
        self.escalate = True
        self.requested_at = 0.0


#: a second Ctrl-C this long after the first stops a run that has not stopped
ESCALATE_AFTER_S = 1.0


_SIGINT_FLAG: SigintFlag | None = None


@contextlib.contextmanager
def deferred_sigint():
    """While active, the first SIGINT sets ``flag.requested`` (the
    :class:`SigintFlag` this yields) instead of raising.  Re-entrant (nested uses
    share the flag).  Outside the main thread, or when SIGINT is ignored, nothing
    is installed and the flag stays unset."""
    global _SIGINT_FLAG
    if _SIGINT_FLAG is not None:
        yield _SIGINT_FLAG
        return
    flag = SigintFlag()
    previous = None
    if threading.current_thread() is threading.main_thread():
        def on_sigint(signum, frame):
            if not flag.requested:
                flag.requested, flag.requested_at = True, _time.monotonic()
            elif flag.escalate and _time.monotonic() - flag.requested_at >= ESCALATE_AFTER_S:
                raise KeyboardInterrupt
        try:
            if signal.getsignal(signal.SIGINT) is not signal.SIG_IGN:
                previous = signal.signal(signal.SIGINT, on_sigint)
        except (ValueError, OSError, TypeError):
            previous = None
    if previous is None:
        yield flag
        return
    _SIGINT_FLAG = flag
    try:
        yield flag
    finally:
        _SIGINT_FLAG = None
        signal.signal(signal.SIGINT, previous)


class _Interrupted(Exception):
    """The SIGINT flag was seen between two steps."""


class Execution:
    """One run of a checked system (libcosim's ``execution``): the slaves, the bus,
    an algorithm and the observers added with :meth:`add_observer`.

    :meth:`run` instantiates and initializes every unit, then steps from ``t0`` in
    ``n_steps`` steps of ``h``; each observer gets ``simulation_started(execution)``
    once the units are initialized, ``step_complete(t, k)`` at t0 (``k = 0``) and
    at every record point (every ``every`` steps and the last; ``k`` the steps
    done) and ``simulation_finished(execution)`` at the end, whatever the outcome.
    An observer that raises :class:`SimulationError` (the finiteness check) fails
    the run.  The outcome is in ``status``, ``message``, ``error`` and ``failure``.
    """

    def __init__(self, system: System, signals: dict[str, Signal], t0: float, t_end: float, h: float,
                 algorithm: str, coupling: str, exchange: str = "propagated", adaptive: bool = False,
                 step: str = "python", every: int = 1, stop_when: str | None = None):
        self.system, self.signals = system, signals
        #: 'unit.output' that ends the run at the end of the first step after which it is nonzero
        self.stop_when, self.stopped = stop_when, False
        self.t0, self.t_end, self.h, self.every = t0, t_end, h, every
        self.algorithm_name, self.coupling, self.exchange = algorithm, coupling, exchange
        self.adaptive, self.step_mode = adaptive, step
        self.observers: list[Any] = []
        self.slaves: dict[str, Fmu2Slave] = {}
        self.bus: Bus | None = None
        self.algorithm = None
        self.adapt: StepDoubling | None = None
        self.t = t0
        self.n_steps = 0
        self.status, self.message, self.error = "ok", "", None
        self.failure: dict[str, Any] = {}
        self.started = False

    def add_observer(self, observer: Any) -> Any:
        """Add an observer (called in the order added); returns it."""
        self.observers.append(observer)
        return observer

    # -- the run ----------------------------------------------------------------------
    def run(self, n_steps: int) -> None:
        """Run ``n_steps`` steps (never raises for a unit failure or Ctrl-C: see
        ``status``)."""
        self.n_steps = n_steps
        with deferred_sigint() as interrupted:
            try:
                try:
                    self._instantiate()
                    self._initialize()
                    self._notify_started()
                    self._loop(interrupted)
                except BaseException as exc:
                    if isinstance(exc, (KeyboardInterrupt, _Interrupted)):
                        interrupted.escalate = False  # stopped: a further Ctrl-C must not cut the clean-up short
                    elif not isinstance(exc, Exception):
                        raise
                    self.status, self.message, self.error, self.failure = classify_failure(exc, self.bus, self.t)
            finally:
                self._notify_finished()
                self._teardown()

    def _instantiate(self) -> None:
        """Load, instantiate and set up every unit, its parameters and start values set."""
        for name, unit in self.system.units.items():
            cwd = os.getcwd()
            try:
                slave = open_slave(name, unit.fmu, unit.info.model_description)   # FMI 2.0 or 3.0
            except Exception as exc:  # fmpy: a binary that is missing or will not load
                os.chdir(cwd)  # fmpy 0.3 leaves the binary's folder as cwd when loading fails
                raise SimulationError(f"unit '{name}': cannot load {unit.fmu}: {exc}") from exc
            self.slaves[name] = slave
            slave.messages(clear=True)  # the log is per instance name: drop an earlier run's
            slave.instantiate()
            slave.setup_experiment(self.t0, self.t_end)
            _set_parameters(slave, self.system, name)
            slave.enter_initialization_mode()

    def _initialize(self) -> None:
        """Leave initialization in the order of the connections (the Gauss-Seidel
        order), each unit seeing the initial outputs of the units before it; the
        exchange then makes all of t0 consistent."""
        t0 = self.t0
        bus = self.bus = Bus(self.system, self.slaves, self.signals, coupling=self.coupling,
                             exchange=self.exchange, step=self.step_mode)
        bus.sample_signals(t0)
        for p in bus.gauss_seidel:
            bus.set_inputs(p, t0)
            p.slave.exit_initialization_mode()
            bus.get_outputs(p, t0)
        self.algorithm = ALGORITHMS[self.algorithm_name](bus)
        if self.adaptive:
            self.adapt = StepDoubling(self.algorithm, h_min=self.h, h_max=self.h * self.every)
        self.algorithm.initialize(t0)

    def _notify_started(self) -> None:
        self.started = True
        for obs in self.observers:
            obs.simulation_started(self)
        for obs in self.observers:
            obs.step_complete(self.t0, 0)

    def _stop_index(self) -> int | None:
        """Where the stop_when output is in the bus's outputs (None without one)."""
        if self.stop_when is None:
            return None
        names = self.bus.output_names
        if self.stop_when not in names:
            raise SimulationError(f"stop_when: {self.stop_when!r} is not an output of the system")
        return names.index(self.stop_when)

    def _loop(self, interrupted: SigintFlag) -> None:
        t0, h, n_steps, every = self.t0, self.h, self.n_steps, self.every
        complete = [obs.step_complete for obs in self.observers]
        stop = self._stop_index()
        if stop is not None:
            return self._loop_until(interrupted, complete, stop)
        if self.adapt is not None:
            advance = self.adapt.advance
            for r in range(1, int(math.ceil(n_steps / every)) + 1):
                if interrupted.requested:
                    raise _Interrupted
                k = min(r * every, n_steps)
                self.t = advance(self.t, t0 + k * h)
                for f in complete:
                    f(self.t, k)
            return
        step = self.algorithm.step
        t = t0
        try:
            for k in range(1, n_steps + 1):
                if interrupted.requested:
                    raise _Interrupted
                step(t, h)
                t = t0 + k * h
                if k % every == 0 or k == n_steps:
                    for f in complete:
                        f(t, k)
        finally:
            self.t = t

    def _loop_until(self, interrupted: SigintFlag, complete: list, stop: int) -> None:
        """:meth:`_loop` that ends, recorded, at the first step (or, adaptive, record
        point) after which output ``stop`` of the bus is nonzero."""
        t0, h, n_steps, every, y = self.t0, self.h, self.n_steps, self.every, self.bus.y
        adaptive = self.adapt is not None
        step = self.adapt.advance if adaptive else self.algorithm.step
        k, per = 0, every if adaptive else 1
        while k < n_steps:
            if interrupted.requested:
                raise _Interrupted
            k_next = min(k + per, n_steps)
            if adaptive:
                self.t = step(self.t, t0 + k_next * h)
            else:
                step(self.t, h)
                self.t = t0 + k_next * h
            k = k_next
            done = y[stop] != 0.0
            if done or k % every == 0 or k == n_steps:
                for f in complete:
                    f(self.t, k)
            if done:
                self.stopped = True
                return

    def _notify_finished(self) -> None:
        if not self.started:
            return
        for obs in self.observers:
            try:
                obs.simulation_finished(self)
            except Exception:
                pass

    def _teardown(self) -> None:
        """Free the adaptive step's states; terminate (after a run that went well)
        and free every unit."""
        if self.adapt is not None:
            try:
                self.adapt.free()
            except Exception:
                pass
        for slave in self.slaves.values():
            try:
                if self.status == "ok":
                    slave.terminate()
            except FmiError as exc:
                if self.status == "ok":
                    self.status, self.message, self.error = "failed", str(exc), exc
            try:
                slave.free_instance()
            except Exception:
                pass
            slave.messages(clear=True)

    def info(self) -> dict[str, Any]:
        """What ran: the options, the end time, the step backend, the failure."""
        bus = self.bus
        info = {"algorithm": self.algorithm_name, "coupling": self.coupling, "exchange": self.exchange,
                "step_s": self.h, "steps": self.n_steps, "adaptive": self.adaptive, "end_time_s": self.t,
                # the generated step compiled (master.cosim.codegen) or in Python
                "master_step": bus.step_backend if bus is not None else None}
        if self.failure:
            info["failure"] = self.failure
        if self.adapt is not None and self.started:
            info.update(accepted_steps=self.adapt.accepted, rejected_steps=self.adapt.rejected)
        if self.stop_when is not None:
            # ended by the stop_when output (then end_time_s is when), or at t_end
            info.update(stop_when=self.stop_when, stopped_by_stop_when=self.stopped)
        return info


def classify_failure(exc: BaseException, bus: Bus | None, t: float) -> tuple[str, str, BaseException | None,
                                                                              dict[str, Any]]:
    """(status, message, error, failure fields) of what ended a run: a unit's
    FMI error (or, when another unit's non-finite output caused it, that output
    first), a :class:`SimulationError` (a unit that will not load, a non-finite
    output), Ctrl-C, or a bug or an environment problem (the results so far are
    kept in every case)."""
    if isinstance(exc, FmiError):
        failure = {"unit": exc.unit, "function": exc.function, "time_s": exc.time,
                   "variables": list(exc.variables)}
        # a unit that produced a non-finite output (without failing itself)
        # is the cause when another unit then refused that value
        cause = _non_finite(bus, exc.time if exc.time is not None else t, exclude=exc.unit) \
            if bus is not None else None
        if cause is not None:
            return "failed", f"{cause[0]}; then {exc}", exc, cause[1]
        return "failed", str(exc), exc, failure
    if isinstance(exc, SimulationError):
        return "failed", str(exc), exc, getattr(exc, "failure", {}) or {}
    if isinstance(exc, (KeyboardInterrupt, _Interrupted)):
        return "interrupted", f"interrupted by the user (Ctrl-C) at t = {t:.6g} s", None, {}
    return "failed", f"master error at t = {t:.6g} s: {type(exc).__name__}: {exc}", exc, {}


def simulate(system: System, signals: dict[str, Signal], t0: float, t_end: float, h: float, n_steps: int,
             every: int, algorithm: str, coupling: str, exchange: str = "propagated", adaptive: bool = False,
             progress: Callable[[float, float], None] | None = None, step: str = "python",
             stop_when: str | None = None) -> Results:
    """Run a checked system by co-simulation from ``t0`` to ``t_end`` in ``n_steps``
    steps of ``h``, recording every ``every`` steps; returns :class:`Results` (never
    raises for a unit failure or Ctrl-C: see ``status``).  An :class:`Execution`
    with three observers: the finiteness check, the recorder and the progress."""
    wall0 = _time.perf_counter()
    execution = Execution(system, signals, t0, t_end, h, algorithm, coupling, exchange, adaptive, step, every,
                          stop_when)
    execution.add_observer(FiniteCheck())
    recorder = execution.add_observer(Recorder(n_steps // every + 2))
    if progress is not None:
        execution.add_observer(Progress(progress, t_end, 1 if adaptive else max(1, n_steps // 100), every))
    execution.run(n_steps)
    wall = _time.perf_counter() - wall0
    info = execution.info()
    status, message, error = execution.status, execution.message, execution.error
    if recorder.data is None:
        # failed while loading, instantiating or initializing: no rows
        return Results(np.zeros(0), [], [], np.zeros((0, 0)), status, message, wall, None, info, error)
    tt, data = recorder.results()
    units = recorder.units[:recorder.n_y] + [_unit_of(system, n) for n in recorder.bus.signal_names]
    alg = execution.algorithm
    return Results(tt, recorder.names, units, data, status, message, wall, None, info, error,
                   alg.sources if alg is not None else {})
