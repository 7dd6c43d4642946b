"""Linear interpolation in two pieces, written once for every unit that interpolates (the
signal generator's piecewise-linear table, the designed compensator's gain schedule).

Two functions rather than one expression so that each keeps its own rounding when the
native build (``fmus/native/generate.py``) traces it into C: ``fraction`` divides, ``blend``
multiplies the fraction by the difference; as one expression sympy would multiply first and
divide last, which rounds differently.
"""
from __future__ import annotations


def fraction(x: float, x0: float, x1: float) -> float:
    """Where ``x`` lies between ``x0`` and ``x1`` (0 at x0, 1 at x1; x1 != x0)."""
    return (x - x0) / (x1 - x0)


def blend(a: float, b: float, f: float) -> float:
    """The value a fraction ``f`` of the way from ``a`` to ``b``."""
    return a + f * (b - a)
