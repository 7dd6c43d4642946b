"""How close the native twins come to the Python units on whole scenarios: each scenario run on
the Python FMUs and again with ``--units native`` (every unit on its native twin), compared on
every recorded signal and on the event times its metrics read.

    python fmus/native/agreement.py                      # every shipped scenario
    python fmus/native/agreement.py jammed_stern_plane   # the named ones

prints per scenario the worst agreement max |native - python| / max(1, |python|) over all
signals and times (the tests require <= 1e-9), the signal it occurs on, how many signals are
equal bit for bit, and the largest difference of an event time (s) against the communication
step.  ``tests/subpilot/test_native_units.py`` asserts on the same comparison (:func:`compare`).
"""
from __future__ import annotations

import dataclasses
import sys
from pathlib import Path
from typing import Callable

import numpy as np


def agreement(a, b) -> float:
    """max |a - b| / max(1, |b|)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b) / np.maximum(1.0, np.abs(b)))) if a.size else 0.0


@dataclasses.dataclass
class Comparison:
    """A scenario on Python and on native units: the runs, the worst agreement per signal, the
    difference of each event time (s) and the communication step (s)."""

    python: object
    native: object
    worst: dict[str, float]
    events: dict[str, float]
    step_s: float
    native_units: list[str]

    @property
    def worst_signal(self) -> tuple[str, float]:
        name = max(self.worst, key=self.worst.get)
        return name, self.worst[name]

    @property
    def bit_for_bit(self) -> int:
        return sum(np.array_equal(np.asarray(self.native[n]), np.asarray(self.python[n])) for n in self.worst)


def compare(scenario_of: Callable[[], object]) -> Comparison:
    """Run ``scenario_of()`` (a fresh scenario each call) on the Python units and on native ones."""
    from master.outputs.metrics import scenario_metrics
    from master.scenario.document import fmu_dir
    from master.scenario.simulate import run
    from master.scenario.units import use_units
    python = run(scenario_of())
    scenario = scenario_of()
    choices = use_units(scenario, "native", fmu_dir())
    native = run(scenario)
    worst = {n: agreement(native[n], python[n]) for n in python.names} if native.status == "ok" else {}
    mp, mn = scenario_metrics(python), scenario_metrics(native) if native.status == "ok" else {}
    # an event of the Python run the native run lacks is infinitely far
    events = {k: abs(mn[k] - v) if isinstance(mn.get(k), float) else float("inf") for k, v in mp.items()
              if k.endswith("_s") and isinstance(v, float)}
    return Comparison(python, native, worst, events, scenario.step_s, [c.runs for c in choices])


def main(argv: list[str]) -> int:
    from master.scenario.loader import SCENARIO_DIR, load_scenario
    names = argv or sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))
    print(f"{'scenario':30s} {'worst':>9s}  {'on':38s} {'bit for bit':>11s} {'events (s)':>10s} {'step (s)':>8s}")
    for name in names:
        c = compare(lambda: load_scenario(name, []))
        if c.native.status != "ok" or c.python.status != "ok":
            print(f"{name:30s} failed: {c.python.message or c.native.message}")
            continue
        signal, worst = c.worst_signal
        event = max(c.events.values(), default=0.0)
        print(f"{name:30s} {worst:9.2g}  {signal:38s} {c.bit_for_bit:>5d} of {len(c.worst):<3d} {event:10.2g} "
              f"{c.step_s:8g}")
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
    sys.exit(main(sys.argv[1:]))
