"""What a valid scenario is: the keys of each table, the type, unit and range of
every named parameter, the values an FMU variable accepts, and the limits of a run.

:mod:`master.scenario` reads a file and applies these checks before anything runs;
a violation is a :class:`ScenarioError` (exit code 2) whose message names the file
(or ``--set``), the key, the value and what is allowed, and for an unknown key the
nearest valid one.

The operating envelope (named parameters, wherever they appear: ``[parameters]``,
``--set``, or an FMU parameter of the same name)

=====================  ========================  ===============================================
name                   allowed                   why
=====================  ========================  ===============================================
``speed_kn``           0 < v <= 20 kn            ahead motion; LIM(U), the error limiter of the
                                                 steady-state decoupling, is defined up to 20 kn
``command_speed_kn``   0 < v <= 20 kn            the same speed as an FMU parameter
``depth_change_ft``    -1000 <= v <= 1000 ft     the operating envelope: at most 1000 ft up or down
``initial_depth_ft``   0 <= v <= 2000 ft         depth is positive down from the surface (0); the
                                                 model has no free surface: the physical scenarios
                                                 start deeply submerged at 400 ft, the ``_thesis``
                                                 twins at 0, the thesis's start
ordered depth          0 <= v <= 2000 ft         ``initial_depth_ft + depth_change_ft``: never above
                                                 the surface, never below 2000 ft
``rudder_deg``         -35 <= v <= 35 deg        the rudder's travel (Appendix D)
``rudder_duration_s``  v >= 0 s
``weight_error_lb``    -20000 <= v <= 20000 lb   0.1 % of the 2.0e7 lb displacement: the size of
``forward_trim_lb``    -20000 <= v <= 20000 lb   the neutral-trim tank loads over 0-20 kn (the thesis
                                                 studies 1000 lb)
``initial_pitch_deg``  -80 <= v <= 80 deg        the Euler angles are singular at 90 deg (the plant
                                                 itself refuses ``|pitch| >= 85`` deg)
``amplitude_deg``      -35 <= v <= 35 deg        a plane's travel
``omega_rad_s``        0 < v <= 100 rad/s        and at least 10 communication steps per period
``max_angle_deg``      0 < v <= 35 deg           an actuator's position limit: the planes' travel
``initial_angle_deg``  -35 <= v <= 35 deg
``order_time_s``       0 <= v <= 1e6 s
``stop_time_s``        0 < v <= 1e6 s            and after ``start_time_s``
``step_s``             0 < v <= 1000 s           at most the run length, a whole number of steps
                                                 per run (so the run ends at the stop time), and
                                                 at most 1e8 steps
``plane``              ``stern`` or ``bow``
=====================  ========================  ===============================================

Values: a number is an int or a float, never a bool, always finite; TOML dates and
times are not scenario values.  ``[simulation] record_interval_s`` is > 0 and gives at
most 1e6 recorded rows.

FMU variables given as ``[units.<name>.parameters]``, ``start`` or ``--set
<instance>.<variable>=VALUE`` are checked against the FMU's model description
(:func:`fmu_value_problems`): the variable exists (else the nearest one is named),
is a parameter (or an input, for a start value), and the value has its type -- a
Real is a finite number, an Integer an integer, or one of the names the model
description gives its values (the signal's ``kind``, the plant's ``trim_mode``,
:data:`STRING_CHOICES`), a Boolean ``true``/``false``, a String a string.
"""
from __future__ import annotations

import datetime
import math
import zipfile
from typing import Any, Iterable, Mapping, Sequence

from master.errors import nearest


class ScenarioError(ValueError):
    """A scenario file or an override is invalid (exit code 2)."""


# -- the tables and their keys ------------------------------------------------------------
TOP_KEYS = ("name", "kind", "description", "parameters", "simulation", "units", "connections", "signals",
            "metrics")
#: what a scenario is (its ``kind``): what the console summary of a run shows
SCENARIO_KINDS = ("depth_change", "turn", "out_of_trim", "open_loop", "turning_circle", "zigzag",
                  "jammed_stern_plane")
