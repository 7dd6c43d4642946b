"""The one interface every model of this project implements.

A *unit* is a piece of the study (the plant, a compensator, an actuator) written as
plain Python, with no FMI in it.  The FMU adapter (:mod:`subpilot.fmi_adapter`) maps
a unit's declared variables onto pythonfmu, and the master's monolithic reference
(``master/reference.py``) integrates the same units' continuous-time form in one
ODE.  So there is exactly one copy of every equation.

Conventions
-----------
* Inputs and outputs are plain sequences of floats, in the order of the class
  attributes ``INPUTS`` and ``OUTPUTS`` (names carry their unit: ``depth_ft``,
  ``pitch_deg``).  Sequences rather than dicts keep the FMU hot path cheap.
* Parameters are keyword arguments of the constructor (with their defaults, the
  one place those are defined), validated there; an invalid value raises
  :class:`ValueError` naming the parameter, the value and what is allowed.
* Each class documents what it exposes next to it: ``VARIABLES`` (every input and
  output -> its description) and ``PARAMETERS`` (every constructor keyword -> its
  description).  The unit of a name is the one its suffix says (``_ft``, ``_deg_s``,
  ... :func:`subpilot.fmi_adapter.unit_of`); ``UNITS_OF`` declares the unit of a
  real name that has no such suffix (``"1"`` for dimensionless).  The FMU of a unit
  (:mod:`subpilot.registry`) takes its variables, descriptions and units from here.
* A parameter that takes one of a few named values (the signal's ``kind``, the
  plant's ``trim_mode``) is a string keyword of the constructor, its names listed
  in ``CHOICES``; its FMU variable is an Integer, the index of the name in that
  list (the model description documents the values and carries the names, see
  :mod:`subpilot.fmi_adapter`), so that hosts without String variables
  (OMSimulator) set it.  ``INTEGER_PARAMETERS`` names the keywords that are counts
  (an Integer FMU variable); every other number is a Real.
* ``FEEDTHROUGH`` maps each output name to the input names it depends on
  *directly* (at the same instant); the master uses it to order Gauss-Seidel
  stepping and to find algebraic loops, and the build writes it into the
  model description's ``ModelStructure`` (``Outputs``; ``InitialUnknowns`` the
  same, or ``INITIAL_FEEDTHROUGH`` where :meth:`Unit.initialize` changes what an
  initial output reads, and the parameters).
* A failure during integration (non-finite state, a state the model cannot
  represent) raises :class:`ModelError` with a message that says what and when.
"""
from __future__ import annotations

import abc
from typing import Any, ClassVar, Mapping, Sequence

import numpy as np


class ModelError(RuntimeError):
    """A unit cannot go on: non-finite or unrepresentable state, invalid input."""


