"""``python -m master limit``: what the boat can do, the minimum time of a depth change.

For each ordered depth change at each speed, :func:`limit_case` solves the
optimal control problem of :mod:`.problem` (the plant's own equations traced by
CasADi, the physical actuators, section III's constraints as
:mod:`master.studies.criteria` judges them, IPOPT) on a mesh and on the mesh with
every interval halved (the refinement check: the optimum moves by less than
:data:`MESH_TOLERANCE` of itself), then once more with each constraint backed
off by :func:`.problem.replay_margins` (the overshoot's growing with the change),
whose commands are replayed open loop
through the plant and actuators FMUs (:mod:`.replay`) and judged by the
suite's code.  :mod:`.table` writes the table (``limit.json``, ``limit.csv``,
``limit.md``) with its provenance, and the designed compensator's times of
``specs`` beside the limit when asked.
"""
from __future__ import annotations

import time
from typing import Any, Iterable, Sequence

from master.errors import UsageError
from master.scenario.schema import PARAMETER_RANGES, ScenarioError, check_number
from master.studies.limit.problem import (FABS_SMOOTHING, OVERSHOOT_MARGIN_PER_FT, PLANTS, REPLAY_MARGINS,
                                          SQRT_SMOOTHING, Boat, Margins, Mesh, Solution, replay_margins, solve)
from master.studies.limit.replay import INITIAL_DEPTH_FT, replay

__all__ = ["limit_case", "LimitSolveError", "check_case", "parse_values", "Mesh", "MESH_TOLERANCE",
           "DEFAULT_MESH", "TOLERANCE"]

#: the mesh of the table: 40 intervals to the order, 10 more of their length after it, 4 RK4 sub-steps
#: each; 30 to 400 s, 12 sub-steps each
DEFAULT_MESH = Mesh(intervals=40, settle_intervals=30, horizon_s=400.0, substeps=4, after_intervals=10,
                    settle_substeps=12)
#: IPOPT's convergence tolerance (its ``tol``; constraints within 1e-9)
TOLERANCE = 1e-8
#: the refinement check: the optimum on the mesh halved moves by less than this fraction of itself
MESH_TOLERANCE = 0.005


class LimitSolveError(RuntimeError):
    """IPOPT did not converge (exit 3): its status and the iterate's largest constraint violation."""

    def __init__(self, solution: Solution, what: str):
        self.solution = solution
        super().__init__(f"limit: {what} of {solution.depth_change_ft:g} ft at {solution.speed_kn:g} kn "
                         f"({solution.plant}, {solution.mesh.total} intervals) "
                         f"did not converge: IPOPT {solution.status} after {solution.iterations} iterations, "
                         f"largest constraint violation {solution.max_violation:.3g}")


def check_case(speed_kn: float, depth_change_ft: float) -> None:
    """A speed and a depth change within the envelope of the scenarios (exit 2, ``ScenarioError``)."""
    check_number("speed_kn", speed_kn, "limit --speed-kn", PARAMETER_RANGES["speed_kn"])
    check_number("depth_change_ft", depth_change_ft, "limit --depth-change-ft", PARAMETER_RANGES["depth_change_ft"])
    if depth_change_ft == 0.0:
        raise ScenarioError("limit --depth-change-ft: depth_change_ft = 0 is not a depth change; allowed: "
                            "within +-1000 ft, not 0")
    if depth_change_ft < -INITIAL_DEPTH_FT:
        raise ScenarioError(f"limit --depth-change-ft: depth_change_ft = {depth_change_ft:g} rises above the "
                            f"surface from {INITIAL_DEPTH_FT:g} ft; allowed: at least -{INITIAL_DEPTH_FT:g} ft")


def parse_values(items: Iterable[str], option: str) -> list[float]:
    """Numbers of a repeatable option: each ``V`` or a range ``FROM:TO:STEP`` (both ends included)."""
    out: list[float] = []
    for item in items:
        parts = str(item).split(":")
        try:
            numbers = [float(p) for p in parts]
        except ValueError:
            raise UsageError(f"{option} {item!r}: a number or FROM:TO:STEP") from None
        if len(numbers) == 1:
            out.append(numbers[0])
        elif len(numbers) == 3 and numbers[2] > 0 and numbers[1] >= numbers[0]:
            start, stop, step = numbers
            n = int(round((stop - start) / step))
            values = [start + k * step for k in range(n + 1)]
            if abs(values[-1] - stop) > 1e-9 * max(1.0, abs(stop)):
                raise UsageError(f"{option} {item!r}: {stop:g} is not FROM plus a whole number of STEPs")
            out.extend(values)
        else:
            raise UsageError(f"{option} {item!r}: a number or FROM:TO:STEP with TO >= FROM and STEP > 0")
    return list(dict.fromkeys(out))


