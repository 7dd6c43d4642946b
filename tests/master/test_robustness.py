"""Bad input gets a clear error, faults lose nothing (issue 8).

* :data:`CASES` is the table of ``tests/ROBUSTNESS.md``: every bad input tried,
  run through the command line (in-process through :func:`master.cli.main`, or in a
  subprocess where marked, to show what the user sees; those run two at a time in
  a module fixture) and checked for its exit
  code, a message naming the key or value, and no traceback;
  ``python tests/test_robustness.py`` runs them all and rewrites the table with the
  answers they got.
* Faults: a unit that fails mid-run, a non-finite output, the plant's guards and
  Ctrl-C each leave a complete ``results.csv`` up to that point and a
  ``metrics.json`` saying ``failed`` or ``interrupted`` with the message.
* Nothing half-written; the same run twice gives the same bytes.
* Properties (hypothesis): random scenario documents and ``--set`` values meet the
  validator, the system check, the runner and the command line: an answer, never a
  traceback, never a hang.
"""
from __future__ import annotations

import contextlib
import io
import json
import math
import os
import re
import signal
import subprocess
import sys
import time
import zipfile
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path

import pytest

from tests.helpers import read_terminal, selected, side_by_side

ROOT = Path(__file__).resolve().parents[2]
TABLE = Path(__file__).resolve().parent / "ROBUSTNESS.md"
if str(ROOT) not in sys.path:  # run as a script
    sys.path.insert(0, str(ROOT))


# -- the inputs ---------------------------------------------------------------------------
#: a two-unit system of test FMUs (master.testfmus): an integrator feeding MasterFaulty
TWO_UNITS = """\
name = "{name}"
[parameters]
stop_time_s = 1.0
step_s = 0.01
[simulation]
record_interval_s = 0.01
[units.src]
fmu = "{fmus}/MasterIntegrator.fmu"
start = {{ u = 1.0 }}
[units.bad]
fmu = "{fmu}"
parameters = {{ fail_time_s = {fail}, mode = "{mode}" }}
[connections]
"bad.u" = "src.x"
"""


def two_units(name="two_units", fmu="{fmus}/MasterFaulty.fmu", fail=100.0, mode="error"):
    return TWO_UNITS.format(name=name, fmus="{fmus}", fmu=fmu, fail=fail, mode=mode)


GAINS = """\
[parameters]
stop_time_s = 1.0
step_s = 0.1
[units.a]
fmu = "{{fmus}}/MasterGain.fmu"
[units.b]
fmu = "{{fmus}}/MasterGain.fmu"
{extra}"""

#: the 6-DOF plant alone, its planes held by constant signals
PLANT = """\
[parameters]
speed_kn = {speed}
initial_pitch_deg = {pitch}
weight_error_lb = {weight}
forward_trim_lb = {trim}
stop_time_s = {stop}
step_s = 0.1
[simulation]
record_interval_s = 0.5
[units.plant]
fmu = "SubmarinePlant"
parameters = {{ command_speed_kn = "= speed_kn", initial_pitch_deg = "= initial_pitch_deg", weight_error_lb = "= weight_error_lb", forward_trim_lb = "= forward_trim_lb" }}
[signals."plant.stern_plane_deg"]
kind = "constant"
value = {stern}
[signals."plant.bow_plane_deg"]
kind = "constant"
value = {bow}
[signals."plant.rudder_deg"]
kind = "constant"
value = 0.0
"""
#: pitch passes 85 deg at about t = 5 s; forward speed falls through 0 at about 13.7 s
PITCH_GUARD = PLANT.format(speed=20.0, pitch=80.0, weight=0.0, trim=0.0, stop=10.0, stern=-35.0, bow=35.0)
SPEED_GUARD = PLANT.format(speed=0.2, pitch=60.0, weight=20000.0, trim=-20000.0, stop=20.0, stern=35.0, bow=35.0)

#: the Ctrl-C case: a run of about 30 s, interrupted once it reports progress
LONG = """\
[parameters]
stop_time_s = 20000.0
step_s = 0.01
[simulation]
record_interval_s = 1.0
[units.src]
fmu = "{fmus}/MasterIntegrator.fmu"
start = { u = 1.0 }
[units.g]
fmu = "{fmus}/MasterGain.fmu"
[connections]
"g.u" = "src.x"
"""

DEPTH_CHANGE = (ROOT / "scenarios" / "depth_change.toml").read_text(encoding="utf-8")


def edited(old: str, new: str, text: str = DEPTH_CHANGE) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


@dataclass(frozen=True)
class Case:
    """One bad input: ``args`` follow ``python -m master run``; ``{work}`` is the
    case folder (``files`` are written there, ``{fmus}`` in them is the test FMUs'
    folder).  ``--out {work}/out --no-plots --quiet`` are added unless ``--out`` is given."""

    id: str
    what: str
    args: tuple[str, ...]
    exit: int
    expect: tuple[str, ...]
    files: dict = field(default_factory=dict)
    subprocess: bool = False
    interrupt: bool = False  #: send SIGINT once the run reports progress


def C(id, what, args, exit, expect, files=None, sub=False, interrupt=False):
    return Case(id, what, tuple(args.split()) if isinstance(args, str) else tuple(args), exit,
                tuple(expect), dict(files or {}), sub, interrupt)


