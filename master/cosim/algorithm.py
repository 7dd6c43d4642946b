"""Co-simulation algorithms: how the units are stepped and how values move.

The :class:`Bus` owns every buffer of a run, allocated once: one ctypes array
``Y`` holding all outputs of all units (a view per unit), one array ``U`` with all
inputs the master sets (a view per unit), and per unit the value-reference arrays.
A unit's *pull* (copying the sources of its inputs into its slice of ``U``, with
unit conversion, and the external signals) is generated once as straight-line
Python, so the hot loop allocates nothing and calls the raw FMI functions.

Algorithms (fixed communication step):

* :class:`Jacobi` -- every unit steps from t with the inputs of t; then the
  exchange at t + h: units in propagation order (outputs with direct feedthrough
  after their inputs), then the inputs of units that pulled stale values.
* :class:`GaussSeidel` -- units step one after another in
  :meth:`master.system.System.gauss_seidel_order`; each pulls its inputs just
  before it steps, so it sees the t + h outputs of the units before it.

How an input is held over a step (``coupling``):

* ``"zoh"`` -- the classic zero-order hold: the value at the start of the step
  (t for Jacobi; for Gauss-Seidel the newest value, t + h for units already
  stepped).  Error of first order in h: it delays every signal by about h/2.
  This is what libcosim's fixed-step algorithm does.
* ``"midpoint"`` (default) -- the value at the middle of the step: external
  signals sampled at t + h/2; a connection from a unit already stepped
  (Gauss-Seidel) takes the mean of its outputs at t and t + h, one from a unit
  not yet stepped the linear extrapolation y(t) + (y(t) - y(t - h))/2 (plain y(t)
  on the first step).  Units with direct feedthrough then get their inputs at the
  communication point again before their outputs are read, so outputs stay
  consistent.  Second order in h for smooth signals, at the cost of one more
  ``fmi2SetReal`` per feedthrough unit and step.

:class:`StepDoubling` wraps either: each step of size H is compared with two
steps of H/2 (rolling back through fmi2GetFMUstate/fmi2SetFMUstate); the step
is halved on rejection and doubled when the error is small.

The algorithms know nothing of files, scenarios or recording.
"""
from __future__ import annotations

import bisect
import ctypes
import math
import re
import warnings
from ctypes import c_double, c_size_t, c_uint, c_void_p
from typing import Callable

import numpy as np

from master.cosim import codegen as native_step
from master.cosim.codegen import register_source
from master.cosim.fmi import FMI2_WARNING, FmiError, Fmu2Slave
from master.cosim.plan import Do, Get, Set, StepPlan, exchange_plan, step_plan
from master.cosim.signals import Signal
from master.cosim.system import System


#: how a step runs: the plain loop over the plan's ops (:func:`run_plan`), the
#: plan rendered as one Python function, or rendered as C and compiled
#: (:mod:`master.cosim.codegen`); the same FMI calls with the same values
STEPS = ("plain", "python", "native")
#: the op kinds as the generators name them
_KIND = {Set: "set", Do: "do", Get: "get"}


#: memmove called with ready-made arguments (see master.fmi.raw_function)
_RAW_MEMMOVE = ctypes.CFUNCTYPE(ctypes.c_void_p)(ctypes.cast(ctypes.memmove, ctypes.c_void_p).value)


class SignalJumps:
    """Where the external signals jump: ``(at_start, at_end)`` for the step
    [t, t + h] after a step of ``h_previous`` -- a breakpoint in
    (t - h_previous, t] (the outputs of t are past it, those of t - h before it)
    and in (t, t + h].  Stateless (bisection), so rollbacks need nothing."""

    TOLERANCE_S = 1e-9

    def __init__(self, signals):
        self.times = sorted({b for sig in signals for b in sig.breakpoints})

    def __call__(self, t: float, h: float, h_previous: float) -> tuple[bool, bool]:
        times = self.times
        if not times:
            return False, False
        tol = self.TOLERANCE_S
        # the usual case first: every breakpoint behind (t - h_previous, or t),
        # or every one beyond t + h: no jump either side
        if times[-1] <= (t - h_previous if h_previous > 0.0 else t) + tol or times[0] > t + h + tol:
            return False, False
        now = bisect.bisect_right(times, t + tol)
        before = bisect.bisect_right(times, t - h_previous + tol) if h_previous > 0.0 else now
        return now > before, bisect.bisect_right(times, t + h + tol) > now


