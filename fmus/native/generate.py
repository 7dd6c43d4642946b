"""Generate the C of a native unit from the Python model code: a sympy trace.

The equations are written once, in ``fmus/subpilot``.  This module runs the very
functions of the model package on sympy symbols instead of floats and prints what
they compute as straight-line C with sympy's C99 code printer, common
subexpressions shared (``sympy.cse``):

* the model's functions are run by :func:`subpilot.compiled.rebound` with the
  elementary functions they call by name (:data:`subpilot.sixdof.ELEMENTARY`) bound
  to sympy's (``sin``, ``cos``, ``sqrt``, ``Abs`` for ``fabs``, ``sign``): the
  same code objects the Python and numba paths run;
* every value a user or the unit can set is a *named C parameter*, never a baked
  number: the coefficients (``coef->Xvr``, a struct of every entry of
  ``coefficients.toml``), the ship's constants (``ship->u_c``, ``ship->W_t``,
  ``ship->mass_inverse[i][j]`` ...), the states (``x[i]``), the planes, the
  command speed and the tank loads; what is printed as a number is a constant of
  the code itself (0.5, pi/180, the knot);
* what is not an equation stays out: the 6x6 inverse (``np.linalg.inv`` in
  Python) is the runtime's Gauss-Jordan (``runtime/numerics.c``), and the unit's
  step logic (sub-steps, the blow, the checks) is its ``model.c``.

For the 6-DOF plant (:func:`submarine_plant_c`) the trace gives nine functions:
``kn_to_fps``, ``neutral_trim`` and ``out_of_trim`` (:mod:`subpilot.trim`),
``ship_constants`` and ``mass_matrix`` (:mod:`subpilot.sixdof`), ``derivatives``
(Appendix A, 12 expressions), ``initial_state`` and ``plant_outputs``
(:class:`subpilot.plant.SixDofPlant`), plus the ``Coefficients`` and
``ShipConstants`` structs and the nominal coefficients (data, from the toml).

The other units' headers, each from its unit's own module: ``linear_plant_c``,
``actuator_c``, ``steady_state_decoupling_c``, ``total_decoupling_c``,
``designed_compensator_c`` (the gain table designed_gains.json as data, ``dynamics`` traced
for its four regimes, the law's named arithmetic), ``signal_generator_c``, ``zigzag_c``,
``jam_recovery_c``; the branches around the traced pieces are each unit's ``model.c``.

    python fmus/native/generate.py            # prints the C header of the plant

``build_native.py`` writes it into the FMU's ``sources/`` at build time.  Needs
sympy (the ``native`` extra of pyproject.toml).
"""
from __future__ import annotations

import dataclasses
import sys
import time
from types import SimpleNamespace
from typing import Iterable, Sequence

import sympy as sp
from sympy.printing.c import C99CodePrinter

from subpilot import (actuator, compensators, conversions, designed, interpolation, linear, plant, recovery,
                      signal_generator, sixdof, trim, zigzag)
from subpilot.coefficients import load_coefficients
from subpilot.compiled import rebound

#: what the elementary functions of subpilot.sixdof (ELEMENTARY) are bound to when traced
SYMPY_ELEMENTARY = {"sin": sp.sin, "cos": sp.cos, "sqrt": sp.sqrt, "fabs": sp.Abs, "sign": sp.sign}
assert set(SYMPY_ELEMENTARY) == set(sixdof.ELEMENTARY)


def symbol(c_expression: str) -> sp.Symbol:
    """A real symbol printed as the C expression that holds its value (``coef->Xvr``)."""
    return sp.Symbol(c_expression, real=True)


class Names:
    """An object whose attribute ``a`` is the symbol ``<prefix>a`` (``coef.Xvr`` ->
    ``coef->Xvr``): what the traced functions read their constants from."""

    def __init__(self, prefix: str):
        self._prefix = prefix

    def __getattr__(self, name: str) -> sp.Symbol:
        if name.startswith("__"):
            raise AttributeError(name)
        return symbol(self._prefix + name)


def array(name: str, n: int) -> list[sp.Symbol]:
    return [symbol(f"{name}[{i}]") for i in range(n)]


