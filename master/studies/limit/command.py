"""The ``limit`` sub-command of ``python -m master`` (:mod:`master.cli` registers it)."""
from __future__ import annotations

import sys
import time

from master.errors import EXIT_FAILED, UsageError

EPILOG = ("exit codes: 0 every case solved and proven (replay holds, refinement within its tolerance), "
          "1 a replay breaks a constraint or a refinement moves too far, 2 usage or out-of-envelope value "
          "(before anything runs), 3 the solver did not converge (its status and largest constraint violation)")


def add_limit_parser(subparsers, epilog: str) -> None:
    p = subparsers.add_parser(
        "limit", epilog=EPILOG,
        help="the minimum time of a depth change: an optimal control problem on the plant's own equations",
        description="The minimum time to first reach an ordered depth change, subject over 400 s to section "
                    "III's constraints (plane commands within the speed schedule and 35 deg, pitch below 2 deg, "
                    "overshoot within its limit) with the physical actuators, solved by IPOPT (CasADi) on the "
                    "6-DOF equations (or the linear model); each optimum checked on the mesh halved and replayed "
                    "open loop through the plant and actuators FMUs.")
    p.add_argument("--speed-kn", action="append", default=[], metavar="KN",
                   help="speed, kn: a number or FROM:TO:STEP (repeatable; default 3)")
    p.add_argument("--depth-change-ft", action="append", default=[], metavar="FT",
                   help="ordered depth change, ft, + deeper: a number or FROM:TO:STEP (repeatable; default 100)")
    p.add_argument("--plant", choices=("sixdof", "linear"), default="sixdof",
                   help="sixdof (default): the non-linear 6-DOF plant; linear: the linear vertical-plane model")
    p.add_argument("--intervals", type=int, default=None, metavar="N",
                   help="mesh intervals to the order (default 40; a quarter as many more of their length "
                        "after it, three quarters to 400 s; refined to twice as many)")
    p.add_argument("--max-iterations", type=int, default=3000, metavar="N",
                   help="IPOPT's iteration limit (default 3000); reaching it is exit 3")
    p.add_argument("--no-refine", action="store_true", help="skip the refinement check")
    p.add_argument("--no-replay", action="store_true", help="skip the replay through the FMUs")
    p.add_argument("--compensator", action="append", default=[], metavar="NAME",
                   help="also run the specification suite's depth changes of these speeds with this compensator "
                        "(steady_state, total_decoupling, designed or an FMU path; repeatable) and table its "
                        "times beside the minimum")
    p.add_argument("--out", metavar="DIR", help="write DIR/limit.json, DIR/limit.csv, DIR/limit.md")
    p.add_argument("--plot", action="store_true",
                   help="with --out: also DIR/limit_times.png, the minimum time against speed beside each "
                        "--compensator's time and section III's required time")
    p.add_argument("--force", action="store_true", help="write into a --out folder that is not empty")
    p.add_argument("--json", action="store_true", help="print the table as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.set_defaults(handler=cmd_limit)


def cmd_limit(args) -> int:
    import json

    from master.outputs.files import checked_out_folder
    from master.studies import limit
    from master.studies.limit import table
    speeds = limit.parse_values(args.speed_kn or ["3"], "--speed-kn")
    changes = limit.parse_values(args.depth_change_ft or ["100"], "--depth-change-ft")
    for kn in speeds:
        for ft in changes:
            limit.check_case(kn, ft)
    if args.max_iterations < 1:
        raise UsageError(f"--max-iterations {args.max_iterations}: at least 1")
    mesh = limit.DEFAULT_MESH
    if args.intervals is not None:
        if args.intervals < 4:
            raise UsageError(f"--intervals {args.intervals}: at least 4")
        mesh = limit.Mesh(args.intervals, (3 * args.intervals) // 4, mesh.horizon_s, mesh.substeps,
                          max(1, args.intervals // 4), mesh.settle_substeps)
    if args.plot and not args.out:
        raise UsageError("--plot: needs --out DIR (the figure is DIR/limit_times.png)")
    out = checked_out_folder(args.out, args.force)
    comps = {}
    if args.compensator:
        comps = _compensator_times(args.compensator, speeds, changes, args.quiet)
    rows = []
    wall0 = time.perf_counter()
    for kn in speeds:
        for ft in changes:
            try:
                doc = limit.limit_case(kn, ft, plant=args.plant, mesh=mesh, refine=not args.no_refine,
                                       check_replay=not args.no_replay, max_iterations=args.max_iterations)
            except limit.LimitSolveError as exc:
                print(f"error: {exc}", file=sys.stderr)
                return EXIT_FAILED
            doc["compensators"] = {name: times.get(table.spec_run_name(kn, ft)) for name, times in comps.items()
                                   if times.get(table.spec_run_name(kn, ft))}
            row = table.row_of(doc)
            rows.append(row)
            if not args.quiet and not args.json:
                rep = row.get("replay") or {}
                print(f"limit: {ft:g} ft at {kn:g} kn ({args.plant}): minimum {row['minimum_time_s']:.2f} s"
                      + (f" (refined mesh {row['mesh_change_s']:+.3f} s)" if row["mesh_change_s"] is not None else "")
                      + (f"; replay {rep['depth_reached_s']:.2f} s, overshoot {rep['overshoot_ft']:.2f} ft, pitch "
                         f"{rep['max_pitch_deg']:.3f} deg, {'holds' if rep['holds'] else 'DOES NOT HOLD'}"
                         if rep and rep.get("depth_reached_s") is not None else ""), flush=True)
    prov = limit.provenance(mesh, limit.TOLERANCE, args.plant)
    doc = table.document(rows, prov)
    if out is not None:
        table.write_outputs(out, doc)
        if args.plot:
            from master.studies.limit.figure import plot_times
            plot_times(out, doc)
    print(json.dumps(doc, indent=1) if args.json else table.console_table(rows))
    if not args.json:
        cpu = sum(r["cpu_s"] for r in rows)
        print(f"limit: {len(rows)} cases, {cpu:.1f} s CPU ({cpu / len(rows):.1f} s a case), "
              f"wall time {time.perf_counter() - wall0:.1f} s"
              + (f"; {out / 'limit.md'}" if out is not None else ""))
    return limit.exit_code_of(rows)


def _compensator_times(names, speeds, changes, quiet: bool) -> dict[str, dict[str, dict]]:
    """Each compensator's figures (time to depth, overshoot, pitch, passed) on the
    specification suite's depth changes among these speeds and changes."""
    from master.studies import specs
    from master.studies.limit.table import spec_run_name
    known = {r.run for r in specs.spec_suite("limited")}
    wanted = [spec_run_name(kn, ft) for kn in speeds for ft in changes if spec_run_name(kn, ft) in known]
    if not wanted:
        return {}
    docs = specs.run_specs(names, only=wanted, progress=not quiet and sys.stderr.isatty())
    return {d["compensator"]: {r["run"]: {"depth_reached_s": r["depth_reached_s"], "overshoot_ft": r["overshoot_ft"],
                                          "max_pitch_deg": r["max_pitch_deg"], "passed": r["passed"]}
                               for r in d["results"]} for d in docs}
