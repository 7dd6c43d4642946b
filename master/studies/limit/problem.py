"""The minimum-time depth change as an optimal control problem (issue 29, item 1).

The boat: the plant's own equations, traced.  :func:`subpilot.compiled.rebound`
runs :func:`subpilot.sixdof.derivatives` (and the functions it calls) with the
elementary functions of :data:`subpilot.sixdof.ELEMENTARY` bound to CasADi's
(:data:`CASADI_ELEMENTARY`), on CasADi symbols for the vertical-plane states and
on the plant unit's own constants (:class:`subpilot.plant.SixDofPlant`: the
coefficient file, the neutral trim of the command speed); ``--plant linear``
uses the linear model's matrices (:func:`subpilot.linear.state_matrices`, what
:class:`subpilot.plant.LinearPlant` integrates).  No equation is written here.

The vertical plane: the lateral states v, p, r, roll, yaw and the rudder are the
float 0.0, not symbols.  With them 0 the lateral forces Y, K, N vanish term by
term and the mass matrix has no lateral-vertical coupling, so v_dot = p_dot =
r_dot = 0: the vertical plane is an exact invariant of the 6-DOF equations, not an
approximation.  ``sign(v)`` is evaluated at the float 0 (CasADi's sign, 0 there,
as :func:`subpilot.sixdof.sign`): the terms ``Y'v|r| sign(v) ...`` vanish identically and
no smoothing of the lateral terms enters.  In the vertical plane three terms are
not smooth: ``Z'w|q| sign(w) |w| |q| = Z'w|q| w |q|``, ``M'|w|q |w| q`` and the C1 ``w |w|``
of ``Z'w|w|``, ``M'w|w|`` (the cross-flow speed ``sqrt(v^2 + w^2) = |w|``, whose derivative
CasADi would evaluate as 0/0 at w = 0, the start of every run).  IPOPT stalls on their
kinks (it cycles without converging), so the tracer binds ``fabs`` to
sqrt(x^2 + e^2), e = :data:`FABS_SMOOTHING`, and ``sqrt`` to sqrt(x + e^2),
e = :data:`SQRT_SMOOTHING`: each moves its value by at most its epsilon (1e-5 in the
argument's unit, rad/s for ``|q|``; 1e-3 ft/s for ``|w|``), and the optimum by 0.02 s at
3 kn, 100 ft against epsilons ten times smaller (233.13 s against 233.11 s); the
replay (:mod:`.replay`) then runs the commands on the plant unit itself, with
the exact functions.

The actuators: the physical ones (:data:`subpilot.actuator.PHYSICAL_ACTUATOR`):
``angle' = sat_rate((command - angle)/T)``, the command limited to the plane
schedule before the lag.  The rate limit is made a constraint on the command,
``|command - angle| <= rate T`` (35.02 deg): from any angle the set of rates this
allows is exactly the set the rate-limited lag reaches with commands within the
schedule, so the formulation is exact, and on it the lag alone moves the angle
(the optimal command is the one the rate limiter would pass through
unchanged).  Over a mesh interval the command is held and the lag is solved
exactly (``command + (angle0 - command) exp(-t/T)``, as the actuator unit steps);
the plant is integrated by classical RK4 in equal sub-steps seeing that angle.

Constraints (section III as :mod:`master.studies.criteria` judges them), at every
RK4 sub-step of both phases: ``|pitch| <= 2 deg``; depth <= order + the overshoot
limit (5 % of changes up to 100 ft, 5 ft above); for a change section III gives
no time (300 ft), the depth at the end within 5 ft of the order, as specs judges
it; each plane command within the schedule at the speed u of that sub-step (34.38 deg, and 0.015 rad/ft times the
straight line of LIM(U) above 11.82 ft/s: :func:`subpilot.compensators.limit_line_ft`
traced, so min(40 ft, line) = LIM(U), within 0.005 ft at the break) and 35 deg.

Phases: phase 1, ``intervals`` of T1/N (T1 free, minimised), ends on the ordered
depth: T1 is the time the order is first reached; phase 2, ``after_intervals`` of
the same length (where the overshoot peaks) and ``settle_intervals`` over the rest
of the horizon, to 400 s after the order (the specification suite's run), every
constraint held.  Each interval's command is held (piecewise
constant), the plant integrated by ``substeps`` RK4 sub-steps.  The problem is
solved by direct multiple shooting with IPOPT (CasADi's ``nlpsol`` through
``Opti``), the states scaled to their typical magnitudes.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from subpilot import sixdof
from subpilot.actuator import PHYSICAL_ACTUATOR, PlaneActuators
from subpilot.compensators import LIMIT_LOW_SPEED_FT, limit_line_ft
from subpilot.compiled import rebound
from subpilot.conversions import DEG_PER_RAD, RAD_PER_DEG, kn_to_fps
from subpilot.linear import state_matrices
from subpilot.plant import SixDofPlant

from master.studies import criteria, thesis_tables as thesis

#: abs(x) traced as sqrt(x^2 + FABS_SMOOTHING^2) (the unit of x: rad/s for q, ft/s for w)
FABS_SMOOTHING = 1e-5
#: the cross-flow speed sqrt(v^2 + w^2) traced as sqrt(v^2 + w^2 + SQRT_SMOOTHING^2), ft/s
SQRT_SMOOTHING = 1e-3
PLANTS = ("sixdof", "linear")


def casadi_elementary():
    """What :data:`subpilot.sixdof.ELEMENTARY` is bound to when CasADi traces the plant."""
    import casadi as ca
    names = {"sin": ca.sin, "cos": ca.cos, "sign": ca.sign,
             "fabs": lambda x: ca.sqrt(x * x + FABS_SMOOTHING ** 2),
             "sqrt": lambda x: ca.sqrt(x + SQRT_SMOOTHING ** 2)}
    assert set(names) == set(sixdof.ELEMENTARY)
    return names


@dataclass(frozen=True)
class Margins:
    """How far inside each constraint the optimum is held (the replay's margins):
    pitch deg, overshoot ft, plane command within its schedule deg, the rate limit's
    command-angle gap deg, and the depth to reach beyond the order ft."""
    pitch_deg: float = 0.0
    overshoot_ft: float = 0.0
    command_deg: float = 0.0
    gap_deg: float = 0.0
    reach_ft: float = 0.0

    def as_dict(self) -> dict[str, float]:
        return dict(self.__dict__)


#: the margins of the replay (item 2) of a change up to 100 ft: each constraint backed off by these
REPLAY_MARGINS = Margins(pitch_deg=0.05, overshoot_ft=0.1, command_deg=0.1, gap_deg=0.1, reach_ft=0.02)
#: the overshoot margin per ft of change beyond 100 ft: the replay's overshoot exceeds the backed-off
#: optimizer's by up to 0.013 ft on 10 ft, 0.077 ft on 100 ft and 0.14 ft on 300 ft (11 kn each; the
#: shipped tables), growing with the change, so the 0.1 ft of 100 ft grows at 0.1 % of the change
OVERSHOOT_MARGIN_PER_FT = 0.001


def replay_margins(depth_change_ft: float) -> Margins:
    """The replay's margins of a change: :data:`REPLAY_MARGINS`, the overshoot's
    the larger of its 0.1 ft and :data:`OVERSHOOT_MARGIN_PER_FT` times the change
    (0.1 ft up to 100 ft, 0.3 ft on 300 ft)."""
    overshoot = max(REPLAY_MARGINS.overshoot_ft, OVERSHOOT_MARGIN_PER_FT * abs(depth_change_ft))
    return Margins(**{**REPLAY_MARGINS.as_dict(), "overshoot_ft": overshoot})


@dataclass(frozen=True)
class Mesh:
    """The discretisation: ``intervals`` of T1/intervals in phase 1 (to the order); in
    phase 2 first ``after_intervals`` more of that length (where the overshoot peaks),
    then ``settle_intervals`` to ``horizon_s`` s; ``substeps`` RK4 sub-steps per interval,
    ``settle_substeps`` in the settling intervals (longer: their sub-steps as short)."""
    intervals: int = 40
    settle_intervals: int = 30
    horizon_s: float = 400.0
    substeps: int = 4
    after_intervals: int = 10
    settle_substeps: int = 12

    def refined(self) -> "Mesh":
        """Every interval halved (twice the intervals, the same sub-steps per interval)."""
        return Mesh(2 * self.intervals, 2 * self.settle_intervals, self.horizon_s, self.substeps,
                    2 * self.after_intervals, self.settle_substeps)

    @property
    def total(self) -> int:
        """The number of intervals."""
        return self.intervals + self.after_intervals + self.settle_intervals

    def as_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


class Boat:
    """The vertical-plane dynamics of one plant at one speed, as CasADi functions.

    State: (u ft/s, w ft/s, q rad/s, theta rad, depth change ft) for the 6-DOF plant,
    (z_dot ft/s, q rad/s, theta rad, depth change ft) for the linear one, then the
    stern and bow plane angles (deg).  Control: the stern and bow plane commands (deg).
    """

    def __init__(self, speed_kn: float, plant: str = "sixdof"):
        import casadi as ca
        if plant not in PLANTS:
            raise ValueError(f"plant={plant!r}; allowed: {PLANTS}")
        self.plant, self.speed_kn = plant, float(speed_kn)
        self.u_c = kn_to_fps(self.speed_kn)
        actuators = PlaneActuators(**PHYSICAL_ACTUATOR)
        channel = actuators.channels[0]
        self.time_constant_s = channel.time_constant_s
        self.rate_limit_deg_s = channel.rate_limit_deg_s
        self.max_angle_deg = channel.max_angle_deg
        self.schedule_deg_per_ft = channel.schedule_gain_rad_per_ft * DEG_PER_RAD
        if plant == "sixdof":
            unit = SixDofPlant(command_speed_kn=self.speed_kn)
            coef, ship = unit.model.coef, unit.model.ship
            traced = rebound(vars(sixdof), ("forces", "_dot6", "derivatives", "depth_rate"),
                             casadi_elementary())["derivatives"]
            s = ca.SX.sym("s", 5)
            planes = ca.SX.sym("planes", 2)
            x12 = [s[0], 0.0, s[1], 0.0, s[2], 0.0, 0.0, s[3], 0.0, 0.0, 0.0, s[4]]
            d = traced(coef, ship, x12, planes[0] * RAD_PER_DEG, planes[1] * RAD_PER_DEG, 0.0)
            rhs = ca.vertcat(*(d[i] for i in (sixdof.U, sixdof.W, sixdof.Q, sixdof.THETA, sixdof.Z0)))
            self.initial = np.array([self.u_c, 0.0, 0.0, 0.0, 0.0])
            self.theta_index, self.depth_index, self.u_index = 3, 4, 0
            self.scale = np.array([self.u_c, 1.0, 0.01, 0.03, 100.0])
        else:
            A, B = state_matrices(self.u_c)
            s = ca.SX.sym("s", 4)
            planes = ca.SX.sym("planes", 2)
            top = ca.mtimes(ca.DM(A), s[0:3]) + ca.mtimes(ca.DM(B), planes * RAD_PER_DEG)
            rhs = ca.vertcat(top, s[0])
            self.initial = np.array([0.0, 0.0, 0.0, 0.0])
            self.theta_index, self.depth_index, self.u_index = 2, 3, None
            self.scale = np.array([1.0, 0.01, 0.03, 100.0])
        self.n_plant = s.shape[0]
        self.rhs = ca.Function("rhs", [s, planes], [rhs])

    def speed(self, x):
        """The forward speed (ft/s) of a state: u, or the linear model's constant u_c."""
        return self.u_c if self.u_index is None else x[self.u_index]

    def schedule_limits(self, x):
        """The plane-command bounds at state ``x`` (deg): the low-speed schedule and
        the mechanical limit as numbers, the straight line of LIM(U) in u."""
        low = min(self.max_angle_deg, self.schedule_deg_per_ft * LIMIT_LOW_SPEED_FT)
        if self.u_index is None:    # the linear model's speed is the constant u_c
            low = min(low, self.schedule_deg_per_ft * limit_line_ft(self.u_c))
        return low, self.schedule_deg_per_ft * limit_line_ft(self.speed(x))

    def interval(self, substeps: int):
        """F(x0, c, h) -> (x at the end, the states at the ``substeps`` sub-step ends):
        the command ``c`` held for ``h`` s, the lag solved exactly, RK4 on the plant."""
        import casadi as ca
        n = self.n_plant
        x0 = ca.SX.sym("x0", n + 2)
        c = ca.SX.sym("c", 2)
        h = ca.SX.sym("h")
        T = self.time_constant_s
        a0 = x0[n:n + 2]

        def angle(t):
            return c + (a0 - c) * ca.exp(-t / T)

        dt = h / substeps
        p = x0[0:n]
        states = []
        for j in range(substeps):
            t = j * dt
            k1 = self.rhs(p, angle(t))
            k2 = self.rhs(p + 0.5 * dt * k1, angle(t + 0.5 * dt))
            k3 = self.rhs(p + 0.5 * dt * k2, angle(t + 0.5 * dt))
            k4 = self.rhs(p + dt * k3, angle(t + dt))
            p = p + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
            states.append(ca.vertcat(p, angle(t + dt)))
        return ca.Function("interval", [x0, c, h], [states[-1], ca.horzcat(*states)])


@dataclass
class Solution:
    """One solved problem: the time to the order, the commands and the states on
    the mesh, the solver's account."""
    speed_kn: float
    depth_change_ft: float
    plant: str
    mesh: Mesh
    margins: Margins
    time_s: float                  #: the time to first reach the order (phase 1), s
    times_s: np.ndarray            #: the mesh nodes of both phases, s
    commands_deg: np.ndarray       #: (intervals, 2): stern, bow command on each interval, deg
    states: np.ndarray             #: (nodes, n): the states at the nodes
    status: str                    #: IPOPT's return status
    success: bool
    iterations: int
    max_violation: float           #: the largest constraint violation of the last iterate
    cpu_s: float                   #: process CPU time of the solve, s
    tolerance: float
    info: dict[str, Any] = field(default_factory=dict)

    def command_at(self, t) -> np.ndarray:
        """The held commands (stern, bow) at times ``t`` (s): the interval's command;
        after the horizon the last one."""
        t = np.atleast_1d(np.asarray(t, float))
        k = np.searchsorted(self.times_s, t, side="right") - 1
        k = np.clip(k, 0, len(self.commands_deg) - 1)
        return self.commands_deg[k]


def mesh_times(mesh: Mesh, t1: float) -> np.ndarray:
    """The nodes (s) of both phases for a time ``t1`` to the order."""
    h1 = t1 / mesh.intervals
    t2 = t1 + mesh.after_intervals * h1
    return np.concatenate([h1 * np.arange(mesh.intervals + mesh.after_intervals + 1),
                           np.linspace(t2, mesh.horizon_s, mesh.settle_intervals + 1)[1:]])


def overshoot_limit_ft(change_ft: float) -> float:
    return criteria.overshoot_requirement_ft(change_ft)


def solve(speed_kn: float, depth_change_ft: float, *, plant: str = "sixdof", mesh: Mesh = Mesh(),
          margins: Margins = Margins(), tolerance: float = 1e-8, guess: Solution | None = None,
          boat: Boat | None = None, print_level: int = 0, max_iterations: int = 3000) -> Solution:
    """The minimum time to first reach a depth change of ``depth_change_ft`` (ft, +
    deeper) at ``speed_kn``, on ``mesh``, each constraint backed off by ``margins``;
    ``guess``: a solution to start from (interpolated onto this mesh); at most
    ``max_iterations`` IPOPT iterations."""
    import casadi as ca
    boat = boat or Boat(speed_kn, plant)
    sign = 1.0 if depth_change_ft > 0 else -1.0
    change = abs(depth_change_ft)
    n = boat.n_plant
    nx = n + 2
    N1, Na, N2, M = mesh.intervals, mesh.after_intervals, mesh.settle_intervals, mesh.substeps
    N, M2 = mesh.total, mesh.settle_substeps
    opti = ca.Opti()
    # the states scaled to their typical magnitudes (ft/s, rad/s, rad, ft, deg)
    scale = np.concatenate([boat.scale, [30.0, 30.0]])
    Xs = opti.variable(nx, N + 1)
    X = ca.diag(ca.DM(scale)) @ Xs
    Us = opti.variable(2, N)
    U = 30.0 * Us
    T1s = opti.variable()
    T1 = 100.0 * T1s
    h1 = T1 / N1
    h2 = (mesh.horizon_s - (N1 + Na) * h1) / N2
    H = ca.horzcat(ca.repmat(h1, 1, N1 + Na), ca.repmat(h2, 1, N2))
    x0 = np.concatenate([boat.initial, [0.0, 0.0]])
    opti.subject_to(X[:, 0] == x0)
    # the depth change as "deeper is positive" in the problem: a rise is the mirror
    # image only for the linear model, so the sign is carried into the constraints
    z, th = boat.depth_index, boat.theta_index
    pitch_max = (thesis.PITCH_DEVIATION_LIMIT_DEG - margins.pitch_deg) * RAD_PER_DEG
    depth_max = change + overshoot_limit_ft(change) - margins.overshoot_ft
    gap_max = boat.rate_limit_deg_s * boat.time_constant_s - margins.gap_deg
    low, _ = boat.schedule_limits(x0)
    Nf = N1 + Na                   # the intervals of the phase-1 length
    end1, sub1 = boat.interval(M).map(Nf)(X[:, 0:Nf], U[:, 0:Nf], H[:, 0:Nf])
    end2, sub2 = boat.interval(M2).map(N2)(X[:, Nf:N], U[:, Nf:N], H[:, Nf:N])
    opti.subject_to(X[:, 1:N + 1] == ca.horzcat(end1, end2))
    sub = ca.horzcat(sub1, sub2)
    depth_of = lambda x: sign * x[z, :]
    opti.subject_to(opti.bounded(-pitch_max, sub[th, :], pitch_max))
    opti.subject_to(depth_of(sub) <= depth_max)
    opti.subject_to(opti.bounded(-(low - margins.command_deg), U, low - margins.command_deg))
    gap = U - X[n:n + 2, 0:N]
    opti.subject_to(opti.bounded(-gap_max, gap, gap_max))
    if boat.u_index is not None:
        _schedule_line(opti, boat, X, U, sub, margins, mesh)
    opti.subject_to(depth_of(X[:, N1]) == change + margins.reach_ft)
    if criteria.time_requirement_s(speed_kn, change) is None:
        # section III gives no time for this change: specs judges the depth kept at the
        # end of the run instead (within DEPTH_KEPT_FT of the order)
        opti.subject_to(depth_of(X[:, N]) >= change - criteria.DEPTH_KEPT_FT + margins.overshoot_ft)
    opti.subject_to(T1 >= 1.0)
    opti.subject_to(h2 >= 0.01)   # the settling intervals of positive length (0.01 s at least)
    opti.minimize(T1)
    _initial_guess(opti, (Xs, scale), (Us, 30.0), (T1s, 100.0), boat, mesh, sign, change, guess)
    opti.solver("ipopt", {"print_time": False},
                {"print_level": print_level, "tol": tolerance, "max_iter": max_iterations, "sb": "yes",
                 "constr_viol_tol": 1e-9})
    cpu0 = time.process_time()
    try:
        value, ok = opti.solve().value, True
    except RuntimeError:
        value, ok = opti.debug.value, False
    cpu = time.process_time() - cpu0
    stats = opti.stats()
    t1 = float(value(T1))
    return Solution(speed_kn=float(speed_kn), depth_change_ft=float(depth_change_ft), plant=boat.plant, mesh=mesh,
                    margins=margins, time_s=t1, times_s=mesh_times(mesh, t1),
                    commands_deg=np.asarray(value(U)).T.reshape(N, 2), states=np.asarray(value(X)).T,
                    status=str(stats.get("return_status")), success=ok and bool(stats.get("success")),
                    iterations=int(stats.get("iter_count", 0)), max_violation=_largest_violation(opti, value),
                    cpu_s=cpu, tolerance=tolerance)


def _schedule_line(opti, boat: Boat, X, U, sub, margins: Margins, mesh: Mesh) -> None:
    """The schedule's straight line in u, at the nodes and at every sub-step (each
    interval's command against the speeds it is held over)."""
    import casadi as ca
    N, Nf, M, M2 = mesh.total, mesh.intervals + mesh.after_intervals, mesh.substeps, mesh.settle_substeps
    start_line = boat.schedule_limits(X[:, 0:N])[1] - margins.command_deg
    line = boat.schedule_limits(sub)[1] - margins.command_deg
    held = ca.horzcat(*[ca.repmat(U[:, k], 1, M if k < Nf else M2) for k in range(N)])
    for command, bound in ((U, start_line), (held, line)):
        for row in (0, 1):
            opti.subject_to(ca.vec(command[row, :] - bound) <= 0)
            opti.subject_to(ca.vec(-command[row, :] - bound) <= 0)


def _largest_violation(opti, value) -> float:
    """The largest violation of any constraint by the iterate (0 if none)."""
    g = np.asarray(value(opti.g)).ravel()
    lbg, ubg = np.asarray(value(opti.lbg)).ravel(), np.asarray(value(opti.ubg)).ravel()
    return float(np.max(np.concatenate([[0.0], lbg - g, g - ubg])))


def _initial_guess(opti, X, U, T1, boat: Boat, mesh: Mesh, sign: float, change: float,
                   guess: Solution | None) -> None:
    """Initial values of the scaled variables (each given as (variable, scale)): the
    guess's solution interpolated onto this mesh (a linear model's states mapped to
    the 6-DOF's: u = u_c, w = z_dot + u_c theta), or a smooth depth profile."""
    N1, N = mesh.intervals, mesh.total
    (Xv, xscale), (Uv, uscale), (Tv, tscale) = X, U, T1
    if guess is not None:
        t1 = guess.time_s
        times = mesh_times(mesh, t1)
        old = guess.states
        if guess.plant == "linear" and boat.plant == "sixdof":
            z_dot, q, theta, depth, ds, db = old.T
            old = np.column_stack([np.full_like(z_dot, boat.u_c), z_dot + boat.u_c * theta, q, theta, depth, ds, db])
        xs = np.column_stack([np.interp(times, guess.times_s, old[:, i]) for i in range(old.shape[1])])
        opti.set_initial(Xv, (xs / xscale).T)
        opti.set_initial(Uv, guess.command_at(0.5 * (times[:-1] + times[1:])).T / uscale)
        opti.set_initial(Tv, t1 / tscale)
        return
    t1 = change / (0.06 * boat.u_c) + 10.0
    frac = np.concatenate([np.linspace(0.0, 1.0, N1 + 1), np.ones(N - N1)])
    xs = np.tile(np.concatenate([boat.initial, [0.0, 0.0]]), (N + 1, 1))
    xs[:, boat.depth_index] = sign * change * (3 * frac ** 2 - 2 * frac ** 3)
    opti.set_initial(Xv, (xs / xscale).T)
    opti.set_initial(Uv, np.zeros((2, N)))
    opti.set_initial(Tv, t1 / tscale)