SIMULATION_KEYS = ("algorithm", "coupling", "record_interval_s", "order", "start_time_s", "stop_when")
UNIT_KEYS = ("fmu", "parameters", "start")
METRIC_SIGNAL_KEYS = ("depth", "ordered_depth", "pitch", "ordered_pitch", "bow_plane", "stern_plane",
                      "speed", "yaw", "roll", "response", "depth_rate")  #: each names a recorded signal 'unit.variable'
#: the zig-zag's settings in [metrics]: numbers, and the name its overshoots take
ZIGZAG_KEYS = ("trigger_deg", "first_sign", "execute_time_s", "response_name")
METRIC_KEYS = ("kind",) + METRIC_SIGNAL_KEYS + ("command_speed_kn", "order_time_s", "plants", "x", "y") \
    + ZIGZAG_KEYS
#: closed_loop, open_loop (the thesis's runs), turning_circle and zigzag (the standard
#: manoeuvres: master.outputs.manoeuvres)
METRIC_KINDS = ("closed_loop", "open_loop", "turning_circle", "zigzag", "jammed_stern_plane")
ALGORITHMS = ("jacobi", "gauss-seidel")
COUPLINGS = ("midpoint", "zoh")  #: how inputs are held over a step (master.cosim.algorithm)
EXCHANGES = ("propagated", "direct")  #: how the Jacobi exchange is made (master.cosim.plan)
STEPS = ("plain", "python", "native")  #: how a step runs (master.cosim.algorithm.STEPS)

# -- the envelope -------------------------------------------------------------------------
#: name -> (low, high, inclusive-low, text); checked wherever the parameter appears
PARAMETER_RANGES: dict[str, tuple[float, float, bool, str]] = {
    "speed_kn": (0.0, 20.0, False, "above 0 and at most 20 kn (where the error limiter is defined)"),
    "depth_change_ft": (-1000.0, 1000.0, True, "within +-1000 ft (the operating envelope)"),
    "initial_depth_ft": (0.0, 2000.0, True, "between 0 (the surface) and 2000 ft"),
    "rudder_deg": (-35.0, 35.0, True, "within +-35 deg (the rudder's travel)"),
    "rudder_duration_s": (0.0, 1.0e6, True, "between 0 and 1e6 s"),
    "weight_error_lb": (-20000.0, 20000.0, True, "within +-20000 lb (0.1 % of the displacement)"),
    "forward_trim_lb": (-20000.0, 20000.0, True, "within +-20000 lb (0.1 % of the displacement)"),
    "initial_pitch_deg": (-80.0, 80.0, True, "within +-80 deg (Euler angles are singular at 90)"),
    "amplitude_deg": (-35.0, 35.0, True, "within +-35 deg (a plane's travel)"),
    "omega_rad_s": (0.0, 100.0, False, "above 0 and at most 100 rad/s"),
    "order_time_s": (0.0, 1.0e6, True, "between 0 and 1e6 s"),
    "stop_time_s": (0.0, 1.0e6, False, "above 0 and at most 1e6 s"),
    "step_s": (0.0, 1.0e3, False, "above 0 and at most 1000 s"),
}
PARAMETER_CHOICES: dict[str, tuple[str, ...]] = {"plane": ("stern", "bow")}

#: FMU variables with the study's meaning: ranges by variable name (any model)
VARIABLE_RANGES: dict[str, tuple[float, float, bool, str]] = {
    **PARAMETER_RANGES,
    "command_speed_kn": PARAMETER_RANGES["speed_kn"],
    "max_angle_deg": (0.0, 35.0, False, "above 0 and at most 35 deg (the planes' travel)"),
    "initial_angle_deg": (-35.0, 35.0, True, "within +-35 deg (the planes' travel)"),
}

