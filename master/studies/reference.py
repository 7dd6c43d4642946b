"""The monolithic reference: a scenario as one ODE, from the same model code.

The units are the very classes the FMUs wrap (:data:`subpilot.registry.UNITS`,
looked up by each FMU's model name, built with the scenario's parameters), but
nothing goes through FMI and nothing is held over a communication step: the
whole system ``X' = F(t, X)`` is integrated at once, the external signals
evaluated at each instant.  The difference between a co-simulation and this
reference is the coupling error of the co-simulation.

Two integrators:

* ``method="rk4"`` (default): classical RK4 with a fixed step equal to the
  plant's internal sub-step (``max_substep_s``, 0.01 s by default), so that the
  ratio of wall times isolates what co-simulation costs; ``project`` (actuator
  clamps) after every step;
* ``method="DOP853"`` (or any :func:`scipy.integrate.solve_ivp` method): adaptive,
  restarted at every signal breakpoint.
"""
from __future__ import annotations

import math
import time as _time
from typing import Any

import numpy as np

from master.cosim.execution import Results
from master.scenario.document import Scenario, build_system
from master.cosim.signals import breakpoints


class MonolithicSystem:
    """The units of a checked system as one ODE."""

    def __init__(self, scenario: Scenario, system=None):
        from subpilot.registry import UNITS
        self.scenario = scenario
        self.system = system or build_system(scenario)
        sysm = self.system
        self.names = sysm.propagation_order()
        self.units = {}
        for name in self.names:
            u = sysm.units[name]
            cls = UNITS.get(u.info.model_name)
            if cls is None:
                raise ValueError(f"unit '{name}': no model class for {u.info.model_name} in subpilot.registry")
            self.units[name] = cls(**u.parameters)
        fed = {c.target: c for c in sysm.connections}
        self.signals = scenario.signals
        # per unit: how to build each input: ("out", unit, index, factor, offset) | ("sig", name) | ("const", v)
        self.index = {n: {o: i for i, o in enumerate(type(self.units[n]).OUTPUTS)} for n in self.names}
        self.plans = {}
        for n in self.names:
            plan = []
            info = sysm.units[n].info
            for inp in type(self.units[n]).INPUTS:
                q = f"{n}.{inp}"
                if q in fed:
                    c = fed[q]
                    plan.append(("out", c.source_unit, self.index[c.source_unit][c.source_var], c.factor, c.offset))
                elif q in self.signals:
                    plan.append(("sig", self.signals[q]))
                elif inp not in sysm.units[n].start and inp in type(self.units[n]).INPUT_DEFAULTS:
                    plan.append(("const", self.units[n].default_input(inp)))   # an optional input's default
                else:
                    start = sysm.units[n].start.get(inp, info.variables[inp].start)
                    plan.append(("const", float(start or 0.0)))
            self.plans[n] = plan
        self.outputs = {n: [0.0] * len(type(self.units[n]).OUTPUTS) for n in self.names}
        self.slices = {}

    def _inputs(self, n: str, t: float) -> list[float]:
        vals = []
        for item in self.plans[n]:
            kind = item[0]
            if kind == "out":
                vals.append(item[3] * self.outputs[item[1]][item[2]] + item[4])
            elif kind == "sig":
                vals.append(item[1].value(t))
            else:
                vals.append(item[1])
        return vals

    def initialize(self, t0: float) -> np.ndarray:
        order = self.system.gauss_seidel_order()
        for n in order:
            unit = self.units[n]
            unit.initialize(t0, self._inputs(n, t0))
            self.outputs[n] = list(unit.outputs(t0, self._inputs(n, t0)))
        parts, k = [], 0
        for n in self.names:
            x = np.asarray(self.units[n].state_vector(), float)
            self.slices[n] = slice(k, k + x.size)
            k += x.size
            parts.append(x)
        return np.concatenate(parts) if parts else np.zeros(0)

    def evaluate(self, t: float, X: np.ndarray) -> dict[str, list[float]]:
        """Outputs of every unit at (t, X), in propagation order; returns inputs."""
        for n in self.names:
            self.outputs[n] = list(self.units[n].outputs_at(t, X[self.slices[n]], self._inputs(n, t)))
        return {n: self._inputs(n, t) for n in self.names}

    def derivatives(self, t: float, X: np.ndarray) -> np.ndarray:
        inputs = self.evaluate(t, X)
        dX = np.empty_like(X)
        for n in self.names:
            s = self.slices[n]
            dX[s] = self.units[n].derivatives(t, X[s], inputs[n])
        return dX

    def project(self, t: float, X: np.ndarray) -> np.ndarray:
        inputs = self.evaluate(t, X)
        for n in self.names:
            s = self.slices[n]
            X[s] = self.units[n].project(t, X[s], inputs[n])
        return X

    def record_row(self, t: float, X: np.ndarray) -> list[float]:
        self.evaluate(t, X)
        row = [v for n in self.system.units for v in self.outputs[n]]
        return row + [s.value(t) for s in self.signals.values()]

    def column_names(self) -> tuple[list[str], list[str | None]]:
        names, units = [], []
        for n in self.system.units:
            info = self.system.units[n].info
            for o in type(self.units[n]).OUTPUTS:
                names.append(f"{n}.{o}")
                units.append(info.variables[o].unit)
        for q in self.signals:
            u, _, v = q.partition(".")
            names.append(q)
            units.append(self.system.units[u].info.variables[v].unit)
        return names, units


