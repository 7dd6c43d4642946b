"""Robustness of the compensators to the hydrodynamic derivatives: the 100 ft depth
change (``scenarios/depth_change.toml``, the physical boat) at 7, 11 and 15 kn, each
with draws of the plant's hydrodynamic derivatives (every X', Y', Z', K', M', N'
coefficient of Appendix A scaled by its own factor, uniform in 0.8-1.2; mass, inertia,
BG and the propulsion law as they are; the neutral trim recomputed for the perturbed
boat: ``plant.derivative_seed`` = 1..N, ``plant.derivative_spread``), judged by the
design specifications of section III.  A benchmark, not a test::

    python benchmarks/robustness.py --out runs/robustness [--draws 50] [--speeds 7,11,15]
        [--compensator steady_state --compensator total_decoupling] [--workers 2] [--step 0.01]

The runs go through the Dask sweep (:func:`master.studies.sweep.run_sweep`, one sweep per
compensator over speed x seed, ``--keep-runs`` so that each run's signals can be judged;
an interrupted benchmark resumes).  Each run is judged with
:func:`master.studies.report.checks.spec_check`, the report's section-III check (time to
depth: below 9 kn 100 ft in 240 s, from 9 kn on in 100 s; overshoot at most 5 ft; pitch
within 2 deg; the planes within the speed schedule at the measured speed from 5 s after
the order), the same function that judges the report's runs.

Compensators: ``steady_state`` is ``depth_change.toml`` as shipped; ``total_decoupling``
the same file with the ``TotalDecoupling`` unit (its depth-error limit is scheduled in
absolute time for an order at 2 s, the DSL's ``STEP(2.)``, so the order is at 2 s);
``designed`` the ``DesignedCompensator`` unit when this build has it.  Prints the
fraction of passing runs per compensator and speed and writes ``OUT/robustness.json``
(every run's verdict) and ``OUT/robustness.png``.  Each speed also runs seed 0, the
nominal boat, shown apart (the fractions count the draws 1..N only).
"""
from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "depth_change.toml"
#: the compensator block of depth_change.toml, replaced for the other compensators
STEADY_STATE_BLOCK = '''[units.compensator]
fmu = "SteadyStateDecoupling"
[units.compensator.parameters]
K1 = 1.5
K2 = 60.0
error_limit_on = true
limit_speed_source = "measured"                # LIM(U) of the actual speed
'''
VARIANTS = {
    "steady_state": (None, {}),
    "total_decoupling": ('[units.compensator]\nfmu = "TotalDecoupling"\nparameters = { error_limit_on = true }\n',
                         {"order_time_s": 2.0}),
    "designed": ('[units.compensator]\nfmu = "DesignedCompensator"\n', {}),
}
SIGNALS = ("plant.u_fps", "actuators.bow_plane_deg", "actuators.stern_plane_deg")


def scenario_file(name: str, folder: Path) -> Path:
    """The scenario of compensator ``name``: depth_change.toml, or a copy with its unit."""
    block, _ = VARIANTS[name]
    if block is None:
        return SCENARIO
    text = SCENARIO.read_text(encoding="utf-8")
    if STEADY_STATE_BLOCK not in text:
        raise SystemExit(f"{SCENARIO}: its compensator block is not the expected one; update {__file__}")
    path = folder / f"depth_change_{name}.toml"
    path.write_text(text.replace(STEADY_STATE_BLOCK, block).replace('name = "depth_change"',
                                                                   f'name = "depth_change_{name}"'), encoding="utf-8")
    return path


def judge(row: dict, run_dir: Path, fixed: dict) -> dict:
    """The section-III verdict of one sweep row (its metrics and its results.csv)."""
    from master.outputs.files import read_csv
    from master.studies.report.checks import spec_check
    signals = {}
    csv = run_dir / "results.csv"
    if csv.is_file():
        header, data = read_csv(csv)
        names = [h.split(" [")[0] for h in header]
        signals = {"time": data[:, 0], **{n: data[:, names.index(n)] for n in SIGNALS if n in names}}
    parameters = {"depth_change_ft": 100.0, "speed_kn": row["speed_kn"], **fixed}
    result = {"metrics": row, "signals": signals, "parameters": parameters, "status": row.get("status")}
    return spec_check(None, result)


