"""Model name -> unit class, for everything that builds units without FMI.

The FMU of model ``Name`` (``build/fmus/Name.fmu``) wraps ``UNITS["Name"]`` and its
parameters are that class's constructor keywords, so the monolithic reference
(``master/reference.py``) can build the very same models from a scenario.
"""
from __future__ import annotations

from subpilot.actuator import PlaneActuator, PlaneActuators
from subpilot.compensators import SteadyStateDecoupling, TotalDecoupling
from subpilot.plant import LinearPlant, SixDofPlant
from subpilot.signal_generator import SignalGenerator
from subpilot.unit import Unit

UNITS: dict[str, type[Unit]] = {
    "SubmarinePlant": SixDofPlant,
    "LinearPlant": LinearPlant,
    "SteadyStateDecoupling": SteadyStateDecoupling,
    "TotalDecoupling": TotalDecoupling,
    "PlaneActuator": PlaneActuator,
    "PlaneActuators": PlaneActuators,
    "SignalGenerator": SignalGenerator,
}
