"""``python -m master``: run scenarios, write results a person can read.

Exit codes: 0 success, 2 usage or scenario error, 3 simulation failure,
130 interrupted.  User errors print one message, no traceback (``--debug``
shows it).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import signal
import sys
import time
import traceback
from pathlib import Path

#: when this process reached the command line (``run`` tells the whole time it took)
_STARTED = time.perf_counter()

# what ``run`` needs; each other sub-command imports its study module in its own
# functions (the report, the specification suite, scipy and Dask cost a fresh ``run``
# most of a second: see build_parser)
from master.cosim.execution import deferred_sigint
from master.cosim.system import SystemCheckError
from master.errors import (EXIT_FAILED, EXIT_INTERRUPTED, EXIT_OF_STATUS, EXIT_OK, EXIT_USAGE, UsageError,
                           UsageErrors)
from master.outputs.files import OutputError, RunFolder, checked_out_folder, write_csv, write_json
from master.outputs.plots import plot_results
from master.scenario.document import build_system, fmu_dir
from master.scenario.loader import load_scenario
from master.scenario.loader import SCENARIO_DIR
from master.scenario.schema import PARAMETER_RANGES, ScenarioError, check_number, check_sampling, check_timing
from master.scenario.expressions import parse_overrides
from master.scenario.units import FMI_VERSIONS, UNIT_SETS, describe, describe_fmi, use_fmi, use_units
from master.studies.runner import run_and_measure

EPILOG = "exit codes: 0 success, 2 usage or scenario error, 3 simulation failure, 130 interrupted"
#: the errors of a user (exit 2, one line each, no traceback)
USER_ERRORS = (UsageError, ScenarioError, SystemCheckError, OutputError, FileNotFoundError)


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # exit 2 with one line, as argparse does, but never a traceback
        self.print_usage(sys.stderr)
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        raise SystemExit(EXIT_USAGE)


def _plain(text: str) -> str:
    """Help text from a docstring, without its RST double backticks."""
    return text.replace("``", "")


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The parser of every sub-command, or with ``command`` (a sub-command's name) of
    that one only: building the others imports their study modules (``analyze``
    python-control, ``report`` and ``specs`` the compensators and scipy)."""
    p = _Parser(prog="python -m master", description=_plain(__doc__.splitlines()[0]), epilog=EPILOG)
    p.add_argument("--debug", action="store_true", help="show tracebacks")
    p.add_argument("--version", action="version", version=f"subpilot {_version()}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    # each ``add_*_parser(subparsers, epilog)`` adds its parser with
    # ``set_defaults(handler=...)``; a handler returns the exit code
    for add in dict.fromkeys(add for name, add in COMMANDS.items() if command in (None, name)):
        add(sub, EPILOG)
    return p


def command_of(argv: list[str]) -> str | None:
    """The sub-command ``argv`` names (its first word that is not an option), if it
    is one; None otherwise (then the whole parser is built, to list them all)."""
    word = next((a for a in argv if not a.startswith("-")), None)
    return word if word in COMMANDS else None


def add_list_parser(sub, epilog: str) -> None:
    ls = sub.add_parser("list", help="list the shipped scenarios, one line each", epilog=epilog,
                        description="The shipped scenarios (scenarios/*.toml): name and description.")
    ls.set_defaults(handler=cmd_list)


def add_critical_speed_parser(sub, epilog: str) -> None:
    cs = sub.add_parser("critical-speed", epilog=epilog,
                        help="the speed at which each plane's steady effect on depth rate reverses",
                        description="Critical speeds of the stern and bow planes: where the steady (DC) gain of "
                                    "depth rate to the plane (pitch free, the other plane at zero) crosses zero "
                                    "in the linear model of the non-linear plant.")
    cs.add_argument("--json", action="store_true", help="JSON output")
    cs.set_defaults(handler=cmd_critical_speed)


def add_run_parser(sub, epilog: str) -> None:
    r = sub.add_parser("run", help="run one scenario", epilog=epilog,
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
    _add_units_option(r)
    _add_fmi_option(r)
    r.add_argument("--step", type=float, help="communication step, s (default: the scenario's step_s)")
    r.add_argument("--adaptive", action="store_true",
                   help="adaptive communication step (step doubling with rollback)")
    r.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    r.add_argument("--quiet", action="store_true", help="no progress")
    r.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                   help="show tracebacks and write the generated step (step.py, step.c) into the run folder "
                        "(also: python -m master --debug run ...)")
    r.set_defaults(handler=cmd_run)


def add_analysis_parsers(sub, epilog: str) -> None:
    """``linearize`` and ``roots``."""
    for name, text in (("linearize", "linearize the non-linear plant about its neutral trim; print A, B as JSON"),
                       ("roots", "print the linear model's roots, zeros and gains (Tables 06-10)")):
        q = sub.add_parser(name, help=text, epilog=epilog, description=text)
        if name == "linearize":
            q.add_argument("--speed-kn", type=float, default=9.0, help="command speed, kn (default 9)")
        else:
            q.add_argument("--speed-kn", type=float, action="append",
                           help="speed, kn (repeatable; default 1 to 15 kn)")
        q.add_argument("--json", action="store_true", help="JSON output")
        q.set_defaults(handler=cmd_analysis)


class _Progress:
    """The progress line of ``run`` on a terminal: what runs (``label``: the
    co-simulation, then the reference), simulated time, per cent done and the wall
    time left, estimated from the wall time since the first step (redrawn in place).
    Until the first step it says that the units are being set up."""

    def __init__(self, start_time_s: float, label: str = "", units: int = 0):
        self.clock = time.perf_counter
        self.start_time_s, self.label = start_time_s, label
        self.wall0 = None
        if units:
            self._show(f"  setting up: loading {units} FMUs and the step ...")

    def _show(self, text: str) -> None:
        print("\r" + text.ljust(66), end="", file=sys.stderr, flush=True)

    def __call__(self, t: float, t_end: float) -> None:
        from master.studies.sweep.progress import duration_text
        if self.wall0 is None:   # the first step: the time left is estimated from here on
            self.wall0, self.t0 = self.clock(), t
        span = t_end - self.t0
        done = min(1.0, max(0.0, (t - self.t0) / span)) if span > 0 else 1.0
        text = f"  {self.label}t = {t:8.1f} / {t_end:g} s  {100 * done:3.0f} %"
        if done > 0:
            left = (self.clock() - self.wall0) * (1 - done) / done
            text += f"  about {duration_text(left)} left"
        self._show(text)


class _Checks:
    """Checks that need no run, each made whatever the others found: call one as
    ``checks(function, *args)`` (its result, or None if it raised a user error), then
    :meth:`done` raises what they found, every error at once."""

    def __init__(self):
        self.errors: list[Exception] = []

    def __call__(self, check, *args, **kwargs):
        try:
            return check(*args, **kwargs)
        except USER_ERRORS as exc:
            self.errors.append(exc)
            return None

    def done(self) -> None:
        if len(self.errors) == 1:
            raise self.errors[0]
        if self.errors:
            raise UsageErrors(self.errors)


def _add_units_option(p) -> None:
    p.add_argument("--units", choices=UNIT_SETS, default="python",
                   help="the Python FMUs (default) or their native twins, <Name>Native, where the build has one "
                        "(the units without one stay Python; the command says which on stderr)")


def _tell_units(units: str, lines) -> None:
    """On stderr, for a unit set other than Python: what ran native and what stayed Python."""
    if units != "python":
        _tell(lines)


def _tell_fmi(fmi: str, lines) -> None:
    """On stderr, for ``--fmi 3``: which units run FMI 3.0 builds and which stay FMI 2.0."""
    if fmi != "2":
        _tell(lines)


def _tell(lines) -> None:
    for line in dict.fromkeys(lines):
        print(line, file=sys.stderr)


def _add_fmi_option(p) -> None:
    p.add_argument("--fmi", choices=FMI_VERSIONS, default="2",
                   help="3: each unit's FMI 3.0 build, <Name>3, where the build has one (today the native twins': "
                        "with --units native); the units without one stay FMI 2.0 (said on stderr)")


def _load_with_units(args):
    """load_scenario of the command's scenario and --set, on the FMUs of --units and --fmi
    (said on stderr)."""
    scenario = load_scenario(args.scenario, args.overrides)
    choices = use_units(scenario, args.units, fmu_dir())
    if args.units != "python":
        print(describe(choices), file=sys.stderr)
    if getattr(args, "fmi", "2") != "2":
        print(describe_fmi(use_fmi(scenario, args.fmi, fmu_dir())), file=sys.stderr)
    return scenario


def _run_inputs(args):
    """The scenario, run folder and system of ``run``, each checked before anything is
    said: the scenario's values (--step, --set against the FMUs), then --out."""
    checks = _Checks()
    scenario = checks(_load_with_units, args)
    system = None
    if scenario is not None:
        if args.step is not None:
            where = str(scenario.path) if scenario.path else scenario.name
            checks(check_timing, scenario.start_time_s, scenario.stop_time_s, args.step, where, "--step")
            checks(check_sampling, scenario.signals, args.step, where)
        system = checks(build_system, scenario)
    folder = None
    if args.out or scenario is not None:
        folder = checks(RunFolder, Path(args.out) if args.out else Path("runs") / scenario.name, force=args.force)
    checks.done()
    return scenario, folder, system


def cmd_run(args) -> int:
    """Validate everything, run (:func:`master.studies.runner.run_and_measure`), and
    write the run folder whole (or not at all): results.csv, metrics.json (with
    status and message), reference.csv, plots."""
    scenario, folder, system = _run_inputs(args)
    show = not args.quiet and sys.stderr.isatty()
    with deferred_sigint() as interrupted, folder as staging:
        progress = _Progress(scenario.start_time_s, units=len(system.units)) if show else None
        measured = run_and_measure(scenario, algorithm=args.algorithm, step_s=args.step, adaptive=args.adaptive,
                                   coupling=args.coupling, exchange=args.exchange, progress=progress,
                                   system=system, reference=args.reference, debug=args.debug, units=args.units,
                                   fmi=args.fmi,
                                   reference_progress=_Progress(scenario.start_time_s, "reference: ")
                                   if show else None)
        res, metrics, status, message = measured.results, measured.metrics, measured.status, measured.message
        if show:
            print(file=sys.stderr)
        if args.debug and res.error is not None:
            traceback.print_exception(res.error)
        for text in scenario.warnings + measured.warnings:
            print(f"warning: {text}", file=sys.stderr)
        interrupted.escalate = False  # the results are written whatever the user presses now
        write_csv(staging / "results.csv", res)
        if measured.reference is not None:
            write_csv(staging / "reference.csv", measured.reference)
        write_json(staging / "metrics.json", metrics)
        if args.debug:  # the generated step, as it ran
            for name, text in res.sources.items():
                (staging / name).write_text(text, encoding="utf-8")
        if not args.no_plots and res.time.size > 1 and not interrupted.requested:
            interrupted.escalate = True
            _plots(res, staging, args.debug, measured.reference)
            interrupted.escalate = False
        out = folder.commit()
    _summary(scenario, res, metrics, status, message, out)
    if "reference" in metrics:
        print("  " + reference_line(metrics["reference"]["max_abs_difference"]))
    print("  " + wall_time_line(res.wall_time_s, metrics.get("reference", {}).get("reference_wall_time_s"),
                                time.perf_counter() - _STARTED) + (f"; results in {out}" if status == "ok" else ""))
    return EXIT_OF_STATUS[status]


def wall_time_line(cosim_s: float, reference_s: float | None, total_s: float) -> str:
    """Where the command's time went: the co-simulation, the reference (if it ran),
    and the whole command, set-up, files and plots included."""
    parts = [f"co-simulation {cosim_s:.2f} s"] + ([f"reference {reference_s:.2f} s"] if reference_s else [])
    return f"wall time {total_s:.2f} s in all ({', '.join(parts)}; the rest: start, files and plots)"


def reference_line(differences: dict) -> str:
    """One line: the largest ``|co-simulation - reference|`` of depth (ft) and pitch (deg)."""
    parts = [f"max |{what} difference| {differences[name]:.2g} {unit}"
             for what, name, unit in (("depth", "plant.depth_ft", "ft"), ("pitch", "plant.pitch_deg", "deg"))
             if name in differences]
    return "reference: " + (", ".join(parts) or "no common depth or pitch signal") + \
        " (co-simulation - monolithic reference; reference.csv)"


#: what the console summary shows, by the scenario's kind (the rest is in metrics.json)
SUMMARY_KEYS = {
    "depth_change": ("depth_reached_s", "overshoot_ft", "max_pitch_deg", "max_bow_plane_deg",
                     "max_stern_plane_deg", "max_speed_loss_kn"),
    "turn": ("max_depth_deviation_ft", "final_yaw_deg", "max_pitch_deg", "max_speed_loss_kn"),
    "out_of_trim": ("final_depth_error_ft", "final_pitch_error_deg", "overshoot_ft", "max_pitch_deg"),
    "open_loop": ("max_pitch_difference_deg", "max_z_dot_difference_fps", "max_depth_difference_ft"),
    "turning_circle": ("advance_ft", "transfer_ft", "tactical_diameter_ft", "steady_turning_diameter_ft",
                       "steady_speed_kn", "max_roll_deg"),
    "zigzag": ("time_to_first_reversal_s", "first_overshoot_yaw_deg", "second_overshoot_yaw_deg",
               "first_overshoot_pitch_deg", "second_overshoot_pitch_deg", "period_s"),
    "jammed_stern_plane": ("max_depth_excursion_ft", "max_pitch_deg", "time_to_arrest_s", "depth_at_arrest_ft"),
}


def _summary(scenario, res, metrics, status, message, out) -> None:
    """One line of status; a failed run says so once (on stderr, with the unit, the
    variable and the time) and shows no metrics of its partial results."""
    if status != "ok":
        t_end = f" at t = {res.time[-1]:g} s" if res.time.size else ""
        print(f"{scenario.name}: {status}{t_end}; partial results in {out}")
        print(f"error: {scenario.name} {status}: {message}", file=sys.stderr)
        return
    print(f"{scenario.name}: ok")
    if message:                     # e.g. a jammed-stern-plane run that ended at the plant's limits
        print(f"  {message}")
    if res.info.get("stopped_by_stop_when"):
        print(f"  ended at t = {res.info['end_time_s']:g} s: {res.info['stop_when']} turned nonzero")
    kind = scenario.document.get("kind", "depth_change")
    for k in SUMMARY_KEYS.get(kind, SUMMARY_KEYS["depth_change"]):
        if isinstance(metrics.get(k), (int, float)):
            print(f"  {k:28s} {metrics[k]:10.3f}")


#: set (to anything but ``""`` or ``0``) to let a plot that fails fail the run (exit 3)
#: instead of being skipped with a warning; tests/conftest.py sets it, so that a bug in
#: the plots fails every test that runs ``run`` with plots, not only a test of the PNGs
STRICT_PLOTS_ENV = "SUBPILOT_STRICT_PLOTS"


def _plots(res, staging: Path, debug: bool, reference=None) -> None:
    """PNG plots (with the specification bands, and the reference if it ran), drawn
    in a sub-folder and moved up only when all are done (an interrupted plot leaves
    no half-written PNG).  A plot that fails is skipped with a warning (the results
    are kept), or, with :data:`STRICT_PLOTS_ENV` set, raises."""
    from master.studies.report.bands import spec_guides
    tmp = staging / ".plots"
    try:
        tmp.mkdir()
        plot_results(res, tmp, reference=reference, guides=spec_guides(res))
        for f in tmp.iterdir():
            os.replace(f, staging / f.name)
    except KeyboardInterrupt:
        print("interrupted: plots skipped", file=sys.stderr)
    except Exception as exc:  # a plot is not worth losing the results for
        if os.environ.get(STRICT_PLOTS_ENV, "") not in ("", "0"):
            raise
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
    _add_units_option(p)
    _add_fmi_option(p)
    p.set_defaults(handler=cmd_export_ssp)


def cmd_export_ssp(args) -> int:
    import zipfile
    from master.scenario.ssp import export_ssp, signal_generator_model
    out = Path(args.out)
    if out.suffix.lower() != ".ssp":
        raise UsageError(f"--out {out}: an SSP archive's name ends in .ssp")
    if out.exists() and not args.force:
        raise UsageError(f"--out {out}: exists (use --force to overwrite)")
    if out.is_dir():
        raise UsageError(f"--out {out}: is a folder")
    scenario = _load_with_units(args)
    # the signals swapped as the units are (--units native: no Python in the archive)
    export_ssp(scenario, out, generator=signal_generator_model(args.units, getattr(args, "fmi", "2")))
    with zipfile.ZipFile(out) as z:
        fmus = [n for n in z.namelist() if n.endswith(".fmu")]
    generators = len(scenario.signal_specs)
    print(f"{out}: {len(scenario.units) + generators} components ({generators} signal generators), "
          f"{len(scenario.connections) + generators} connections, {len(fmus)} FMUs")
    return EXIT_OK


def _version() -> str:
    try:
        from importlib.metadata import version
        return version("subpilot")
    except Exception:   # not installed (run from a checkout)
        import subpilot
        return subpilot.__version__


def cmd_list(args) -> int:
    import tomllib
    for path in sorted(SCENARIO_DIR.glob("*.toml")):
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
        print(f"{path.stem:32s} {doc.get('description', '')}")
    return EXIT_OK


def cmd_critical_speed(args) -> int:
    from subpilot import analysis
    found = [analysis.critical_speed_kn(plane) for plane in analysis.PLANES]
    for f in found:   # confirmed by simulation: the plane held at 5 deg for 300 s
        sim = analysis.simulated_critical_speed(f["plane"], f["speed_kn"]) if f["speed_kn"] is not None else None
        f["simulated_speed_kn"] = sim["speed_kn"] if sim else None
        f["simulated_bracket"] = sim["bracket"] if sim else []
    if args.json:
        print(json.dumps(found, indent=2))
    else:
        for f in found:
            speed = "none in 0.5-20 kn" if f["speed_kn"] is None else f"{f['speed_kn']:.3f} kn"
            sim = f["simulated_speed_kn"]
            line = (f"{f['plane']:6s} plane: critical speed {speed} in the linear model (steady depth-rate gain "
                    f"{f['gain_below']:+.4g} below, {f['gain_above']:+.4g} above, ft/s per rad)")
            if f["simulated_bracket"]:
                rates = ", ".join(f"{b['depth_rate_fps']:+.2g} ft/s at {b['speed_kn']:.2f} kn"
                                  for b in f["simulated_bracket"])
                line += (f"; {'%.2f kn' % sim if sim is not None else 'no reversal within 4 kn'} in the non-linear "
                         f"plant (plane held at 5 deg for 300 s; final depth rate {rates})")
            print(line)
    return EXIT_OK


def _check_speeds(args) -> None:
    """The speeds of linearize and roots within the envelope, before anything runs."""
    speeds = [args.speed_kn] if args.command == "linearize" else (args.speed_kn or [])
    for v in speeds:
        try:
            check_number("--speed-kn", v, args.command, PARAMETER_RANGES["speed_kn"])
        except ScenarioError as exc:
            raise UsageError(str(exc)) from None


def cmd_analysis(args) -> int:
    from subpilot import analysis
    _check_speeds(args)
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


# -- report ------------------------------------------------------------------------------
def add_report_parser(subparsers, epilog: str) -> None:
    """``report``: the thesis suite (:mod:`master.studies.report`)."""
    from master.studies import report
    p = subparsers.add_parser(
        "report", help="run the thesis suite and write the report (report.md, report.html)", epilog=epilog,
        description="Run the thesis's runs (Tables 01-05 and 11-13, total decoupling, section V) from the "
                    "shipped scenario files, in parallel processes, compute Tables 06-10 from the linear model, "
                    "and write DIR/report.md, DIR/report.html (the same, one self-contained page, figures "
                    "embedded), DIR/report.json and DIR/figures/.")
    p.add_argument("--out", default="runs/report", help="output folder (default runs/report)")
    p.add_argument("--workers", type=int, default=None, help="worker processes (default: os.cpu_count())")
    p.add_argument("--quick", action="store_true",
                   help=f"communication step {report.QUICK_STEP_S:g} s instead of the scenarios' 0.01 s (labelled)")
    p.add_argument("--only", action="append", default=[], metavar="GROUP",
                   help=f"run only these groups (repeatable or comma-separated): {', '.join(report.GROUPS)} "
                        "(roots: Tables 06-10, no runs); specs: none (with --specs)")
    p.add_argument("--no-figures", action="store_true", help="skip the figures (about a fifth of the time)")
    p.add_argument("--specs", action="append", nargs="+", default=[], metavar="FILE",
                   help="add the compensators side by side from saved python -m master specs --json results "
                        "(specs.json of specs --out DIR, whose run folders give the figures); with --only specs "
                        "the report runs nothing else")
    p.add_argument("--force", action="store_true", help="overwrite an existing report folder")
    _add_units_option(p)
    _add_fmi_option(p)
    p.add_argument("--quiet", action="store_true", help="no progress")
    p.set_defaults(handler=cmd_report)


def cmd_report(args) -> int:
    from master.studies import report
    from master.studies.report.specs_section import load_specs
    groups = [g.strip() for item in args.only for g in item.split(",") if g.strip()] or list(report.GROUPS)
    saved = load_specs([f for item in args.specs for f in item])
    if "specs" in groups:
        if not saved:
            raise UsageError("--only specs: needs --specs FILE (saved python -m master specs --json results)")
        groups = [g for g in groups if g != "specs"]
    try:
        specs = report.thesis_suite(groups)
    except ValueError as exc:
        raise UsageError(f"--only: {exc}") from None
    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers {args.workers}: must be at least 1")
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out}: exists and is not a folder")
    if out.is_dir() and any(out.iterdir()) and not args.force:
        raise UsageError(f"--out {out}: folder exists and is not empty (use --force to overwrite)")
    told, fmi_told = report.units_told(specs, args.units, args.fmi)
    _tell_units(args.units, told["told"])
    _tell_fmi(args.fmi, fmi_told["told"])
    results, wall = report.write_report(out, specs, groups, quick=args.quick, workers=args.workers,
                                        figures=not args.no_figures, progress=not args.quiet and sys.stderr.isatty(),
                                        saved_specs=saved, units=told, fmi=fmi_told)
    failed = [k for k, r in results.items() if r["status"] != "ok"]
    print(f"report: {len(results)} runs, {len(failed)} failed, wall time {wall:.1f} s; {out / 'report.md'}, "
          f"{out / 'report.html'}")
    return EXIT_FAILED if failed else EXIT_OK


