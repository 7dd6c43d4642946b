"""The plant's recovery inputs (command speed, ballast blow), the blown mass as a
state, and the JamRecovery unit (issue 14, item 5)."""
from __future__ import annotations

import math

import pytest

from subpilot import compiled, sixdof_compiled
from subpilot.conversions import fps_to_kn, kn_to_fps
from subpilot.plant import SixDofPlant
from subpilot.recovery import JAMMED, NORMAL, RECOVERING, JamRecovery
from subpilot.unit import ModelError


def _run(plant, inputs, seconds, dt=0.1):
    plant.initialize(0.0, inputs)
    for k in range(int(round(seconds / dt))):
        plant.advance(k * dt, dt, inputs)
    return dict(zip(plant.OUTPUTS, plant.outputs(seconds, inputs)))


def test_default_recovery_inputs_are_the_planes_only_plant_bit_for_bit():
    planes = [5.0, -3.0, 2.0]
    short = _run(SixDofPlant(command_speed_kn=9.0), planes, 30.0)
    full = _run(SixDofPlant(command_speed_kn=9.0), planes + [9.0, 0.0], 30.0)
    assert short == full
    assert SixDofPlant(command_speed_kn=9.0).default_input("speed_command_kn") == 9.0
    assert SixDofPlant().default_input("blow_lb_s") == 0.0


def test_propulsion_stopped_coasts_down_as_the_drag_law_says():
    """u_c = 0 leaves the drag (X'uu + a1) u^2 alone: m_x du/dt = -k u^2, so
    u(t) = u0 / (1 + k u0 t / m_x) (the surge mass with its added mass)."""
    plant = SixDofPlant(command_speed_kn=12.0)
    ahead = _run(SixDofPlant(command_speed_kn=12.0), [0.0, 0.0, 0.0, 12.0, 0.0], 120.0)
    stopped = _run(plant, [0.0, 0.0, 0.0, 0.0, 0.0], 120.0)
    c, ship = plant.model.coef, plant.model.ship
    rate = -ship.k2 * (c.Xuu + c.a1) / (ship.mass - ship.k3 * c.Xudot)
    u0 = kn_to_fps(12.0)
    assert ahead["speed_kn"] == pytest.approx(12.0, abs=1e-6)
    assert stopped["speed_kn"] == pytest.approx(fps_to_kn(u0 / (1.0 + rate * u0 * 120.0)), rel=2e-3)
    assert stopped["speed_kn"] > 0.0                  # coasting, never astern


def test_blow_removes_the_tank_contents_and_the_boat_rises():
    plant = SixDofPlant(command_speed_kn=10.0)
    contents = plant.blowable_lb
    assert contents == pytest.approx(plant.tanks.aux_lb) and contents > 1000.0
    plant.initialize(0.0, [0.0] * 5)
    for k in range(50):                                     # 5 s at 100 lb/s: 500 lb
        plant.advance(0.1 * k, 0.1, [0.0, 0.0, 0.0, 10.0, 100.0])
    assert plant.get_state()[12] == pytest.approx(500.0, rel=1e-12)
    for k in range(50, 400):                                # then at 1000 lb/s: empty at ~9.4 s
        plant.advance(0.1 * k, 0.1, [0.0, 0.0, 0.0, 10.0, 1000.0])
    assert plant.get_state()[12] == contents                # down to its contents, no further
    out = dict(zip(plant.OUTPUTS, plant.outputs(40.0, [0.0] * 5)))
    kept = _run(SixDofPlant(command_speed_kn=10.0), [0.0] * 3, 40.0)
    weight, moment = plant._base_tanks
    assert plant.model.ship.W_t == weight - contents and plant.model.ship.W_m == moment   # x_aux = 0: no moment
    assert out["depth_ft"] < kept["depth_ft"] - 1.0 and out["z_dot_fps"] < 0.0   # light: rising


def test_blown_mass_is_in_the_state_round_trip():
    a = SixDofPlant(command_speed_kn=11.0)
    inputs = [2.0, 1.0, 0.0, 5.0, 300.0]
    a.initialize(0.0, inputs)
    for k in range(20):
        a.advance(0.1 * k, 0.1, inputs)
    saved = a.get_state()
    assert len(saved) == 13 and saved[12] == pytest.approx(600.0)
    b = SixDofPlant(command_speed_kn=11.0)
    b.initialize(0.0, inputs)
    b.set_state(saved)
    for unit in (a, b):
        for k in range(20, 40):
            unit.advance(0.1 * k, 0.1, inputs)
    assert a.get_state() == b.get_state()
    with pytest.raises(ValueError, match="blown_lb"):
        b.set_state(saved[:12] + [-1.0])