CASES: list[Case] = [
    # -- the scenario file --------------------------------------------------------------
    C("malformed_toml", "TOML syntax error", "{work}/s.toml", 2,
      ["s.toml", "malformed TOML", "line 2"], {"s.toml": 'name = "x"\n[parameters\n'}, sub=True),
    C("not_utf8", "a binary file as scenario", "{work}/s.toml", 2, ["s.toml", "cannot read", "utf-8"],
      {"s.toml": b"\xff\xfe\x00garbage"}),
    C("missing_scenario", "a scenario that does not exist", "no_such_scenario", 2,
      ["'no_such_scenario' not found", "shipped scenarios"]),
    C("scenario_name_typo", "a misspelt shipped scenario", "depth_chang", 2, ["did you mean 'depth_change'"]),
    C("scenario_is_folder", "a folder given as scenario", "{work}", 2, ["is a folder"], {"x": ""}),
    C("empty_scenario", "an empty file (no units)", "{work}/s.toml", 2, ["s.toml", "no [units.<name>] tables"],
      {"s.toml": ""}),
    C("unsafe_name", "name = '../escape' (would write outside runs/)", "{work}/s.toml", 2,
      ["s.toml", "name = '../escape'", "a folder name"], {"s.toml": edited('name = "depth_change"', 'name = "../escape"')}),
    # -- unknown keys, at every level -----------------------------------------------------
    C("unknown_top_key", "[signal] for [signals]", "{work}/s.toml", 2,
      ["s.toml", "unknown key 'signal'", "did you mean 'signals'"],
      {"s.toml": DEPTH_CHANGE + '\n[signal."a.b"]\nkind = "constant"\n'}, sub=True),
    C("unknown_simulation_key", "[simulation] algoritm", "{work}/s.toml", 2,
      ["s.toml", "[simulation]", "unknown key 'algoritm'", "did you mean 'algorithm'"],
      {"s.toml": edited('algorithm = "gauss-seidel"', 'algoritm = "gauss-seidel"')}),
    C("unknown_unit_key", "[units.plant] fmuu", "{work}/s.toml", 2,
      ["s.toml", "[units.plant]", "unknown key 'fmuu'", "did you mean 'fmu'"],
      {"s.toml": edited('fmu = "SubmarinePlant"', 'fmuu = "SubmarinePlant"')}),
    C("unknown_signal_key", "step signal with tim_s", "{work}/s.toml", 2,
      ["s.toml", "compensator.ordered_depth_ft", "'tim_s'", "did you mean 'time_s'"],
      {"s.toml": edited('time_s = "= order_time_s"', 'tim_s = "= order_time_s"')}),
    C("unknown_signal_kind", "kind = 'stp'", "{work}/s.toml", 2, ["s.toml", "kind = 'stp'", "did you mean 'step'"],
      {"s.toml": edited('kind = "step"', 'kind = "stp"')}),
    C("unknown_metrics_key", "[metrics] comand_speed_kn", "{work}/s.toml", 2,
      ["s.toml", "[metrics]", "'comand_speed_kn'", "did you mean 'command_speed_kn'"],
      {"s.toml": edited('command_speed_kn = "= speed_kn"\norder_time_s', 'comand_speed_kn = "= speed_kn"\norder_time_s')}),
    C("unknown_fmu_parameter", "[units.compensator.parameters] K3", "{work}/s.toml", 2,
      ["s.toml", "[units.compensator] parameters.K3", "has no variable 'K3'", "did you mean"],
      {"s.toml": edited("K1 = 1.5", "K3 = 1.5")}),
    C("unknown_set_parameter", "--set spead_kn=9", "depth_change --set spead_kn=9", 2,
      ["depth_change.toml", "spead_kn", "did you mean 'speed_kn'"]),
    C("renamed_parameter", "[parameters] sped_kn, the expressions use speed_kn", "{work}/s.toml", 2,
      ["s.toml", "[parameters] 'sped_kn'", "did you mean 'speed_kn'", "command_speed_kn"],
      {"s.toml": edited("\nspeed_kn = 11.0", "\nsped_kn = 11.0")}),
    C("misspelt_expression_name", "command_speed_kn = '= sped_kn'", "{work}/s.toml", 2,
      ["s.toml", "unknown name 'sped_kn'", "did you mean 'speed_kn'"],
      {"s.toml": edited('command_speed_kn = "= speed_kn"', 'command_speed_kn = "= sped_kn"')}),
    C("unknown_set_unit", "--set compensatr.K1=1", "depth_change --set compensatr.K1=1", 2,
      ["depth_change.toml", "'compensatr'", "did you mean 'compensator'"]),
    C("unknown_set_variable", "--set compensator.K9=1", "depth_change --set compensator.K9=1", 2,
      ["--set compensator.K9=1", "has no variable 'K9'", "did you mean"]),
    C("set_without_value", "--set speed_kn (no =)", "depth_change --set speed_kn", 2, ["--set 'speed_kn'", "NAME=VALUE"]),
    C("unknown_option", "--stpe 0.1", "depth_change --stpe 0.1", 2, ["unrecognized arguments: --stpe"]),
    # -- wrong types ------------------------------------------------------------------------
    C("parameter_not_number", "speed_kn = 'fast' in the file", "{work}/s.toml", 2,
      ["s.toml", "speed_kn must be a number, got 'fast'", "allowed"],
      {"s.toml": edited("speed_kn = 11.0", 'speed_kn = "fast"')}),
    C("set_wrong_type", "--set speed_kn=fast", "depth_change --set speed_kn=fast", 2,
      ["--set speed_kn='fast'", "expected a value like 11.0"]),
    C("parameter_is_date", "speed_kn = 1976-06-01", "{work}/s.toml", 2, ["s.toml", "speed_kn must be a number"],
      {"s.toml": edited("speed_kn = 11.0", "speed_kn = 1976-06-01")}),
    C("fmu_real_gets_string", "--set compensator.K1=abc", "depth_change --set compensator.K1=abc", 2,
      ["--set compensator.K1='abc'", "allowed: a finite number (Real)"]),
    C("fmu_boolean_gets_number", "--set compensator.error_limit_on=1", "depth_change --set compensator.error_limit_on=1",
      2, ["compensator.error_limit_on", "allowed: true or false"]),
    C("fmu_string_choice", "--set plant.trim_mode=level", "depth_change --set plant.trim_mode=level", 2,
      ["plant.trim_mode", "'level'", "allowed: neutral, explicit"]),
    C("fmu_string_choice_file", "limit_speed_source = 'actual' in the file", "{work}/s.toml", 2,
      ["s.toml", "compensator.limit_speed_source", "allowed: measured, command"],
      {"s.toml": edited('limit_speed_source = "measured"', 'limit_speed_source = "actual"')}),
    C("set_output", "--set plant.depth_ft=1 (an output)", "depth_change --set plant.depth_ft=1", 2,
      ["'plant.depth_ft' is an output", "cannot be set"]),
    C("connection_not_string", "a connection = 5", "{work}/s.toml", 2, ["s.toml", "[connections]", "got 5"],
      {"s.toml": edited('"compensator.depth_ft" = "plant.depth_ft"', '"compensator.depth_ft" = 5')}),
    C("signal_value_not_number", "constant value = 'zero'", "{work}/s.toml", 2,
      ["s.toml", "compensator.ordered_pitch_deg", "value = 'zero'", "a finite number"],
      {"s.toml": edited("value = 0.0", 'value = "zero"')}),
    # -- out of range ------------------------------------------------------------------------
    C("speed_zero", "--set speed_kn=0", "depth_change --set speed_kn=0", 2,
      ["speed_kn = 0", "above 0 and at most 20 kn"], sub=True),
    C("speed_too_high", "--set speed_kn=25", "depth_change --set speed_kn=25", 2,
      ["speed_kn = 25", "at most 20 kn"]),
    C("fmu_speed_too_high", "--set plant.command_speed_kn=30", "depth_change --set plant.command_speed_kn=30", 2,
      ["command_speed_kn = 30", "at most 20 kn"]),
    C("depth_change_too_big", "--set depth_change_ft=5000", "depth_change --set depth_change_ft=5000", 2,
      ["depth_change_ft = 5000", "within +-1000 ft"]),
    C("ordered_depth_above_surface", "--set depth_change_ft=-500 from 400 ft", "depth_change --set depth_change_ft=-500",
      2, ["ordered depth", "-100.0 ft", "between 0 (the surface) and 2000 ft"]),
    C("initial_depth_negative", "--set initial_depth_ft=-5", "depth_change --set initial_depth_ft=-5", 2,
      ["initial_depth_ft = -5", "between 0 (the surface) and 2000 ft"]),
    C("rudder_too_far", "--set rudder_deg=40", "turn --set rudder_deg=40", 2, ["rudder_deg = 40", "within +-35 deg"]),
    C("weight_error_too_big", "--set weight_error_lb=50000", "out_of_trim --set weight_error_lb=50000", 2,
      ["weight_error_lb = 50000", "within +-20000 lb"]),
    C("initial_pitch_too_big", "--set initial_pitch_deg=89", "initial_pitch --set initial_pitch_deg=89", 2,
      ["initial_pitch_deg = 89", "within +-80 deg"]),
    C("amplitude_too_big", "--set amplitude_deg=40", "forced_planes --set amplitude_deg=40", 2,
      ["amplitude_deg = 40", "within +-35 deg"]),
    C("omega_zero", "--set omega_rad_s=0", "forced_planes --set omega_rad_s=0", 2, ["omega_rad_s = 0", "above 0"]),
    C("omega_undersampled", "--set omega_rad_s=90 at a 0.01 s step", "forced_planes --set omega_rad_s=90", 2,
      ["omega_rad_s = 90", "steps per period", "at least 10"]),
    C("plane_unknown", "--set plane=top", "forced_planes --set plane=top", 2, ["plane = 'top'", "allowed: stern, bow"]),
    C("stop_time_negative", "--set stop_time_s=-1", "depth_change --set stop_time_s=-1", 2,
      ["stop_time_s = -1", "above 0"]),
    C("step_zero", "--set step_s=0", "depth_change --set step_s=0", 2, ["step_s = 0", "above 0"]),
    C("step_negative", "--step -0.01", "depth_change --step -0.01", 2, ["--step = -0.01", "above 0"]),
    C("step_beyond_stop", "--step 10 with stop_time_s=5", "depth_change --set stop_time_s=5 --step 10", 2,
      ["--step = 10", "at most the run length 5 s"]),
    C("step_not_dividing", "--step 0.03 over 400 s", "depth_change --step 0.03", 2,
      ["--step = 0.03", "does not divide the run length 400 s"]),
    C("step_too_small", "--step 1e-9 (4e11 steps)", "depth_change --step 1e-9", 2, ["--step = 1e-09", "at most 1e+08 steps"]),
    C("step_not_number", "--step abc", "depth_change --step abc", 2, ["argument --step: invalid float value: 'abc'"]),
    C("record_interval_zero", "record_interval_s = 0", "{work}/s.toml", 2, ["s.toml", "record_interval_s", "above 0"],
      {"s.toml": edited("record_interval_s = 0.1", "record_interval_s = 0.0")}),
    C("algorithm_typo", "algorithm = 'gauss_seidel'", "{work}/s.toml", 2,
      ["s.toml", "algorithm = 'gauss_seidel'", "did you mean 'gauss-seidel'"],
      {"s.toml": edited('algorithm = "gauss-seidel"', 'algorithm = "gauss_seidel"')}),
    C("algorithm_option", "--algorithm euler", "depth_change --algorithm euler", 2, ["invalid choice: 'euler'"]),
    # -- NaN, inf, expressions ------------------------------------------------------------------
    C("set_nan", "--set speed_kn=nan", "depth_change --set speed_kn=nan", 2, ["speed_kn must be finite, got nan"],
      sub=True),
    C("set_fmu_inf", "--set compensator.K1=inf", "depth_change --set compensator.K1=inf", 2,
      ["--set compensator.K1", "must be finite, got inf"]),
    C("file_nan", "K1 = nan in the file", "{work}/s.toml", 2, ["s.toml", "[units.compensator]", "K1 must be finite"],
      {"s.toml": edited("K1 = 1.5", "K1 = nan")}),
    C("signal_inf", "a signal value = inf", "{work}/s.toml", 2, ["s.toml", "value = inf", "a finite number"],
      {"s.toml": edited("value = 0.0", "value = inf")}),
    C("expression_division_by_zero", "'= speed_kn / 0'", "{work}/s.toml", 2,
      ["s.toml", "cannot evaluate", "speed_kn / 0"],
      {"s.toml": edited('command_speed_kn = "= speed_kn"', 'command_speed_kn = "= speed_kn / 0"')}),
    C("expression_unknown_name", "'= sped_kn'", "{work}/s.toml", 2,
      ["s.toml", "unknown name 'sped_kn'", "did you mean 'speed_kn'"],
      {"s.toml": edited('command_speed_kn = "= speed_kn"', 'command_speed_kn = "= sped_kn"')}),
    C("expression_unsafe", "'= __import__(\"os\")'", "{work}/s.toml", 2, ["s.toml", "is not allowed in expression"],
      {"s.toml": edited('command_speed_kn = "= speed_kn"', "command_speed_kn = \"= __import__('os')\"")}),
    C("expression_huge", "'= 10 ** 10 ** 10'", "{work}/s.toml", 2, ["s.toml", "cannot evaluate", "10 ** 10 ** 10"],
      {"s.toml": edited('command_speed_kn = "= speed_kn"', 'command_speed_kn = "= 10 ** 10 ** 10"')}),
    # -- FMU files ------------------------------------------------------------------------------
    C("fmu_missing", "fmu = a path that does not exist", "{work}/s.toml", 2, ["s.toml", "unit 'bad'", "FMU not found"],
      {"s.toml": two_units(fmu="{work}/gone.fmu")}),
    C("fmu_model_typo", "fmu = 'SubmarinPlant'", "{work}/s.toml", 2,
      ["s.toml", "FMU not found", "did you mean 'SubmarinePlant'"],
      {"s.toml": edited('fmu = "SubmarinePlant"', 'fmu = "SubmarinPlant"')}),
    C("fmu_not_zip", "a text file named .fmu (not an FMU)", "{work}/s.toml", 2,
      ["unit 'bad'", "cannot read the model description", "not a zip file"],
      {"s.toml": two_units(fmu="{work}/notfmu.fmu"), "notfmu.fmu": "this is not an FMU\n"}, sub=True),
    C("fmu_truncated", "an FMU cut short (corrupt zip)", "{work}/s.toml", 2, ["unit 'bad'", "cannot read the model description"],
      {"s.toml": two_units(fmu="{work}/truncated.fmu"), "truncated.fmu": "<truncated MasterFaulty>"}),
    C("fmu_no_model_description", "a zip without modelDescription.xml", "{work}/s.toml", 2,
      ["unit 'bad'", "modelDescription.xml"],
      {"s.toml": two_units(fmu="{work}/nomd.fmu"), "nomd.fmu": "<zip without modelDescription.xml>"}),
    C("fmu_bad_xml", "a model description cut in half", "{work}/s.toml", 2, ["unit 'bad'", "cannot read the model description"],
      {"s.toml": two_units(fmu="{work}/badxml.fmu"), "badxml.fmu": "<MasterFaulty, half its XML>"}),
    C("fmu_no_binary", "an FMU without a binary for this platform", "{work}/s.toml", 2,
      ["unit 'bad'", "has no binary for this platform", "binaries/linux64/MasterFaulty.so"],
      {"s.toml": two_units(fmu="{work}/nobin.fmu"), "nobin.fmu": "<MasterFaulty without binaries>"}),
    C("fmu_binary_will_not_load", "an FMU whose binary is garbage", "{work}/s.toml", 3,
      ["unit 'bad'", "cannot load", "Failed to load shared library"],
      {"s.toml": two_units(fmu="{work}/badbin.fmu"), "badbin.fmu": "<MasterFaulty with a garbage .so>"}),
    # -- the connection graph ----------------------------------------------------------------------
    C("unconnected_input", "an input with no connection, signal or start value", "{work}/s.toml", 2,
      ["s.toml", "input 'a.u' is not connected", "[units.a.start]"], {"s.toml": GAINS.format(extra="")}),
    C("algebraic_loop", "two direct-feedthrough gains in a loop", "{work}/s.toml", 2,
      ["s.toml", "algebraic loop: a.u -> a.y -> b.u -> b.y -> a.u"],
      {"s.toml": GAINS.format(extra='[connections]\n"a.u" = "b.y"\n"b.u" = "a.y"\n')}, sub=True),
    C("connection_unknown_variable", "a connection from b.yy", "{work}/s.toml", 2, ["has no variable 'yy'", "did you mean 'y'"],
      {"s.toml": GAINS.format(extra='[connections]\n"a.u" = "b.yy"\n[units.b.start]\nu = 0.0\n')}),
    C("connection_from_input", "a connection from an input", "{work}/s.toml", 2, ["source is an input"],
      {"s.toml": GAINS.format(extra='[connections]\n"a.u" = "b.u"\n[units.b.start]\nu = 0.0\n')}),
    C("input_fed_twice", "an input connected and driven by a signal", "{work}/s.toml", 2, ["'b.u' is fed twice"],
      {"s.toml": GAINS.format(extra='[connections]\n"b.u" = "a.y"\n[signals."b.u"]\nkind = "constant"\nvalue = 1.0\n'
                                    '[units.a.start]\nu = 0.0\n')}),
    C("start_for_output", "a start value for an output", "{work}/s.toml", 2, ["'a.y' is an output", "start value is for an input"],
      {"s.toml": GAINS.format(extra='[units.a.start]\nu = 0.0\ny = 1.0\n[units.b.start]\nu = 0.0\n')}),
    # -- the output folder ----------------------------------------------------------------------
    C("out_is_file", "--out names a file", "{work}/s.toml --out {work}/taken.txt", 2, ["taken.txt", "is not a folder"],
      {"s.toml": two_units(), "taken.txt": "a file\n"}, sub=True),
    C("out_not_empty", "--out holds a previous run, no --force", "{work}/s.toml --out {work}/old", 2,
      ["old", "not empty", "--force"], {"s.toml": two_units(), "old/metrics.json": "{}\n"}),
    C("out_not_a_run", "--force on a folder that is not a run", "{work}/s.toml --out {work}/mine --force", 2,
      ["mine", "holds no previous run"], {"s.toml": two_units(), "mine/thesis.tex": "keep me\n"}),
    C("out_under_file", "--out inside a file", "{work}/s.toml --out {work}/taken.txt/run", 2, ["cannot create"],
      {"s.toml": two_units(), "taken.txt": "a file\n"}),
    # -- faults during the run: exit 3, partial results, metrics.json says failed --------------------
    C("unit_fails_mid_run", "MasterFaulty returns fmi2Discard from t = 0.5 s", "{work}/s.toml", 3,
      ["unit 'bad'", "fmi2DoStep", "t = 0.49 s", "injected failure"], {"s.toml": two_units(fail=0.5)}, sub=True),
    C("unit_output_nan", "MasterFaulty's output becomes NaN at t = 0.5 s", "{work}/s.toml", 3,
      ["unit 'bad'", "output y is not finite (nan)", "t = 0.5 s"], {"s.toml": two_units(fail=0.5, mode="nan")}),
    C("fmu_rejects_parameter", "--set plant.max_substep_s=-1 (outside the min the FMU declares)",
      "depth_change --set stop_time_s=1 --set plant.max_substep_s=-1", 2,
      ["'plant.max_substep_s' = -1", "allowed: [0, inf)"]),
    C("fmu_refuses_parameter_at_init", "--set plant.max_substep_s=0 (in the declared range; the FMU refuses it)",
      "depth_change --set stop_time_s=1 --set plant.max_substep_s=0", 3,
      ["unit 'plant'", "t = 0 s", "invalid parameter: max_substep_s=0.0"]),
    C("plant_pitch_guard", "pitch driven past 85 deg", "{work}/s.toml", 3,
      ["unit 'plant'", "t = 4.9 s", "pitch_rad is 1.484", "(85.0", "Euler-angle singularity"],
      {"s.toml": PITCH_GUARD}, sub=True),
    C("plant_speed_guard", "forward speed driven below 0", "{work}/s.toml", 3,
      ["unit 'plant'", "u_fps", "forward speed <= 0"], {"s.toml": SPEED_GUARD}),
    C("ctrl_c", "SIGINT (Ctrl-C) in the middle of a run", "{work}/s.toml", 130,
      ["interrupted by the user (Ctrl-C) at t ="], {"s.toml": LONG}, sub=True, interrupt=True),
]


