"""The ModelStructure of every FMU against a probe of the FMU itself.

``Outputs`` and ``InitialUnknowns`` declare which inputs each output depends on
(``subpilot.fmi_adapter.UnitSlave.to_xml``: the unit's ``FEEDTHROUGH``, and for the
initial values also ``INITIAL_FEEDTHROUGH``, the inputs ``initialize`` reads).  A host
that finds no dependency list on an initial unknown takes it to depend on every
input (FMI 2.0) and may see an algebraic loop that is not there (OMSimulator did).

The probe, at several operating points of each unit (parameters and inputs), moves
one input at a time by 1e-3 of its size (at least 1e-3):

* initial values: two fresh instances, initialized with and without the move, their
  outputs at the end of initialization compared;
* outputs: one instance, initialized and stepped once (0.05 s), its outputs read
  before and after the input is moved (no step between).

An output whose value moves with an input must list it; an input it lists must move
it at one of the points at least.  The points are interior (no limiter in force) but
where a dependency exists only through a limit: the error limiter LIM(U) of the
steady-state decoupling (the bow plane reads the speed only when the depth error is
limited) and the actuators' initial angle clamped to the speed schedule.
"""
from __future__ import annotations

import math

import pytest
from fmpy import read_model_description

from tests.subpilot.test_fmus import ALL_FMUS, _free, _inputs, _open
from subpilot.registry import UNITS

STEP_S = 0.05
#: relative change of a probed input (at least this, absolute)
MOVE = 1e-3
#: an output "moves" when it changes by more than this relative to its size (at least 1)
MOVED = 1e-12


def _twin(name: str) -> str:
    return name.removesuffix("Native")


def _points(name: str) -> list[tuple[dict, list[float]]]:
    """(parameters, inputs) of the operating points probed for FMU ``name``."""
    twin = _twin(name)
    cls = UNITS[twin]
    points = [({}, _inputs(twin, t)) for t in (0.5, 3.0, 8.0)]
    if twin == "SteadyStateDecoupling":   # a depth error beyond LIM(U): the bow plane reads the speed
        points.append(({}, [150.0, 0.0, 10.0, 0.5, 18.0]))
    if twin == "PlaneActuator":           # the initial angle clamped to the schedule at 30 ft/s (8.3 deg)
        points.append(({"speed_schedule_on": True, "initial_angle_deg": 30.0}, [0.0, 30.0]))
    if twin == "PlaneActuators":
        points.append(({"speed_schedule_on": True, "initial_stern_plane_deg": 30.0,
                        "initial_bow_plane_deg": -30.0, "initial_rudder_deg": 0.0}, [0.0, 0.0, 0.0, 30.0]))
    assert all(len(u) == len(cls.INPUTS) for _, u in points)
    return points


def _moved(a: list[float], b: list[float]) -> list[bool]:
    return [abs(x - y) > MOVED * max(1.0, abs(x)) for x, y in zip(a, b)]


def _declared(path, structure: str) -> dict[str, set[str]]:
    """output -> the inputs its ``structure`` (outputs, initialUnknowns) entry lists."""
    md = read_model_description(str(path))
    inputs = {v.name for v in md.modelVariables if v.causality == "input"}
    return {u.variable.name: {d.name for d in u.dependencies} & inputs for u in getattr(md, structure)}


def _initial_outputs(path, name, params, inputs) -> list[float]:
    cls = UNITS[_twin(name)]
    md, vars_, slave = _open(path, name, params=params, inputs=dict(zip(cls.INPUTS, inputs)))
    try:
        return slave.getReal([vars_[o].valueReference for o in cls.OUTPUTS])
    finally:
        slave.terminate()
        _free(slave)


def _probe_initial(path, name) -> dict[str, set[str]]:
    cls = UNITS[_twin(name)]
    seen = {o: set() for o in cls.OUTPUTS}
    for params, u in _points(name):
        base = _initial_outputs(path, name, params, u)
        for i, inp in enumerate(cls.INPUTS):
            moved = list(u)
            moved[i] += MOVE * max(1.0, abs(u[i]))
            for o, m in zip(cls.OUTPUTS, _moved(base, _initial_outputs(path, name, params, moved))):
                if m:
                    seen[o].add(inp)
    return seen


def _probe_outputs(path, name) -> dict[str, set[str]]:
    cls = UNITS[_twin(name)]
    seen = {o: set() for o in cls.OUTPUTS}
    for params, u in _points(name):
        md, vars_, slave = _open(path, name, params=params, inputs=dict(zip(cls.INPUTS, u)))
        try:
            slave.doStep(0.0, STEP_S)
            in_vrs = [vars_[i].valueReference for i in cls.INPUTS]
            out_vrs = [vars_[o].valueReference for o in cls.OUTPUTS]
            base = slave.getReal(out_vrs)
            for i, inp in enumerate(cls.INPUTS):
                slave.setReal([in_vrs[i]], [u[i] + MOVE * max(1.0, abs(u[i]))])
                for o, m in zip(cls.OUTPUTS, _moved(base, slave.getReal(out_vrs))):
                    if m:
                        seen[o].add(inp)
                slave.setReal([in_vrs[i]], [u[i]])
                assert not any(_moved(base, slave.getReal(out_vrs))), (name, inp)
        finally:
            slave.terminate()
            _free(slave)
    return seen


@pytest.mark.parametrize("name", ALL_FMUS)
def test_initial_unknowns_list_exactly_the_inputs_that_move_them(built_fmus, name):
    path = built_fmus / f"{name}.fmu"
    assert _declared(path, "initialUnknowns") == _probe_initial(path, name)


@pytest.mark.parametrize("name", ALL_FMUS)
def test_outputs_list_exactly_the_inputs_that_move_them(built_fmus, name):
    path = built_fmus / f"{name}.fmu"
    assert _declared(path, "outputs") == _probe_outputs(path, name)


@pytest.mark.parametrize("name", ALL_FMUS)
def test_initial_unknowns_depend_on_inputs_and_parameters_only(built_fmus, name):
    """FMI 2.0 (2.2.8): an initial unknown's dependencies are inputs and variables with
    initial="exact" (every parameter of ours); none is left without a list."""
    md = read_model_description(str(built_fmus / f"{name}.fmu"))
    parameters = {v.name for v in md.modelVariables if v.causality == "parameter"}
    assert all(v.initial == "exact" for v in md.modelVariables if v.causality == "parameter")
    inputs = {v.name for v in md.modelVariables if v.causality == "input"}
    outputs = {v.name for v in md.modelVariables if v.causality == "output"}
    assert {u.variable.name for u in md.initialUnknowns} == outputs
    for u in md.initialUnknowns:
        assert u.dependencies is not None
        names = {d.name for d in u.dependencies}
        assert names <= inputs | parameters and parameters <= names, u.variable.name
