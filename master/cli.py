"""``python -m master``: run scenarios, write results a person can read.

Exit codes: 0 success, 2 usage or scenario error, 3 simulation failure,
130 interrupted.  User errors print one message, no traceback (``--debug``
shows it).
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import traceback
import zipfile
from pathlib import Path

from master.cosim.execution import deferred_sigint
from master.cosim.system import SystemCheckError
from master.errors import EXIT_FAILED, EXIT_INTERRUPTED, EXIT_OF_STATUS, EXIT_OK, EXIT_USAGE, UsageError
from master.outputs.files import OutputError, RunFolder, write_csv, write_json
from master.outputs.plots import plot_results
from master.scenario.document import build_system
from master.scenario.loader import load_scenario
from master.scenario.schema import ScenarioError, check_sampling, check_timing
from master.scenario.ssp import export_ssp
from master.studies import bench, report, sweep
from master.studies.runner import run_and_measure

EPILOG = "exit codes: 0 success, 2 usage or scenario error, 3 simulation failure, 130 interrupted"


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # exit 2 with one line, as argparse does, but never a traceback
        self.print_usage(sys.stderr)
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        raise SystemExit(EXIT_USAGE)


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="python -m master", description=__doc__.splitlines()[0], epilog=EPILOG)
    p.add_argument("--debug", action="store_true", help="show tracebacks")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    r = sub.add_parser("run", help="run one scenario", epilog=EPILOG,
                       description="Run a scenario file (or a shipped scenario name) by co-simulation.")
    r.add_argument("scenario", help="scenario file, or a name in scenarios/ (e.g. depth_change)")
    r.add_argument("--set", dest="overrides", action="append", default=[], metavar="K=V",
                   help="override a scenario parameter (speed_kn=9) or an FMU variable (compensator.K1=1.0)")
    r.add_argument("--out", help="output folder (default: runs/<scenario name>)")
    r.add_argument("--force", action="store_true", help="overwrite an existing output folder")
    r.add_argument("--reference", action="store_true",
                   help="also run the monolithic reference (same model code, no FMI) and compare")
    r.add_argument("--algorithm", choices=["jacobi", "gauss-seidel"], help="default: the scenario's")
    r.add_argument("--coupling", choices=["midpoint", "zoh"],
                   help="input hold over a step: midpoint (default, 2nd order) or zoh (classic, as libcosim)")
    r.add_argument("--exchange", choices=["propagated", "direct"], default="propagated",
                   help="Jacobi exchange: propagated (default: feedthrough outputs from the inputs of t+h) or "
                        "direct (outputs read right after the step: libcosim's fixed-step algorithm; with --coupling zoh)")
    r.add_argument("--step", type=float, help="communication step, s (default: the scenario's step_s)")
    r.add_argument("--adaptive", action="store_true",
                   help="adaptive communication step (step doubling with rollback)")
    r.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    r.add_argument("--quiet", action="store_true", help="no progress")
    r.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                   help="show tracebacks and write the generated step (step.py, step.c) into the run folder "
                        "(also: python -m master --debug run ...)")
    for name, text in (("linearize", "linearize the non-linear plant about its neutral trim; print A, B as JSON"),
                       ("roots", "print the linear model's roots, zeros and gains (Tables 06-10)")):
        q = sub.add_parser(name, help=text, epilog=EPILOG, description=text)
        if name == "linearize":
            q.add_argument("--speed-kn", type=float, default=9.0, help="command speed, kn (default 9)")
        else:
            q.add_argument("--speed-kn", type=float, action="append",
                           help="speed, kn (repeatable; default 1 to 15 kn)")
        q.add_argument("--json", action="store_true", help="JSON output")
        q.set_defaults(handler=cmd_analysis)
    r.set_defaults(handler=cmd_run)
    # the study tools: each has ``add_parser(subparsers, epilog)``, which adds its
    # parser with ``set_defaults(handler=...)``; a handler returns the exit code
    report.add_parser(sub, EPILOG)
    sweep.add_parser(sub, EPILOG)
    add_export_ssp_parser(sub, EPILOG)
    bench.add_parser(sub, EPILOG)
    return p


def _progress(t, t_end):
    print(f"\r  t = {t:8.1f} / {t_end:g} s", end="", file=sys.stderr, flush=True)


def cmd_run(args) -> int:
    """Validate everything, run (:func:`master.studies.runner.run_and_measure`), and
    write the run folder whole (or not at all): results.csv, metrics.json (with
    status and message), reference.csv, plots."""
    scenario = load_scenario(args.scenario, args.overrides)
    where = str(scenario.path) if scenario.path else scenario.name
    if args.step is not None:
        check_timing(scenario.start_time_s, scenario.stop_time_s, args.step, where, "--step")
        check_sampling(scenario.signals, args.step, where)
    folder = RunFolder(Path(args.out) if args.out else Path("runs") / scenario.name, force=args.force)
    system = build_system(scenario)
    show = not args.quiet and sys.stderr.isatty()
    with deferred_sigint() as interrupted, folder as staging:
        measured = run_and_measure(scenario, algorithm=args.algorithm, step_s=args.step, adaptive=args.adaptive,
                                   coupling=args.coupling, exchange=args.exchange,
                                   progress=_progress if show else None, system=system,
                                   reference=args.reference, debug=args.debug)
        res, metrics, status, message = measured.results, measured.metrics, measured.status, measured.message
        if show:
            print(file=sys.stderr)
        if args.debug and res.error is not None:
            traceback.print_exception(res.error)
        for text in measured.warnings:
            print(f"warning: {text}", file=sys.stderr)
        interrupted.escalate = False  # the results are written whatever the user presses now
        write_csv(staging / "results.csv", res)
        if measured.reference is not None:
            write_csv(staging / "reference.csv", measured.reference)
        write_json(staging / "metrics.json", metrics)
        if args.debug:  # the generated step, as it ran
            for name, text in res.sources.items():
                (staging / name).write_text(text, encoding="utf-8")
        if not args.no_plots and res.time.size and not interrupted.requested:
            interrupted.escalate = True
            _plots(res, staging, args.debug)
            interrupted.escalate = False
        out = folder.commit()
    print(f"{scenario.name}: {status}" + (f" ({message})" if message else ""))
    if status != "ok":
        print(f"error: {scenario.name} {status}: {message}", file=sys.stderr)
    for k in ("depth_reached_s", "overshoot_ft", "max_pitch_deg", "max_bow_plane_deg", "max_stern_plane_deg",
              "max_speed_loss_kn", "final_yaw_deg", "max_pitch_difference_deg", "max_depth_difference_ft"):
        if isinstance(metrics.get(k), (int, float)):
            print(f"  {k:26s} {metrics[k]:10.3f}")
    print(f"  wall time {res.wall_time_s:.2f} s; results in {out}")
    return EXIT_OF_STATUS[status]


def _plots(res, staging: Path, debug: bool) -> None:
    """PNG plots, drawn in a sub-folder and moved up only when all are done (an
    interrupted plot leaves no half-written PNG)."""
    tmp = staging / ".plots"
    try:
        tmp.mkdir()
        plot_results(res, tmp)
        for f in tmp.iterdir():
            os.replace(f, staging / f.name)
    except KeyboardInterrupt:
        print("interrupted: plots skipped", file=sys.stderr)
    except Exception as exc:  # a plot is not worth losing the results for
        if debug:
            traceback.print_exc()
        print(f"warning: plots skipped: {type(exc).__name__}: {exc}", file=sys.stderr)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def add_export_ssp_parser(subparsers, epilog: str) -> None:
    """``export-ssp``: see the module doc."""
    text = "write a scenario as an SSP 1.0 archive (libcosim and other SSP tools run it)"
    p = subparsers.add_parser("export-ssp", help=text, epilog=epilog, description=text[0].upper() + text[1:] + ".")
    p.add_argument("scenario", help="scenario file, or a name in scenarios/ (e.g. depth_change)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="K=V",
                   help="override a scenario parameter (speed_kn=9) or an FMU variable (compensator.K1=1.0)")
    p.add_argument("--out", required=True, metavar="FILE.ssp", help="the archive to write")
    p.add_argument("--force", action="store_true", help="overwrite an existing file")
    p.set_defaults(handler=cmd_export_ssp)


def cmd_export_ssp(args) -> int:
    out = Path(args.out)
    if out.suffix.lower() != ".ssp":
        raise UsageError(f"--out {out}: an SSP archive's name ends in .ssp")
    if out.exists() and not args.force:
        raise UsageError(f"--out {out}: exists (use --force to overwrite)")
    if out.is_dir():
        raise UsageError(f"--out {out}: is a folder")
    scenario = load_scenario(args.scenario, args.overrides)
    export_ssp(scenario, out)
    with zipfile.ZipFile(out) as z:
        fmus = [n for n in z.namelist() if n.endswith(".fmu")]
    generators = len(scenario.signal_specs)
    print(f"{out}: {len(scenario.units) + generators} components ({generators} signal generators), "
          f"{len(scenario.connections) + generators} connections, {len(fmus)} FMUs")
    return EXIT_OK


def cmd_analysis(args) -> int:
    from subpilot import analysis
    if args.command == "linearize":
        result = analysis.linearize(args.speed_kn)
    else:
        result = analysis.roots_table(args.speed_kn or range(1, 16))
    if args.json or args.command == "linearize":
        print(json.dumps(result, indent=2, default=_json_number))
    else:
        print(roots_text(list(result)))
    return EXIT_OK


def _json_number(x):
    if isinstance(x, complex):
        return [x.real, x.imag]
    return x.tolist() if hasattr(x, "tolist") else str(x)


def _root(z: complex) -> str:
    """A root as the thesis prints it: real, or a conjugate pair ``re +- j im``."""
    if abs(z.imag) < 1e-12:
        return f"{z.real:.4e}"
    return f"{z.real:.4e} +- j {abs(z.imag):.4e}"


def _roots(zs) -> str:
    out, seen = [], []
    for z in zs:
        z = complex(z)
        if abs(z.imag) > 1e-12 and any(abs(z.conjugate() - w) < 1e-12 + 1e-9 * abs(z) for w in seen):
            continue  # the conjugate of one already printed
        seen.append(z)
        out.append(_root(z))
    return ",  ".join(out)


def roots_text(rows: list[dict]) -> str:
    """Tables 06-10 of the thesis from the linear model, one block per table."""
    lines = ["Table 06 - characteristic roots", f"{'kn':>4s}  roots"]
    lines += [f"{row['speed_kn']:>4g}  {_roots(row['characteristic_roots'])}" for row in rows]
    for title, key in (("Table 07 - zeros of pitch/DS", "pitch_ds"), ("Table 08 - zeros of pitch/DB", "pitch_db"),
                       ("Table 09 - zeros of depth/DS", "depth_ds"), ("Table 10 - zeros of depth/DB", "depth_db")):
        lines += ["", title, f"{'kn':>4s}  {'gain':>12s}  zeros"]
        lines += [f"{row['speed_kn']:>4g}  {row[key]['gain']:>12.4e}  {_roots(row[key]['zeros'])}" for row in rows]
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:
        return int(exc.code or 0)
    debug = getattr(args, "debug", False)
    try:
        return args.handler(args)
    except (UsageError, ScenarioError, SystemCheckError, OutputError, FileNotFoundError) as exc:
        if debug:
            traceback.print_exc()
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        if debug:
            traceback.print_exc()
        print("interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except OSError as exc:  # the environment: a full disk, a folder without permission
        if debug:
            traceback.print_exc()
        print(f"error: {exc} (nothing was written)", file=sys.stderr)
        return EXIT_FAILED
    except Exception as exc:  # a bug: one line unless --debug
        if debug:
            traceback.print_exc()
        print(f"error: {type(exc).__name__}: {exc} (run with --debug for the traceback)", file=sys.stderr)
        return EXIT_FAILED
