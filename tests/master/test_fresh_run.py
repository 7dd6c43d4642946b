"""A fresh ``python -m master run`` loads what a run needs and no more: not the
report, the specification suite, the analysis, Dask nor pyplot (issue: a run waited
0.8 s on the report and specs modules and then on pyplot before its first PNG)."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from tests.helpers import assert_png

ROOT = Path(__file__).resolve().parents[2]
#: modules a run does not need (prefixes of sys.modules)
NOT_FOR_A_RUN = ("master.studies.report.markdown", "master.studies.report.runs", "master.studies.specs",
                 "master.studies.analyze", "master.studies.bench", "master.studies.soe", "control", "dask",
                 "distributed", "matplotlib.pyplot")

PROBE = """
import json, sys
from master.cli import main
code = main(sys.argv[1:])
print(json.dumps({"code": code, "modules": sorted(sys.modules)}))
"""


def test_a_fresh_run_imports_neither_the_studies_nor_pyplot(built_fmus, tmp_path):
    out = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-c", PROBE, "run", "linear_depth_change", "--set", "stop_time_s=20",
                           "--out", str(out), "--quiet"], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout.strip().splitlines()[-1])
    assert doc["code"] == 0
    loaded = [m for m in doc["modules"] if m.startswith(NOT_FOR_A_RUN)]
    assert loaded == []
    for name in ("depth", "pitch", "planes"):     # the plots are still drawn, at their size
        assert_png(out / f"{name}.png", (8.4, 4.2), 150)


def test_the_parser_of_one_command_is_that_command_alone():
    from master.cli import COMMANDS, build_parser, command_of
    assert command_of(["--debug", "run", "depth_change"]) == "run" and command_of(["--help"]) is None
    assert command_of(["bogus"]) is None
    import argparse
    choices = lambda p: sorted(next(a for a in p._actions if isinstance(a, argparse._SubParsersAction)).choices)
    assert choices(build_parser("run")) == ["run"]
    assert choices(build_parser("roots")) == ["linearize", "roots"]
    assert choices(build_parser()) == sorted(COMMANDS)
