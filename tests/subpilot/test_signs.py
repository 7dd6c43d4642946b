"""Signs that hold: the plants' documented sign conventions against the model code.

The convention (the descriptions of the plants' inputs and outputs,
``subpilot.plant``, shared by the SubmarinePlant and LinearPlant FMUs):

* stern plane delta_s, + deg = dive: trailing edge down, an upward force at the stern
  (Z'ds < 0) and a bow-down moment (M'ds < 0), so the boat pitches bow down and goes
  deeper; - deg = rise;
* bow plane delta_b, + deg = rise (Z'db < 0, M'db > 0);
* rudder delta_r, + deg = turn to port (Y'dr > 0, N'dr < 0, yaw decreasing);
* pitch + = bow up, depth + = down, yaw + = to starboard.

Each is checked by holding one surface in a simulation of the model code itself
(:class:`subpilot.plant.SixDofPlant`, the SubmarinePlant FMU's unit, and
:class:`subpilot.plant.LinearPlant`, the LinearPlant FMU's unit; no FMI), and the
documented texts are checked to say so, so that the words and the physics cannot drift
apart again.  The coefficient inequalities the texts quote (Z'ds < 0 ...) are read
from the texts and checked against ``coefficients.toml``.
"""
from __future__ import annotations

import re

import pytest

from subpilot.coefficients import load_coefficients
from subpilot.plant import PLANE_INPUT_DOCS, PLANT_OUTPUT_DOCS, LinearPlant, SixDofPlant
from subpilot.registry import fmu_class

SPEED_KN = 11.0
HOLD_S = 60.0
STERN, BOW, RUDDER = 0, 1, 2


def hold(cls, surface: int, angle_deg: float, seconds: float = HOLD_S, dt: float = 1.0):
    """A plant of ``cls`` in trim at 11 kn, one surface held at ``angle_deg`` from
    t = 0: its outputs by name at every ``dt`` (the first entry at t = dt)."""
    inputs = [0.0, 0.0, 0.0]
    inputs[surface] = angle_deg
    plant = cls(command_speed_kn=SPEED_KN)
    plant.initialize(0.0, inputs)
    history = []
    for i in range(int(round(seconds / dt))):
        plant.advance(i * dt, dt, inputs)
        history.append(dict(zip(plant.OUTPUTS, plant.outputs((i + 1) * dt, inputs))))
    return history


def series(history, name):
    return [h[name] for h in history]


def decreasing(values):
    return all(b < a for a, b in zip(values, values[1:]))


# -- the model code --------------------------------------------------------------------
#: (pitch deg, depth ft) after +10 deg stern plane held for 60 s at 11 kn
STERN_PLUS_10_AT_60_S = {SixDofPlant: (-19.8, 113.0), LinearPlant: (-22.8, 123.3)}


@pytest.mark.parametrize("cls", [SixDofPlant, LinearPlant], ids=lambda c: c.__name__)
def test_positive_stern_plane_dives_bow_down(cls):
    """+10 deg stern plane held at 11 kn: bow down from the start, and after a brief
    initial rise (the upward force at the stern acts before the bow-down moment has
    turned the boat) the boat goes deep: the 6-DOF plant at -19.8 deg pitch and
    113 ft deeper at 60 s."""
    history = hold(cls, STERN, +10.0)
    pitch, depth = series(history, "pitch_deg"), series(history, "depth_ft")
    assert decreasing([0.0] + pitch)                     # bow down throughout
    assert all(d > 0.0 for d in depth[20:])              # deeper from 20 s on
    assert all(b > a for a, b in zip(depth[10:], depth[11:]))   # and going deeper
    want_pitch, want_depth = STERN_PLUS_10_AT_60_S[cls]
    assert pitch[-1] == pytest.approx(want_pitch, rel=0.03)
    assert depth[-1] == pytest.approx(want_depth, rel=0.03)


@pytest.mark.parametrize("cls", [SixDofPlant, LinearPlant], ids=lambda c: c.__name__)
def test_negative_stern_plane_rises_bow_up(cls):
    history = hold(cls, STERN, -10.0)
    pitch, depth = series(history, "pitch_deg"), series(history, "depth_ft")
    assert all(p > 0.0 for p in pitch)
    want_pitch, want_depth = STERN_PLUS_10_AT_60_S[cls]
    assert pitch[-1] == pytest.approx(-want_pitch, rel=0.03)
    assert depth[-1] == pytest.approx(-want_depth, rel=0.03)