# -- compare -----------------------------------------------------------------------------
def add_compare_parser(subparsers, epilog: str) -> None:
    """``compare``: several run folders on one figure (:mod:`master.outputs.compare`)."""
    p = subparsers.add_parser(
        "compare", help="overlay several runs (run folders) on one figure, a PNG", epilog=epilog,
        description="Draw the runs of several run folders (written by python -m master run) on one figure: "
                    "one axes per signal against time, a legend entry per run (its scenario and the "
                    "parameters in which the runs differ).")
    p.add_argument("runs", nargs="+", metavar="RUN_DIR", help="run folders (each with results.csv)")
    p.add_argument("--out", default="compare.png", help="the PNG to write (default compare.png)")
    p.add_argument("--signal", action="append", default=[], metavar="NAME",
                   help="a recorded signal to draw, e.g. plant.depth_ft (repeatable; default depth, pitch, "
                        "bow and stern plane)")
    p.add_argument("--title", help="the figure's title (default: the scenarios' names)")
    p.set_defaults(handler=cmd_compare)


def cmd_compare(args) -> int:
    from master.outputs.compare import labels, load_run, plot_compare
    runs = [load_run(d) for d in args.runs]
    out = plot_compare(runs, args.out, args.signal or None, args.title)
    for label, r in zip(labels(runs), runs):
        print(f"  {label}: {r.path}")
    print(f"compare: {len(runs)} runs; {out}")
    return EXIT_OK


