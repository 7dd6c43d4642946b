"""The order of one communication step, as data: a :class:`StepPlan`.

The plan is decided once per run, from the algorithm (Jacobi or Gauss-Seidel),
the coupling (zoh or midpoint hold) and the exchange (propagated or direct), and
it is the only place that order is written.  Three renderers follow it: the plain
loop (:func:`master.cosim.algorithm.run_plan` interprets it op by op), the
generated Python step and the generated C step (:meth:`master.cosim.algorithm.Bus.make_step`,
:class:`master.cosim.codegen.CStep`).

Ops, in order:

* ``Set(port, hold, late)``: copy the unit's sources into its inputs and call
  ``fmi2SetReal``; ``hold`` is ``None`` (the values at the communication point),
  ``"jacobi"`` or ``"gauss-seidel"`` (the midpoint hold of the coming step);
* ``Do(port)``: ``fmi2DoStep(t, h)``;
* ``Get(port, late)``: ``fmi2GetReal`` into the outputs buffer.

``late`` says whether the call is at t + h (else at t): the time an error names.
Before the ops, ``midpoint`` plans begin the hold (the outputs of t and t - h
kept, the signals sampled at t + h/2), and the external signals are sampled at
``signals_at`` (``"t"`` or ``"th"``, t + h).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple, Sequence

ORDERS = ("jacobi", "gauss-seidel")


class Set(NamedTuple):
    port: Any
    hold: str | None
    late: bool


class Do(NamedTuple):
    port: Any


class Get(NamedTuple):
    port: Any
    late: bool


@dataclass(frozen=True)
class StepPlan:
    """One communication step (or the exchange of the initialization) as ops."""

    order: str
    midpoint: bool
    signals_at: str          #: "t" or "th": when the external signals S are sampled
    ops: tuple


def _set(port, hold: str | None, late: bool) -> list:
    return [Set(port, hold, late)] if port.n_in else []


def _get(port, late: bool) -> list:
    return [Get(port, late)] if port.n_out else []


def exchange_ops(propagation: Sequence, repull: Sequence, coupling: str, exchange: str) -> list:
    """The Jacobi exchange at t + h: every output and input consistent at the
    communication point (with the midpoint hold, only the units with direct
    feedthrough get their inputs set: the others get the hold before they step)."""
    ops: list = []
    if exchange == "direct":
        for p in propagation:
            ops += _get(p, True)
        for p in propagation:
            ops += _set(p, None, True)
        return ops
    all_inputs = coupling == "zoh"
    for p in propagation:
        if all_inputs or p.feedthrough:
            ops += _set(p, None, True)
        ops += _get(p, True)
    for p in repull:
        if all_inputs or p.feedthrough:
            ops += _set(p, None, True)
    return ops


def step_plan(order: str, coupling: str, exchange: str, propagation: Sequence, repull: Sequence,
              gauss_seidel: Sequence) -> StepPlan:
    """The plan of one step of ``order`` (see the module doc of
    :mod:`master.cosim.algorithm` for what each order and hold does)."""
    midpoint = coupling == "midpoint"
    ops: list = []
    if order == "jacobi":
        for p in propagation:
            if midpoint:
                ops += _set(p, "jacobi", False)
            ops.append(Do(p))
        ops += exchange_ops(propagation, repull, coupling, exchange)
        return StepPlan(order, midpoint, "th", tuple(ops))
    if order == "gauss-seidel":
        for p in gauss_seidel:
            ops += _set(p, "gauss-seidel" if midpoint else None, False)
            ops.append(Do(p))
            if midpoint and p.feedthrough:
                ops += _set(p, None, True)     # outputs at t + h from inputs at t + h
            ops += _get(p, True)
        return StepPlan(order, midpoint, "th" if midpoint else "t", tuple(ops))
    raise ValueError(f"order must be one of {ORDERS}, got {order!r}")


def exchange_plan(coupling: str, exchange: str, propagation: Sequence, repull: Sequence) -> StepPlan:
    """The exchange alone (the initialization's, at t0: run it with h = 0)."""
    return StepPlan("exchange", False, "th", tuple(exchange_ops(propagation, repull, coupling, exchange)))


#: The midpoint hold's bookkeeping before a step from t, written once, as data; rendered
#: as Python (:func:`master.cosim.codegen.render_hold`: the plain loop's
#: ``Bus.begin_midpoint_step`` and the generated Python step) and as C (the compiled step).
#: Remember the outputs of t (and of t - h) in ``Y0`` (``Ym``); the extrapolation factor
#: ``cx`` is (h/2) / h_previous, the Gauss-Seidel mean's weight ``wx`` 1/2.  Across a jump
#: of an external signal (``js``: in (t - h_previous, t], ``je``: in (t, t + h]) neither
#: the slope nor the mean would mean anything: after one, the hold is y(t) (``cx`` 0);
#: before one, a source already at t + h is not averaged with its post-jump value
#: (``wx`` 0).  On the first step (``hist[0]``: no history) there is no slope yet.
#: Statements: ("move", dst, src) copies all outputs; ("let", target, expr) with expr
#: a text or (test, if true, if false); ("if", test, then, else).
MIDPOINT_HOLD = (
    ("if", "hist[0]",
     (("move", "Ym", "Y0"), ("move", "Y0", "Y"), ("let", "cx", ("js", "0.0", "0.5 * h / hist[1]"))),
     (("move", "Y0", "Y"), ("move", "Ym", "Y"), ("let", "cx", "0.0"), ("let", "hist[0]", "1.0"))),
    ("let", "wx", ("je", "0.0", "0.5")),
    ("let", "hist[1]", "h"),
    ("let", "C[0]", "cx"),
    ("let", "W[0]", "wx"),
)
