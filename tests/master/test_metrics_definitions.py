"""The depth-change metrics on a response with known answers, and their definitions."""
from __future__ import annotations

import math

import numpy as np
import pytest

from master.outputs.metrics import CLOSED_LOOP_KEYS, DEFINITIONS, closed_loop_metrics


def first_order(tau=20.0, change=100.0, order=10.0):
    t = np.arange(0.0, 400.0, 0.01)
    depth = np.where(t < order, 0.0, change * (1.0 - np.exp(-(t - order) / tau)))
    ordered = np.where(t < order, 0.0, change)
    bow = np.where((t > 10.0) & (t < 11.0), -313.0, np.where(t > 11.0, 5.0, 0.0))
    stern = np.zeros_like(t)
    return t, depth, ordered, bow, stern


def test_rise_settling_iae_and_travel_of_a_first_order_response():
    tau, change = 20.0, 100.0
    t, depth, ordered, bow, stern = first_order(tau, change)
    m = closed_loop_metrics(t, depth, ordered, np.zeros_like(t), 0.0, bow, stern, order_time_s=10.0)
    assert m["rise_time_s"] == pytest.approx(tau * math.log(9.0), abs=0.02)
    assert m["settling_time_s"] == pytest.approx(tau * math.log(100.0), abs=0.02)
    assert m["iae_depth_ft_s"] == pytest.approx(change * tau, rel=1e-3)     # integral of change e^(-t/tau)
    assert m["peak_bow_plane_signed_deg"] == -313.0 and m["peak_bow_plane_deg"] == 313.0
    assert m["bow_plane_travel_deg"] == pytest.approx(313.0 + 318.0 + 0.0, abs=1e-9)
    assert m["stern_plane_travel_deg"] == 0.0


def test_every_closed_loop_metric_is_defined():
    assert set(CLOSED_LOOP_KEYS) <= set(DEFINITIONS)
    for key, (window, magnitude, text) in DEFINITIONS.items():
        assert window in ("run", "order", "settled") and isinstance(magnitude, bool) and text
        assert not (magnitude and key.endswith("_signed_deg")), key