# -- sweep -------------------------------------------------------------------------------
def add_sweep_parser(subparsers, epilog: str) -> None:
    """The ``sweep`` sub-command of ``python -m master``."""
    from master.studies import sweep
    p = subparsers.add_parser(
        "sweep", help="run a scenario over a grid or Monte Carlo sample of parameters on Dask",
        epilog=epilog + "; a sweep with failed runs completes and exits 3",
        description="Run a scenario at every point of a parameter grid (--vary) and/or of Monte Carlo "
                    "draws (--random), on a local Dask cluster or a running one. DIR/sweep.csv gets one "
                    "row per run as runs finish; the same command again resumes.")
    p.add_argument("scenario", help="scenario file, or a name in scenarios/ (e.g. linear_depth_change)")
    p.add_argument("--vary", action="append", default=[], metavar="KEY=V1,V2|KEY=start:stop:step",
                   help="vary a parameter or FMU variable (repeatable: the full grid); a range includes "
                        "its stop when on the grid")
    p.add_argument("--random", action="append", default=[], metavar="KEY=normal(MEAN,SD)|uniform(LO,HI)",
                   help="Monte Carlo: draw KEY for each of --samples runs (repeatable)")
    p.add_argument("--samples", type=int, default=0, metavar="N", help="number of Monte Carlo draws")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="seed of the draws (default 0)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="K=V",
                   help="fix a parameter or FMU variable for every run (as run --set)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, metavar="N",
                       help=f"local Dask worker processes (default: one per core, here {sweep.default_workers()})")
    where.add_argument("--scheduler", metavar="ADDRESS",
                       help="address of a running Dask scheduler (tcp://host:8786)")
    p.add_argument("--ship-fmus", action="store_true",
                   help="upload the client's built FMUs to every worker (else each worker uses its own)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (an existing sweep resumes)")
    p.add_argument("--keep-runs", action="store_true", help="also write DIR/runs/<run_id>/results.csv, metrics.json")
    p.add_argument("--retry-failed", action="store_true", help="run the failed rows of an earlier sweep again")
    p.add_argument("--plot", metavar="METRIC[,METRIC]", help="write DIR/sweep.png of these metrics")
    p.add_argument("--algorithm", choices=["jacobi", "gauss-seidel"], help="as run --algorithm")
    p.add_argument("--coupling", choices=["midpoint", "zoh"], help="as run --coupling")
    p.add_argument("--step", type=float, help="communication step, s (as run --step)")
    p.add_argument("--adaptive", action="store_true", help="as run --adaptive")
    _add_units_option(p)
    _add_fmi_option(p)
    p.add_argument("--quiet", action="store_true", help="no progress line")
    p.set_defaults(handler=cmd_sweep)