#: (model name, variable) -> its allowed names, as the models define them (subpilot.plant.TRIM_MODES;
#: subpilot.compensators.LIMIT_SPEED_SOURCES); their FMUs take the Integer index of the name (the
#: names are in the model description, :attr:`master.cosim.system.Variable.choices`)
STRING_CHOICES: dict[tuple[str, str], tuple[str, ...]] = {
    ("SubmarinePlant", "trim_mode"): ("neutral", "explicit"),
    ("SteadyStateDecoupling", "limit_speed_source"): ("measured", "command"),
}

#: the ordered depth initial_depth_ft + depth_change_ft, ft
ORDERED_DEPTH_FT = (0.0, 2000.0)
MAX_STEPS = 10 ** 8             #: communication steps of one run
MAX_RECORDED_ROWS = 10 ** 6     #: rows of results.csv (the recorder preallocates them)
MIN_STEPS_PER_PERIOD = 10       #: of a sine signal
MAX_EXPRESSION_LENGTH = 1000    #: characters of one "= expr"
#: (stop - start) / step may miss a whole number by this many steps (rounding)
STEP_TOLERANCE = 1e-6


# -- values ------------------------------------------------------------------------------
def is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _allowed_range(value: float, rng: tuple[float, float, bool, str]) -> bool:
    lo, hi, incl, _ = rng
    return (value >= lo if incl else value > lo) and value <= hi


def check_number(name: str, value: Any, where: str,
                 rng: tuple[float, float, bool, str] | None = None) -> None:
    """A finite number (int or float, not bool), within ``rng`` if given."""
    if not is_number(value):
        raise ScenarioError(f"{where}: {name} must be a number, got {value!r}"
                            + (f"; allowed: {rng[3]}" if rng else ""))
    try:
        finite = math.isfinite(value)
    except OverflowError:  # an int beyond the float range
        finite = False
    if not finite:
        raise ScenarioError(f"{where}: {name} must be finite, got {value!r}"
                            + (f"; allowed: {rng[3]}" if rng else ""))
    if rng and not _allowed_range(value, rng):
        raise ScenarioError(f"{where}: {name} = {value!r} is out of range; allowed: {rng[3]}")


def check_plain(name: str, value: Any, where: str) -> None:
    """A value a scenario may hold: a bool, a finite number, a string, or a list or
    table of them (no TOML dates or times: they have no meaning here and no JSON)."""
    if isinstance(value, (bool, str)):
        return
    if is_number(value):
        check_number(name, value, where)
        return
    if isinstance(value, list):
        for i, v in enumerate(value):
            check_plain(f"{name}[{i}]", v, where)
        return
    if isinstance(value, Mapping):
        for k, v in value.items():
            check_plain(f"{name}.{k}", v, where)
        return
    kind = "a date or time" if isinstance(value, (datetime.date, datetime.time)) else type(value).__name__
    raise ScenarioError(f"{where}: {name} = {value!r} is {kind}; allowed: a number, true/false, a string, "
                        "or a list of them")


def check_parameter(name: str, value: Any, where: str) -> None:
    """Type and range check of a named parameter (known names get ranges)."""
    if name in PARAMETER_CHOICES:
        if value not in PARAMETER_CHOICES[name] or not isinstance(value, str):
            raise ScenarioError(f"{where}: {name} = {value!r}; allowed: {', '.join(PARAMETER_CHOICES[name])}")
        return
    if name in PARAMETER_RANGES:
        check_number(name, value, where, PARAMETER_RANGES[name])
    else:
        check_plain(name, value, where)


def check_variable_value(name: str, value: Any, where: str) -> None:
    """A value for an FMU variable, before its model description is read: plain,
    finite, and within :data:`VARIABLE_RANGES` for the study's names."""
    if name in VARIABLE_RANGES and is_number(value):
        check_number(name, value, where, VARIABLE_RANGES[name])
    else:
        check_plain(name, value, where)


def check_name(value: Any, where: str) -> str:
    """A scenario ``name``: it names the default output folder ``runs/<name>``."""
    if not isinstance(value, str) or not value.strip():
        raise ScenarioError(f"{where}: name = {value!r}; allowed: a non-empty string")
    bad = [c for c in ("/", "\\", "\0") if c in value]
    if bad or value.startswith(".") or len(value) > 100:
        raise ScenarioError(f"{where}: name = {value!r}; allowed: a folder name (no '/' or '\\', "
                            "not starting with '.', at most 100 characters)")
    return value


