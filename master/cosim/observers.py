"""Observers of an execution (libcosim's ``observer``): what an
:class:`master.cosim.execution.Execution` tells, at its start, after the steps it
reports (``step_complete(t, k)``: at t0 and at every record point) and at its end.

* :class:`FiniteCheck` fails the run at the first non-finite output (naming the
  unit, the variable, the time and what the unit logged);
* :class:`Recorder` copies every output (one numpy copy of the bus) and every
  external signal at the record points into an array allocated before the run;
* :class:`Progress` calls ``progress(t, t_end)`` about a hundred times a run.
"""
from __future__ import annotations

from typing import Any, Callable

import numpy as np

from master.cosim.algorithm import Bus
from master.errors import SimulationError


class Observer:
    """What an execution calls; every method does nothing here."""

    def simulation_started(self, execution: Any) -> None:
        """The units are initialized (``execution.bus`` exists)."""

    def step_complete(self, t: float, k: int) -> None:
        """The system is at ``t`` after ``k`` steps (at t0 and every record point)."""

    def simulation_finished(self, execution: Any) -> None:
        """The run ended (``execution.status`` says how)."""


def non_finite(bus: Bus, t: float, exclude: str | None = None) -> tuple[str, dict[str, Any]] | None:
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


class FiniteCheck(Observer):
    """Raises :class:`SimulationError` (with ``failure`` fields) when an output is
    not finite at a reported step."""

    def __init__(self) -> None:
        self.bus: Bus | None = None

    def simulation_started(self, execution: Any) -> None:
        self.bus = execution.bus

    def step_complete(self, t: float, k: int) -> None:
        bus = self.bus
        if bus.first_non_finite() is not None:
            text, fields = non_finite(bus, t)
            err = SimulationError(text)
            err.failure = fields
            raise err


class Recorder(Observer):
    """Records every output and every external signal into a preallocated array
    of ``n_rows`` rows at the reported steps."""

    def __init__(self, n_rows: int):
        self.n_rows = n_rows
        self.bus: Bus | None = None
        self.data: np.ndarray | None = None
        self.rows = 0

    def simulation_started(self, execution: Any) -> None:
        bus = self.bus = execution.bus
        self.names = bus.output_names + bus.signal_names
        self.units = bus.output_units + [None] * len(bus.signal_names)
        self.n_y = bus.n_y
        self.data = np.full((self.n_rows, len(self.names)), np.nan)
        self.time = np.full(self.n_rows, np.nan)
        self.rows = 0

    def step_complete(self, t: float, k: int) -> None:
        self.record(t)

    def record(self, t: float) -> None:
        i = self.rows
        self.time[i] = t
        row = self.data[i]
        row[:self.n_y] = self.bus.y
        for j, s in enumerate(self.bus.signals):
            row[self.n_y + j] = s.value(t)
        self.rows = i + 1

    def results(self) -> tuple[np.ndarray, np.ndarray]:
        return self.time[:self.rows].copy(), self.data[:self.rows].copy()


class Progress(Observer):
    """Calls ``progress(t, t_end)`` at the reported steps after which another
    ``report_every`` steps have passed (not at t0)."""

    def __init__(self, progress: Callable[[float, float], None], t_end: float, report_every: int, every: int):
        self.progress, self.t_end = progress, t_end
        self.report_every, self.every = report_every, every

    def step_complete(self, t: float, k: int) -> None:
        if k and k % self.report_every < self.every:
            self.progress(t, self.t_end)