def design_from_args(args) -> "sweep.Design":
    """The design of ``sweep``'s arguments."""
    from master.studies import sweep
    grid: dict[str, list] = {}
    for text in args.vary:
        key, values = sweep.parse_vary(text)
        if key in grid:
            raise sweep.SweepError(f"--vary {key}: given twice")
        grid[key] = values
    random: dict[str, sweep.Distribution] = {}
    for text in args.random:
        key, dist = sweep.parse_random(text)
        if key in random:
            raise sweep.SweepError(f"--random {key}: given twice")
        random[key] = dist
    if args.samples < 0:
        raise sweep.SweepError("--samples must be >= 0")
    if args.step is not None and not (args.step > 0 and math.isfinite(args.step)):
        raise sweep.SweepError(f"--step {args.step}: must be > 0")
    options = {"algorithm": args.algorithm, "coupling": args.coupling, "step_s": args.step,
               "adaptive": args.adaptive, "units": None if args.units == "python" else args.units,
               "fmi": None if args.fmi == "2" else args.fmi}   # the defaults unnamed: the run ids stay
    return sweep.Design(args.scenario, parse_overrides(args.overrides), grid, random, args.samples, args.seed,
                  {k: v for k, v in options.items() if v not in (None, False)})


def cmd_sweep(args) -> int:
    from master.studies import sweep
    try:
        design = design_from_args(args)
        plot = sweep.parse_plot(args.plot)
        if plot and not design.keys:
            raise sweep.SweepError("--plot needs a --vary or a --random key")
        if args.workers is not None and args.workers < 1:
            raise sweep.SweepError("--workers must be >= 1")
    except sweep.SweepError as exc:
        raise UsageError(str(exc)) from None

    def terminate(signum, frame):  # SIGTERM as Ctrl-C: keep every finished row
        raise KeyboardInterrupt
    previous = signal.signal(signal.SIGTERM, terminate)
    try:
        outcome = sweep.run_sweep(design, args.out, workers=args.workers, scheduler=args.scheduler,
                            keep_runs=args.keep_runs, retry_failed=args.retry_failed, ship=args.ship_fmus,
                            progress=not args.quiet)
    except sweep.SweepError as exc:
        raise UsageError(str(exc)) from None
    finally:
        signal.signal(signal.SIGTERM, previous)
    if plot and outcome.rows and not outcome.interrupted:
        png = sweep.plot_sweep(outcome.rows, design, plot, Path(args.out) / sweep.PLOT)
        print(f"  plot: {png}")
    print(f"{design.scenario}: {len(outcome.rows)} of {outcome.total} runs, {outcome.ok} ok, "
          f"{outcome.failed} failed; table in {outcome.table}")
    for r in [r for r in outcome.rows if r.get("status") == "failed"][:5]:
        print(f"  failed {r['run_id']} " + " ".join(f"{k}={sweep.csv_cell(r.get(k))}" for k in design.keys)
              + f": {r.get('message')}")
    if design.random and plot:
        print("\n".join(sweep.summary_lines(outcome.rows, plot)))
    explained = [k for r in outcome.rows for k in (r.get(sweep.UNDEFINED) or {})]
    for line in sweep.undefined_lines(outcome.rows, design, list(dict.fromkeys(plot + explained))):
        print(f"warning: {line}", file=sys.stderr)
    if outcome.interrupted:
        print("interrupted: every finished run is kept; run the same command again to resume", file=sys.stderr)
        return EXIT_INTERRUPTED
    missing = outcome.total - len(outcome.rows)
    if missing:
        print(f"{missing} runs not done (cancelled by the cluster); run the same command again to resume",
              file=sys.stderr)
    return EXIT_FAILED if outcome.failed or missing else EXIT_OK


