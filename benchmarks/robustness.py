"""Robustness of the compensators to the hydrodynamic derivatives: the 100 ft depth
change of the specification suite (``python -m master specs``, run
``depth_change_100ft_<v>kn``: ``scenarios/depth_change.toml``, the physical boat) at 7, 11
and 15 kn, each with draws of the plant's hydrodynamic derivatives (every X', Y', Z', K',
M', N' coefficient of Appendix A scaled by its own factor, uniform in 0.8-1.2; mass,
inertia, BG and the propulsion law as they are; the neutral trim recomputed for the
perturbed boat: ``plant.derivative_seed`` = 1..N, ``plant.derivative_spread``), judged by
the design specifications of section III.  A benchmark, not a test::

    python benchmarks/robustness.py --out runs/robustness [--draws 50] [--speeds 7,11,15]
        [--compensator steady_state --compensator total_decoupling --compensator designed]
        [--workers 2] [--step 0.01] [--keep-runs]

Each run is the specification suite's run with the seed and spread as ``--set`` values:
a :class:`master.studies.specs.runs.SpecJob` (the compensator swapped by
:func:`master.studies.specs.compensators.swap_compensator`: the unit and its whole
parameter block, total decoupling's ramp start from the order time), run by
:func:`master.studies.specs.runs.execute_job` in the report's worker processes and judged
by :func:`master.studies.specs.judge_result`, i.e. :func:`master.studies.criteria.judge`
(time to depth: below 9 kn 100 ft in 240 s, from 9 kn on in 100 s; overshoot at most
5 ft; pitch within 2 deg; the compensator's plane commands within the speed schedule at
the measured speed from 5 s after the order and within 35 deg).  The compensator names
are those of :data:`subpilot.registry.COMPENSATORS`.

Prints the passing draws per compensator and speed and the failed criteria, and writes
``OUT/robustness.json`` (every run's verdict) and ``OUT/robustness.png``.  Each speed also
runs seed 0, the nominal boat, shown apart (the fractions count the draws 1..N only).
Every judged run is appended to ``OUT/runs.jsonl`` as its speed finishes: an interrupted
benchmark resumes.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

#: the criteria of a 100 ft depth change (master.studies.criteria.CRITERIA that apply), in table order
CRITERIA = ("time", "overshoot", "pitch", "plane_schedule", "plane_limit")
#: the criteria on the boat's response (the others judge the plane commands)
RESPONSE = ("time", "overshoot", "pitch")
JOURNAL = "runs.jsonl"


def suite_run(speed_kn: float):
    """The specification suite's 100 ft depth change at ``speed_kn`` (limited planes)."""
    from master.errors import UsageError
    from master.studies.specs.suite import select, spec_suite
    try:
        return select(spec_suite("limited"), [f"depth_change_100ft_{speed_kn:g}kn"])[0]
    except UsageError:
        raise UsageError(f"--speeds {speed_kn:g}: the specification suite has no 100 ft change at it; "
                         "allowed: 3, 5, 7, 9, 11, 13, 15") from None


def job(name: str, speed_kn: float, seed: int, spread: float, step_s: float | None = None):
    """The run of compensator ``name`` at ``speed_kn`` with derivative draw ``seed``: the
    suite's job with the draw (and the step) as ``--set`` values."""
    from master.studies.specs.compensators import resolve_compensator
    from master.studies.specs.runs import SpecJob
    overrides = (("plant.derivative_seed", int(seed)), ("plant.derivative_spread", float(spread)))
    if step_s:
        overrides += (("step_s", float(step_s)),)
    return SpecJob(suite_run(speed_kn), resolve_compensator(name), overrides)


def _key(name: str, speed_kn: float, seed: int, spread: float, step_s) -> str:
    """A run's key in the journal: compensator, speed, seed, spread and step."""
    return f"{name}/{speed_kn:g}kn/seed{seed}/spread{spread:g}" + (f"/step{step_s:g}s" if step_s else "")


def verdict(name: str, speed_kn: float, seed: int, job_, result: dict) -> dict:
    """One run's row: its verdict by the suite's judgement and the criteria's values."""
    from master.studies.specs import judge_result
    row = judge_result(job_.run, result)
    return {"compensator": name, "speed_kn": float(speed_kn), "seed": int(seed), "status": row["status"],
            "message": row["message"], "pass": row["passed"], "failed": row["failed"],
            "checks": {k: {"pass": c["pass"], "value": c["value"], "required": c["required"]}
                       for k, c in row["criteria"].items()}}