@pytest.mark.parametrize("cls", [SixDofPlant, LinearPlant], ids=lambda c: c.__name__)
@pytest.mark.parametrize("angle_deg", [+10.0, -10.0])
def test_bow_plane_positive_rises_negative_dives(cls, angle_deg):
    """+10 deg bow plane held at 11 kn: shallower at every instant (about 38 ft at
    60 s) and bow up; -10 deg the opposite."""
    history = hold(cls, BOW, angle_deg)
    rise = [-h["depth_ft"] * (angle_deg / 10.0) for h in history]
    bow_up = [h["pitch_deg"] * (angle_deg / 10.0) for h in history]
    assert all(r > 0.0 for r in rise) and rise[-1] > 20.0
    assert all(p > 0.0 for p in bow_up)


def test_positive_rudder_turns_to_port():
    """+10 deg rudder held at 11 kn: the heading decreases (yaw rate negative), the
    boat moves to the west of its initial northward track, and -10 deg mirrors it."""
    port = hold(SixDofPlant, RUDDER, +10.0)
    yaw = series(port, "yaw_deg")
    assert all(y < 0.0 for y in yaw) and decreasing(yaw[3:]) and yaw[-1] < -20.0
    assert all(r < 0.0 for r in series(port, "r_deg_s"))
    assert port[-1]["y_ft"] < 0.0
    starboard = hold(SixDofPlant, RUDDER, -10.0)
    assert starboard[-1]["yaw_deg"] == pytest.approx(-yaw[-1], rel=1e-9)
    assert starboard[-1]["y_ft"] > 0.0


def test_linear_plant_ignores_the_rudder():
    """The linear model is the vertical plane only: rudder_deg is accepted, unused."""
    history = hold(LinearPlant, RUDDER, +10.0)
    assert all(v == 0.0 for h in history for v in (h["depth_ft"], h["pitch_deg"], h["q_deg_s"]))


# -- the documented texts ---------------------------------------------------------------
def _has(text: str, *words: str) -> bool:
    return all(w.lower() in text.lower() for w in words)


def test_stern_plane_text_says_dive_and_bow_down():
    text = PLANE_INPUT_DOCS["stern_plane_deg"]
    assert _has(text, "positive dives", "trailing edge down", "bow-down", "deeper", "negative rises",
                "Z'ds < 0", "M'ds < 0"), text
    assert not re.search(r"bow[- ]up", text, re.I), text


def test_bow_plane_text_says_rise_and_bow_up():
    text = PLANE_INPUT_DOCS["bow_plane_deg"]
    assert _has(text, "positive rises", "bow-up", "negative dives", "Z'db < 0", "M'db > 0"), text
    assert not re.search(r"bow[- ]down", text, re.I), text


def test_rudder_text_says_port():
    text = PLANE_INPUT_DOCS["rudder_deg"]
    assert _has(text, "positive turns the boat to port", "yaw decreasing", "Y'dr > 0", "N'dr < 0",
                "negative to starboard"), text


def test_output_texts_give_the_axes():
    assert _has(PLANT_OUTPUT_DOCS["pitch_deg"], "positive bow up")
    assert _has(PLANT_OUTPUT_DOCS["depth_ft"], "positive down")
    assert _has(PLANT_OUTPUT_DOCS["yaw_deg"], "positive to starboard")
    assert _has(PLANT_OUTPUT_DOCS["z_dot_fps"], "positive sinking")


def test_quoted_coefficient_signs_are_those_of_the_coefficients():
    """Every "X'dy < 0" / "> 0" the input texts quote holds in coefficients.toml."""
    c = load_coefficients()
    quoted = [(m.group(1) + m.group(2), m.group(3))
              for text in PLANE_INPUT_DOCS.values()
              for m in re.finditer(r"\b([XYZKMN])'(d[sbr])\s*([<>])\s*0\b", text)]
    assert {name for name, _ in quoted} == {"Zds", "Mds", "Zdb", "Mdb", "Ydr", "Ndr"}
    for name, op in quoted:
        value = getattr(c, name)
        assert (value < 0.0) if op == "<" else (value > 0.0), f"{name} = {value}, the text says {op} 0"


@pytest.mark.parametrize("name,unit,inputs", [
    ("SubmarinePlant", SixDofPlant, ("stern_plane_deg", "bow_plane_deg", "rudder_deg")),
    ("LinearPlant", LinearPlant, ("stern_plane_deg", "bow_plane_deg")),
])
def test_plant_fmus_describe_their_inputs_with_these_texts(name, unit, inputs):
    """The FMUs whose units are simulated above carry exactly the texts checked above."""
    cls = fmu_class(name)
    assert cls.UNIT is unit
    for variable in inputs:
        assert cls.VARIABLE_DOCS[variable] == PLANE_INPUT_DOCS[variable], variable
    for variable in ("depth_ft", "pitch_deg"):
        assert cls.VARIABLE_DOCS[variable] == PLANT_OUTPUT_DOCS[variable], variable
    if "rudder_deg" not in inputs:
        assert _has(cls.VARIABLE_DOCS["rudder_deg"], "does not use it")