@dataclasses.dataclass
class CFunction:
    """One generated C function: its signature and its assignments (C lvalue, sympy
    expression), printed after ``sympy.cse`` (``returns``: a single expression
    returned instead)."""

    signature: str
    assignments: Sequence[tuple[str, sp.Expr]] = ()
    returns: sp.Expr | None = None
    doc: str = ""

    def c(self, printer: C99CodePrinter) -> str:
        exprs = [sp.sympify(e) for _, e in self.assignments] + ([sp.sympify(self.returns)] if self.returns is not None else [])
        shared, reduced = sp.cse(exprs, symbols=sp.numbered_symbols("t", real=True), optimizations=None)
        lines = [f"/* {self.doc} */", f"static {self.signature} {{"]
        lines += [f"    const double {printer.doprint(s)} = {printer.doprint(e)};" for s, e in shared]
        for (lhs, _), e in zip(self.assignments, reduced):
            lines.append(f"    {lhs} = {printer.doprint(e)};")
        if self.returns is not None:
            lines.append(f"    return {printer.doprint(reduced[-1])};")
        return "\n".join(lines + ["}"])


def _traced_sixdof() -> dict:
    """The functions of subpilot.sixdof run on sympy's elementary functions."""
    return rebound(vars(sixdof), ("forces", "_dot6", "derivatives", "depth_rate", "dimensional_constants",
                                  "mass_matrix"), SYMPY_ELEMENTARY)


def coefficient_names() -> tuple[str, ...]:
    return tuple(f.name for f in dataclasses.fields(load_coefficients()))


def plant_functions() -> list[CFunction]:
    """The traced functions of the 6-DOF plant (see the module docstring)."""
    traced = _traced_sixdof()
    coef, ship = Names("coef->"), Names("ship->")
    ship.mass_inverse = tuple(tuple(symbol(f"ship->mass_inverse[{i}][{j}]") for j in range(6)) for i in range(6))
    x, u_c = array("x", 12), symbol("command_speed_fps")
    ds, db, dr = symbol("ds"), symbol("db"), symbol("dr")
    tanks = array("tanks", 3)
    load = SimpleNamespace(aux_lb=tanks[0], forward_lb=tanks[1], aft_lb=tanks[2])

    neutral = trim.neutral_trim(u_c, coef)
    shifted = trim.TankLoad(*tanks).out_of_trim(symbol("weight_error_lb"), symbol("forward_trim_lb"))
    constants = traced["dimensional_constants"](coef, u_c, load)
    M = traced["mass_matrix"](coef, ship)
    dx = traced["derivatives"](coef, ship, x, ds, db, dr)
    outputs_at = rebound({**vars(plant), "outputs_at": plant.SixDofPlant.outputs_at}, ("outputs_at",),
                         {"depth_rate": traced["depth_rate"]})["outputs_at"]
    y = outputs_at(None, 0.0, x, ())
    x0 = plant.SixDofPlant._initial_state(Names(""))
    return [
        CFunction("double kn_to_fps(double speed_kn)", returns=conversions.kn_to_fps(symbol("speed_kn")),
                  doc="subpilot.conversions.kn_to_fps"),
        CFunction("void neutral_trim(const Coefficients *coef, double command_speed_fps, double tanks[3])",
                  [(f"tanks[{i}]", v) for i, v in enumerate((neutral.aux_lb, neutral.forward_lb, neutral.aft_lb))],
                  doc="subpilot.trim.neutral_trim: (aux, forward, aft) lb"),
        CFunction("void out_of_trim(const double tanks[3], double weight_error_lb, double forward_trim_lb, "
                  "double out[3])",
                  [(f"out[{i}]", v) for i, v in enumerate((shifted.aux_lb, shifted.forward_lb, shifted.aft_lb))],
                  doc="subpilot.trim.TankLoad.out_of_trim"),
        CFunction("void ship_constants(const Coefficients *coef, double command_speed_fps, const double tanks[3], "
                  "ShipConstants *ship)",
                  [(f"ship->{k}", v) for k, v in constants.items()],
                  doc="subpilot.sixdof.dimensional_constants (all of ShipConstants but mass_inverse)"),
        CFunction("void mass_matrix(const Coefficients *coef, const ShipConstants *ship, double M[6][6])",
                  [(f"M[{i}][{j}]", M[i][j]) for i in range(6) for j in range(6)],
                  doc="subpilot.sixdof.mass_matrix"),
        CFunction("void derivatives(const Coefficients *coef, const ShipConstants *ship, const double x[12], "
                  "double ds, double db, double dr, double dx[12])",
                  [(f"dx[{i}]", v) for i, v in enumerate(dx)],
                  doc="subpilot.sixdof.derivatives (Appendix A, sections A-G)"),
        CFunction("void initial_state(double u_c, double initial_pitch_deg, double initial_yaw_deg, "
                  "double initial_depth_ft, double x[12])",
                  [(f"x[{i}]", v) for i, v in enumerate(x0)],
                  doc="subpilot.plant.SixDofPlant._initial_state"),
        CFunction("void plant_outputs(const double x[12], double y[14])",
                  [(f"y[{i}]", v) for i, v in enumerate(y)],
                  doc="subpilot.plant.SixDofPlant.outputs_at (its OUTPUTS, in order)"),
    ]