# -- making the inputs ---------------------------------------------------------------------------
def _derived_fmu(source: Path, target: Path, how: str) -> None:
    """A broken copy of a test FMU."""
    with zipfile.ZipFile(source) as z:
        items = [(n, z.read(n)) for n in z.namelist()]
    if how == "truncated":
        target.write_bytes(source.read_bytes()[:3000])
        return
    with zipfile.ZipFile(target, "w") as z:
        for name, data in items:
            if how == "nomd" and name == "modelDescription.xml":
                continue
            if how == "nobin" and name.startswith("binaries/"):
                continue
            if how == "badxml" and name == "modelDescription.xml":
                data = data[:len(data) // 2]
            if how == "badbin" and name.endswith(".so"):
                data = b"garbage"
            z.writestr(name, data)


def prepare(case: Case, work: Path, fmus: Path) -> list[str]:
    """Write the case's files into ``work``; return the full argument list."""
    work.mkdir(parents=True, exist_ok=True)
    for name, content in case.files.items():
        target = work / name
        target.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(content, str) and content.startswith("<") and name.endswith(".fmu"):
            how = {"<truncated": "truncated", "<zip without": "nomd", "<MasterFaulty without": "nobin",
                   "<MasterFaulty, half": "badxml", "<MasterFaulty with a garbage": "badbin"}
            kind = next(v for k, v in how.items() if content.startswith(k))
            _derived_fmu(fmus / "MasterFaulty.fmu", target, kind)
        elif isinstance(content, bytes):
            target.write_bytes(content)
        else:
            target.write_text(content.replace("{fmus}", str(fmus)).replace("{work}", str(work)), encoding="utf-8")
    args = ["run"] + [a.replace("{work}", str(work)) for a in case.args]
    if "--out" not in args:
        args += ["--out", str(work / "out")]
    return args + ["--no-plots", "--quiet"]


def _env() -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT)] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
    return env