def _plant_substep(system) -> float:
    steps = [float(u.parameters.get("max_substep_s", u.info.variables["max_substep_s"].start))
             for u in system.units.values() if "max_substep_s" in u.info.variables]
    return min(steps) if steps else 0.01


def run_reference(scenario: Scenario, method: str = "rk4", step_s: float | None = None,
                  rtol: float = 1e-9, atol: float = 1e-9, progress=None) -> Results:
    """Integrate the scenario monolithically; results on the record grid;
    ``progress(t, t_end)`` (RK4) about a hundred times a run, as the co-simulation's."""
    wall0 = _time.perf_counter()
    mono = MonolithicSystem(scenario)
    t0, t1 = scenario.start_time_s, scenario.stop_time_s
    h_rec = scenario.record_interval_s
    n_rec = int(round((t1 - t0) / h_rec))
    grid = t0 + h_rec * np.arange(n_rec + 1)
    grid[-1] = t1
    X = mono.initialize(t0)
    rows = [mono.record_row(t0, X)]
    status, message = "ok", ""
    try:
        if method == "rk4":
            h = step_s or _plant_substep(mono.system)
            f = mono.derivatives
            t = t0
            for k in range(1, n_rec + 1):
                t_next = grid[k]
                n = max(1, math.ceil((t_next - t) / h - 1e-9))
                hh = (t_next - t) / n
                for i in range(n):
                    ti = t + i * hh
                    k1 = f(ti, X)
                    k2 = f(ti + hh / 2, X + hh / 2 * k1)
                    k3 = f(ti + hh / 2, X + hh / 2 * k2)
                    k4 = f(ti + hh, X + hh * k3)
                    X = mono.project(ti + hh, X + hh / 6 * (k1 + 2 * k2 + 2 * k3 + k4))
                t = t_next
                if not np.isfinite(X).all():
                    raise FloatingPointError(f"reference state not finite at t = {t:g} s")
                rows.append(mono.record_row(t, X))
                if progress is not None and (k % max(1, n_rec // 100) == 0 or k == n_rec):
                    progress(t, t1)
        else:
            from scipy.integrate import solve_ivp
            cuts = [t0] + breakpoints(list(mono.signals.values()), t0, t1) + [t1]
            for a, b in zip(cuts, cuts[1:]):
                sel = grid[(grid > a + 1e-12) & (grid <= b + 1e-12)]
                sol = solve_ivp(mono.derivatives, (a, b), X, method=method, t_eval=sel, rtol=rtol, atol=atol)
                if not sol.success:
                    raise FloatingPointError(f"solve_ivp ({method}) failed on [{a}, {b}]: {sol.message}")
                for j, tj in enumerate(sol.t):
                    rows.append(mono.record_row(tj, sol.y[:, j]))
                X = sol.y[:, -1] if sol.t.size and abs(sol.t[-1] - b) < 1e-12 else \
                    solve_ivp(mono.derivatives, (a, b), X, method=method, rtol=rtol, atol=atol).y[:, -1]
    except (FloatingPointError, ValueError, RuntimeError) as exc:
        status, message = "failed", f"reference: {exc}"
    names, units = mono.column_names()
    data = np.array(rows, float)
    return Results(grid[:len(rows)].copy(), names, units, data, status, message,
                   _time.perf_counter() - wall0, scenario, {"method": method})


def compare(cosim: Results, ref: Results) -> dict[str, Any]:
    """Largest ``|co-simulation - reference|`` per common output, on the reference's grid."""
    out = {}
    for name in ref.names:
        if name in cosim and cosim.time.size and ref.time.size:
            a = np.interp(ref.time, cosim.time, cosim[name])
            out[name] = float(np.max(np.abs(a - ref[name])))
    return {"max_abs_difference": out, "reference_wall_time_s": ref.wall_time_s}