class copysign(sp.Function):
    """C's copysign(magnitude, sign), printed as itself: the actuator's slew (math.copysign)."""
    nargs = 2


#: what the elementary functions of subpilot.actuator (its ELEMENTARY) are bound to when traced
ACTUATOR_ELEMENTARY = {"exp": sp.exp, "fabs": sp.Abs, "copysign": copysign}
assert set(ACTUATOR_ELEMENTARY) == set(actuator.ELEMENTARY)


class sqrt_as_written(sp.Function):
    """C's sqrt of its argument as the Python writes it (sympy's own sqrt would split sqrt(2 a |e|)
    into sqrt(2) sqrt(a) sqrt(|e|), which rounds otherwise)."""
    nargs = 1


def printer() -> C99CodePrinter:
    return C99CodePrinter({"user_functions": {"copysign": "copysign", "sqrt_as_written": "sqrt"}})


def _header(sources: str, body: Sequence[str]) -> str:
    return "\n\n".join([
        f"/* Generated by fmus/native/generate.py from {sources}\n"
        " * (a sympy trace of those functions, printed by sympy's C99 printer).\n"
        " * Do not edit: change the Python and rebuild. */",
        "#include <math.h>", *body]) + "\n"


def _scalar(name: str, doc: str, fn, *args: str) -> CFunction:
    """``static double name(double a, ...)``: ``fn`` traced on the symbols ``args``."""
    return CFunction(f"double {name}({', '.join(f'double {a}' for a in args)})",
                     returns=fn(*(symbol(a) for a in args)), doc=doc)


def actuator_functions() -> list[CFunction]:
    """The arithmetic pieces of subpilot.actuator.PlaneActuator's exact step, traced
    (the step's branches are fmus/native/actuator/actuator_step.h)."""
    t = rebound(vars(actuator), ("decay_factor", "lag_approach", "linear_phase_s", "slew", "slew_end",
                                 "scheduled_limit_deg"), {**ACTUATOR_ELEMENTARY, "min": sp.Min})
    return [
        _scalar("decay_factor", "subpilot.actuator.decay_factor", t["decay_factor"], "h", "time_constant_s"),
        _scalar("lag_approach", "subpilot.actuator.lag_approach", t["lag_approach"], "x", "c", "decay"),
        _scalar("linear_phase_s", "subpilot.actuator.linear_phase_s", t["linear_phase_s"],
                "gap", "rate", "time_constant_s"),
        _scalar("slew", "subpilot.actuator.slew", t["slew"], "x", "gap", "rate", "dt"),
        _scalar("slew_end", "subpilot.actuator.slew_end", t["slew_end"], "c", "gap", "rate", "time_constant_s"),
        _scalar("scheduled_limit_deg", "subpilot.actuator.scheduled_limit_deg", t["scheduled_limit_deg"],
                "max_angle_deg", "schedule_deg_per_ft", "limit_ft"),
        _scalar("limit_line_ft", "subpilot.compensators.limit_line_ft", compensators.limit_line_ft, "speed_fps"),
    ]


def error_limit_constants() -> list[str]:
    """subpilot.compensators' constants of LIM(U) and the conversions the units' messages use."""
    c = compensators
    return [f"static const double {name} = {getattr(c, name)!r};  /* subpilot.compensators.{name} */"
            for name in ("LIMIT_BREAK_SPEED_FPS", "LIMIT_LOW_SPEED_FT", "LIMIT_ZERO_SPEED_FPS")] + [
            f"static const double DEG_PER_RAD = {conversions.DEG_PER_RAD!r};  /* subpilot.conversions */",
            f"static const double KN_PER_FPS = {conversions.fps_to_kn(1.0)!r};  /* subpilot.conversions.fps_to_kn(1) */"]


def actuator_c() -> str:
    """The generated C header of the actuators (PlaneActuator and PlaneActuators)."""
    return _header("subpilot.actuator and subpilot.compensators",
                   [*error_limit_constants(), *(f.c(printer()) for f in actuator_functions())])