def run_in_process(args: list[str]) -> tuple[int, str]:
    from master.cli import main
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(args)
    return code, out.getvalue() + err.getvalue()


def run_subprocess(args: list[str], cwd: Path, timeout: float = 120) -> tuple[int, str]:
    p = subprocess.run([sys.executable, "-m", "master", *args], cwd=cwd, capture_output=True, text=True,
                       env=_env(), timeout=timeout)
    return p.returncode, p.stdout + p.stderr


def run_interrupted(args: list[str], cwd: Path, timeout: float = 120) -> tuple[int, str]:
    """Run with stderr on a terminal (so it reports progress), send SIGINT once it
    has, and collect everything it printed."""
    import pty
    master_fd, slave_fd = pty.openpty()
    args = [a for a in args if a != "--quiet"]
    p = subprocess.Popen([sys.executable, "-m", "master", *args], cwd=cwd, stdout=subprocess.PIPE,
                         stderr=slave_fd, env=_env())
    os.close(slave_fd)
    sent = []   # the SIGINT, once the run has reported progress

    def interrupt(seen: bytes) -> None:
        if not sent and b"t = " in seen:
            p.send_signal(signal.SIGINT)
            sent.append(True)
    try:
        seen, timed_out = read_terminal(p, master_fd, timeout, interrupt)
        if timed_out:
            p.kill()
    finally:
        os.close(master_fd)
    out = p.stdout.read().decode()
    p.wait(timeout=30)
    assert sent, "the run never reported progress"
    return p.returncode, out + seen.decode(errors="replace")


