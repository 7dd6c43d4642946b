"""How closely the native twins reproduce the Python units through a whole command:
``python -m master report`` run twice, on the Python units and with ``--units native``,
every metric of every run compared.  Prints the worst |native - python| / max(1, |python|),
how many values differ at all, and what ran native::

    python benchmarks/units_agreement.py --only table11 --quick --out runs/units_agreement

The report's options (``--only``, ``--quick``, ``--workers``) are passed on; the two
reports are written to ``OUT/python`` and ``OUT/native``.
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def report(out: Path, units: str, only: str, quick: bool, workers: int) -> dict:
    cmd = [sys.executable, "-m", "master", "report", "--only", only, "--out", str(out), "--force", "--quiet",
           "--no-figures", "--workers", str(workers), "--units", units] + (["--quick"] if quick else [])
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed:\n{proc.stderr}")
    return json.loads((out / "report.json").read_text(encoding="utf-8"))


def compare(native: dict, python: dict) -> tuple[float, int, int]:
    """(worst relative difference, values that differ, values compared) over every run's
    numeric metrics."""
    worst, differ, compared = 0.0, 0, 0
    for key, run in python["runs"].items():
        for name, value in run["metrics"].items():
            other = native["runs"][key]["metrics"].get(name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not isinstance(other, (int, float)):
                continue
            compared += 1
            differ += other != value
            worst = max(worst, abs(other - value) / max(1.0, abs(value)))
    return worst, differ, compared


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--only", default="table11", help="the report's groups (default table11)")
    p.add_argument("--quick", action="store_true", help="the report's --quick")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--out", default="runs/units_agreement")
    args = p.parse_args()
    out = Path(args.out)
    python = report(out / "python", "python", args.only, args.quick, args.workers)
    native = report(out / "native", "native", args.only, args.quick, args.workers)
    worst, differ, compared = compare(native, python)
    print(f"{len(python['runs'])} runs ({args.only}{', quick' if args.quick else ''}): {'; '.join(native['units']['told'])}")
    print(f"worst |native - python| / max(1, |python|) = {worst:.2g} over {compared} metric values "
          f"({differ} not the same bits)")


if __name__ == "__main__":
    main()