def unknown_keys(table: Mapping[str, Any], allowed: Sequence[str], where: str) -> None:
    """Raise for the first key of ``table`` not in ``allowed``, naming the nearest."""
    for k in table:
        if k not in allowed:
            raise ScenarioError(f"{where}: unknown key {k!r}" + nearest(k, allowed)
                                + f"; allowed keys: {', '.join(allowed)}")


# -- the run -----------------------------------------------------------------------------
def check_choice(name: str, value: Any, allowed: Sequence[str], where: str) -> str:
    if value not in allowed:
        raise ScenarioError(f"{where}{name} = {value!r}; allowed: {', '.join(allowed)}" + nearest(str(value), allowed))
    return value


def check_options(algorithm: Any, coupling: Any, exchange: Any, step: Any, where: str = "") -> None:
    """The run's options, checked once, here: algorithm, coupling, exchange (direct
    only with Jacobi and zoh: libcosim's fixed-step algorithm) and step."""
    if exchange not in EXCHANGES or (exchange == "direct" and (coupling != "zoh" or algorithm == "gauss-seidel")):
        raise ScenarioError(f"exchange {exchange!r}: allowed 'propagated', or 'direct' with "
                            f"algorithm 'jacobi' and coupling 'zoh' (libcosim's fixed-step algorithm)")
    check_choice("algorithm", algorithm, ALGORITHMS, where)
    check_choice("coupling", coupling, COUPLINGS, where)
    check_choice("step", step, STEPS, where)


def check_adaptive(units: Mapping[str, Any]) -> None:
    """The adaptive step rolls units back: every unit must declare canGetAndSetFMUstate."""
    missing = [n for n, u in units.items() if not u.info.can_get_and_set_state]
    if missing:
        raise ScenarioError(f"--adaptive needs fmi2GetFMUstate/fmi2SetFMUstate; units {missing} do not "
                            "declare canGetAndSetFMUstate")


def check_timing(start_s: Any, stop_s: Any, step_s: Any, where: str, step_name: str = "step_s") -> int:
    """Start, stop and communication step of a run; returns the number of steps."""
    check_number("start_time_s", start_s, where, (-1.0e6, 1.0e6, True, "within +-1e6 s"))
    check_number("stop_time_s", stop_s, where, PARAMETER_RANGES["stop_time_s"])
    check_number(step_name, step_s, where, PARAMETER_RANGES["step_s"])
    length = stop_s - start_s
    if not length > 0:
        raise ScenarioError(f"{where}: stop_time_s = {stop_s!r} must be after start_time_s = {start_s!r}")
    if step_s > length:
        raise ScenarioError(f"{where}: {step_name} = {step_s!r} must be at most the run length {length:g} s")
    n = length / step_s
    if n > MAX_STEPS:
        raise ScenarioError(f"{where}: {step_name} = {step_s!r} gives {n:.3g} steps over {length:g} s; "
                            f"allowed: at most {MAX_STEPS:.0e} steps")
    if abs(n - round(n)) > STEP_TOLERANCE:
        raise ScenarioError(f"{where}: {step_name} = {step_s!r} does not divide the run length {length:g} s "
                            f"({n:.6g} steps: the run would end at t = {start_s + round(n) * step_s:.6g} s); "
                            "allowed: a step that gives a whole number of steps")
    return max(1, int(round(n)))


def check_recording(record_interval_s: Any, step_s: float, n_steps: int, where: str) -> None:
    check_number("record_interval_s", record_interval_s, f"{where}: [simulation]",
                 (0.0, math.inf, False, "a number of seconds above 0"))
    every = max(1, int(round(record_interval_s / step_s)))
    rows = n_steps // every + 2
    if rows > MAX_RECORDED_ROWS:
        raise ScenarioError(f"{where}: [simulation] record_interval_s = {record_interval_s!r} gives {rows} "
                            f"recorded rows; allowed: at most {MAX_RECORDED_ROWS:.0e} (record less often)")