@pytest.mark.parametrize("inputs, name", [([0.0, 0.0, 0.0, -1.0, 0.0], "speed_command_kn"),
                                          ([0.0, 0.0, 0.0, 11.0, -5.0], "blow_lb_s")])
def test_negative_recovery_inputs_are_refused(inputs, name):
    plant = SixDofPlant(command_speed_kn=11.0)
    plant.initialize(0.0, inputs)
    with pytest.raises(ModelError, match=name):
        plant.advance(0.0, 0.1, inputs)


def test_compiled_and_python_paths_agree_with_blow_and_speed_command():
    pytest.importorskip("numba")
    ok, why = compiled._numba_usable()
    if not ok:
        pytest.skip(why)
    inputs = [20.0, 30.0, 0.0, 2.0, 800.0]
    fast = SixDofPlant(command_speed_kn=14.0)
    plain = SixDofPlant(command_speed_kn=14.0)
    coef, ship = plain.model.coef, plain.model.ship
    plain.model._path = (coef, ship, sixdof_compiled.derivatives, sixdof_compiled.advance)   # the Python path
    if compiled.backend() != "numba":
        pytest.skip("this process runs the Python path")
    for unit in (fast, plain):
        unit.initialize(0.0, inputs)
        for k in range(300):
            unit.advance(0.1 * k, 0.1, inputs)
    assert fast.get_state()[12] == plain.get_state()[12] == pytest.approx(fast.blowable_lb)
    for a, b in zip(fast.get_state(), plain.get_state()):
        assert a == pytest.approx(b, rel=1e-9, abs=1e-9)
    assert fast.model.ship.u_c == pytest.approx(2.0 * 6080.0 / 3600.0)


def test_continuous_form_integrates_the_blow():
    plant = SixDofPlant(command_speed_kn=11.0)
    plant.initialize(0.0, [0.0] * 5)
    x = plant.state_vector()
    d = plant.derivatives(0.0, x, [0.0, 0.0, 0.0, 11.0, 250.0])
    assert len(x) == 13 and d[12] == 250.0
    x[12] = plant.blowable_lb
    assert plant.derivatives(0.0, x, [0.0, 0.0, 0.0, 11.0, 250.0])[12] == 0.0   # empty


# -- the jam and the recovery -------------------------------------------------------------
def test_jam_recovery_phases_and_outputs():
    unit = JamRecovery(jam_time_s=10.0, jam_deg=20.0, reaction_s=3.0, recovery_bow_deg=35.0,
                       recovery_speed_kn=0.0, recovery_blow_lb_s=500.0, command_speed_kn=15.0)
    inputs = [-4.0, 6.0]
    assert unit.outputs(5.0, inputs) == [-4.0, 6.0, 15.0, 0.0, NORMAL]
    assert unit.outputs(10.0, inputs) == [20.0, 6.0, 15.0, 0.0, JAMMED]
    assert unit.outputs(12.99, inputs) == [20.0, 6.0, 15.0, 0.0, JAMMED]
    assert unit.outputs(13.0, inputs) == [20.0, 35.0, 0.0, 500.0, RECOVERING]
    assert unit.outputs(300.0, inputs) == [20.0, 35.0, 0.0, 500.0, RECOVERING]


def test_jam_without_recovery_stays_jammed():
    unit = JamRecovery(recovery=False, command_speed_kn=9.0)
    assert unit.outputs(500.0, [1.0, 2.0]) == [20.0, 2.0, 9.0, 0.0, JAMMED]
    assert unit.get_state() == [] and len(unit.state_vector()) == 0


@pytest.mark.parametrize("kwargs, name", [({"jam_deg": 40.0}, "jam_deg"), ({"reaction_s": -1.0}, "reaction_s"),
                                          ({"recovery_blow_lb_s": -2.0}, "recovery_blow_lb_s"),
                                          ({"recovery": 1.0}, "recovery")])
def test_jam_recovery_bad_parameters(kwargs, name):
    with pytest.raises(ValueError, match=name):
        JamRecovery(**kwargs)


def test_jam_recovery_refuses_non_finite_inputs():
    with pytest.raises(ModelError, match="not finite"):
        JamRecovery().outputs(1.0, [math.nan, 0.0])