def run_compensator(name: str, args, out: Path) -> list[dict]:
    """Every run of compensator ``name``, one speed at a time (each in the report's
    worker processes); the runs already in ``OUT/runs.jsonl`` are not rerun."""
    from master.studies.report.runs import map_in_workers
    from master.studies.specs.runs import execute_job
    journal = out / JOURNAL
    done = {}
    if journal.is_file():
        for line in journal.read_text(encoding="utf-8").splitlines():
            if line.strip():
                r = json.loads(line)
                done[r["key"]] = r
    verdicts = []
    for v in args.speeds:
        jobs = {}
        for seed in range(0, args.draws + 1):   # seed 0, the nominal boat, beside the draws 1..N
            key = _key(name, v, seed, args.spread, args.step)
            if key not in done:
                jobs[key] = (seed, job(name, v, seed, args.spread, args.step))
        if jobs:
            tasks = [(key, (j, str(out / name / f"{v:g}kn_seed{seed}") if args.keep_runs else None))
                     for key, (seed, j) in jobs.items()]
            if not args.quiet:
                print(f"{name} at {v:g} kn: {len(tasks)} runs", file=sys.stderr, flush=True)
            results = map_in_workers(execute_job, tasks, args.workers, progress=not args.quiet,
                                     prefix="subpilot-robustness-fmus-")
            with journal.open("a", encoding="utf-8") as f:
                for key, (seed, j) in jobs.items():
                    done[key] = {"key": key, **verdict(name, v, seed, j, results[key])}
                    f.write(json.dumps(done[key], default=float) + "\n")
        verdicts += [done[_key(name, v, seed, args.spread, args.step)] for seed in range(0, args.draws + 1)]
    return verdicts


def summary(results: dict[str, list[dict]], speeds) -> tuple[list[str], dict]:
    """The printed table (passing draws per speed, the nominal boat apart, the draws
    failing each criterion) and its numbers."""
    lines = [f"{'compensator':18s} " + "  ".join(f"{v:>5g} kn" for v in speeds)
             + "   draws failing (time/overshoot/pitch/schedule/35 deg/run failed) at each speed"]
    table = {}
    for name, verdicts in results.items():
        cells, fails, nominal = [], [], []
        table[name] = {}
        for v in speeds:
            runs = [r for r in verdicts if r["speed_kn"] == v and r["seed"] > 0]
            base = [r for r in verdicts if r["speed_kn"] == v and r["seed"] == 0]
            nominal.append("pass" if base and base[0]["pass"] else "FAIL" if base else "-")
            passed = sum(r["pass"] for r in runs)
            table[name][f"{v:g}"] = {"runs": len(runs), "passed": passed,
                                     "fraction": passed / len(runs) if runs else None,
                                     **{k: sum(1 for r in runs if k in r["checks"] and not r["checks"][k]["pass"])
                                        for k in CRITERIA},
                                     "response_passed": sum(all(r["checks"][k]["pass"] for k in RESPONSE
                                                                if k in r["checks"]) for r in runs),
                                     "failed_runs": sum(r["status"] != "ok" for r in runs),
                                     "nominal_pass": base[0]["pass"] if base else None}
            t = table[name][f"{v:g}"]
            cells.append(f"{passed:>3d}/{len(runs):<3d}")
            fails.append("/".join(str(t[k]) for k in (*CRITERIA, "failed_runs")))
        lines.append(f"{name:18s} " + "  ".join(f"{c:>8s}" for c in cells) + "   " + "  ".join(fails))
        response = [f"{table[name][f'{v:g}']['response_passed']:>3d}/{table[name][f'{v:g}']['runs']:<3d}"
                    for v in speeds]
        lines.append(f"{'  response only':18s} " + "  ".join(f"{c:>8s}" for c in response)
                     + "   (time, overshoot and pitch; the plane commands not judged)")
        lines.append(f"{'  nominal (seed 0)':18s} " + "  ".join(f"{c:>8s}" for c in nominal))
    return lines, table