# -- analyze -----------------------------------------------------------------------------
def add_analyze_parser(subparsers, epilog: str) -> None:
    """``analyze``: the linear analysis of a compensator (:mod:`master.studies.analyze`)."""
    from master.studies import analyze as an
    text = "linear analysis of the compensators: root loci, Bode plots, margins, closed-loop poles (python-control)"
    p = subparsers.add_parser("analyze", help=text, epilog=epilog,
                              description=text[0].upper() + text[1:] + ". Writes DIR/analysis.json and PNG figures.")
    p.add_argument("--speed-kn", type=float, default=an.DESIGN_SPEED_KN,
                   help=f"speed of the root loci, Bode plots and poles, kn (default {an.DESIGN_SPEED_KN:g}); "
                        "the margins table covers 3 to 20 kn")
    p.add_argument("--compensator", action="append", default=[], metavar="NAME",
                   help=f"{', '.join(an.COMPENSATORS)} (repeatable; default: every one in this build)")
    p.add_argument("--plant", choices=an.PLANTS, default="linear",
                   help="linear: equation (7) with the printed constants (default, the thesis's design model); "
                        "linearized: the non-linear plant linearised about its trim")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--no-figures", action="store_true", help="JSON only")
    p.set_defaults(handler=cmd_analyze)