def run_case(case: Case, work: Path, fmus: Path) -> tuple[int, str]:
    args = prepare(case, work, fmus)
    if case.interrupt:
        return run_interrupted(args, work)
    if case.subprocess:
        return run_subprocess(args, work)
    return run_in_process(args)


# -- fixtures ----------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def ready(built_fmus, master_test_fmus):
    """The project's FMUs built, and the test FMUs' folder."""
    return next(iter(master_test_fmus.values())).parent


@pytest.fixture(scope="module")
def subprocess_answers(request, ready, tmp_path_factory) -> dict[str, tuple[int, str, Path]]:
    """The cases run in a subprocess (marked *sub*, ``ctrl_c`` among them), each run
    once, two at a time, in a folder of its own: case id -> (exit code, output, the
    case folder).  For the selected tests only: the table's rows and
    test_ctrl_c_leaves_partial_results_and_interrupted_status (the ``ctrl_c`` row's run)."""
    table = selected(request, "test_bad_input_gets_a_clear_answer")
    wanted = {item.callspec.params["case"].id for item in table}
    if selected(request, "test_ctrl_c_leaves_partial_results_and_interrupted_status"):
        wanted.add("ctrl_c")
    cases = [c for c in CASES if c.subprocess and c.id in wanted]
    root = tmp_path_factory.mktemp("subprocess_cases")
    answers = side_by_side(*(partial(run_case, c, root / c.id, ready) for c in cases))
    return {c.id: (code, output, root / c.id) for c, (code, output) in zip(cases, answers)}


# -- the table -----------------------------------------------------------------------------------
@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_bad_input_gets_a_clear_answer(case, ready, subprocess_answers, tmp_path):
    if case.subprocess:   # run by the fixture, beside another
        code, output, work = subprocess_answers[case.id]
    else:
        work = tmp_path / case.id
        code, output = run_case(case, work, ready)
    assert "Traceback" not in output, output
    assert "run with --debug for the traceback" not in output, output  # no unexpected exception
    assert code == case.exit, output
    for text in case.expect:
        assert text in output, (text, output)
    out = work / "out"
    if case.exit == 2:
        assert not out.exists(), "a rejected run wrote results"
    else:  # a run that started: its results up to the end, and the status with the message
        m = _metrics(out)
        assert m["status"] == {0: "ok", 3: "failed", 130: "interrupted"}[case.exit]
        assert m["message"] and m["message"] in output
        assert (out / "results.csv").read_text(encoding="utf-8").startswith("time [s]")


def test_debug_shows_the_traceback_and_help_the_exit_codes(ready):
    for args in (["--debug", "run", "no_such_scenario"], ["run", "no_such_scenario", "--debug"]):
        code, output = run_in_process(args)
        assert code == 2 and "Traceback" in output and "ScenarioError" in output, output
    code, output = run_in_process(["run", "--help"])
    assert code == 0 and "exit codes: 0 success, 2 usage or scenario error, 3 simulation failure, 130 interrupted" \
        in " ".join(output.split())


def _table_rows(text: str) -> list[list[str]]:
    rows = []
    for line in text.splitlines():
        if line.startswith("| `"):
            rows.append([c.strip() for c in line.strip().strip("|").split(" | ")])
    return rows


