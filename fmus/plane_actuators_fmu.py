"""FMU adapter: the three actuators with limiter, stern plane, bow plane and rudder
(thesis Appendix D, one REALPL(0.667) each), in one FMU.

Thin: the lag and the limiter are :class:`subpilot.actuator.PlaneActuator`, once per
channel, in :class:`subpilot.actuator.PlaneActuators`.
"""
try:
    from subpilot.fmi_adapter import UnitSlave as Fmi2Slave, hold_namespace  # the loader looks for a Fmi2Slave subclass
    from subpilot.actuator import PlaneActuators as PlaneActuatorsModel
    from subpilot.fmu_docs import ACTUATORS_DOCS, ACTUATORS_PARAMETER_DOCS, parameters_of
except ImportError as exc:  # a host without numpy/scipy: a clear FMI error naming the package, not a crash
    from subpilot.missing import hold_namespace, missing_package_slave

    hold_namespace(globals())
    PlaneActuators = missing_package_slave("PlaneActuators", exc)
else:
    hold_namespace(globals())  # see subpilot.fmi_adapter.hold_namespace

    class PlaneActuators(Fmi2Slave):
        description = ("Stern plane, bow plane and rudder actuators: each a first-order lag (time constant "
                       "0.667 s) followed by a position limit (35 deg; for the planes optionally the speed "
                       "schedule 0.015 rad/ft * LIM(U)) and an optional rate limit, without wind-up")
        UNIT = PlaneActuatorsModel
        VARIABLE_DOCS = ACTUATORS_DOCS
        PARAMETERS = parameters_of(PlaneActuatorsModel, docs=ACTUATORS_PARAMETER_DOCS)