def run_compensator(name: str, args, out: Path, client) -> list[dict]:
    from master.studies.sweep import Design, run_sweep
    folder = out / name
    folder.mkdir(parents=True, exist_ok=True)
    _, fixed = VARIANTS[name]
    options = {"step_s": args.step} if args.step else {}
    # seed 0, the nominal boat, beside the draws 1..N: the reference of each speed
    design = Design(str(scenario_file(name, out)), {**fixed, "plant.derivative_spread": args.spread},
                    {"speed_kn": args.speeds, "plant.derivative_seed": list(range(0, args.draws + 1))},
                    options=options)
    outcome = run_sweep(design, folder / "sweep", client=client, keep_runs=True, progress=not args.quiet)
    if outcome.interrupted:
        raise KeyboardInterrupt
    verdicts = []
    for row in outcome.rows:
        run_dir = folder / "sweep" / "runs" / row["run_id"]
        v = judge(row, run_dir, fixed)
        verdicts.append({"speed_kn": row["speed_kn"], "seed": int(row["plant.derivative_seed"]),
                         "status": row.get("status"), "message": row.get("message"), "pass": v["pass"],
                         "checks": {k: v[k] for k in ("time", "overshoot", "pitch", "planes") if k in v}})
        if not args.keep_runs:
            shutil.rmtree(run_dir, ignore_errors=True)
    return verdicts


def summary(results: dict[str, list[dict]], speeds) -> tuple[list[str], dict]:
    lines = [f"{'compensator':18s} " + "  ".join(f"{v:>5g} kn" for v in speeds)
             + "   failing checks (time/overshoot/pitch/planes/run failed)"]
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
                                        for k in ("time", "overshoot", "pitch", "planes")},
                                     "failed_runs": sum(r["status"] != "ok" for r in runs),
                                     "nominal_pass": base[0]["pass"] if base else None}
            t = table[name][f"{v:g}"]
            cells.append(f"{passed:>3d}/{len(runs):<3d}")
            fails.append(f"{t['time']}/{t['overshoot']}/{t['pitch']}/{t['planes']}/{t['failed_runs']}")
        lines.append(f"{name:18s} " + "  ".join(f"{c:>8s}" for c in cells) + "   " + "  ".join(fails))
        lines.append(f"{'  nominal (seed 0)':18s} " + "  ".join(f"{c:>8s}" for c in nominal))
    return lines, table


def plot(table: dict, speeds, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6.5, 4.0))
    width = 0.8 / max(1, len(table))
    for i, (name, cells) in enumerate(table.items()):
        x = np.arange(len(speeds)) + (i - (len(table) - 1) / 2) * width
        ax.bar(x, [100.0 * (cells[f"{v:g}"]["fraction"] or 0.0) for v in speeds], width, label=name)
    ax.set_xticks(np.arange(len(speeds)), [f"{v:g} kn" for v in speeds])
    ax.set_ylabel("runs meeting section III, %")
    ax.set_ylim(0, 105)
    ax.set_title("100 ft depth change, hydrodynamic derivatives x U(0.8, 1.2)", fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", required=True, help="output folder (an interrupted benchmark resumes)")
    p.add_argument("--draws", type=int, default=50, help="draws per speed: seeds 1..N (default 50)")
    p.add_argument("--speeds", default="7,11,15", help="speeds, kn (default 7,11,15)")
    p.add_argument("--spread", type=float, default=0.2, help="factors uniform in 1 +- spread (default 0.2)")
    p.add_argument("--compensator", action="append", default=[], choices=list(VARIANTS),
                   help="repeatable (default: steady_state, total_decoupling, and designed if built)")
    p.add_argument("--workers", type=int, default=None, help="local Dask workers (default: one per core)")
    p.add_argument("--step", type=float, default=None, help="communication step, s (default the scenario's 0.01)")
    p.add_argument("--keep-runs", action="store_true", help="keep every run's results.csv")
    p.add_argument("--quiet", action="store_true")
    args = p.parse_args(argv)
    args.speeds = [float(v) for v in args.speeds.split(",")]
    if args.draws < 1:
        p.error("--draws must be at least 1")
    from subpilot import compensators
    names = args.compensator or ["steady_state", "total_decoupling"] + (
        ["designed"] if hasattr(compensators, "DesignedCompensator") else [])
    if "designed" in names and not hasattr(compensators, "DesignedCompensator"):
        p.error("--compensator designed: subpilot.compensators has no DesignedCompensator in this build")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    from master.studies.sweep import close_client, open_client
    client, cluster = open_client(args.workers, None)
    try:
        results = {name: run_compensator(name, args, out, client) for name in names}
    except KeyboardInterrupt:
        print("interrupted: every finished run is kept; run the same command again to resume", file=sys.stderr)
        return 130
    finally:
        close_client(client, cluster)
    lines, table = summary(results, args.speeds)
    print("\n".join(lines))
    doc = {"scenario": "depth_change", "speeds_kn": args.speeds, "draws": args.draws, "seeds": [1, args.draws],
           "spread": args.spread, "step_s": args.step, "criteria": "master.studies.report.checks.spec_check",
           "table": table, "runs": results}
    (out / "robustness.json").write_text(json.dumps(doc, indent=2, default=float) + "\n", encoding="utf-8")
    plot(table, args.speeds, out / "robustness.png")
    print(f"robustness: {out / 'robustness.json'}, {out / 'robustness.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
