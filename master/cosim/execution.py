"""An *execution*: the slaves of a checked system, an algorithm, observers and
manipulators (the external signals), after libcosim's separation.  It knows no
scenario file: :func:`master.scenario.run` builds the system and calls
:func:`simulate`.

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
from master.cosim.fmi import FmiError, Fmu2Slave, real_array, vr_array
from master.cosim.observers import Recorder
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
        vals.append(value)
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


def simulate(system: System, signals: dict[str, Signal], t0: float, t_end: float, h: float, n_steps: int,
             every: int, algorithm: str, coupling: str, exchange: str = "propagated", adaptive: bool = False,
             progress: Callable[[float, float], None] | None = None, step: str = "python") -> Results:
    """Run a checked system by co-simulation from ``t0`` to ``t_end`` in ``n_steps``
    steps of ``h``, recording every ``every`` steps; returns :class:`Results` (never
    raises for a unit failure or Ctrl-C: see ``status``)."""
    wall0 = _time.perf_counter()
    slaves: dict[str, Fmu2Slave] = {}
    status, message, error = "ok", "", None
    failure: dict[str, Any] = {}
    recorder = None
    bus = None
    t = t0
    adapt = None
    alg = None
    with deferred_sigint() as interrupted:
        try:
            try:
                for name, unit in system.units.items():
                    cwd = os.getcwd()
                    try:
                        slave = Fmu2Slave(name, unit.fmu, unit.info.model_description)
                    except Exception as exc:  # fmpy: a binary that is missing or will not load
                        os.chdir(cwd)  # fmpy 0.3 leaves the binary's folder as cwd when loading fails
                        raise SimulationError(f"unit '{name}': cannot load {unit.fmu}: {exc}") from exc
                    slaves[name] = slave
                    slave.messages(clear=True)  # the log is per instance name: drop an earlier run's
                    slave.instantiate()
                    slave.setup_experiment(t0, t_end)
                    _set_parameters(slave, system, name)
                    slave.enter_initialization_mode()
                bus = Bus(system, slaves, signals, coupling=coupling, exchange=exchange, step=step)
                # leave initialization in the order of the connections (the
                # Gauss-Seidel order), each unit seeing the initial outputs of the
                # units before it; the exchange then makes all of t0 consistent
                bus.sample_signals(t0)
                for p in bus.gauss_seidel:
                    bus.set_inputs(p, t0)
                    p.slave.exit_initialization_mode()
                    bus.get_outputs(p, t0)
                alg = ALGORITHMS[algorithm](bus)
                if adaptive:
                    adapt = StepDoubling(alg, h_min=h, h_max=h * every)
                recorder = Recorder(bus, n_steps // every + 2)
                alg.initialize(t0)
                _check_finite(bus, t0)
                recorder.record(t0)
                step = alg.step
                record = recorder.record
                report_every = max(1, n_steps // 100)
                if adapt is not None:
                    n_rec = int(math.ceil(n_steps / every))
                    for k in range(1, n_rec + 1):
                        if interrupted.requested:
                            raise _Interrupted
                        t_next = t0 + min(k * every, n_steps) * h
                        t = adapt.advance(t, t_next)
                        _check_finite(bus, t)
                        record(t)
                        if progress is not None:
                            progress(t, t_end)
                else:
                    for k in range(1, n_steps + 1):
                        if interrupted.requested:
                            raise _Interrupted
                        step(t, h)
                        t = t0 + k * h
                        if k % every == 0 or k == n_steps:
                            _check_finite(bus, t)
                            record(t)
                            if progress is not None and k % report_every < every:
                                progress(t, t_end)
            except FmiError as exc:
                status, error = "failed", exc
                failure = {"unit": exc.unit, "function": exc.function, "time_s": exc.time,
                           "variables": list(exc.variables)}
                # a unit that produced a non-finite output (without failing itself)
                # is the cause when another unit then refused that value
                cause = _non_finite(bus, exc.time if exc.time is not None else t, exclude=exc.unit) \
                    if bus is not None else None
                if cause is not None:
                    message = f"{cause[0]}; then {exc}"
                    failure = cause[1]
                else:
                    message = str(exc)
            except SimulationError as exc:
                status, message, error = "failed", str(exc), exc
                failure = getattr(exc, "failure", {}) or failure
            except (KeyboardInterrupt, _Interrupted):
                interrupted.escalate = False  # stopped: a further Ctrl-C must not cut the clean-up short
                status, message = "interrupted", f"interrupted by the user (Ctrl-C) at t = {t:.6g} s"
            except Exception as exc:  # a bug or an environment problem: the results so far are kept
                status, error = "failed", exc
                message = f"master error at t = {t:.6g} s: {type(exc).__name__}: {exc}"
        finally:
            if adapt is not None:
                try:
                    adapt.free()
                except Exception:
                    pass
            for slave in slaves.values():
                try:
                    if status == "ok":
                        slave.terminate()
                except FmiError as exc:
                    if status == "ok":
                        status, message, error = "failed", str(exc), exc
                try:
                    slave.free_instance()
                except Exception:
                    pass
                slave.messages(clear=True)
    wall = _time.perf_counter() - wall0
    info = {"algorithm": algorithm, "coupling": coupling, "exchange": exchange, "step_s": h, "steps": n_steps, "adaptive": adaptive,
            "end_time_s": t,
            # the generated step compiled (master.native_step) or in Python
            "master_step": bus.step_backend if bus is not None else None}
    if failure:
        info["failure"] = failure
    if recorder is None:
        # failed while loading, instantiating or initializing: no rows
        names: list[str] = []
        return Results(np.zeros(0), names, [], np.zeros((0, 0)), status, message, wall, None, info, error)
    tt, data = recorder.results()
    units = recorder.units[:recorder.n_y] + [_unit_of(system, n) for n in recorder.bus.signal_names]
    if adapt is not None:
        info.update(accepted_steps=adapt.accepted, rejected_steps=adapt.rejected)
    return Results(tt, recorder.names, units, data, status, message, wall, None, info, error,
                   alg.sources if alg is not None else {})


def _non_finite(bus: Bus, t: float, exclude: str | None = None) -> tuple[str, dict[str, Any]] | None:
    """(message, failure fields) for the first non-finite output of a unit other
    than ``exclude``, with the errors that unit logged; None if all are finite."""
    y = bus.y
    bad = np.flatnonzero(~np.isfinite(y))
    for i in bad.tolist():
        name = bus.output_names[i]
        unit, _, var = name.partition(".")
        if unit == exclude:
            continue
        text = f"unit '{unit}': output {var} is not finite ({y[i]}) at t = {t:.6g} s"
        port = bus.ports.get(unit)
        logged = [m for m in port.slave.messages() if m.startswith(("[error]", "[fatal]"))] if port else []
        if logged:
            text += ": " + " | ".join(m.strip() for m in logged[-3:])
        return text, {"unit": unit, "variables": [var], "time_s": t}
    return None


def _check_finite(bus: Bus, t: float) -> None:
    if bus.first_non_finite() is not None:
        text, fields = _non_finite(bus, t)
        err = SimulationError(text)
        err.failure = fields
        raise err