def cmd_analyze(args) -> int:
    from master.studies import analyze as an
    names = args.compensator or an.available_compensators()
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out}: exists and is not a folder")
    try:
        doc = an.analyze(out, names, speed_kn=args.speed_kn, plant=args.plant, figures=not args.no_figures)
    except an.AnalysisError as exc:
        raise UsageError(str(exc)) from None
    print("\n".join(an.summary_lines(doc)))
    print(f"analysis: {out / 'analysis.json'}" + (f" and {len(doc['figures'])} figures" if doc["figures"] else ""))
    return EXIT_OK


# -- bench -------------------------------------------------------------------------------
def cmd_bench(args) -> int:
    from master.studies import bench
    result = bench.bench(quick=args.quick, repeat=args.repeat)
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print(bench.table(result))
    return 0


def add_bench_parser(subparsers, epilog: str) -> None:
    from master.studies import bench
    p = subparsers.add_parser(
        "bench", help="measure co-simulation, reference, libcosim and the master's overhead",
        epilog=epilog, description=_plain(bench.__doc__.splitlines()[0]))
    p.add_argument("--json", action="store_true", help="one JSON object instead of the table")
    p.add_argument("--quick", action="store_true",
                   help="short runs (checks the machinery; the figures mean little)")
    p.add_argument("--repeat", type=int, default=None,
                   help="warm repetitions per figure, the best is kept (default 2; 1 with --quick)")
    p.set_defaults(handler=cmd_bench)


