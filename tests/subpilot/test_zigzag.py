"""The zig-zag switching unit on a boat whose response is known in closed form."""
from __future__ import annotations

import numpy as np
import pytest

from subpilot.unit import ModelError
from subpilot.zigzag import ZigZag

H = 0.01


def drive(unit: ZigZag, stop_s: float, rate_per_deg: float = 0.1, lag_s: float = 0.0):
    """A boat whose response rate is response_sign * rate * (the command, lagged by a
    first-order ``lag_s``): the heading of a boat turning at a rate proportional to
    its rudder (the lag makes it overshoot the trigger)."""
    t, response, surface = 0.0, 0.0, 0.0
    unit.initialize(0.0, [response])
    rows = []
    for _ in range(int(round(stop_s / H))):
        command, count, finished = unit.outputs(t, [response])
        rows.append((t, response, command, count, finished))
        unit.advance(t, H, [response])
        surface += (command - surface) * (H / lag_s if lag_s else 1.0)
        response += unit.response_sign * rate_per_deg * surface * H
        t += H
    return np.array(rows)


def test_the_surface_reverses_at_each_trigger_and_holds_after_the_last():
    unit = ZigZag(amplitude_deg=20.0, trigger_deg=20.0, execute_time_s=10.0, first_sign=1.0, response_sign=-1.0)
    rows = drive(unit, 200.0)
    t, resp, cmd, count = rows[:, 0], rows[:, 1], rows[:, 2], rows[:, 3]
    assert np.all(cmd[t < 10.0 - 1e-9] == 0.0)
    assert cmd[np.searchsorted(t, 10.0) + 1] == 20.0          # first execute: +20 (port rudder)
    # the response falls at 2 deg/s (20 deg * 0.1): the trigger -20 deg ten seconds later
    first = t[np.argmax(count >= 1)]
    assert first == pytest.approx(20.0, abs=4 * H)   # to a few steps: the switching acts at communication points
    assert np.all(cmd[(t > first + H) & (count == 1)] == -20.0)
    # each later reversal takes 20 s (40 deg at 2 deg/s), the surface then holds
    times = [t[np.argmax(count >= k)] for k in (1, 2, 3, 4)]
    assert np.diff(times) == pytest.approx([20.0, 20.0, 20.0], abs=5 * H)   # plus the switching delay of a few steps
    assert count.max() == 4
    assert np.all(cmd[t > times[3] + 2 * H] == cmd[-1])
    # the response stays within the triggers until the last reversal
    assert np.all(np.abs(resp[t < times[3]]) <= 20.0 + 2 * 0.1 * 20 * H)


def test_finished_once_the_response_peaks_after_the_last_reversal():
    unit = ZigZag(amplitude_deg=10.0, trigger_deg=10.0, execute_time_s=5.0, reversals=2.0)
    rows = drive(unit, 200.0, lag_s=3.0)
    t, resp, count, finished = rows[:, 0], rows[:, 1], rows[:, 3], rows[:, 4]
    last = t[np.argmax(count >= 2)]
    done = t[np.argmax(finished == 1.0)]
    assert finished.max() == 1.0 and done > last
    # by then the response has overshot against the reversed surface and turned: its
    # extreme over the overshoot lies just before (a step or two)
    i0, k = np.searchsorted(t, last), np.searchsorted(t, done)
    against = -np.sign(rows[k, 2]) * unit.response_sign     # the direction the surface no longer drives
    overshoot = resp[i0:k + 1] * against
    assert t[i0 + int(np.argmax(overshoot))] == pytest.approx(done, abs=3 * H)
    assert overshoot.max() > overshoot[0] + 0.1            # it did overshoot


def test_the_mirror_run_mirrors_the_commands():
    a = drive(ZigZag(first_sign=1.0), 120.0)
    b = drive(ZigZag(first_sign=-1.0), 120.0)
    np.testing.assert_array_equal(a[:, 2], -b[:, 2])
    np.testing.assert_allclose(a[:, 1], -b[:, 1], atol=1e-12)


def test_state_round_trip_continues_identically():
    unit = ZigZag()
    drive(unit, 35.0)
    state = unit.get_state()
    other = ZigZag()
    other.set_state(state)
    assert other.get_state() == state
    assert other.outputs(35.0, [0.0]) == unit.outputs(35.0, [0.0])


@pytest.mark.parametrize("kw, match", [({"amplitude_deg": 0.0}, "amplitude_deg"),
                                       ({"amplitude_deg": 40.0}, "amplitude_deg"),
                                       ({"trigger_deg": -1.0}, "trigger_deg"),
                                       ({"first_sign": 0.5}, "first_sign"),
                                       ({"reversals": 2.5}, "reversals")])
def test_invalid_parameters_are_refused(kw, match):
    with pytest.raises(ValueError, match=match):
        ZigZag(**kw)


def test_the_reference_is_refused_with_a_reason():
    with pytest.raises(ModelError, match="no continuous-time form"):
        ZigZag().state_vector()