class UnitPort:
    """One unit's buffers and raw FMI entry points (attributes only, for speed)."""

    __slots__ = ("name", "slave", "component", "set_real", "get_real", "do_step",
                 "in_names", "in_vr", "n_in", "in_buf", "in_offset",
                 "out_names", "out_vr", "n_out", "out_buf", "out_offset", "pull",
                 "hold_jacobi", "hold_gauss_seidel", "feedthrough",
                 "c", "raw_set", "raw_get", "raw_do", "n_in_c", "n_out_c")

    def __init__(self, name: str, slave: Fmu2Slave):
        self.name = name
        self.slave = slave


class Bus:
    """Buffers of a run and the generated pull functions."""

    def __init__(self, system: System, slaves: dict[str, Fmu2Slave], signals: dict[str, Signal],
                 coupling: str = "midpoint", exchange: str = "propagated", step: str = "python"):
        # the options are checked once, in master.scenario.schema
        self.coupling = coupling
        #: how the Jacobi exchange at t + h is made: "propagated" (outputs with direct
        #: feedthrough recomputed from the inputs of t + h, in propagation order) or
        #: "direct" (every output read straight after fmi2DoStep, then every input set:
        #: libcosim's fixed-step algorithm, one step of delay through feedthrough)
        self.exchange_mode = exchange
        #: one of STEPS; "native" falls back to "python" (with a warning) when the C
        #: step cannot be compiled
        self.step_mode = step
        #: which step ran: "plain", "python" or "native"
        self.step_backend = step
        self._fed = {c.target: c for c in system.connections}
        self.system = system
        self.signal_names = list(signals)
        self.signals = [signals[n] for n in self.signal_names]
        self.signal_index = {n: i for i, n in enumerate(self.signal_names)}
        self.ports = self._lay_out_ports(slaves)
        self._allocate()
        for p in self.ports.values():
            self._bind_port(p)
        self._order_ports()
        self.T, self.H = c_double(), c_double()           # doStep's arguments, set per step
        self._hold = self._make_hold()

    def _lay_out_ports(self, slaves: dict[str, Fmu2Slave]) -> dict[str, UnitPort]:
        """A port per unit, its outputs' and inputs' places in ``Y`` and ``U``
        (inputs: those connected or fed by an external signal)."""
        ports: dict[str, UnitPort] = {}
        n_y = n_u = 0
        for name, unit in self.system.units.items():
            p = UnitPort(name, slaves[name])
            p.out_names = list(unit.info.outputs)
            p.in_names = [i for i in unit.info.inputs
                          if f"{name}.{i}" in self._fed or f"{name}.{i}" in self.signal_index]
            p.out_offset, p.in_offset = n_y, n_u
            p.n_out, p.n_in = len(p.out_names), len(p.in_names)
            n_y += p.n_out
            n_u += p.n_in
            ports[name] = p
        self.n_y, self.n_u, self.n_s = n_y, n_u, len(self.signals)
        return ports

    def _allocate(self) -> None:
        """The buffers of the run, once."""
        n_y, n_u = self.n_y, self.n_u
        self.Y = (c_double * max(n_y, 1))()
        # U holds what each unit was last given; NaN (never equal) until then
        self.U = (c_double * max(n_u, 1))(*([math.nan] * max(n_u, 1)))
        self.S = (c_double * max(self.n_s, 1))()
        self.S_mid = (c_double * max(self.n_s, 1))()      # signals at the step midpoint
        self.Y0 = (c_double * max(n_y, 1))()              # outputs at the start of the step
        self.Ym = (c_double * max(n_y, 1))()              # outputs one step earlier
        self._y_bytes = ctypes.sizeof(self.Y)
        self._history = (c_double * 2)(0.0, 0.0)          # has_history (0/1), h_previous (the generated step's)
        self.C = (c_double * 1)(0.0)                      # extrapolation factor (h/2) / h_previous
        self.W = (c_double * 1)(0.5)                      # weight of y(t + h) in a Gauss-Seidel mean
        self.jumps = SignalJumps(self.signals)
        self.y = np.frombuffer(self.Y, dtype=np.float64, count=max(n_y, 1))[:n_y]
        self.u = np.frombuffer(self.U, dtype=np.float64, count=max(n_u, 1))[:n_u]
        self.output_index: dict[str, int] = {}

    def _bind_port(self, p: UnitPort) -> None:
        """A port's value references, views of the buffers and raw entry points."""
        info = self.system.units[p.name].info
        p.out_vr = (c_uint * max(p.n_out, 1))(*[info.variables[v].value_reference for v in p.out_names])
        p.in_vr = (c_uint * max(p.n_in, 1))(*[info.variables[v].value_reference for v in p.in_names])
        p.out_buf = (c_double * max(p.n_out, 1)).from_buffer(self.Y, 8 * p.out_offset) if p.n_out else None
        p.in_buf = (c_double * max(p.n_in, 1)).from_buffer(self.U, 8 * p.in_offset) if p.n_in else None
        p.component = p.slave.component
        p.set_real = p.slave._set_real
        p.get_real = p.slave._get_real
        p.do_step = p.slave._do_step
        p.c = p.slave.component_arg
        p.raw_set, p.raw_get, p.raw_do = p.slave.raw_set_real, p.slave.raw_get_real, p.slave.raw_do_step
        p.n_in_c, p.n_out_c = c_size_t(p.n_in), c_size_t(p.n_out)
        for i, v in enumerate(p.out_names):
            self.output_index[f"{p.name}.{v}"] = p.out_offset + i

    def _order_ports(self) -> None:
        """The pulls of every port, the propagation and Gauss-Seidel orders, the
        units that pull stale values in propagation order, the outputs' names."""
        system, ports, fed = self.system, self.ports, self._fed
        gs_names = system.gauss_seidel_order()
        self._gs_position = gs_position = {n: i for i, n in enumerate(gs_names)}
        for p in ports.values():
            p.feedthrough = any(system.units[p.name].info.feedthrough.get(o) for o in p.out_names)
            p.pull = self._make_pull(p, fed)
            p.hold_jacobi = self._make_pull(p, fed, hold="jacobi")
            p.hold_gauss_seidel = self._make_pull(p, fed, hold="gauss-seidel", position=gs_position)
        self.propagation = [ports[n] for n in system.propagation_order()]
        self.feedthrough_ports = [p for p in self.propagation if p.feedthrough]
        position = {p.name: i for i, p in enumerate(self.propagation)}
        self.repull = [p for p in self.propagation
                       if any(position[fed[f"{p.name}.{i}"].source_unit] >= position[p.name]
                              for i in p.in_names if f"{p.name}.{i}" in fed)]
        self.gauss_seidel = [ports[n] for n in gs_names]
        self.output_names = [f"{p.name}.{v}" for p in ports.values() for v in p.out_names]
        self.output_units = [system.units[p.name].info.variables[v].unit for p in ports.values()
                             for v in p.out_names]

    def _make_hold(self) -> Callable[[float, bool, bool], None]:
        """The midpoint hold's bookkeeping (:data:`master.cosim.plan.MIDPOINT_HOLD`) as a
        Python function of (h, js, je), for the plain loop."""
        src = "def hold(h, js, je):\n" + "\n".join(native_step.render_hold("python")) + "\n"
        ns = self._namespace()
        ns.update(hist=self._history, MOVE=_RAW_MEMMOVE, NB=c_size_t(self._y_bytes))
        exec(compile(src, register_source("midpoint hold", src), "exec"), ns)
        return ns["hold"]

    def _pull_lines(self, p: UnitPort, fed, hold: str | None = None,
                    position: dict[str, int] | None = None) -> list[tuple[int, str]]:
        """(index in U, expression) for each input of a unit: the values at the
        communication point (``hold=None``) or the midpoint hold of the coming
        step for the Jacobi or Gauss-Seidel order (see the module doc)."""
        lines = []
        for j, var in enumerate(p.in_names):
            q = f"{p.name}.{var}"
            dst = p.in_offset + j
            if q in self.signal_index:
                lines.append((dst, f"{'S_mid' if hold else 'S'}[{self.signal_index[q]}]"))
            else:
                c = fed[q]
                src = self.output_index[c.source]
                if hold is None:
                    expr = f"Y[{src}]"
                elif hold == "gauss-seidel" and position[c.source_unit] < position[p.name]:
                    expr = f"(Y0[{src}] + W[0] * (Y[{src}] - Y0[{src}]))"  # source at t + h: the mean
                else:
                    expr = f"(Y0[{src}] + C[0] * (Y0[{src}] - Ym[{src}]))"  # extrapolated to t + h/2
                if c.factor != 1.0:
                    expr = f"{c.factor!r} * {expr}"
                if c.offset != 0.0:
                    expr = f"{expr} + {c.offset!r}"
                lines.append((dst, expr))
        return lines

    @property
    def has_history(self) -> bool:
        """Whether the outputs one step back (``Ym``) are known (midpoint hold)."""
        return self._history[0] != 0.0

    @has_history.setter
    def has_history(self, value: bool) -> None:
        self._history[0] = 1.0 if value else 0.0

    @property
    def h_previous(self) -> float:
        """The previous step size (midpoint hold's extrapolation)."""
        return self._history[1]

    @h_previous.setter
    def h_previous(self, value: float) -> None:
        self._history[1] = float(value)

    def _namespace(self) -> dict:
        return {"U": self.U, "Y": self.Y, "S": self.S, "S_mid": self.S_mid, "Y0": self.Y0, "Ym": self.Ym,
                "C": self.C, "W": self.W}

    def _make_pull(self, p: UnitPort, fed, hold: str | None = None,
                   position: dict[str, int] | None = None) -> Callable[[], None]:
        """Straight-line code copying a unit's sources into its inputs (see
        :meth:`_pull_lines`)."""
        lines = [f"    U[{dst}] = {expr}" for dst, expr in self._pull_lines(p, fed, hold, position)]
        src = "def pull():\n" + ("\n".join(lines) if lines else "    pass") + "\n"
        ns = self._namespace()
        exec(compile(src, register_source(f"pull {p.name}", src), "exec"), ns)
        return ns["pull"]

    # -- the generated step -------------------------------------------------------------
    def make_step(self, plan: StepPlan) -> Callable[[float, float], None]:
        """A step plan rendered as one generated function: the FMI calls of
        :func:`run_plan` in the same order with the same values, written out
        unit by unit with the inputs' pulls inlined, through the raw entry points
        (:func:`master.cosim.fmi.raw_function`) with arguments made once.  No
        allocation, no attribute lookup, no per-unit loop.

        A unit's fmi2SetReal is left out when every one of its inputs equals, bit
        for bit (signed zeros told apart, NaN never equal), the value it was last
        given: the FMU holds those values already, so the call would change
        nothing.  ``U`` records what each unit was last given;
        :meth:`forget_inputs` (after a rollback) makes the next calls
        unconditional.

        With ``step_mode == "native"`` the FMI calls and the holds' arithmetic are
        rendered as C and compiled (:mod:`master.cosim.codegen`; ``step_backend``
        says which ran), bit for bit the same.  The sources are registered with
        :mod:`linecache` and kept as ``step.source`` / ``step.c_source``.
        """
        ns = self._step_namespace()
        self._sample_constant_signals()
        # the FMI calls of the step, in order: ("set", port, hold, late), ("do",
        # port), ("get", port, late); late: at t + h (else at t), for the error
        ops = [(_KIND[type(op)],) + tuple(op) for op in plan.ops]
        pulls = {(op[1].name, op[2]): self._step_pulls(op[1], op[2]) for op in ops if op[0] == "set"}
        used = set(re.findall(r"\bS(?:_mid)?\[\d+\]", " ".join(e for ls in pulls.values() for _, e in ls)))
        self.step_backend = "python"
        c_source = self._native_source(plan, ops, pulls) if self.step_mode == "native" else None
        c_step = self._compile_native(c_source, ns) if c_source is not None else None
        L: list[str] = ["    th = t + h"] + self._prelude(plan, used, native=c_step is not None)
        if c_step is not None:
            self.step_backend = "native"
            L += self._native_call(plan.midpoint)
        else:
            L += self._python_calls(ops, pulls)
        step = self._bind("def step(t, h):\n" + "\n".join(L) + "\n", ns, f"{plan.order} step")
        step.c_source = c_source if c_step is not None else None
        return step

    def _step_namespace(self) -> dict:
        """The names the generated step reads: buffers, signals, per unit ``k`` its
        port, component, raw entry points and arguments (``SET{k}``, ``IVR{k}``, ...)."""
        ns = self._namespace()
        ns.update(T=self.T, H=self.H, copysign=math.copysign, fail=self.fail, hist=self._history,
                  JUMPS=self.jumps, MOVE=_RAW_MEMMOVE, NB=c_size_t(self._y_bytes))
        for i, sig in enumerate(self.signals):
            ns[f"SIG{i}"] = sig.value
        self._index = {}
        for k, p in enumerate(self.ports.values()):
            self._index[p.name] = k
            if p.slave.fmi_version == 3:   # fmi3DoStep's four results (master.cosim.fmi.Fmu3Slave)
                ns.update({f"R{k}_{i}": r for i, r in enumerate(p.slave.do_step_results)})
            ns.update({f"P{k}": p, f"C{k}": p.c, f"SET{k}": p.raw_set, f"GET{k}": p.raw_get, f"DO{k}": p.raw_do,
                       f"IVR{k}": p.in_vr, f"NIN{k}": p.n_in_c, f"IBUF{k}": p.in_buf,
                       f"OVR{k}": p.out_vr, f"NOUT{k}": p.n_out_c, f"OBUF{k}": p.out_buf})
        return ns

    def _sample_constant_signals(self) -> None:
        """A constant signal is sampled once, here, not at every step (same value)."""
        self._constant = [sig.is_constant for sig in self.signals]
        for i, sig in enumerate(self.signals):
            if self._constant[i]:
                self.S[i] = self.S_mid[i] = sig.value(0.0)

    def _step_pulls(self, p: UnitPort, hold: str | None) -> list[tuple[int, str]]:
        """A unit's pulls for the generated step: C[0] and W[0] are read once a
        step, as the locals cx and wx (the midpoint hold's bookkeeping)."""
        return [(dst, expr.replace("C[0]", "cx").replace("W[0]", "wx"))
                for dst, expr in self._pull_lines(p, self._fed, hold, self._gs_position)]

    def _prelude(self, plan: StepPlan, used: set[str], native: bool) -> list[str]:
        """The external signals the step reads (pure functions of time, so
        sampling them first changes no value; the recorder samples its own) and
        the midpoint hold's bookkeeping (the compiled step does that itself, from
        the jumps found here)."""
        def sample(into: str, time: str) -> list[str]:
            return [f"    {into}[{i}] = SIG{i}({time})" for i in range(self.n_s)
                    if not self._constant[i] and f"{into}[{i}]" in used]

        if not plan.midpoint:
            return sample("S", plan.signals_at)
        L = ["    js, je = JUMPS(t, h, hist[1] if hist[0] else 0.0)"]
        if not native:
            L += native_step.render_hold("python")
        return L + ["    tm = t + 0.5 * h"] + sample("S_mid", "tm") + sample("S", "th")

    def _python_calls(self, ops: list, pulls: dict) -> list[str]:
        """The FMI calls of the ops, in Python; a unit's fmi2SetReal only when an
        input changed (bit for bit)."""
        L = ["    T.value = t", "    H.value = h"]
        for op in ops:
            p = op[1]
            k = self._index[p.name]
            if op[0] == "set":
                L.append("    changed = False")
                for dst, expr in pulls[(p.name, op[2])]:
                    L += [f"    v = {expr}", f"    o = U[{dst}]",
                          "    if v != o or (v == 0.0 and copysign(1.0, v) != copysign(1.0, o)):",
                          f"        U[{dst}] = v", "        changed = True"]
                fmi3 = p.slave.fmi_version == 3   # FMI 3.0's get/set take nValues, its doStep four results
                L += ["    if changed:", f"        s = SET{k}(C{k}, IVR{k}, NIN{k}, IBUF{k}{f', NIN{k}' if fmi3 else ''})",
                      "        if s > 1:",
                      f"            fail(P{k}, 'fmi2SetReal', s, {'th' if op[3] else 't'}, IVR{k}, {p.n_in})"]
            elif op[0] == "do":
                results = "".join(f", R{k}_{i}" for i in range(4)) if p.slave.fmi_version == 3 else ""
                L += [f"    s = DO{k}(C{k}, T, H, 1{results})", "    if s > 1:", f"        fail(P{k}, 'fmi2DoStep', s, t)"]
            else:
                n_values = f", NOUT{k}" if p.slave.fmi_version == 3 else ""
                L += [f"    s = GET{k}(C{k}, OVR{k}, NOUT{k}, OBUF{k}{n_values})", "    if s > 1:",
                      f"        fail(P{k}, 'fmi2GetReal', s, {'th' if op[2] else 't'}, OVR{k}, {p.n_out})"]
        return L

    def _native_source(self, plan: StepPlan, ops: list, pulls: dict) -> str:
        """The C source of the ops (:class:`master.cosim.codegen.CStep`)."""
        c = native_step.CStep(plan.midpoint)
        for op in ops:
            k = self._index[op[1].name]
            fmi = op[1].slave.fmi_version
            if op[0] == "set":
                c.set_inputs(k, pulls[(op[1].name, op[2])], True, op[3], fmi)
            elif op[0] == "do":
                c.do_step(k, fmi)
            else:
                c.get_outputs(k, op[2], fmi)
        return c.source()

    def _compile_native(self, source: str, ns: dict):
        """The compiled step (or None, with a warning, when it cannot be compiled),
        its table of ports and its context of buffers put into ``ns``."""
        try:
            c_step = native_step.compile_step(source)
        except RuntimeError as exc:
            warnings.warn(f"the compiled master step is not available ({exc}); "
                          "using the Python step", RuntimeWarning)
            return None
        table = (native_step.Port * len(self.ports))()
        for k, p in enumerate(self.ports.values()):
            table[k] = native_step.Port(
                p.c.value, ctypes.cast(p.slave.c_set_real, c_void_p).value,
                ctypes.cast(p.slave.c_get_real, c_void_p).value, ctypes.cast(p.slave.c_do_step, c_void_p).value, ctypes.addressof(p.in_vr), p.n_in,
                ctypes.addressof(p.in_buf) if p.in_buf is not None else None,
                ctypes.addressof(p.out_vr), p.n_out,
                ctypes.addressof(p.out_buf) if p.out_buf is not None else None)
        self._c_table = table    # kept alive with the bus
        self._c_args = (c_double * 4)()
        self._c_error = (ctypes.c_int * 4)()
        self._c_context = native_step.Context(
            *(ctypes.addressof(a) for a in (self.U, self.Y, self.Y0, self.Ym, self.S, self.S_mid,
                                            self._c_args, self._history, self.C, self.W, self._c_error)),
            self._y_bytes)
        ns.update(CSTEP=c_step, PORTS=table, CTX=ctypes.byref(self._c_context), ARGS=self._c_args,
                  CFAIL=self._c_fail)
        return c_step

    @staticmethod
    def _native_call(midpoint: bool) -> list[str]:
        L = ["    ARGS[0] = t", "    ARGS[1] = h"]
        if midpoint:
            L += ["    ARGS[2] = js", "    ARGS[3] = je"]
        return L + ["    if CSTEP(PORTS, CTX):", "        CFAIL(t, th)"]

    @staticmethod
    def _bind(src: str, ns: dict, name: str) -> Callable[[float, float], None]:
        """``src`` compiled with every name of ``ns`` bound as a default argument
        (locals are the fastest lookups); registered with linecache."""
        names = sorted(n for n in ns if n != "__builtins__")
        factory = (f"def make({', '.join(names)}):\n"
                   + "".join(f"    {line}\n" for line in src.splitlines())
                   + "    return step\n")
        scope: dict = {}
        exec(compile(factory, register_source(name, factory), "exec"), scope)
        step = scope["make"](**{n: ns[n] for n in names})
        step.source = src
        return step

    def _c_fail(self, t: float, th: float) -> None:
        """Raise the error the compiled step recorded (as the Python step would)."""
        k, function, status, late = self._c_error
        p = list(self.ports.values())[k]
        name = native_step.FUNCTIONS[function]
        time = th if late else t
        if function == 0:
            self.fail(p, name, status, time, p.in_vr, p.n_in)
        elif function == 2:
            self.fail(p, name, status, time, p.out_vr, p.n_out)
        else:
            self.fail(p, name, status, time)

    def forget_inputs(self) -> None:
        """Make the next fmi2SetReal of every unit unconditional (after the
        units' states were restored, e.g. a rollback)."""
        for i in range(max(self.n_u, 1)):
            self.U[i] = math.nan

    # -- operations ---------------------------------------------------------------------
    def sample_signals(self, t: float, into=None) -> None:
        S = self.S if into is None else into
        for i, s in enumerate(self.signals):
            S[i] = s.value(t)

    def begin_midpoint_step(self, t: float, h: float) -> None:
        """Before a midpoint-hold step from ``t``: the hold's bookkeeping
        (:data:`master.cosim.plan.MIDPOINT_HOLD`: the outputs of t and t - h kept, the
        factors across the external signals' jumps), the signals sampled at t + h/2."""
        jump_at_start, jump_at_end = self.jumps(t, h, self.h_previous if self.has_history else 0.0)
        self._hold(h, jump_at_start, jump_at_end)
        self.sample_signals(t + 0.5 * h, self.S_mid)

    def set_hold(self, p: UnitPort, pull, t: float) -> None:
        if p.n_in:
            pull()
            s = p.set_real(p.component, p.in_vr, p.n_in, p.in_buf)
            if s > FMI2_WARNING:
                self.fail(p, "fmi2SetReal", s, t, p.in_vr, p.n_in)

    def reset_history(self) -> None:
        """Forget the slope (after a rollback or a change of step size)."""
        self.has_history = False

    def fail(self, p: UnitPort, function: str, status: int, t: float, vr=None, n: int = 0):
        p.slave.time = t
        p.slave._fail(function, status, vr, n)

    def set_inputs(self, p: UnitPort, t: float) -> None:
        if p.n_in:
            p.pull()
            s = p.set_real(p.component, p.in_vr, p.n_in, p.in_buf)
            if s > FMI2_WARNING:
                self.fail(p, "fmi2SetReal", s, t, p.in_vr, p.n_in)

    def get_outputs(self, p: UnitPort, t: float) -> None:
        if p.n_out:
            s = p.get_real(p.component, p.out_vr, p.n_out, p.out_buf)
            if s > FMI2_WARNING:
                self.fail(p, "fmi2GetReal", s, t, p.out_vr, p.n_out)

    def first_non_finite(self) -> str | None:
        """Name of the first non-finite output, or None."""
        bad = np.flatnonzero(~np.isfinite(self.y))
        return self.output_names[bad[0]] if bad.size else None