# -- specs -------------------------------------------------------------------------------
def add_specs_parser(subparsers, epilog: str) -> None:
    """``specs``: the specification suite (:mod:`master.studies.specs`)."""
    from master.studies import specs
    p = subparsers.add_parser(
        "specs", help="judge compensators against the design specifications of section III (31 runs)",
        epilog="exit codes: 0 every run passes, 1 a run fails a criterion, 2 usage or scenario error, "
               "3 a run fails to simulate (3 wins over 1), 130 interrupted",
        description="Run the specification suite (non-linear plant: 10 and 100 ft at 3-15 kn, 300 ft at 7, 11, "
                    "15 kn, turns at 11 kn with depth keeping and during a 100 ft change, the eight out-of-trim "
                    "cases) with each compensator and judge every run against section III: time to depth, "
                    "overshoot, pitch within 2 deg, the plane commands within the speed schedule and 35 deg.")
    p.add_argument("--compensator", action="append", default=[], metavar="NAME",
                   help="steady_state (default), total_decoupling, designed, or a path to an FMU with the inputs "
                        "and outputs of SteadyStateDecoupling; repeatable: a table side by side")
    p.add_argument("--planes", choices=specs.PLANES, default="limited",
                   help="limited (default): the physical boat, planes clamped by the speed schedule; thesis: "
                        "actuator lag only (the <name>_thesis scenarios)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="worker processes (default: os.cpu_count())")
    p.add_argument("--json", action="store_true", help="print the results as JSON instead of the table")
    p.add_argument("--out", metavar="DIR", help="keep each run's folder in DIR/<compensator>/<run>/, and "
                                                "DIR/specs.json, DIR/specs.md")
    p.add_argument("--force", action="store_true", help="write into a --out folder that is not empty")
    p.add_argument("--only", action="append", default=[], metavar="PATTERN",
                   help="run only the runs whose name matches (shell wildcards, repeatable or comma-separated; "
                        "e.g. 'depth_change_10ft_*')")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="K=V",
                   help="override a scenario parameter or FMU variable in every run, after the run's own")
    _add_units_option(p)
    _add_fmi_option(p)
    p.add_argument("--quiet", action="store_true", help="no progress")
    p.set_defaults(handler=cmd_specs)


def cmd_specs(args) -> int:
    from master.studies import specs
    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers {args.workers}: must be at least 1")
    out = checked_out_folder(args.out, args.force)
    docs = specs.run_specs(args.compensator or ["steady_state"], planes=args.planes, workers=args.workers,
                           overrides=tuple(parse_overrides(args.overrides).items()), only=args.only, out=out,
                           progress=not args.quiet and not args.json and sys.stderr.isatty(), units=args.units,
                           fmi=args.fmi)
    _tell_units(args.units, [line for d in docs for line in d["units"]["told"]])
    _tell_fmi(args.fmi, [line for d in docs for line in d["fmi"]["told"]])
    if out is not None:
        specs.table.write_outputs(out, docs)
    print(specs.table.dumps(docs) if args.json else specs.table.console_table(docs))
    if not args.json:
        print(f"specs: {docs[0]['runs']} runs per compensator, wall time {docs[0]['wall_time_s']:.1f} s"
              + (f"; {out / 'specs.md'}" if out is not None else ""))
    for d in docs:
        for r in d["results"]:
            if r["status"] != "ok":
                print(f"error: {d['compensator']} {r['run']} {r['status']}: {r['message']}", file=sys.stderr)
    return specs.exit_code(docs)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(command_of(argv))
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:
        return int(exc.code or 0)
    debug = getattr(args, "debug", False)
    try:
        return args.handler(args)
    except USER_ERRORS as exc:
        if debug:
            traceback.print_exc()
        for error in getattr(exc, "errors", [exc]):
            print(f"error: {error}", file=sys.stderr)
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


def add_design_parser(sub, epilog: str) -> None:
    """``design``: the gain tables of the designed compensator (master/studies/design.py)."""
    text = ("design the DesignedCompensator's gain tables (LQI per speed from the linearised plant) and write "
            "them with their provenance")
    p = sub.add_parser("design", help=text, epilog=epilog, description=text + "; prints one line per speed "
                       "and how far the result is from the table the FMU ships (fmus/subpilot/designed_gains.json).")
    p.add_argument("--out", help="write the tables (JSON) to this file")
    p.add_argument("--quiet", action="store_true", help="print only the comparison with the shipped table")
    p.set_defaults(handler=cmd_design)