def test_robustness_table_lists_exactly_the_cases():
    rows = _table_rows(TABLE.read_text(encoding="utf-8"))
    assert [r[0].strip("`") for r in rows] == [c.id for c in CASES]
    assert [int(r[3]) for r in rows] == [c.exit for c in CASES]
    assert len(CASES) >= 30 and len({c.id for c in CASES}) == len(CASES)


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def write_table(results: dict[str, tuple[int, str]], work: Path) -> str:
    """ROBUSTNESS.md from the answers the cases got."""
    lines = [
        "# Bad inputs tried, and the answers they got",
        "",
        "Every row is a case of `tests/test_robustness.py` (`CASES`), run through",
        "`python -m master run ARGS --out <case>/out --no-plots --quiet`; the test asserts the exit",
        "code, that the answer names the key or value (the *checked* column), and that no traceback",
        "is printed.  Rows marked *sub* run in a subprocess (what a user sees), the others",
        "in-process through `master.cli.main`.  Exit codes: 0 success, 2 usage or scenario error",
        "(nothing is run, nothing written), 3 simulation failure (partial results and",
        "`metrics.json` with `\"status\": \"failed\"` are written), 130 interrupted (the same with",
        "`\"interrupted\"`).  Regenerate with `python tests/test_robustness.py`.",
        "",
        "`<case>` is the case's folder, `<fmus>` the test FMUs' (`master.testfmus`).",
        "The operating envelope the range checks apply is documented in `master/scenario/schema.py`.",
        "",
        "| id | bad input | command (`python -m master run ...`) | exit | answer | checked |",
        "|---|---|---|---|---|---|",
    ]
    for case in CASES:
        code, output = results[case.id]
        case_dir = str(work / case.id)
        answer = next((ln for ln in output.splitlines() if ln.strip().startswith(("error:", "- ", "python -m master")) and
                       "usage:" not in ln), output.strip().splitlines()[0] if output.strip() else "")
        if "system check failed" in answer:  # the problem is on the next line
            rest = output.splitlines()
            answer += " " + rest[rest.index(answer) + 1].strip() if answer in rest else ""
        answer = answer.replace(case_dir, "<case>").replace(str(ROOT) + "/", "").strip()
        answer = re.sub(r"/tmp/\S*?/(robustness_fmus\d*)", "<fmus>", answer)
        answer = re.sub(r"/tmp/master-fmus-\w+/", "<extracted>/", answer)
        if len(answer) > 300:
            answer = answer[:297] + "..."
        command = " ".join(case.args).replace("{work}", "<case>")
        lines.append(f"| `{case.id}` | {_cell(case.what)} | `{_cell(command)}` | {code} | {_cell(answer)} | "
                     f"{_cell('; '.join(case.expect))}{' (sub)' if case.subprocess else ''} |")
    from master.scenario import schema
    lines += ["", "## The envelope the range checks apply (`master/scenario/schema.py`)", "",
              "Named parameters wherever they appear (`[parameters]`, `--set`, an FMU parameter of the",
              "same name):", "", "| name | allowed |", "|---|---|"]
    lines += [f"| {name} | {text} |" for name, (_, _, _, text) in schema.VARIABLE_RANGES.items()]
    lines += [f"| {name} | {', '.join(v)} |" for name, v in schema.PARAMETER_CHOICES.items()]
    lines += [f"| {model}.{var} | {', '.join(v)} |" for (model, var), v in schema.STRING_CHOICES.items()]
    lo, hi = schema.ORDERED_DEPTH_FT
    lines += [f"| initial_depth_ft + depth_change_ft | between {lo:g} (the surface) and {hi:g} ft |",
              f"| (stop - start) / step | a whole number of steps, at most {schema.MAX_STEPS:.0e} |",
              f"| recorded rows | at most {schema.MAX_RECORDED_ROWS:.0e} |",
              f"| a sine signal | at least {schema.MIN_STEPS_PER_PERIOD} steps per period |",
              f"| an expression | at most {schema.MAX_EXPRESSION_LENGTH} characters, arithmetic on numbers |"]
    return "\n".join(lines) + "\n"


# -- faults: partial results, status ----------------------------------------------------------------
def _metrics(out: Path) -> dict:
    return json.loads((out / "metrics.json").read_text(encoding="utf-8"))


def _times(out: Path) -> list[float]:
    lines = (out / "results.csv").read_text(encoding="utf-8").splitlines()
    return [float(line.split(",")[0]) for line in lines[1:]]


@pytest.mark.parametrize("mode, words", [("error", ("fmi2DoStep", "injected failure", "t = 0.49 s")),
                                         ("nan", ("output y is not finite", "t = 0.5 s"))])
def test_failing_unit_leaves_partial_results_and_failed_status(ready, tmp_path, mode, words):
    (tmp_path / "s.toml").write_text(two_units(fail=0.5, mode=mode).replace("{fmus}", str(ready)), encoding="utf-8")
    code, output = run_in_process(["run", str(tmp_path / "s.toml"), "--out", str(tmp_path / "out"), "--no-plots"])
    assert code == 3, output
    m = _metrics(tmp_path / "out")
    assert m["status"] == "failed" and "unit 'bad'" in m["message"] and all(w in m["message"] for w in words)
    assert m["run"]["failure"]["unit"] == "bad"
    times = _times(tmp_path / "out")
    assert len(times) == 50 and times[0] == 0.0 and times[-1] == pytest.approx(0.49)  # every row before it
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".out.")], "staging folder left behind"


def test_unit_failing_at_initialization_is_named(ready, tmp_path):
    """The compensator refuses its parameter at initialization (a value inside the
    range its FMU declares, 0 <= pole, that it refuses all the same: a pole must be
    > 0); the message names it, not the plant that then refuses NaN inputs."""
    code, output = run_in_process(["run", "depth_change", "--set", "stop_time_s=1", "--set",
                                   "compensator.depth_pole_rad_s=0", "--out", str(tmp_path / "out"), "--no-plots"])
    assert code == 3, output
    m = _metrics(tmp_path / "out")
    assert m["status"] == "failed" and m["message"].startswith("unit 'compensator'"), m["message"]
    assert "depth_pole_rad_s" in m["message"] and "t = 0 s" in m["message"]


def test_plant_guard_reaches_the_user_as_a_failed_run(ready, tmp_path):
    (tmp_path / "s.toml").write_text(PITCH_GUARD, encoding="utf-8")
    code, output = run_in_process(["run", str(tmp_path / "s.toml"), "--out", str(tmp_path / "out"), "--no-plots"])
    assert code == 3
    m = _metrics(tmp_path / "out")
    assert m["status"] == "failed" and "Euler-angle singularity" in m["message"]
    times = _times(tmp_path / "out")
    assert 4.0 <= times[-1] <= 5.0      # every 0.5 s record before the singularity
    from master.outputs.files import read_csv
    header, data = read_csv(tmp_path / "out" / "results.csv")
    pitch = data[:, header.index("plant.pitch_deg [deg]")]
    assert math.isfinite(pitch[-1]) and 80.0 < pitch[-1] < 85.0


def test_ctrl_c_leaves_partial_results_and_interrupted_status(subprocess_answers):
    """The ``ctrl_c`` row's run (subprocess_answers): its partial results."""
    code, output, work = subprocess_answers["ctrl_c"]
    assert code == 130, output
    m = _metrics(work / "out")
    assert m["status"] == "interrupted" and "interrupted by the user" in m["message"]
    times = _times(work / "out")
    end = m["run"]["end_time_s"]
    assert 0 < times[-1] <= end < 20000.0
    assert times == pytest.approx([float(i) for i in range(len(times))])  # complete rows, 1 s apart