class Unit(abc.ABC):
    """Abstract unit: discrete stepping for co-simulation, continuous form for the
    monolithic reference."""

    #: input names, in the order of the ``inputs`` sequences
    INPUTS: ClassVar[tuple[str, ...]] = ()
    #: output names, in the order returned by :meth:`outputs`
    OUTPUTS: ClassVar[tuple[str, ...]] = ()
    #: output name -> names of the inputs it depends on directly
    FEEDTHROUGH: ClassVar[Mapping[str, tuple[str, ...]]] = {}
    #: input or output name -> description (with the sign convention where one applies)
    VARIABLES: ClassVar[Mapping[str, str]] = {}
    #: constructor keyword -> description
    PARAMETERS: ClassVar[Mapping[str, str]] = {}
    #: name -> unit, for the real variables and parameters whose name has no unit suffix
    UNITS_OF: ClassVar[Mapping[str, str]] = {}
    #: real constructor keyword -> the values it may take (a subpilot.checks.Range): the
    #: constructor checks them, the FMU declares them as min/max
    RANGES: ClassVar[Mapping[str, Any]] = {}
    #: output name -> the inputs its *initial* value (at the end of initialization) depends on,
    #: where :meth:`initialize` makes that differ from FEEDTHROUGH (an actuator's initial angle
    #: is clamped to the limit at the initial speed); the model description's InitialUnknowns
    #: list these (:meth:`initial_feedthrough`)
    INITIAL_FEEDTHROUGH: ClassVar[Mapping[str, tuple[str, ...]]] = {}

    @classmethod
    def initial_feedthrough(cls, output: str) -> tuple[str, ...]:
        """The inputs the initial value of ``output`` depends on."""
        return tuple(cls.INITIAL_FEEDTHROUGH.get(output, cls.FEEDTHROUGH.get(output, ())))
    #: constructor keyword -> the names it may take; its FMU variable is the Integer index of the name
    CHOICES: ClassVar[Mapping[str, tuple[str, ...]]] = {}
    #: constructor keywords that are counts (Integer FMU variables, their RANGES declared as min/max)
    INTEGER_PARAMETERS: ClassVar[tuple[str, ...]] = ()
    #: optional inputs -> their value when nothing drives them: a number, or the name of
    #: a parameter whose value they take (:meth:`default_input`); the FMU marks them
    #: optional in its model description, and the master lets them stay unconnected
    INPUT_DEFAULTS: ClassVar[Mapping[str, Any]] = {}

    def default_input(self, name: str) -> float:
        """The value of the optional input ``name`` when nothing drives it."""
        default = self.INPUT_DEFAULTS[name]
        return float(getattr(self, default) if isinstance(default, str) else default)

    # -- co-simulation form ---------------------------------------------------
    @abc.abstractmethod
    def initialize(self, t0: float, inputs: Sequence[float]) -> None:
        """Set the initial state at time ``t0`` (s) from the parameters (and, where
        documented, the initial inputs)."""

    @abc.abstractmethod
    def outputs(self, t: float, inputs: Sequence[float]) -> list[float]:
        """Outputs at time ``t`` from the current state and the current inputs."""

    @abc.abstractmethod
    def advance(self, t: float, dt: float, inputs: Sequence[float]) -> None:
        """Advance the state from ``t`` to ``t + dt`` (s), inputs held constant
        (zero-order hold).  Deterministic; raises :class:`ModelError` on failure,
        leaving the state as it was before the call."""

    @abc.abstractmethod
    def get_state(self) -> list[float]:
        """Every internal state as a flat list of floats (JSON-serialisable)."""

    @abc.abstractmethod
    def set_state(self, state: Sequence[float]) -> None:
        """Restore a state returned by :meth:`get_state`."""

    # -- continuous-time form (monolithic reference) ----------------------------
    @abc.abstractmethod
    def state_vector(self) -> np.ndarray:
        """The continuous state x (a copy) after :meth:`initialize`."""

    @abc.abstractmethod
    def derivatives(self, t: float, x: np.ndarray, inputs: Sequence[float]) -> np.ndarray:
        """dx/dt at time ``t`` for state ``x`` and the given inputs."""

    @abc.abstractmethod
    def outputs_at(self, t: float, x: np.ndarray, inputs: Sequence[float]) -> list[float]:
        """Outputs for an explicit state ``x`` (same as :meth:`outputs` when ``x`` is
        the current state)."""

    def project(self, t: float, x: np.ndarray, inputs: Sequence[float]) -> np.ndarray:
        """Map an integrated state back onto the admissible set (e.g. an actuator
        clamped at its limit).  Identity by default."""
        return x


class StatelessUnit(Unit):
    """A unit whose outputs are functions of the time and the inputs only (a signal
    source, a switch): no state to get, set or integrate."""

    def get_state(self) -> list[float]:
        return []

    def set_state(self, state: Sequence[float]) -> None:
        if len(state):
            raise ModelError(f"{type(self).__name__}: has no state, got {list(state)!r}")

    def state_vector(self) -> np.ndarray:
        return np.zeros(0)

    def derivatives(self, t: float, x: np.ndarray, inputs: Sequence[float]) -> np.ndarray:
        return np.zeros(0)

    def outputs_at(self, t: float, x: np.ndarray, inputs: Sequence[float]) -> list[float]:
        return self.outputs(t, inputs)
