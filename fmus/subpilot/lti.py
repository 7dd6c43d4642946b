"""Small linear time-invariant (LTI) state-space helpers for the compensators.

The thesis builds its compensators from CSMP blocks (Appendix D): ``LEDLAG(ic, P1,
P2, x) = (1 + P1 s)/(1 + P2 s)``, ``INTGRL`` and gains, in series and in parallel.
This module gives the same building blocks as continuous state-space systems
``x' = A x + B u, y = C x + D u`` and composes them, so that a compensator is
written once, block by block as in the DSL, and used twice:

* by the monolithic reference, in continuous form (:meth:`StateSpace.derivatives`,
  :meth:`StateSpace.output`);
* by co-simulation, through :class:`ZohStepper`: the *exact* zero-order-hold
  discretisation of a step ``h`` (the matrix exponential of the augmented matrix
  ``[[A, B], [0, 0]] h``), cached per step size.  For inputs held over the step it
  is exact at any communication step, however fast the poles (gc22 has one at
  -10 rad/s, a time constant of 0.1 s); there is no explicit Euler anywhere.

The building blocks and their composition are dtype-neutral: given floats they work on
float arrays (``dtype=float``, as always); given a symbol (sympy, the native build's
trace, fmus/native/generate.py) on object arrays, so that the same code gives the
matrices of a compensator as expressions of its parameters.  The float results do not
depend on that: a float array stays a float array and takes the same operations.
"""
from __future__ import annotations

import math

from dataclasses import dataclass
from operator import mul
from typing import Sequence

import numpy as np

# scipy.linalg is imported where a block is composed or discretised, not here: every
# FMU of the package imports this module through the registry, and scipy.linalg's
# import (about 0.2 s) would be paid by the plant's, the actuators' and the signal
# generator's processes too, which never call it.


def _array(value) -> np.ndarray:
    """``np.array(value, dtype=float)``, or an object array when ``value`` holds a
    symbol (something ``float`` cannot convert: the native build's trace)."""
    try:
        return np.array(value, dtype=float)
    except TypeError:
        return np.array(value, dtype=object)


def _zeros(shape, *like: np.ndarray) -> np.ndarray:
    """``np.zeros(shape)`` of the arrays' common dtype (float, or object for symbols)."""
    return np.zeros(shape, dtype=np.result_type(float, *like))


