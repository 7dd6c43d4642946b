"""Critical speeds: where a plane's steady effect on depth rate reverses."""
from __future__ import annotations

import pytest

from subpilot.analysis import critical_speed_kn, steady_depth_rate_gain


@pytest.mark.parametrize("plane", ["stern", "bow"])
def test_the_steady_gain_changes_sign_at_the_critical_speed(plane):
    found = critical_speed_kn(plane)
    v = found["speed_kn"]
    assert v is not None
    assert abs(steady_depth_rate_gain(v, plane)) < 1e-6 * max(abs(found["gain_below"]), abs(found["gain_above"]))
    below, above = steady_depth_rate_gain(v - 0.5, plane), steady_depth_rate_gain(v + 0.5, plane)
    assert below * above < 0.0


def test_stern_plane_critical_speed_is_near_4_kn_and_a_dive_plane_dives_above_it():
    """The stern planes' steady effect reverses near 4 kn (the low-speed reversal
    the design must hold across); above it +stern (dive) deepens the boat."""
    v = critical_speed_kn("stern")["speed_kn"]
    assert 3.0 < v < 5.0
    assert steady_depth_rate_gain(11.0, "stern") > 0.0 > steady_depth_rate_gain(2.0, "stern")


def test_bow_plane_reverses_at_a_higher_speed_rising_below_it():
    v = critical_speed_kn("bow")["speed_kn"]
    assert 10.0 < v < 16.0
    assert steady_depth_rate_gain(9.0, "bow") < 0.0          # +bow (rise) rises the boat at 9 kn


def test_unknown_plane_is_refused():
    with pytest.raises(ValueError, match="plane"):
        steady_depth_rate_gain(9.0, "rudder")