def check_sampling(signals: Mapping[str, Any], step_s: float, where: str) -> None:
    """Every sine signal gets at least :data:`MIN_STEPS_PER_PERIOD` steps a period."""
    for target, s in signals.items():
        omega = getattr(s, "omega", None)
        if getattr(s, "kind", "") == "sine" and omega and s.amplitude != 0.0:
            steps = 2.0 * math.pi / (abs(omega) * step_s)
            if steps < MIN_STEPS_PER_PERIOD:
                raise ScenarioError(
                    f"{where}: [signals.\"{target}\"] omega_rad_s = {omega!r} with step {step_s!r} s gives "
                    f"{steps:.3g} steps per period; allowed: at least {MIN_STEPS_PER_PERIOD} "
                    f"(omega_rad_s <= {2 * math.pi / (MIN_STEPS_PER_PERIOD * step_s):.4g} at this step)")


def check_envelope(params: Mapping[str, Any], where: str) -> None:
    """Checks across named parameters: the ordered depth."""
    if "initial_depth_ft" in params and "depth_change_ft" in params:
        ordered = params["initial_depth_ft"] + params["depth_change_ft"]
        lo, hi = ORDERED_DEPTH_FT
        if not lo <= ordered <= hi:
            raise ScenarioError(
                f"{where}: the ordered depth initial_depth_ft + depth_change_ft = {params['initial_depth_ft']!r} "
                f"+ {params['depth_change_ft']!r} = {ordered!r} ft; allowed: between {lo:g} (the surface) and "
                f"{hi:g} ft")


def check_metrics(metrics: Mapping[str, Any], unit_names: Iterable[str], where: str) -> None:
    w = f"{where}: [metrics]"
    units = list(unit_names)
    kind = metrics.get("kind", "closed_loop")
    if kind not in METRIC_KINDS:
        raise ScenarioError(f"{w} kind = {kind!r}; allowed: {', '.join(METRIC_KINDS)}")
    for key in METRIC_SIGNAL_KEYS:
        if key in metrics:
            v = metrics[key]
            if not isinstance(v, str) or v.count(".") < 1 or not v.split(".")[0]:
                raise ScenarioError(f"{w} {key} = {v!r}; allowed: a recorded signal 'unit.variable'")
    for key in ("command_speed_kn", "order_time_s", "trigger_deg", "execute_time_s"):
        if key in metrics:
            check_number(key, metrics[key], w, VARIABLE_RANGES.get(key))
    if "first_sign" in metrics and metrics["first_sign"] not in (1, -1, 1.0, -1.0):
        raise ScenarioError(f"{w} first_sign = {metrics['first_sign']!r}; allowed: +1 or -1")
    if "response_name" in metrics and metrics["response_name"] not in ("yaw_deg", "pitch_deg"):
        raise ScenarioError(f"{w} response_name = {metrics['response_name']!r}; allowed: 'yaw_deg' or 'pitch_deg'")
    if kind == "zigzag":
        missing = [k for k in ("response", "trigger_deg", "first_sign", "execute_time_s", "response_name")
                   if k not in metrics]
        if missing:
            raise ScenarioError(f"{w} kind = 'zigzag' needs {', '.join(missing)}")
    if kind == "jammed_stern_plane" and "execute_time_s" not in metrics:
        raise ScenarioError(f"{w} kind = 'jammed_stern_plane' needs execute_time_s (the jam's time)")
    if "plants" in metrics:
        p = metrics["plants"]
        if not (isinstance(p, list) and len(p) == 2 and all(isinstance(x, str) for x in p)):
            raise ScenarioError(f"{w} plants = {p!r}; allowed: two unit names [non-linear, linear]")
        for x in p:
            if x not in units:
                raise ScenarioError(f"{w} plants: unknown unit {x!r}" + nearest(x, units)
                                    + f"; units: {', '.join(units)}")
    for key in ("x", "y"):
        if key in metrics and not isinstance(metrics[key], str):
            raise ScenarioError(f"{w} {key} = {metrics[key]!r}; allowed: a signal name")


