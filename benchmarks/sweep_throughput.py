"""Throughput of ``python -m master sweep`` on a local Dask cluster: runs per
second with 1 worker process and with 2 (target: at least 1.7 times as many
with 2 on a 2-core machine).  A benchmark, not a test::

    python benchmarks/sweep_throughput.py [--runs 16] [--stop-time 120] [--repeat 3] [--check]

Each measurement is a whole sweep through :func:`master.studies.sweep.run_sweep` (tasks
on the workers, the journal and ``sweep.csv`` written as runs finish) of
``linear_depth_change`` over ``compensator.K1``, every run ``--stop-time``
seconds long.  Both clusters (1 and 2 workers) are started first and their
workers warmed up (FMUs loaded), so start-up is not counted; the sweeps then
alternate between them, round by round, so that load from other programs falls
on both alike, and the best round of each counts (the least disturbed).
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

TARGET_RATIO = 1.7
WORKER_COUNTS = (1, 2)


def sweep_rate(client, runs: int, stop_time_s: float) -> tuple[float, float]:
    """Runs per second of one sweep of ``runs`` runs on ``client``'s workers, and
    how busy the workers were: the runs' own wall times over workers x elapsed
    (1.0: no worker ever waited for the client or the scheduler)."""
    from master.studies.sweep import Design, run_sweep
    gains = [round(1.0 + 0.05 * i, 2) for i in range(runs)]
    design = Design("linear_depth_change", {"stop_time_s": stop_time_s}, {"compensator.K1": gains})
    with tempfile.TemporaryDirectory(prefix="sweep_bench_") as out:
        t0 = time.perf_counter()
        outcome = run_sweep(design, Path(out), client=client, progress=False, log=lambda text: None)
        elapsed = time.perf_counter() - t0
    assert outcome.ok == runs, outcome
    n_workers = len(client.scheduler_info()["workers"])
    busy = sum(r["wall_time_s"] for r in outcome.rows) / (n_workers * elapsed)
    return runs / elapsed, busy


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=16, help="runs per sweep (default 16)")
    p.add_argument("--stop-time", type=float, default=120.0, help="simulated seconds per run (default 120)")
    p.add_argument("--repeat", type=int, default=3, help="rounds; the best of each worker count counts (default 3)")
    p.add_argument("--check", action="store_true", help=f"exit 1 if the ratio is below {TARGET_RATIO}")
    args = p.parse_args(argv)
    from master.scenario.loader import load_scenario
    from master.studies.sweep import close_client, open_client, run_point
    load = os.getloadavg()[0]
    print(f"load average {load:.2f} on {os.cpu_count()} cores at the start"
          + ("  (other programs are running: the figures will be lower)" if load > 0.5 else ""), flush=True)
    clusters = {n: open_client(n) for n in WORKER_COUNTS}
    try:
        document = load_scenario("linear_depth_change").document
        for client, _ in clusters.values():
            warm = [client.submit(run_point, document, None, {"stop_time_s": 2.0}, {}, workers=[w], pure=False)
                    for w in client.scheduler_info()["workers"]]
            assert all(f.result()["metrics"]["status"] == "ok" for f in warm)
        best = dict.fromkeys(WORKER_COUNTS, 0.0)
        for r in range(args.repeat):
            measured = {n: sweep_rate(clusters[n][0], args.runs, args.stop_time) for n in WORKER_COUNTS}
            rates = {n: m[0] for n, m in measured.items()}
            print(f"round {r + 1}: " + ", ".join(f"{n} worker{'s' if n > 1 else ''} {v:.3f} runs/s "
                                                 f"(busy {measured[n][1]:.0%})" for n, v in rates.items())
                  + f"  (ratio {rates[2] / rates[1]:.2f}, load {os.getloadavg()[0]:.2f})", flush=True)
            best = {n: max(best[n], v) for n, v in rates.items()}
    finally:
        for client, cluster in clusters.values():
            close_client(client, cluster)
    for n in WORKER_COUNTS:
        print(f"{n} worker{'s' if n > 1 else ' '}: {best[n]:6.3f} runs/s  "
              f"({args.runs} runs of {args.stop_time:g} s, best of {args.repeat})")
    ratio = best[2] / best[1]
    print(f"2 workers / 1 worker: {ratio:.2f} (target >= {TARGET_RATIO})")
    return 1 if args.check and ratio < TARGET_RATIO else 0


if __name__ == "__main__":
    code = main()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)  # no interpreter finalization after fmpy/pythonfmu (see master/__main__.py)
