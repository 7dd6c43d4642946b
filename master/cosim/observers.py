"""Observers of an execution: who records (libcosim's ``observer``).

* :class:`Recorder` copies every output (one numpy copy of the bus) and every
  external signal at the record points into an array allocated before the run.
"""
from __future__ import annotations

import numpy as np

from master.cosim.algorithm import Bus


class Recorder:
    """Observer: records every output and every external signal into a
    preallocated array at multiples of the record interval."""

    def __init__(self, bus: Bus, n_rows: int):
        self.bus = bus
        self.names = bus.output_names + bus.signal_names
        self.units = bus.output_units + [None] * len(bus.signal_names)
        self.n_y = bus.n_y
        self.data = np.full((n_rows, len(self.names)), np.nan)
        self.time = np.full(n_rows, np.nan)
        self.rows = 0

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