def plot(table: dict, speeds, path: Path, spread: float = 0.2) -> None:
    """Bars of the passing draws per speed: every criterion (left) and the response's
    alone, time, overshoot and pitch (right: the plane commands not judged)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2, figsize=(10.0, 4.0), sharey=True)
    width = 0.8 / max(1, len(table))
    for ax, key, title in ((axes[0], "passed", "every criterion of section III"),
                           (axes[1], "response_passed", "time, overshoot and pitch only")):
        for i, (name, cells) in enumerate(table.items()):
            x = np.arange(len(speeds)) + (i - (len(table) - 1) / 2) * width
            ax.bar(x, [100.0 * cells[f"{v:g}"][key] / max(1, cells[f"{v:g}"]["runs"]) for v in speeds],
                   width, label=name)
        ax.set_xticks(np.arange(len(speeds)), [f"{v:g} kn" for v in speeds])
        ax.set_ylim(0, 115)
        ax.set_title(title, fontsize=9)
    axes[0].set_ylabel("draws passing, %")
    axes[1].legend(fontsize=8, loc="upper left", ncols=3)
    fig.suptitle(f"100 ft depth change, hydrodynamic derivatives x U({1 - spread:g}, {1 + spread:g})", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    from subpilot.registry import COMPENSATORS, FMUS
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", required=True, help="output folder (an interrupted benchmark resumes)")
    p.add_argument("--draws", type=int, default=50, help="draws per speed: seeds 1..N (default 50)")
    p.add_argument("--speeds", default="7,11,15", help="speeds, kn, of the suite's 100 ft runs (default 7,11,15)")
    p.add_argument("--spread", type=float, default=0.2, help="factors uniform in 1 +- spread (default 0.2)")
    p.add_argument("--compensator", action="append", default=[], choices=list(COMPENSATORS),
                   help="repeatable (default: every one this build has)")
    p.add_argument("--workers", type=int, default=None, help="worker processes (default: one per core)")
    p.add_argument("--step", type=float, default=None, help="communication step, s (default the scenario's 0.01)")
    p.add_argument("--keep-runs", action="store_true", help="keep every run's results.csv and metrics.json "
                   "(OUT/<compensator>/<v>kn_seed<n>/)")
    p.add_argument("--quiet", action="store_true")
    args = p.parse_args(argv)
    try:
        args.speeds = [float(v) for v in args.speeds.split(",")]
    except ValueError:
        p.error(f"--speeds {args.speeds!r}: comma-separated numbers, kn")
    if args.draws < 1:
        p.error(f"--draws {args.draws}: must be at least 1")
    names = args.compensator or [n for n, model in COMPENSATORS.items() if model in FMUS]
    out = Path(args.out)
    from master.cosim.system import SystemCheckError
    from master.errors import UsageError
    from master.scenario.document import build_system
    from master.scenario.schema import ScenarioError
    try:
        for name in names:   # every compensator, speed and value checked before anything runs
            for v in args.speeds:
                build_system(job(name, v, 1, args.spread, args.step).scenario())
        out.mkdir(parents=True, exist_ok=True)
        results = {name: run_compensator(name, args, out) for name in names}
    except (UsageError, ScenarioError, SystemCheckError) as exc:
        p.exit(2, f"robustness: {exc}\n")
    except KeyboardInterrupt:
        print("interrupted: every finished speed is kept; run the same command again to resume", file=sys.stderr)
        return 130
    lines, table = summary(results, args.speeds)
    print("\n".join(lines))
    doc = {"scenario": "depth_change", "suite_runs": [suite_run(v).run for v in args.speeds],
           "speeds_kn": args.speeds, "draws": args.draws, "seeds": [1, args.draws], "spread": args.spread,
           "step_s": args.step, "criteria": "master.studies.criteria.judge (master.studies.specs.judge_result)",
           "compensators": {n: {"fmu": c.fmu, "parameters": dict(c.parameters)}
                            for n, c in ((n, job(n, args.speeds[0], 0, args.spread).compensator) for n in names)},
           "table": table, "runs": results}
    (out / "robustness.json").write_text(json.dumps(doc, indent=2, default=float) + "\n", encoding="utf-8")
    plot(table, args.speeds, out / "robustness.png", args.spread)
    print(f"robustness: {out / 'robustness.json'}, {out / 'robustness.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