def _identity(value):
    """float() of the traced code, where a symbol stays a symbol."""
    return value


def linear_plant_functions() -> list[CFunction]:
    """The traced functions of subpilot.plant.LinearPlant: equation (7)'s matrices
    (subpilot.linear.state_matrices), the closed-form RK4 map (LinearPlant.rk4_map), the
    initial state and the outputs."""
    bindings = {"float": _identity}
    matrices = rebound(vars(linear), ("state_matrices",), bindings)["state_matrices"]
    A, B = matrices(symbol("u_c"), Names("k->"))
    cls = plant.LinearPlant
    methods = rebound({**vars(plant), "rk4_map": cls.rk4_map, "system_matrices": cls.system_matrices,
                       "outputs_at": cls.outputs_at, "_initial_state": cls._initial_state},
                      ("rk4_map", "system_matrices", "outputs_at", "_initial_state"),
                      {**bindings, "math": SimpleNamespace(sin=sp.sin)})
    unit = SimpleNamespace(_a=tuple(tuple(symbol(f"a[{i}][{j}]") for j in range(3)) for i in range(2)),
                           _b=tuple(tuple(symbol(f"b[{i}][{j}]") for j in range(2)) for i in range(2)),
                           _rk4_maps={}, u_c=symbol("u_c"), command_speed_kn=symbol("command_speed_kn"),
                           initial_pitch_deg=symbol("initial_pitch_deg"),
                           initial_depth_ft=symbol("initial_depth_ft"))
    unit.system_matrices = lambda: methods["system_matrices"](unit)
    phi, gamma = methods["rk4_map"](unit, symbol("h"))
    y = methods["outputs_at"](unit, 0.0, array("x", 4), ())
    x0 = methods["_initial_state"](unit)
    return [
        CFunction("void linear_matrices(const LinearConstants *k, double u_c, double a[2][3], double b[2][2])",
                  [(f"a[{i}][{j}]", A[i][j]) for i in range(2) for j in range(3)]
                  + [(f"b[{i}][{j}]", B[i][j]) for i in range(2) for j in range(2)],
                  doc="subpilot.linear.state_matrices, the rows of z_ddot and q_dot (LinearPlant._a, _b)"),
        CFunction("void rk4_map(const double a[2][3], const double b[2][2], double h, double phi[4][4], "
                  "double gamma[4][2])",
                  [(f"phi[{i}][{j}]", phi[i][j]) for i in range(4) for j in range(4)]
                  + [(f"gamma[{i}][{j}]", gamma[i][j]) for i in range(4) for j in range(2)],
                  doc="subpilot.plant.LinearPlant.rk4_map: one classical RK4 step of h as an affine map"),
        CFunction("void linear_initial_state(double u_c, double initial_pitch_deg, double initial_depth_ft, "
                  "double x[4])", [(f"x[{i}]", v) for i, v in enumerate(x0)],
                  doc="subpilot.plant.LinearPlant._initial_state"),
        CFunction("void linear_outputs(double command_speed_kn, double u_c, const double x[4], double y[7])",
                  [(f"y[{i}]", v) for i, v in enumerate(y)],
                  doc="subpilot.plant.LinearPlant.outputs_at (its OUTPUTS, in order)"),
    ]


def linear_plant_c() -> str:
    """The generated C header of the linear plant (constants, nominal data, functions)."""
    k = linear.printed_constants()
    nominal = ",\n".join(f"    .{n} = {getattr(k, n)!r}" for n in linear.LINEAR_CONSTANT_NAMES)
    return _header("subpilot.linear, subpilot.plant and subpilot.conversions", [
        _struct("LinearConstants", linear.LINEAR_CONSTANT_NAMES, "subpilot.linear.LinearConstants"),
        f"/* the printed constants of section II.B ([linear] of coefficients.toml) */\n"
        f"static const LinearConstants LINEAR_NOMINAL = {{\n{nominal}\n}};",
        f"/* subpilot.conversions */\nstatic const double RAD_PER_DEG = {conversions.RAD_PER_DEG!r};",
        f"static double kn_to_fps(double speed_kn) {{ return {printer().doprint(conversions.kn_to_fps(symbol('speed_kn')))}; }}",
        *(f.c(printer()) for f in linear_plant_functions())])


def _matrix_assignments(name: str, matrix) -> list[tuple[str, sp.Expr]]:
    return [(f"{name}[{i}][{j}]", matrix[i, j]) for i in range(matrix.shape[0]) for j in range(matrix.shape[1])]


