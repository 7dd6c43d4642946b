"""Fixed-step integration shared by the plant FMU and the monolithic reference.

Classical fourth-order Runge-Kutta with the inputs held over the step (zero-order
hold, as a co-simulation master holds them between communication points).  The
step [t, t + dt] is split into ``ceil(dt / max_step)`` equal sub-steps, so any
communication step the master chooses is integrated to the same accuracy and the
result depends only on (state, inputs, t, dt): deterministic.

The 6-DOF plant runs this RK4 as :func:`subpilot.sixdof_compiled.advance` (on floats,
so that numba can compile it together with the right-hand side);
tests/test_performance_paths.py holds the two to each other.
"""
from __future__ import annotations

import math
from typing import Callable, Sequence

import numpy as np

Derivatives = Callable[[float, np.ndarray, Sequence[float]], np.ndarray]


def substeps(dt: float, max_step: float) -> int:
    """Number of equal sub-steps of at most ``max_step`` in ``dt`` (tolerant of
    round-off: 0.1 / 0.01 is 10 sub-steps, not 11)."""
    if dt <= 0.0:
        return 0
    return max(1, math.ceil(dt / max_step - 1e-9))


def rk4_step(f: Derivatives, t: float, x: np.ndarray, h: float, u: Sequence[float]) -> np.ndarray:
    """One classical RK4 step of size ``h`` with inputs ``u`` held."""
    k1 = f(t, x, u)
    k2 = f(t + 0.5 * h, x + (0.5 * h) * k1, u)
    k3 = f(t + 0.5 * h, x + (0.5 * h) * k2, u)
    k4 = f(t + h, x + h * k3, u)
    return x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def rk4_advance(f: Derivatives, t: float, x: np.ndarray, dt: float, u: Sequence[float],
                max_step: float) -> np.ndarray:
    """Integrate from ``t`` to ``t + dt`` in equal RK4 sub-steps of at most
    ``max_step``."""
    n = substeps(dt, max_step)
    if n == 0:
        return x
    h = dt / n
    for i in range(n):
        x = rk4_step(f, t + i * h, x, h, u)
    return x