def test_same_scenario_twice_gives_identical_results_csv(ready, tmp_path):
    """Two processes, side by side, of the same run: the same bytes."""
    outs = []
    answers = side_by_side(*(partial(run_subprocess, ["run", "depth_change", "--set", "stop_time_s=5", "--out",
                                                      str(tmp_path / f"r{i}"), "--no-plots", "--quiet"], tmp_path)
                             for i in range(2)))
    for i, (code, output) in enumerate(answers):
        assert code == 0, output
        outs.append((tmp_path / f"r{i}" / "results.csv").read_bytes())
    assert outs[0] == outs[1] and len(outs[0]) > 1000


# -- nothing half-written --------------------------------------------------------------------------
def test_force_replaces_a_run_folder_whole(ready, tmp_path):
    """A stale file of an earlier run (reference.csv, a plot) does not survive --force."""
    (tmp_path / "s.toml").write_text(two_units().replace("{fmus}", str(ready)), encoding="utf-8")
    out = tmp_path / "out"
    out.mkdir()
    (out / "metrics.json").write_text("{}\n")
    (out / "reference.csv").write_text("stale\n")
    code, output = run_in_process(["run", str(tmp_path / "s.toml"), "--out", str(out), "--force", "--no-plots"])
    assert code == 0, output
    assert sorted(p.name for p in out.iterdir()) == ["metrics.json", "results.csv"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "s.toml"]  # no staging or old folder left
    assert _metrics(out)["status"] == "ok"
    assert (out / "results.csv").stat().st_mode & 0o044  # readable like any file, not mkstemp's 0600


def test_a_failed_write_leaves_the_previous_run_intact(tmp_path, monkeypatch):
    from master.outputs import files as recorder
    out = tmp_path / "out"
    out.mkdir()
    (out / "metrics.json").write_text('{"old": true}\n')
    folder = recorder.RunFolder(out, force=True)
    with pytest.raises(RuntimeError):
        with folder as staging:
            recorder.atomic_write(staging / "results.csv", "time [s]\n0.0\n")
            raise RuntimeError("disk full")
    assert json.loads((out / "metrics.json").read_text()) == {"old": True}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]

    def boom(*a, **k):
        raise OSError("no space left on device")
    monkeypatch.setattr(recorder.os, "fsync", boom)
    with pytest.raises(OSError):
        recorder.atomic_write(out / "metrics.json", "{}")
    assert json.loads((out / "metrics.json").read_text()) == {"old": True}
    assert sorted(p.name for p in out.iterdir()) == ["metrics.json"]  # no temporary file left


def test_metrics_json_is_strict_json(tmp_path):
    from master.outputs.files import write_json
    write_json(tmp_path / "m.json", {"a": float("nan"), "b": [float("inf"), 1.0], "c": {"d": -float("inf")}})
    assert json.loads((tmp_path / "m.json").read_text(), parse_constant=lambda c: pytest.fail(c)) == \
        {"a": None, "b": [None, 1.0], "c": {"d": None}}


def test_string_choices_are_the_models_own():
    """The schema's allowed String values are those the model code accepts."""
    from master.scenario.schema import STRING_CHOICES
    from subpilot.compensators import SteadyStateDecoupling
    from subpilot.plant import TRIM_MODES
    assert STRING_CHOICES[("SubmarinePlant", "trim_mode")] == TRIM_MODES
    for value in STRING_CHOICES[("SteadyStateDecoupling", "limit_speed_source")]:
        SteadyStateDecoupling(limit_speed_source=value)
    with pytest.raises(ValueError):
        SteadyStateDecoupling(limit_speed_source="actual")


def test_ctrl_c_is_a_flag_in_the_main_thread_and_pressing_twice_loses_nothing():
    import threading
    from master.cosim.execution import deferred_sigint
    before = signal.getsignal(signal.SIGINT)
    seen = []

    def worker():
        with deferred_sigint() as flag:
            seen.append((flag.requested, signal.getsignal(signal.SIGINT) is before))
    t = threading.Thread(target=worker)
    t.start()
    t.join()
    assert seen == [(False, True)]
    with deferred_sigint() as flag:
        assert signal.getsignal(signal.SIGINT) is not before
        os.kill(os.getpid(), signal.SIGINT)  # the first Ctrl-C only sets the flag
        time.sleep(0.05)
        assert flag.requested
        os.kill(os.getpid(), signal.SIGINT)  # nor does a second one at once (a user pressing twice)
        time.sleep(0.05)
        flag.requested_at -= 2.0
        flag.escalate = False
        os.kill(os.getpid(), signal.SIGINT)  # nor one while the results are written
        time.sleep(0.05)
        flag.escalate = True
        flag.requested_at -= 2.0
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGINT)  # otherwise a second one, a second later, stops at once
            time.sleep(0.5)
    assert signal.getsignal(signal.SIGINT) is before


# -- properties -------------------------------------------------------------------------------------
from hypothesis import HealthCheck, event, given, settings, strategies as st  # noqa: E402

SCENARIO_PATHS = sorted((ROOT / "scenarios").glob("*.toml"))
_LEAF = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True), st.integers(min_value=-10 ** 40, max_value=10 ** 40),
    st.booleans(), st.text(max_size=12), st.dates(), st.none(),
    st.sampled_from(["= speed_kn", "= 1/0", "= 10 ** 10 ** 10", "=", "= __import__('os')", "= 'a' * 99999999",
                     "= " + "-" * 990 + "1", "= " + "(" * 300 + "1" + ")" * 300, "plant.depth_ft", "compensator.K1", "SubmarinePlant", "gone.fmu", "step",
                     "sine", "gauss-seidel", "zoh", "stern", "neutral", "nan", "1e999", "../x", "\0"]))
_VALUE = st.recursive(_LEAF, lambda inner: st.lists(inner, max_size=3) |
                      st.dictionaries(st.text(max_size=8), inner, max_size=3), max_leaves=6)


def _paths(node, prefix=()):
    yield prefix
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _paths(v, prefix + (i,))


def _mutate(doc, data):
    """Replace, add or delete a few nodes anywhere in a scenario document."""
    for _ in range(data.draw(st.integers(1, 4), label="mutations")):
        paths = list(_paths(doc))
        path = data.draw(st.sampled_from(paths), label="path")
        parent = doc
        for key in path[:-1]:
            parent = parent[key]
        action = data.draw(st.sampled_from(["replace", "add", "delete"]), label="action")
        if not path:
            if action == "add":
                doc[data.draw(st.sampled_from(["signal", "parameter", "unit", "x"]))] = data.draw(_VALUE)
            continue
        key = path[-1]
        if action == "replace":
            parent[key] = data.draw(_VALUE, label="value")
        elif action == "delete":
            del parent[key]
        elif isinstance(parent[key], dict):
            parent[key][data.draw(st.text(min_size=1, max_size=10), label="new key")] = data.draw(_VALUE)
    return doc


