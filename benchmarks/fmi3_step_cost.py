"""The master's cost per communication step on the native units' FMI 3.0 builds against
their FMI 2.0 builds, in instructions (valgrind's callgrind), not wall time: on a machine
shared with other work wall times move by tens of percent, instruction counts do not.

A scenario on the native units (``--units native``; with ``--fmi 3`` their ``<Name>Native3``
builds) runs in a fresh process under callgrind twice, to two stop times; the difference
of the two counts is the cost of the steps between them alone (the start, the imports, the
loading of the FMUs and the files cancel), divided by their number the cost per step.  Every
run has the same ``PYTHONHASHSEED``: with a random one the Python around the steps (the
recorder, the observers) moves the counts of two identical runs by several percent.  The
step is the compiled one (``master.cosim.codegen``): per step and unit the FMI calls through
the FMUs' function pointers, and the units' own work.

    python benchmarks/fmi3_step_cost.py                               # depth_change, 40 s and 120 s
    python benchmarks/fmi3_step_cost.py --scenario turn --stops 20,60

It prints one line per FMI version, the instructions per step in all and in the FMUs'
binaries and the compiled step alone (callgrind_annotate's count per function, summed over
those objects: no Python in them), and the ratios FMI 3.0 / FMI 2.0.
Four callgrind runs: about 3 min of CPU time here.
"""
from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: one run: the scenario on the native units of FMI version argv[2], to stop time argv[3]
RUN = """
import sys
from master.scenario.document import fmu_dir
from master.scenario.loader import load_scenario
from master.scenario.simulate import run
from master.scenario.units import use_fmi, use_units
scenario = load_scenario(sys.argv[1], [f"stop_time_s={sys.argv[3]}"])
use_units(scenario, "native", fmu_dir())
use_fmi(scenario, sys.argv[2], fmu_dir())
result = run(scenario, step="native")
assert result.status == "ok" and result.info["master_step"] == "native", result.message
print(result.info["steps"])
"""


def instructions(scenario: str, fmi: str, stop_s: float, folder: Path) -> tuple[int, int, int]:
    """(instructions in all, instructions in the FMUs' binaries and the compiled step,
    communication steps) of one run under callgrind."""
    out = folder / f"callgrind.{fmi}.{stop_s}"
    proc = subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", sys.executable, "-c", RUN,
                           scenario, fmi, repr(stop_s)], capture_output=True, text=True, cwd=ROOT,
                          env={**os.environ, "PYTHONHASHSEED": "0"})   # the same dict layouts in every run
    if proc.returncode != 0:
        raise SystemExit(f"the run under callgrind failed:\n{proc.stderr[-3000:]}")
    collected = int(re.search(r"Collected : (\d+)", proc.stderr).group(1))
    listing = subprocess.run(["callgrind_annotate", "--threshold=100", str(out)], capture_output=True, text=True,
                             check=True).stdout
    ours = 0   # exclusive counts of the functions of an FMU's binary or of the compiled step
    for line in listing.splitlines():
        m = re.match(r"\s*([\d,]+) .*\[(.*)\]\s*$", line)
        if m and ("/binaries/" in m.group(2) or "master-steps" in m.group(2)):
            ours += int(m.group(1).replace(",", ""))
    return collected, ours, int(proc.stdout.split()[-1])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", default="depth_change")
    parser.add_argument("--stops", default="40,120", help="the two stop times, s (default 40,120)")
    args = parser.parse_args(argv)
    if shutil.which("valgrind") is None:
        raise SystemExit("valgrind is not installed (apt-get install valgrind)")
    short, long = (float(x) for x in args.stops.split(","))
    per_step = {}
    with tempfile.TemporaryDirectory() as tmp:
        for fmi in ("2", "3"):
            (a0, b0, n0), (a1, b1, n1) = (instructions(args.scenario, fmi, stop, Path(tmp)) for stop in (short, long))
            per_step[fmi] = ((a1 - a0) / (n1 - n0), (b1 - b0) / (n1 - n0))
            print(f"FMI {fmi}.0: {per_step[fmi][0]:8.0f} instructions per communication step in all, "
                  f"{per_step[fmi][1]:8.0f} in the FMUs and the compiled step "
                  f"({args.scenario}, steps {n0} to {n1}, native units)", flush=True)
    print(f"FMI 3.0 / FMI 2.0: {per_step['3'][0] / per_step['2'][0]:.3f} in all, "
          f"{per_step['3'][1] / per_step['2'][1]:.3f} in the FMUs and the compiled step")
    return 0


if __name__ == "__main__":
    sys.exit(main())