def _filter_function(name: str, system, parameters: Sequence[str], doc: str) -> CFunction:
    """``void name(parameters..., a, b, c, d)``: the matrices of the StateSpace ``system``."""
    n = system.n_states
    args = "".join(f"double {p}, " for p in parameters)
    return CFunction(f"void {name}({args}double a[{n}][{n}], double b[{n}][2], double c[2][{n}], double d[2][2])",
                     [*_matrix_assignments("a", system.A), *_matrix_assignments("b", system.B),
                      *_matrix_assignments("c", system.C), *_matrix_assignments("d", system.D)], doc=doc)


def _compensator_c(system_function: CFunction, n_states: int, *limit: CFunction) -> str:
    """A compensator's generated header: its filter's matrices, the errors and its limit's arithmetic."""
    c = compensators
    errors = c.ordered_minus_measured(*(symbol(a) for a in ("ordered_depth_ft", "ordered_pitch_deg", "depth_ft",
                                                             "pitch_deg")))
    return _header("subpilot.compensators, subpilot.lti and subpilot.conversions", [
        f"#define FILTER_STATES {n_states}", *error_limit_constants(),
        CFunction("void ordered_minus_measured(double ordered_depth_ft, double ordered_pitch_deg, double depth_ft, "
                  "double pitch_deg, double e[2])", [("e[0]", errors[0]), ("e[1]", errors[1])],
                  doc="subpilot.compensators.ordered_minus_measured: (depth error ft, pitch error rad)").c(printer()),
        *(f.c(printer()) for f in limit), system_function.c(printer())])


#: the parameters of subpilot.compensators.steady_state_system, by their names in the unit
STEADY_STATE_PARAMETERS = ("K1", "K2", "depth_zero_rad_s", "depth_pole_rad_s", "pitch_zero_rad_s", "pitch_pole_rad_s")


def steady_state_decoupling_c() -> str:
    """The generated header of SteadyStateDecoupling: its filter's matrices as expressions of
    its parameters (subpilot.compensators.steady_state_system through subpilot.lti's object
    arrays), the errors and the line of LIM(U)."""
    system = compensators.steady_state_system(*(symbol(p) for p in STEADY_STATE_PARAMETERS))
    return _compensator_c(_filter_function("steady_state_matrices", system, STEADY_STATE_PARAMETERS,
                                           "subpilot.compensators.steady_state_system: A, B, C, D"),
                          system.n_states,
                          _scalar("limit_line_ft", "subpilot.compensators.limit_line_ft", compensators.limit_line_ft,
                                  "speed_fps"),
                          _scalar("kn_to_fps", "subpilot.conversions.kn_to_fps", conversions.kn_to_fps, "speed_kn"))


def total_decoupling_c() -> str:
    """The generated header of TotalDecoupling: its filter's matrices (numbers: the c_ij are
    printed for 9 kn, no parameter changes them), the errors and the limit's ramp."""
    system = compensators.total_decoupling_system()
    return _compensator_c(_filter_function("total_decoupling_matrices", system, (),
                                           "subpilot.compensators.total_decoupling_system: A, B, C, D"),
                          system.n_states,
                          _scalar("ramp_limit_ft", "subpilot.compensators.ramp_limit_ft", compensators.ramp_limit_ft,
                                  "limit_initial_ft", "limit_rate_ft_s", "limit_ramp_start_s", "t"))


def _constants(module, names: Sequence[str]) -> list[str]:
    """``static const double NAME = value;`` of the named numbers of ``module`` (data, not equations)."""
    return [f"static const double {n} = {float(getattr(module, n))!r};  /* {module.__name__}.{n} */" for n in names]


def zigzag_c() -> str:
    """The generated header of ZigZag: its arithmetic (the response's signed change, the command)
    and its time tolerance; the switching is fmus/native/zigzag/model.c."""
    z = zigzag
    return _header("subpilot.zigzag", [*_constants(z, ("EXECUTE_TOLERANCE_S",)), *(f.c(printer()) for f in (
        _scalar("signed_change_deg", "subpilot.zigzag.signed_change_deg", z.signed_change_deg,
                "sign", "response_sign", "response_deg", "r0_deg"),
        _scalar("surface_command_deg", "subpilot.zigzag.surface_command_deg", z.surface_command_deg,
                "sign", "amplitude_deg")))])


