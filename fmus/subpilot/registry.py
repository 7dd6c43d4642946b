"""The one table of the project's Python FMUs: model name, unit class, description.

The FMU of model ``Name`` (``build/fmus/Name.fmu``) wraps the unit class of its row:
its variables, parameters (the constructor's keywords and defaults), descriptions
and units are that class's declarations (:class:`subpilot.unit.Unit`), and
``build.py`` writes its pythonfmu script from one template.  So adding a model
touches two places: its unit class and its row here.  The monolithic reference
(``master/reference.py``) builds the very same units from a scenario through
:data:`UNITS`.
"""
from __future__ import annotations

from dataclasses import dataclass

from subpilot.actuator import PlaneActuator, PlaneActuators
from subpilot.compensators import SteadyStateDecoupling, TotalDecoupling
from subpilot.designed import DesignedCompensator
from subpilot.plant import LinearPlant, SixDofPlant
from subpilot.recovery import JamRecovery
from subpilot.signal_generator import SignalGenerator
from subpilot.unit import Unit
from subpilot.zigzag import ZigZag


@dataclass(frozen=True)
class FmuRow:
    """One Python FMU: its model name (the FMU's file name and modelIdentifier), the
    unit class it wraps and the description of its model description."""

    name: str
    unit: type[Unit]
    description: str


#: model name -> its row, in build order
FMUS: dict[str, FmuRow] = {row.name: row for row in (
    FmuRow("SubmarinePlant", SixDofPlant,
           "Non-linear 6-DOF submarine (Gertler & Hagen standard equations, Nitsche & Luessow 1976, "
           "Appendix A): planes and rudder in, depth, attitude, speeds and earth-fixed track out"),
    FmuRow("LinearPlant", LinearPlant,
           "Linear vertical-plane submarine model (Nitsche & Luessow 1976, section II.B, constants "
           "A11...B22): stern and bow planes in, depth, pitch, heave and pitch rate out"),
    FmuRow("SteadyStateDecoupling", SteadyStateDecoupling,
           "Steady-state decoupling compensator (Nitsche & Luessow 1976, IV.B): bow plane from the "
           "limited depth error through gc11 = K1 (s+0.4)^2/(s+4)^2, stern plane from the pitch error "
           "through gc22 = K2 (s+0.5)/(s+10); exact discretisation for any step"),
    FmuRow("TotalDecoupling", TotalDecoupling,
           "Total-decoupling compensator designed for 9 kn (Nitsche & Luessow 1976, IV.C): "
           "c11, c12, c21, c22 as printed, time-scheduled depth-error limit"),
    FmuRow("DesignedCompensator", DesignedCompensator,
           "Designed depth-and-pitch compensator (issue 16): LQI gains scheduled over speed (3-20 kn) from the "
           "linearised non-linear plant, depth, pitch and speed measured only (rates estimated), internal "
           "reference generator, commands within the plane schedule, no integrator wind-up"),
    FmuRow("PlaneActuator", PlaneActuator,
           "Plane/rudder actuator: first-order lag (time constant 0.667 s) followed by a position "
           "limit (35 deg, optionally the speed schedule 0.015 rad/ft * LIM(U)), optionally the same limit "
           "on the command before the lag, and an optional rate limit, without wind-up"),
    FmuRow("PlaneActuators", PlaneActuators,
           "Stern plane, bow plane and rudder actuators: each a first-order lag (time constant "
           "0.667 s) followed by a position limit (35 deg; for the planes optionally the speed "
           "schedule 0.015 rad/ft * LIM(U)), optionally the same limit on the command before the lag, "
           "and an optional rate limit, without wind-up"),
    FmuRow("SignalGenerator", SignalGenerator,
           "Signal source: constant, step, pulse, piecewise (hold or linear) or sine, from "
           "parameters; the external inputs of a subpilot scenario as an FMU"),
    FmuRow("ZigZag", ZigZag,
           "Zig-zag (overshoot) manoeuvre switching, ISO 13643 / IMO MSC.137(76): a surface put over at the "
           "first execute and reversed each time the response (heading or pitch) changes by the trigger angle; "
           "in place of the compensator for that surface"),
    FmuRow("JamRecovery", JamRecovery,
           "Stern-plane jam and recovery: the stern planes jam at jam_deg at jam_time_s; after reaction_s the "
           "recovery orders full rise on the bow planes, the command speed to recovery_speed_kn and the ballast "
           "blow; between the actuators and the plant (stern plane), the compensator and the actuators (bow plane)"),
)}

#: the compensators by the name the studies give them (``--compensator NAME`` of ``python -m
#: master specs`` and ``analyze``, ``benchmarks/robustness.py``) -> the model name of their row
COMPENSATORS: dict[str, str] = {"steady_state": "SteadyStateDecoupling", "total_decoupling": "TotalDecoupling",
                                "designed": "DesignedCompensator"}

#: model name -> unit class, for everything that builds units without FMI
UNITS: dict[str, type[Unit]] = {name: row.unit for name, row in FMUS.items()}


def fmu_class(name: str, module: str | None = None) -> type:
    """The pythonfmu slave class of model ``name`` (what its generated script
    defines), made here for tests and tools that need it without building the FMU.
    ``module``: the ``__module__`` it claims (default: this one)."""
    from subpilot.fmi_adapter import UnitSlave
    row = FMUS[name]
    return type(name, (UnitSlave,), {"UNIT": row.unit, "description": row.description,
                                      "__module__": module or __name__})