#: the pull each hold of a Set op uses (UnitPort attributes)
_PULLS = {None: "pull", "jacobi": "hold_jacobi", "gauss-seidel": "hold_gauss_seidel"}


def run_plan(bus: Bus, plan: StepPlan, t: float, h: float) -> None:
    """The plain loop: one step of ``plan`` from ``t``, op by op (the reference
    the generated steps are tested against)."""
    th = t + h
    if plan.midpoint:
        bus.begin_midpoint_step(t, h)
    bus.sample_signals(th if plan.signals_at == "th" else t)
    for op in plan.ops:
        p = op.port
        kind = type(op)
        if kind is Set:
            bus.set_hold(p, getattr(p, _PULLS[op.hold]), th if op.late else t)
        elif kind is Do:
            s = p.do_step(p.component, t, h, 1)
            if s > FMI2_WARNING:
                bus.fail(p, "fmi2DoStep", s, t)
        else:
            bus.get_outputs(p, th if op.late else t)


class Algorithm:
    """Fixed-step algorithm: ``initialize(t0)`` (the exchange at t0), then
    ``step(t, h)``.  Its :class:`~master.cosim.plan.StepPlan` is the order of one
    step; ``step`` is that plan interpreted (``bus.step_mode == "plain"``) or
    rendered (:meth:`Bus.make_step`)."""

    name = ""

    def __init__(self, bus: Bus):
        self.bus = bus
        self.plan = step_plan(self.name, bus.coupling, bus.exchange_mode, bus.propagation, bus.repull,
                              bus.gauss_seidel)
        self.exchange = exchange_plan(bus.coupling, bus.exchange_mode, bus.propagation, bus.repull)
        if bus.step_mode == "plain":
            plan = self.plan
            self.step = lambda t, h: run_plan(bus, plan, t, h)
            self.sources: dict[str, str] = {}
        else:
            self.step = bus.make_step(self.plan)
            self.sources = {"step.py": self.step.source}
            if self.step.c_source:
                self.sources["step.c"] = self.step.c_source

    def initialize(self, t0: float) -> None:
        run_plan(self.bus, self.exchange, t0, 0.0)


