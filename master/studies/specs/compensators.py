"""The compensators ``python -m master specs`` can judge, and how one replaces the
compensator unit of a scenario.

A compensator is the unit named ``compensator`` of every closed-loop scenario.
Swapping it replaces the unit and its whole parameter block by the compensator's
own defaults (the scenario's ``K1``, ``K2`` ... belong to the steady-state
decoupling only), plus, for a compensator with time-scheduled parameters, those
times taken from the scenario's order time.
"""
from __future__ import annotations

import copy
import inspect
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any

from master.cosim.system import model_info
from master.errors import UsageError, nearest
from master.scenario.document import Scenario, fmu_dir, from_document
from subpilot.registry import COMPENSATORS, FMUS

#: the unit every closed-loop scenario names its compensator
UNIT = "compensator"
#: the FMU whose inputs and outputs every compensator must have
REFERENCE_MODEL = "SteadyStateDecoupling"
#: the order time of the DSL of the total-decoupling program (``STEP(2.)``, total_decoupling.toml), s:
#: TotalDecoupling's default ramp start (3.5 s) is this long after it
TOTAL_DECOUPLING_DSL_ORDER_TIME_S = 2.0


@dataclass(frozen=True)
class Compensator:
    """One compensator: its name in the tables, its FMU (a model name in the FMU
    folder or a path to a ``.fmu``) and its parameter block (``"= expr"`` over
    the scenario's parameters, for the times scheduled from the order)."""
    name: str
    fmu: str
    parameters: tuple[tuple[str, Any], ...] = ()

    @property
    def fmu_path(self) -> Path:
        return Path(self.fmu) if self.fmu.endswith(".fmu") else fmu_dir() / f"{self.fmu}.fmu"


def _total_decoupling_block() -> tuple[tuple[str, Any], ...]:
    from subpilot.compensators import TotalDecoupling
    ramp_s = inspect.signature(TotalDecoupling).parameters["limit_ramp_start_s"].default
    delay = ramp_s - TOTAL_DECOUPLING_DSL_ORDER_TIME_S
    return (("limit_ramp_start_s", f"= order_time_s + {delay!r}"),)


#: model name -> its parameter block's maker, for a compensator with parameters scheduled
#: from the order time (total decoupling reads its ramp default); the others get an empty block
SCHEDULED_BLOCKS = {"TotalDecoupling": _total_decoupling_block}


def named(name: str) -> Compensator:
    """The compensator of name ``name`` of :data:`subpilot.registry.COMPENSATORS` (the one
    table of the names): its model and its parameter block."""
    model = COMPENSATORS[name]
    block = SCHEDULED_BLOCKS.get(model)
    return Compensator(name, model, block() if block else ())


#: the named compensators: name -> its maker (the names of :data:`subpilot.registry.COMPENSATORS`)
NAMED = {name: partial(named, name) for name in COMPENSATORS}


def resolve_compensator(name: str) -> Compensator:
    """The compensator of ``--compensator NAME``: a name of :data:`NAMED` or a path to
    an FMU with the inputs and outputs of :data:`REFERENCE_MODEL`; raises
    :class:`UsageError` (one line) for anything else."""
    if name in NAMED:
        if COMPENSATORS[name] not in FMUS:
            raise UsageError(f"--compensator {name}: this build has no {COMPENSATORS[name]} "
                             "(fmus/subpilot/registry.py has no row for it)")
        comp = NAMED[name]()
    elif name.endswith(".fmu"):
        path = Path(name).resolve()
        if not path.is_file():
            raise UsageError(f"--compensator {name}: no such FMU file")
        comp = Compensator(name, str(path))
    else:
        raise UsageError(f"--compensator {name!r}: unknown" + nearest(name, NAMED)
                         + f"; allowed: {', '.join(NAMED)} or a path to a .fmu")
    check_interface(comp)
    return comp


def check_interface(comp: Compensator) -> None:
    """The compensator's FMU has every input and output of :data:`REFERENCE_MODEL`
    (its model description is read, nothing runs); :class:`UsageError` naming the
    missing ones."""
    where = f"--compensator {comp.name}"
    if not comp.fmu_path.is_file():
        raise UsageError(f"{where}: {comp.fmu_path} not found (build the FMUs: python build.py)")
    ref_path = fmu_dir() / f"{REFERENCE_MODEL}.fmu"
    if not ref_path.is_file():
        raise UsageError(f"{ref_path} not found (build the FMUs: python build.py)")
    try:
        info = model_info(comp.fmu_path)
    except (ValueError, OSError) as exc:
        raise UsageError(f"{where}: {exc}") from None
    ref = model_info(ref_path)
    missing = [f"input {v}" for v in ref.inputs if v not in info.inputs] + \
              [f"output {v}" for v in ref.outputs if v not in info.outputs]
    if missing:
        raise UsageError(f"{where}: {comp.fmu_path.name} lacks the {REFERENCE_MODEL} interface: missing "
                         + ", ".join(missing))


def swap_compensator(scenario: Scenario, comp: Compensator) -> Scenario:
    """``scenario`` with its compensator unit replaced by ``comp``: its FMU and its
    own parameter block (nothing of the scenario's block is kept); the scenario's
    overrides (``--set compensator.X=...`` included) apply to the new unit."""
    doc = copy.deepcopy(scenario.document)
    units = doc.get("units", {})
    if UNIT not in units:
        raise UsageError(f"{scenario.name}: has no unit named '{UNIT}' to replace")
    units[UNIT] = {"fmu": comp.fmu, "parameters": dict(comp.parameters)}
    return from_document(doc, scenario.path, scenario.overrides)