def jam_recovery_c() -> str:
    """The generated header of JamRecovery: the recovery's start, the phases and the time tolerance;
    the branches are fmus/native/jam_recovery/model.c."""
    r = recovery
    return _header("subpilot.recovery", [
        *_constants(r, ("EVENT_TOLERANCE_S", "NORMAL", "JAMMED", "RECOVERING")),
        _scalar("recovery_start_s", "subpilot.recovery.recovery_start_s", r.recovery_start_s,
                "jam_time_s", "reaction_s").c(printer())])


def interpolation_functions() -> list[CFunction]:
    """subpilot.interpolation's two pieces (fraction, blend), each traced on its own."""
    i = interpolation
    return [_scalar("fraction", "subpilot.interpolation.fraction", i.fraction, "x", "x0", "x1"),
            _scalar("blend", "subpilot.interpolation.blend", i.blend, "a", "b", "f")]


def _enum(prefix: str, names: Sequence[str], doc: str) -> str:
    """A C enum of the indices of ``names`` (a Unit's CHOICES: its Integer FMU variable's values)."""
    return f"/* {doc} */\nenum {{ {', '.join(f'{prefix}_{n} = {k}' for k, n in enumerate(names))} }};"


def signal_generator_c() -> str:
    """The generated header of SignalGenerator: its kinds and interpolations (the Integer
    parameters' values), the breakpoint table's value references, the time tolerance, and its
    arithmetic (taken_from_s, pulse_end_s, sine_value, the interpolation's fraction and blend);
    the branches of value_at are fmus/native/signal_generator/model.c (config.h included first)."""
    g = signal_generator
    t = rebound(vars(g), ("taken_from_s", "pulse_end_s", "sine_value"),
                {"sin": sp.sin, "TIME_TOLERANCE_S": symbol("TIME_TOLERANCE_S")})
    assert set(g.ELEMENTARY) == {"sin"}
    tables = [f"static const int {name}[MAX_BREAKPOINTS] = {{{', '.join(f'VR_{p}' for p in params)}}};"
              for name, params in (("TIME_VRS", g.TIME_PARAMETERS), ("VALUE_VRS", g.VALUE_PARAMETERS))]
    return _header("subpilot.signal_generator and subpilot.interpolation", [
        *_constants(g, ("TIME_TOLERANCE_S",)), f"#define MAX_BREAKPOINTS {g.MAX_BREAKPOINTS}",
        _enum("KIND", g.KINDS, "subpilot.signal_generator.KINDS"),
        _enum("INTERPOLATION", g.INTERPOLATIONS, "subpilot.signal_generator.INTERPOLATIONS"),
        "/* the piecewise table's parameters time_<k>_s, value_<k> */\n" + "\n".join(tables),
        *(f.c(printer()) for f in (
            _scalar("taken_from_s", "subpilot.signal_generator.taken_from_s", t["taken_from_s"], "event_s"),
            _scalar("pulse_end_s", "subpilot.signal_generator.pulse_end_s", t["pulse_end_s"], "start_s", "duration_s"),
            _scalar("sine_value", "subpilot.signal_generator.sine_value", t["sine_value"],
                    "offset", "amplitude", "omega_rad_s", "phase_rad", "start_s", "t"),
            *interpolation_functions()))])


def _doubles(name: str, values, doc: str) -> str:
    """``static const double name[...] = {...};`` of a (nested) sequence of floats: data."""
    def body(v):
        return "{" + ", ".join(body(x) for x in v) + "}" if isinstance(v, (list, tuple)) else repr(float(v))
    shape, v = "", values
    while isinstance(v, (list, tuple)):
        shape, v = shape + f"[{len(v)}]", v[0]
    return f"/* {doc} */\nstatic const double {name}{shape} = {body(values)};"