def _matrix(value, shape: tuple[int, int], name: str) -> np.ndarray:
    array = _array(value).reshape(shape)
    if array.dtype == float and not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite, got {array!r}")
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False)
class StateSpace:
    """A continuous LTI system ``x' = A x + B u, y = C x + D u`` (read-only arrays)."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray

    def __post_init__(self) -> None:
        a = _array(self.A)
        d = np.atleast_2d(_array(self.D))
        if a.ndim != 2 or a.shape[0] != a.shape[1]:
            raise ValueError(f"A must be square, got shape {a.shape}")
        n, (p, m) = a.shape[0], d.shape
        object.__setattr__(self, "A", _matrix(a, (n, n), "A"))
        object.__setattr__(self, "B", _matrix(self.B, (n, m), "B"))
        object.__setattr__(self, "C", _matrix(self.C, (p, n), "C"))
        object.__setattr__(self, "D", _matrix(d, (p, m), "D"))

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    @property
    def n_inputs(self) -> int:
        return self.D.shape[1]

    @property
    def n_outputs(self) -> int:
        return self.D.shape[0]

    # -- continuous form ------------------------------------------------------
    def derivatives(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``A x + B u``."""
        return self.A @ x + self.B @ u

    def output(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``C x + D u``."""
        return self.C @ x + self.D @ u

    # -- frequency domain -----------------------------------------------------
    def frequency_response(self, s: complex) -> np.ndarray:
        """The transfer matrix ``C (s I - A)^-1 B + D`` at the complex point ``s``."""
        n = self.n_states
        if n == 0:
            return self.D.astype(complex)
        resolvent = np.linalg.solve(s * np.eye(n) - self.A, self.B.astype(complex))
        return self.C @ resolvent + self.D

    def dc_gain(self) -> np.ndarray:
        """``D - C A^-1 B`` (raises :class:`numpy.linalg.LinAlgError` for a system with
        a free integrator, whose DC gain is infinite)."""
        if self.n_states == 0:
            return self.D.copy()
        return self.D - self.C @ np.linalg.solve(self.A, self.B)

    def high_frequency_gain(self) -> np.ndarray:
        """The direct term ``D``: the gain as ``s -> infinity``."""
        return self.D.copy()

    def scaled(self, output_gain: float) -> "StateSpace":
        """The same system with its outputs multiplied by ``output_gain``."""
        return StateSpace(self.A, self.B, output_gain * self.C, output_gain * self.D)


# -- building blocks -----------------------------------------------------------
def transfer_function(num: Sequence[float], den: Sequence[float]) -> StateSpace:
    """Controllable canonical realisation of the proper SISO transfer function
    ``num(s) / den(s)`` (coefficients in descending powers of ``s``)."""
    num = np.trim_zeros(np.atleast_1d(_array(num)), "f")
    den = np.trim_zeros(np.atleast_1d(_array(den)), "f")
    if den.size == 0:
        raise ValueError("transfer_function: the denominator is zero")
    if num.size > den.size:
        raise ValueError(f"transfer_function: improper, numerator degree {num.size - 1} "
                         f"> denominator degree {den.size - 1}")
    if num.size == 0:
        num = _zeros(1, den)
    num = np.concatenate([_zeros(den.size - num.size, num), num]) / den[0]
    den = den / den[0]
    n = den.size - 1
    d = num[0]
    if n == 0:
        return StateSpace(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), [[d]])
    a = _zeros((n, n), den)
    a[0, :] = -den[1:]
    a[1:, :-1] = np.eye(n - 1)
    b = np.zeros((n, 1))
    b[0, 0] = 1.0
    c = (num[1:] - d * den[1:]).reshape(1, n)
    return StateSpace(a, b, c, [[d]])


def gain(k: float) -> StateSpace:
    """A static gain ``k`` (no state)."""
    return transfer_function([k], [1.0])


def lead_lag(lead_s: float, lag_s: float) -> StateSpace:
    """CSMP ``LEDLAG(0, P1, P2, x)``: ``(1 + P1 s)/(1 + P2 s)``, ``P1 = lead_s``,
    ``P2 = lag_s`` (s); ``P1`` may be negative (a right-half-plane zero)."""
    if not lag_s > 0.0:
        raise ValueError(f"lead_lag: lag_s = {lag_s!r}, must be > 0")
    return transfer_function([lead_s, 1.0], [lag_s, 1.0])


def first_order_lag(time_constant_s: float) -> StateSpace:
    """CSMP ``REALPL(0, P, x)``: ``1/(1 + P s)``."""
    return lead_lag(0.0, time_constant_s)


def integrator() -> StateSpace:
    """CSMP ``INTGRL(0, x)``: ``1/s``."""
    return transfer_function([1.0], [1.0, 0.0])


# -- composition ---------------------------------------------------------------
def series(*systems: StateSpace) -> StateSpace:
    """``systems[0]`` first, its output into ``systems[1]``, and so on (the transfer
    matrix ``G_k ... G_1``)."""
    if not systems:
        raise ValueError("series: no systems")
    total = systems[0]
    for nxt in systems[1:]:
        if nxt.n_inputs != total.n_outputs:
            raise ValueError(f"series: {total.n_outputs} outputs into {nxt.n_inputs} inputs")
        n1, n2 = total.n_states, nxt.n_states
        a = _zeros((n1 + n2, n1 + n2), total.A, total.C, nxt.A, nxt.B)
        a[:n1, :n1] = total.A
        a[n1:, :n1] = nxt.B @ total.C
        a[n1:, n1:] = nxt.A
        b = np.vstack([total.B, nxt.B @ total.D])
        c = np.hstack([nxt.D @ total.C, nxt.C])
        total = StateSpace(a, b, c, nxt.D @ total.D)
    return total


def block_diagonal(*systems: StateSpace) -> StateSpace:
    """Systems side by side: inputs and outputs stacked in order, no coupling."""
    if not systems:
        raise ValueError("block_diagonal: no systems")
    import scipy.linalg
    return StateSpace(scipy.linalg.block_diag(*[s.A for s in systems]),
                      scipy.linalg.block_diag(*[s.B for s in systems]),
                      scipy.linalg.block_diag(*[s.C for s in systems]),
                      scipy.linalg.block_diag(*[s.D for s in systems]))


def parallel(*systems: StateSpace) -> StateSpace:
    """Same input into every system, outputs summed (the transfer matrix
    ``G_1 + G_2 + ...``)."""
    if not systems:
        raise ValueError("parallel: no systems")
    m, p = systems[0].n_inputs, systems[0].n_outputs
    if any(s.n_inputs != m or s.n_outputs != p for s in systems):
        raise ValueError("parallel: systems of different input/output sizes")
    diag = block_diagonal(*systems)
    fan_out = np.vstack([np.eye(m)] * len(systems))
    sum_up = np.hstack([np.eye(p)] * len(systems))
    return StateSpace(diag.A, diag.B @ fan_out, sum_up @ diag.C, sum_up @ diag.D @ fan_out)


def from_transfer_matrix(rows: Sequence[Sequence[StateSpace]]) -> StateSpace:
    """A MIMO system from a matrix of SISO systems: output ``i`` is
    ``sum_j rows[i][j](u_j)`` (non-minimal: every element keeps its own states)."""
    p, m = len(rows), len(rows[0])
    if any(len(row) != m for row in rows):
        raise ValueError("from_transfer_matrix: ragged rows")
    elements = [g for row in rows for g in row]
    if any(g.n_inputs != 1 or g.n_outputs != 1 for g in elements):
        raise ValueError("from_transfer_matrix: elements must be SISO")
    diag = block_diagonal(*elements)
    fan_out = np.zeros((p * m, m))   # element (i, j) reads input j
    sum_up = np.zeros((p, p * m))    # output i sums elements (i, *)
    for i in range(p):
        for j in range(m):
            fan_out[i * m + j, j] = 1.0
            sum_up[i, i * m + j] = 1.0
    return StateSpace(diag.A, diag.B @ fan_out, sum_up @ diag.C, sum_up @ diag.D @ fan_out)


# -- exact zero-order-hold discretisation ----------------------------------------
def zoh_matrices(a: np.ndarray, b: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """``(Ad, Bd)`` with ``x(t + h) = Ad x(t) + Bd u`` for ``u`` held over the step:
    ``expm([[A, B], [0, 0]] h) = [[Ad, Bd], [0, I]]``.  A step far too long for the
    filter overflows (quietly: the non-finite matrices make a non-finite state,
    which the compensator reports as a :class:`subpilot.unit.ModelError`)."""
    import scipy.linalg
    n, m = b.shape
    augmented = np.zeros((n + m, n + m))
    augmented[:n, :n] = a * h
    augmented[:n, n:] = b * h
    with np.errstate(over="ignore", invalid="ignore"):
        phi = scipy.linalg.expm(augmented)
    return np.ascontiguousarray(phi[:n, :n]), np.ascontiguousarray(phi[:n, n:])


def rows(*blocks) -> tuple[tuple[float, ...], ...]:
    """The matrix ``[A | B | ...]`` (blocks side by side) as a tuple of rows of
    Python floats, for :func:`affine`."""
    joined = np.hstack([np.asarray(m, dtype=float) for m in blocks])
    return tuple(tuple(float(v) for v in row) for row in joined)


def affine(ab_rows, x: Sequence[float], u: Sequence[float]) -> list[float]:
    """``A x + B u`` on Python floats, ``ab_rows = rows(A, B)``: for the few
    states of a compensator cheaper than numpy's call overhead."""
    xu = [*x, *u]
    return [sum(map(mul, row, xu)) for row in ab_rows]


def affine_function(ab_rows, n_x: int):
    """``affine(ab_rows, x, u)`` as one straight-line Python function ``f(x, u)``
    (``n_x`` states, the rest of each row multiplies ``u``): the coefficients are
    written into its code (``repr`` of each float, which reads back exactly) and
    exact zeros are left out.  The same products and sums as :func:`affine`, in the
    same order, so the same values (a signed zero aside: a sum starts at its first
    non-zero term, not at 0); it only spares the loop.  For the compensators' hot
    path (tests/test_performance_paths.py holds it to numpy)."""
    if not all(math.isfinite(c) for row in ab_rows for c in row):
        # an overflowed matrix (a step far too long for the filter): keep the
        # generic form, whose non-finite result the caller reports
        return lambda x, u: affine(ab_rows, x, u)
    width = len(ab_rows[0]) if ab_rows else n_x
    xs = [f"x{i}" for i in range(n_x)] + [f"u{j}" for j in range(width - n_x)]
    terms = []
    for row in ab_rows:
        products = [f"{c!r} * {v}" for c, v in zip(row, xs) if c != 0.0]
        terms.append(" + ".join(products) if products else "0.0")
    lines = ["def f(x, u):"]
    if n_x:
        lines.append(f"    {', '.join(xs[:n_x])}, = x")
    if width > n_x:
        lines.append(f"    {', '.join(xs[n_x:])}, = u")
    lines.append(f"    return [{', '.join(terms)}]")
    scope: dict = {}
    exec(compile("\n".join(lines) + "\n", "<subpilot.lti affine>", "exec"), scope)
    return scope["f"]


class ZohStepper:
    """Exact ZOH stepping of a :class:`StateSpace`, matrices cached per step size.

    A co-simulation master uses one or two step sizes (the communication step and
    perhaps a shorter last step), so the cache stays small; it is cleared if it ever
    holds more than ``cache_size`` entries.
    """

    def __init__(self, system: StateSpace, cache_size: int = 32) -> None:
        self.system = system
        self._cache: dict[float, tuple[np.ndarray, np.ndarray]] = {}
        self._rows: dict[float, tuple[tuple[float, ...], ...]] = {}
        self._cache_size = cache_size

    def matrices(self, h: float) -> tuple[np.ndarray, np.ndarray]:
        """``(Ad, Bd)`` for the step ``h`` (s)."""
        pair = self._cache.get(h)
        if pair is None:
            if len(self._cache) >= self._cache_size:
                self._cache.clear()
            pair = zoh_matrices(self.system.A, self.system.B, h)
            self._cache[h] = pair
        return pair

    def step(self, x: np.ndarray, u: np.ndarray, h: float) -> np.ndarray:
        """The state after ``h`` seconds with ``u`` held: ``Ad x + Bd u``."""
        ad, bd = self.matrices(h)
        return ad @ x + bd @ u

    def step_floats(self, x: Sequence[float], u: Sequence[float], h: float) -> list[float]:
        """:meth:`step` on Python floats (lists in, a list out; :func:`affine_function`)."""
        return self.step_function(h)(x, u)

    def step_function(self, h: float):
        """``f(x, u)``: :meth:`step_floats` for the step ``h``, as one function."""
        f = self._rows.get(h)
        if f is None:
            if len(self._rows) >= self._cache_size:
                self._rows.clear()
            ad, bd = self.matrices(h)
            f = self._rows[h] = affine_function(rows(ad, bd), self.system.n_states)
        return f