class Jacobi(Algorithm):
    """Every unit steps from t with the inputs of t; then the exchange at t + h."""
    name = "jacobi"


class GaussSeidel(Algorithm):
    """Units step one after another; each sees the t + h outputs of those before it."""
    name = "gauss-seidel"


ALGORITHMS: dict[str, type[Algorithm]] = {"jacobi": Jacobi, "gauss-seidel": GaussSeidel}


class StepDoubling:
    """Adaptive communication step by step doubling with rollback.

    From t, one step of H and, after rolling every unit back, two steps of H/2;
    the error is the largest scaled difference of the outputs.  Accepted steps
    keep the two half steps; H grows by 2 when the error is below 1/4 and halves
    on rejection, within [h_min, h_max].  Needs ``canGetAndSetFMUstate``.
    """

    def __init__(self, inner: Algorithm, h_min: float, h_max: float,
                 rtol: float = 1e-4, atol: float = 1e-6):
        self.inner = inner
        self.bus = inner.bus
        self.h_min, self.h_max = h_min, h_max
        self.rtol, self.atol = rtol, atol
        self.h = h_min
        self.rejected = 0
        self.accepted = 0
        self._states = {n: None for n in self.bus.ports}
        bus = self.bus
        self._buffers = (bus.Y, bus.U, bus.S, bus.S_mid, bus.Y0, bus.Ym, bus.C, bus.W)
        self._saved = [(c_double * len(b))() for b in self._buffers]
        self._saved_history = (False, 0.0)
        self._big = np.empty(self.bus.n_y)

    name = "adaptive"

    def initialize(self, t0: float) -> None:
        self.inner.initialize(t0)

    def _save(self) -> None:
        bus = self.bus
        for n, p in bus.ports.items():
            self._states[n] = p.slave.get_fmu_state(self._states[n])
        for dst, src in zip(self._saved, self._buffers):
            ctypes.memmove(dst, src, ctypes.sizeof(src))
        self._saved_history = (bus.has_history, bus.h_previous)

    def _restore(self) -> None:
        bus = self.bus
        for n, p in bus.ports.items():
            p.slave.set_fmu_state(self._states[n])
        for src, dst in zip(self._saved, self._buffers):
            ctypes.memmove(dst, src, ctypes.sizeof(src))
        bus.has_history, bus.h_previous = self._saved_history
        bus.forget_inputs()

    def free(self) -> None:
        for n, p in self.bus.ports.items():
            if self._states[n] is not None:
                try:
                    p.slave.free_fmu_state(self._states[n])
                except FmiError:
                    pass
                self._states[n] = None

    def advance(self, t: float, t_end: float) -> float:
        """Advance from ``t`` to exactly ``t_end`` with adaptive steps; returns t_end."""
        inner, bus = self.inner, self.bus
        while t < t_end - 1e-12:
            h = min(self.h, t_end - t)
            if h <= self.h_min * (1 + 1e-9) or h < 2e-12:
                inner.step(t, h)
                self.accepted += 1
                t += h
                continue
            self._save()
            inner.step(t, h)
            self._big[:] = bus.y
            self._restore()
            inner.step(t, h / 2)
            inner.step(t + h / 2, h / 2)
            y = bus.y
            scale = self.atol + self.rtol * np.maximum(np.abs(y), np.abs(self._big))
            err = float(np.max(np.abs(y - self._big) / scale)) if y.size else 0.0
            if err <= 1.0 or not math.isfinite(err) and h <= self.h_min:
                t += h
                self.accepted += 1
                if err < 0.25:
                    self.h = min(self.h_max, 2 * h)
            else:
                self._restore()
                self.rejected += 1
                self.h = max(self.h_min, h / 2)
        return t_end