def designed_compensator_c() -> str:
    """The generated header of DesignedCompensator: its gain table (designed_gains.json, data: no
    parameter of the FMU changes it), the speed-independent dynamics traced for the four regimes
    (subpilot.designed.dynamics: integrating or not, tracking or not) as functions of the
    observer, actuator and reference constants, and the law's arithmetic
    (initial_state, unclamped_commands, plane_schedule_rad, order_error_and_rate_cap,
    governor_error_ft, error_band_ft, rate_toward_order, limited_error_ft,
    reference_error_factor, commands_deg; subpilot.interpolation's pieces; fps_to_kn and
    limit_line_ft); the branches of the law are fmus/native/designed_compensator/model.c."""
    d = designed
    table = d.load_table()
    assert set(d.ELEMENTARY) == {"sqrt", "fabs", "copysign", "min", "max"}
    t = rebound(vars(d), ("initial_state", "unclamped_commands", "plane_schedule_rad", "order_error_and_rate_cap",
                          "governor_error_ft", "error_band_ft", "rate_toward_order", "limited_error_ft",
                          "reference_error_factor", "commands_deg", "dynamics"),
                {"sqrt": sqrt_as_written, "fabs": sp.Abs, "copysign": copysign, "min": sp.Min, "max": sp.Max,
                 "RAD_PER_DEG": symbol("RAD_PER_DEG"), "DEG_PER_RAD": symbol("DEG_PER_RAD")})
    # Python divides by the knot: the same division, not a multiplication by its folded reciprocal
    to_kn = rebound(vars(conversions), ("fps_to_kn",), {"FT_PER_S_PER_KN": symbol("FT_PER_S_PER_KN")})["fps_to_kn"]
    n, m = len(d.STATES), len(d.HELD)
    structure = {k: symbol(k) for k in d.STRUCTURE_KEYS}
    regimes = []
    for integrating in (True, False):
        for tracking in (True, False):
            a, b = t["dynamics"](structure, symbol("omega"), symbol("damping"), integrating, tracking)
            regimes.append(CFunction(
                f"void dynamics_{int(integrating)}{int(tracking)}(double {', double '.join(d.STRUCTURE_KEYS)}, "
                f"double omega, double damping, double a[{n}][{n}], double b[{n}][{m}])",
                [*_matrix_assignments("a", a), *_matrix_assignments("b", b)],
                doc=f"subpilot.designed.dynamics(integrating={integrating}, tracking={tracking})"))
    x, row = array("x", n), array("row", 21)
    commands = t["unclamped_commands"](x, row, symbol("ordered_pitch_deg"), symbol("depth_ft"), symbol("pitch_deg"))
    error_cap = t["order_error_and_rate_cap"](*(symbol(a) for a in ("ordered_depth_ft", "reference_depth_ft",
                                                                     "rate_limit_fps", "deceleration_fps2")))
    functions = [
        *regimes,
        CFunction("void initial_state(double depth_ft, double pitch_deg, double x[10])",
                  list(zip((f"x[{i}]" for i in range(n)), t["initial_state"](symbol("depth_ft"), symbol("pitch_deg")))),
                  doc="subpilot.designed.initial_state"),
        CFunction("void unclamped_commands(const double x[10], const double row[21], double ordered_pitch_deg, "
                  "double depth_ft, double pitch_deg, double out[4])",
                  [(f"out[{i}]", v) for i, v in enumerate(commands)],
                  doc="subpilot.designed.unclamped_commands: (pitch, pitch reference, stern, bow) rad"),
        CFunction("void order_error_and_rate_cap(double ordered_depth_ft, double reference_depth_ft, "
                  "double rate_limit_fps, double deceleration_fps2, double out[2])",
                  [(f"out[{i}]", v) for i, v in enumerate(error_cap)],
                  doc="subpilot.designed.order_error_and_rate_cap: (error ft, rate cap ft/s)"),
        CFunction("void commands_deg(double stern_rad, double bow_rad, double out[2])",
                  [(f"out[{i}]", v) for i, v in enumerate(t["commands_deg"](symbol("stern_rad"), symbol("bow_rad")))],
                  doc="subpilot.designed.commands_deg"),
        _scalar("plane_schedule_rad", "subpilot.designed.plane_schedule_rad", t["plane_schedule_rad"],
                "max_angle_deg", "schedule_gain_rad_per_ft", "limit_ft"),
        _scalar("governor_error_ft", "subpilot.designed.governor_error_ft", t["governor_error_ft"],
                "factor", "sign", "depth_rate_fps", "rate_cap_fps"),
        _scalar("error_band_ft", "subpilot.designed.error_band_ft", t["error_band_ft"], "factor", "rate_limit_fps"),
        _scalar("rate_toward_order", "subpilot.designed.rate_toward_order", t["rate_toward_order"],
                "reference_rate_fps", "error_ft"),
        _scalar("limited_error_ft", "subpilot.designed.limited_error_ft", t["limited_error_ft"],
                "factor", "rate_cap_fps", "error_ft"),
        _scalar("reference_error_factor", "subpilot.designed.reference_error_factor", t["reference_error_factor"],
                "omega_rad_s", "damping"),
        *interpolation_functions(),
        _scalar("fps_to_kn", "subpilot.conversions.fps_to_kn", to_kn, "speed_fps"),
        _scalar("limit_line_ft", "subpilot.compensators.limit_line_ft", compensators.limit_line_ft, "speed_fps"),
    ]
    return _header("subpilot.designed (its gain table designed_gains.json as data), subpilot.interpolation, "
                   "subpilot.compensators and subpilot.conversions", [
        f"#define DESIGNED_STATES {n}", f"#define DESIGNED_HELD {m}", f"#define N_SPEEDS {len(table.speeds_kn)}",
        "#define SCHEDULED 21", *error_limit_constants(),
        *_constants(conversions, ("RAD_PER_DEG", "FT_PER_S_PER_KN")),
        _doubles("SPEEDS_KN", table.speeds_kn, "designed_gains.json: the speeds of the table, kn"),
        _doubles("ROWS", table.flat_rows(), "designed_gains.json: per speed the 21 scheduled numbers "
                 "(subpilot.designed.GainTable.flat_rows: K row by row, feedforward, pitch per rate, rate limit, "
                 "braking limit)"),
        _doubles("REFERENCE_OMEGA_RAD_S", table.reference_omega_rad_s, "designed_gains.json: per band omega_r"),
        _doubles("REFERENCE_DAMPING", table.reference_damping, "designed_gains.json: per band zeta_r"),
        _doubles("STRUCTURE", [table.structure[k] for k in d.STRUCTURE_KEYS],
                 f"designed_gains.json: {', '.join(d.STRUCTURE_KEYS)}"),
        *(f.c(printer()) for f in functions)])