def limit_case(speed_kn: float, depth_change_ft: float, *, plant: str = "sixdof", mesh: Mesh = DEFAULT_MESH,
               tolerance: float = TOLERANCE, refine: bool = True, check_replay: bool = True,
               max_iterations: int = 3000) -> dict[str, Any]:
    """The minimum time of one depth change (see the module's doc).  Raises
    :class:`LimitSolveError` when a solve does not converge."""
    if plant not in PLANTS:
        raise UsageError(f"--plant {plant!r}: allowed: {', '.join(PLANTS)}")
    check_case(speed_kn, depth_change_ft)
    cpu0 = time.process_time()
    boat = Boat(speed_kn, plant)
    solves = {}
    coarse = _solved(solve(speed_kn, depth_change_ft, plant=plant, mesh=mesh, tolerance=tolerance, boat=boat,
                           max_iterations=max_iterations), "the problem")
    solves["mesh"] = coarse
    best = coarse
    if refine:
        best = solves["refined"] = _solved(solve(speed_kn, depth_change_ft, plant=plant, mesh=mesh.refined(),
                                                 tolerance=tolerance, boat=boat, guess=coarse),
                                           "the problem on the refined mesh")
    doc: dict[str, Any] = {
        "speed_kn": float(speed_kn), "depth_change_ft": float(depth_change_ft), "plant": plant,
        "minimum_time_s": best.time_s, "mesh_time_s": coarse.time_s,
        "mesh_change_s": best.time_s - coarse.time_s if refine else None,
        "mesh_within_tolerance": None if not refine else abs(best.time_s - coarse.time_s) < MESH_TOLERANCE * best.time_s,
    }
    if check_replay:
        margins = replay_margins(depth_change_ft)
        backed = solves["backed_off"] = _solved(
            solve(speed_kn, depth_change_ft, plant=plant, mesh=mesh, margins=margins, tolerance=tolerance,
                  boat=boat, guess=coarse), "the problem with the replay's margins")
        played = replay(backed)
        bound = backed.time_s + abs(doc["mesh_change_s"] or 0.0)
        reached = played.get("depth_reached_s")
        doc["backed_off_time_s"] = backed.time_s
        doc["replay_margins"] = margins.as_dict()
        doc["replay"] = {k: v for k, v in played.items() if k != "signals"}
        doc["replay"]["time_bound_s"] = bound
        doc["replay"]["within_time"] = reached is not None and reached <= bound
        doc["replay"]["holds"] = bool(played["passed"] and doc["replay"]["within_time"])
        doc["replay_signals"] = played.get("signals")
        doc["backed_off_solution"] = backed
    doc["solves"] = {name: {"status": s.status, "iterations": s.iterations, "max_violation": s.max_violation,
                            "cpu_s": s.cpu_s, "time_s": s.time_s, "intervals": s.mesh.total}
                     for name, s in solves.items()}
    doc["solution"] = best
    doc["cpu_s"] = time.process_time() - cpu0
    return doc


def _solved(solution: Solution, what: str) -> Solution:
    if not solution.success:
        raise LimitSolveError(solution, what)
    return solution


def provenance(mesh: Mesh, tolerance: float, plant: str) -> dict[str, Any]:
    """What the table was computed with: solver, mesh, tolerance, margins, smoothing, the coefficient file's hash."""
    import casadi

    from master.outputs.provenance import coefficients_hash
    return {"solver": f"IPOPT through CasADi {casadi.__version__} (Opti, direct multiple shooting)",
            "plant": plant, "mesh": mesh.as_dict(), "refined_mesh": mesh.refined().as_dict(),
            "tolerance": tolerance, "mesh_tolerance": MESH_TOLERANCE, "replay_margins": REPLAY_MARGINS.as_dict(),
            "overshoot_margin_per_ft": OVERSHOOT_MARGIN_PER_FT,
            "smoothing": {"fabs": FABS_SMOOTHING, "sqrt_ft_s": SQRT_SMOOTHING},
            "coefficients_sha256": coefficients_hash()}


#: exit code of a table one of whose replays breaks a constraint or whose refinement moves too far
EXIT_NOT_PROVEN = 1


def exit_code_of(rows: Sequence[dict[str, Any]]) -> int:
    """0 if every replay holds and every refinement is within its tolerance, else 1."""
    bad = [r for r in rows if r.get("mesh_within_tolerance") is False
           or ("replay" in r and not r["replay"]["holds"])]
    return EXIT_NOT_PROVEN if bad else 0