# -- FMU variables against the model description --------------------------------------------
def _type_text(typ: str) -> str:
    return {"Real": "a finite number (Real)", "Integer": "an integer", "Enumeration": "an integer",
            "Boolean": "true or false (Boolean)", "String": "a string"}.get(typ, typ)


def fmu_value_problems(unit: str, info, parameters: Mapping[str, Any], start: Mapping[str, Any],
                       label) -> list[str]:
    """Problems of a unit's parameter and start values against its model
    description (``info``: :class:`master.system.ModelInfo`); ``label(kind, name,
    value)`` says where a value came from (the file's table or ``--set``)."""
    problems: list[str] = []
    variables = info.variables
    settable = [n for n, v in variables.items() if v.causality in ("parameter", "input")]
    for kind, table in (("parameters", parameters), ("start", start)):
        for name, value in table.items():
            where = label(kind, name, value)
            v = variables.get(name)
            if v is None:
                pool = settable if kind == "parameters" else list(info.inputs)
                problems.append(f"{where}: unit '{unit}' ({info.model_name}) has no variable {name!r}"
                                + nearest(name, pool))
                continue
            if kind == "start" and v.causality != "input":
                problems.append(f"{where}: '{unit}.{name}' is an {v.causality}; a start value is for an input"
                                + nearest(name, info.inputs))
                continue
            if v.causality not in ("parameter", "input"):
                problems.append(f"{where}: '{unit}.{name}' is an {v.causality}, not a parameter; it cannot be set")
                continue
            ok = True
            if v.choices and isinstance(value, str):   # a name for its Integer (subpilot's choices)
                if value not in v.choices:
                    problems.append(f"{where}: '{unit}.{name}' = {value!r}; allowed: {', '.join(v.choices)}")
                continue
            if v.type == "Real":
                ok = is_number(value) and _finite(value)
            elif v.type in ("Integer", "Enumeration"):
                ok = isinstance(value, int) and not isinstance(value, bool) and -2 ** 31 <= value < 2 ** 31
            elif v.type == "Boolean":
                ok = isinstance(value, bool)
            elif v.type == "String":
                ok = isinstance(value, str) and "\0" not in value
            if not ok:
                problems.append(f"{where}: {value!r} is not allowed for {v.type} {v.causality} '{unit}.{name}'; "
                                f"allowed: {_type_text(v.type)}")
                continue
            choices = STRING_CHOICES.get((info.model_name, name))
            if choices and value not in choices:
                problems.append(f"{where}: '{unit}.{name}' = {value!r}; allowed: {', '.join(choices)}")
    return problems


def _finite(value: Any) -> bool:
    try:
        return math.isfinite(value)
    except OverflowError:
        return False


def binary_problems(unit: str, info) -> list[str]:
    """An FMU without a binary for this platform cannot run here: say so before
    anything runs (the loader would fail with a path inside a temporary folder)."""
    md = info.model_description
    cs = getattr(md, "coSimulation", None) if md is not None else None
    if cs is None or not str(info.path).endswith(".fmu"):
        return []
    try:
        from fmpy import platform, platform_tuple, sharedLibraryExtension
        with zipfile.ZipFile(info.path) as z:
            names = z.namelist()
    except (OSError, zipfile.BadZipFile, ImportError):
        return []
    if md.fmiVersion.startswith("3."):   # FMI 3.0's binaries folder: x86_64-linux
        platform = platform_tuple
    wanted = f"binaries/{platform}/{cs.modelIdentifier}{sharedLibraryExtension}"
    if wanted in names:
        return []
    have = sorted({n.split("/")[1] for n in names if n.startswith("binaries/") and n.count("/") >= 2})
    return [f"unit '{unit}': {info.path} has no binary for this platform ({wanted})"
            + (f"; it has binaries for: {', '.join(have)}" if have else "; it has no binaries at all")]