def _struct(name: str, fields: Iterable[str], doc: str) -> str:
    body = "\n".join(f"    double {f};" for f in fields)
    return f"/* {doc} */\ntypedef struct {{\n{body}\n}} {name};"


def submarine_plant_c() -> str:
    """The generated C header of the 6-DOF plant (structs, nominal data, functions)."""
    printer = C99CodePrinter()
    coef = load_coefficients()
    names = coefficient_names()
    nominal = ",\n".join(f"    .{n} = {getattr(coef, n)!r}" for n in names)
    ship_fields = [f for f in sixdof.ShipConstants.__slots__ if f != "mass_inverse"] + ["mass_inverse[6][6]"]
    parts = [
        "/* Generated by fmus/native/generate.py from subpilot.sixdof, subpilot.trim, subpilot.plant and\n"
        " * subpilot.conversions (a sympy trace of those functions, printed by sympy's C99 printer).\n"
        " * Do not edit: change the Python and rebuild. */",
        "#include <math.h>",
        _struct("Coefficients", names, "every entry of coefficients.toml (thesis names, subpilot.coefficients)"),
        f"/* the values of coefficients.toml */\nstatic const Coefficients COEFFICIENTS_NOMINAL = {{\n{nominal}\n}};",
        _struct("ShipConstants", ship_fields, "subpilot.sixdof.ShipConstants"),
        f"/* subpilot.conversions */\nstatic const double RAD_PER_DEG = {conversions.RAD_PER_DEG!r};",
    ]
    parts += [f.c(printer) for f in plant_functions()]
    parts += draw_parts(printer)
    return "\n\n".join(parts) + "\n"


def draw_parts(printer: C99CodePrinter) -> list[str]:
    """The robustness draws' data and arithmetic: the hydrodynamic derivatives in the order of the
    draws (subpilot.coefficients.hydrodynamic_derivatives, as offsets into Coefficients) and the
    factors' interval (factor_bounds); the draws themselves are the runtime's pcg64_uniform."""
    from subpilot import coefficients
    names = coefficients.hydrodynamic_derivatives()
    low, high = coefficients.factor_bounds(symbol("spread"))
    offsets = ",\n".join(f"    offsetof(Coefficients, {n})" for n in names)
    return [
        "#include <stddef.h>",
        f"/* subpilot.coefficients.hydrodynamic_derivatives(): the order of the draws */\n"
        f"#define N_HYDRODYNAMIC_DERIVATIVES {len(names)}\n"
        f"static const size_t HYDRODYNAMIC_DERIVATIVES[N_HYDRODYNAMIC_DERIVATIVES] = {{\n{offsets}\n}};",
        CFunction("void factor_bounds(double spread, double bounds[2])", [("bounds[0]", low), ("bounds[1]", high)],
                  doc="subpilot.coefficients.factor_bounds: (low, high) of the factors").c(printer)]


if __name__ == "__main__":
    start = time.perf_counter()
    text = submarine_plant_c()
    sys.stdout.write(text)
    print(f"generate.py: {len(text)} characters of C in {time.perf_counter() - start:.2f} s", file=sys.stderr)