def _no_traceback_answer(doc, path, overrides=None):
    """Validation and the system check: a scenario or one of their errors."""
    from master.scenario.schema import ScenarioError
    from master.scenario.document import build_system, from_document
    from master.cosim.system import SystemCheckError
    try:
        sc = from_document(doc, path, overrides)
    except ScenarioError as exc:
        assert str(exc)
        event("rejected by the validator")
        return None
    json.dumps(sc.resolved(), allow_nan=False)  # provenance stays strict JSON
    try:
        build_system(sc)
    except SystemCheckError as exc:
        assert exc.problems
        event("rejected by the system check")
        return None
    event("accepted")
    return sc


@settings(max_examples=500, deadline=2000, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_random_scenario_documents_get_an_answer(ready, data):
    import tomllib
    path = data.draw(st.sampled_from(SCENARIO_PATHS), label="scenario")
    doc = _mutate(tomllib.loads(path.read_text(encoding="utf-8")), data)
    _no_traceback_answer(doc, path)


_SET_KEYS = st.one_of(st.sampled_from(["speed_kn", "depth_change_ft", "initial_depth_ft", "rudder_deg", "stop_time_s",
                                       "step_s", "weight_error_lb", "order_time_s", "compensator.K1",
                                       "compensator.error_limit_on", "plant.trim_mode", "plant.initial_pitch_deg",
                                       "actuators.max_angle_deg", "plant.depth_ft", "plant.stern_plane_deg",
                                       "nounit.x", "plant.", ".x"]),
                      st.text(max_size=12))
_SET_TEXT = st.one_of(st.sampled_from(["nan", "-inf", "1e999", "0", "-1", "9", "1e-300", "true", "'x'", '"neutral"',
                                       "[1, 2]", "{a = 1}", "1976-06-01", "= speed_kn * 2", "= 1/0", "", "fast",
                                       "9\nstop_time_s = 1", "0x10", "1_000"]),
                      st.text(max_size=16), st.floats().map(repr), st.integers().map(str))


@settings(max_examples=500, deadline=2000, suppress_health_check=[HealthCheck.too_slow])
@given(items=st.lists(st.tuples(_SET_KEYS, _SET_TEXT), min_size=1, max_size=3))
def test_random_set_values_get_an_answer(ready, items):
    from master.scenario.schema import ScenarioError
    from master.scenario.document import build_system
    from master.scenario.loader import load_scenario
    from master.cosim.system import SystemCheckError
    try:
        sc = load_scenario("depth_change", [f"{k}={v}" for k, v in items])
    except ScenarioError as exc:
        assert str(exc)
        event("rejected by the validator")
        return
    json.dumps(sc.resolved(), allow_nan=False)
    try:
        build_system(sc)
        event("accepted")
    except SystemCheckError as exc:
        assert exc.problems
        event("rejected by the system check")


_RUN_SETS = st.lists(st.one_of(
    st.tuples(st.just("stop_time_s"), st.floats(-1, 2.0).map(lambda x: round(x, 3))),
    st.tuples(st.just("step_s"), st.sampled_from([0.0, 0.001, 0.01, 0.03, 0.05, 0.1, 0.25, 0.5, 1.0, 3.0])),
    st.tuples(st.just("bad.fail_time_s"), st.floats(allow_nan=True, allow_infinity=True)),
    st.tuples(st.just("bad.mode"), st.sampled_from(["error", "nan", "other"])),
    st.tuples(st.just("src.u"), st.floats(allow_nan=True, allow_infinity=True, width=32)),
), max_size=4)


@settings(max_examples=60, deadline=5000, suppress_health_check=[HealthCheck.too_slow])
@given(sets=_RUN_SETS, algorithm=st.sampled_from([None, "jacobi", "gauss-seidel"]),
       coupling=st.sampled_from([None, "zoh", "midpoint"]))
def test_random_short_runs_end_with_a_status(ready, sets, algorithm, coupling):
    """The runner on random (mostly valid) short runs of test FMUs: a status, the
    rows up to the end or the failure, never an exception, never a hang."""
    import tomllib
    from master.scenario.simulate import run
    from master.scenario.schema import ScenarioError
    doc = tomllib.loads(two_units(fail=0.5).replace("{fmus}", str(ready)))
    sc = _no_traceback_answer(doc, None, {k: v for k, v in sets})
    if sc is None:
        return
    try:
        res = run(sc, algorithm=algorithm, coupling=coupling)
    except ScenarioError:
        return
    event(f"run {res.status}")
    assert res.status in ("ok", "failed"), res.message
    assert res.time.size == 0 or res.time[0] == sc.start_time_s
    if res.status == "ok":
        assert res.time[-1] == pytest.approx(sc.stop_time_s) and res.message == ""
    else:
        assert "unit 'bad'" in res.message or "unit 'src'" in res.message, res.message


_PLAUSIBLE_SETS = st.one_of(
    st.tuples(st.just("speed_kn"), st.floats(-1, 25).map(repr)),
    st.tuples(st.just("depth_change_ft"), st.floats(-200, 200).map(repr)),
    st.tuples(st.just("compensator.K1"), st.floats(allow_nan=True, allow_infinity=True).map(repr)),
    st.tuples(st.just("compensator.error_limit_on"), st.sampled_from(["true", "false", "1", "yes"])),
    st.tuples(st.just("plant.initial_pitch_deg"), st.floats(-90, 90).map(repr)),
    st.tuples(st.just("stop_time_s"), st.sampled_from(["0.1", "0.25", "0.3", "0.5", "0", "-1", "nan"])))


@settings(max_examples=25, deadline=10000, suppress_health_check=[HealthCheck.too_slow])
@given(items=st.lists(st.one_of(_PLAUSIBLE_SETS, st.tuples(_SET_KEYS, _SET_TEXT)), max_size=3))
def test_random_command_lines_exit_with_a_documented_code(ready, items, tmp_path_factory):
    out = tmp_path_factory.mktemp("cli")
    args = ["run", "linear_depth_change", "--set", "stop_time_s=0.5"]
    for k, v in items:
        args += ["--set", f"{k}={v}"]
    code, output = run_in_process(args + ["--out", str(out / "o"), "--force", "--no-plots", "--quiet"])
    event(f"exit {code}")
    assert code in (0, 2, 3), output
    assert "Traceback" not in output and "run with --debug" not in output, output


# -- the table, rewritten -------------------------------------------------------------------------------
if __name__ == "__main__":
    import tempfile
    from master.testfmus import build_test_fmus
    with tempfile.TemporaryDirectory() as tmp:
        fmus = Path(tmp) / "robustness_fmus"
        build_test_fmus(fmus)
        work = Path(tmp) / "cases"
        results = {}
        for case in CASES:
            results[case.id] = run_case(case, work / case.id, fmus)
            print(f"{case.id:32s} exit {results[case.id][0]}", file=sys.__stderr__)
        TABLE.write_text(write_table(results, work), encoding="utf-8")
    sys.stdout.flush()