def cmd_design(args) -> int:
    from master.studies import design
    from subpilot.designed import TABLE_FILE
    doc = design.design()
    if args.out:
        try:
            digest = design.write_table(doc, args.out)
        except OSError as exc:
            raise UsageError(f"--out {args.out}: cannot write: {exc.strerror or exc}") from None
        print(f"wrote {args.out} (sha256 {digest[:16]})")
    if not args.quiet:
        print("\n".join(design.summary_lines(doc)))
    try:
        shipped = json.loads(TABLE_FILE.read_text(encoding="utf-8"))
        diff = design.table_difference(doc, shipped)
        verdict = "the same table" if diff <= design.TABLE_TOLERANCE else "a different table"
        print(f"largest relative difference from the shipped {TABLE_FILE.name}: {diff:.3g} "
              f"(tolerance {design.TABLE_TOLERANCE:.3g}: {verdict})")
    except (OSError, ValueError) as exc:
        print(f"no shipped table to compare with: {exc}")
    return EXIT_OK


def add_soe_parser(subparsers, epilog: str) -> None:
    """The ``soe`` sub-command of ``python -m master``: the jammed-stern-plane envelope."""
    from master.studies import soe
    p = subparsers.add_parser(
        "soe", help="safe operating envelope: the jammed-stern-plane recovery over speeds and jam angles",
        epilog=epilog + "; runs that reach the plant's limits are unrecovered cases, not failures",
        description="Run the jammed_stern_plane scenario (recovery on) at every speed and jam angle on the Dask "
                    "sweep and draw the safe operating envelope: depth excursion against speed, one curve per "
                    "jam angle, unrecovered cases marked, a line at the depth limit (DIR/soe.png, DIR/soe.json, "
                    "DIR/sweep.csv).")
    p.add_argument("--speeds", default=soe.DEFAULT_SPEEDS, metavar="START:STOP:STEP|V1,V2",
                   help=f"speeds at the jam, kn (default {soe.DEFAULT_SPEEDS})")
    p.add_argument("--jam-deg", default=soe.DEFAULT_JAMS, metavar="V1,V2|START:STOP:STEP",
                   help=f"stern plane jam angles, deg dive (default {soe.DEFAULT_JAMS})")
    p.add_argument("--depth-limit-ft", type=float, default=soe.DEFAULT_DEPTH_LIMIT_FT,
                   help=f"allowed depth excursion below the start, ft (default {soe.DEFAULT_DEPTH_LIMIT_FT:g})")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="K=V",
                   help="fix another scenario parameter for every run (reaction_s=5, blow_lb_s=1000, stop_time_s=300)")
    p.add_argument("--out", required=True, help="output folder (a sweep folder: resumed if it exists)")
    p.add_argument("--workers", type=int, help="local Dask worker processes (default: one per core)")
    p.add_argument("--scheduler", help="address of a running Dask scheduler (tcp://host:8786)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(handler=cmd_soe)


def _grid_values(text: str, name: str) -> list:
    from master.studies import sweep
    try:
        values = sweep.parse_range(text, name) if ":" in text else [float(v) for v in text.split(",") if v.strip()]
    except (sweep.SweepError, ValueError) as exc:
        raise UsageError(f"{name} {text!r}: {exc}; allowed: START:STOP:STEP or V1,V2,...") from None
    if not values:
        raise UsageError(f"{name} {text!r}: no values; allowed: START:STOP:STEP or V1,V2,...")
    return values


def cmd_soe(args) -> int:
    from master.studies import soe, sweep
    speeds = _grid_values(args.speeds, "--speeds")
    jams = _grid_values(args.jam_deg, "--jam-deg")
    if not (math.isfinite(args.depth_limit_ft) and args.depth_limit_ft > 0):
        raise UsageError(f"--depth-limit-ft {args.depth_limit_ft!r}; allowed: a number above 0 (ft)")
    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers {args.workers}; allowed: 1 or more")
    fixed = parse_overrides(args.overrides)
    for key in ("speed_kn", "jam_deg"):
        if key in fixed:
            raise UsageError(f"--set {key}: soe varies it (use --speeds / --jam-deg)")
    try:
        outcome, env = soe.run_soe(args.out, speeds=speeds, jam_degs=jams, depth_limit_ft=args.depth_limit_ft,
                                   fixed=fixed, workers=args.workers, scheduler=args.scheduler,
                                   progress=not args.quiet)
    except sweep.SweepError as exc:
        raise UsageError(str(exc)) from None
    print(f"soe: {len(outcome.rows)} of {outcome.total} runs, {outcome.ok} ok, {outcome.failed} failed; "
          f"depth limit {args.depth_limit_ft:g} ft")
    print("\n".join(soe.summary_lines(env)))
    print(f"  envelope: {Path(args.out) / soe.ENVELOPE_PNG}, {Path(args.out) / soe.ENVELOPE_JSON}")
    if outcome.interrupted:
        print("interrupted: every finished run is kept; run the same command again to resume", file=sys.stderr)
        return EXIT_INTERRUPTED
    return EXIT_FAILED if outcome.failed or outcome.total > len(outcome.rows) else EXIT_OK


#: the sub-commands, in the order of ``--help``, and the function adding each one's parser
def add_limit_parser(subparsers, epilog: str) -> None:
    """``limit``: the minimum-time depth change (:mod:`master.studies.limit.command`)."""
    from master.studies.limit.command import add_limit_parser as add
    add(subparsers, epilog)


COMMANDS = {"list": add_list_parser, "critical-speed": add_critical_speed_parser, "run": add_run_parser,
            "linearize": add_analysis_parsers, "roots": add_analysis_parsers, "report": add_report_parser,
            "sweep": add_sweep_parser, "export-ssp": add_export_ssp_parser, "bench": add_bench_parser,
            "compare": add_compare_parser, "specs": add_specs_parser, "analyze": add_analyze_parser,
            "design": add_design_parser, "soe": add_soe_parser, "limit": add_limit_parser}
