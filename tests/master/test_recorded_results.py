"""Every shipped scenario against its recorded results, within a measured tolerance.

Each ``scenarios/*.toml`` is run as shipped by the command line, in a fresh process
(``python -m master run scenarios/NAME.toml --out DIR --force --no-plots --quiet``;
two at a time), and its run folder is compared with the reference values recorded in
``tests/data/scenario_reference.json`` by :func:`tests.reference_runs.compare`: every
continuous signal at 41 record rows within ``RTOL`` of its scale, every discrete signal's
transitions (same values, each within one record interval), every metric (numbers
within ``RTOL * max(1, |value|)``, event times within one communication step more;
integers, booleans and text exactly).

``RTOL`` = 7.6e-14 x 1000 = 7.6e-11.  7.6e-14 is the largest relative difference that
``python benchmarks/cpu_paths.py`` measured over eight shipped scenarios (the turns, the
zig-zags, the jam, the depth change, out of trim) under each floating-point path this
machine (Intel Xeon with AVX-512) can take below its own: OpenBLAS's core types Haswell,
SkylakeX, Sandybridge, Nehalem, Katmai; numpy without its X86_V4 and X86_V3 groups;
glibc's libm without AVX2 and FMA; the plant in plain Python instead of numba; and all of
them at once (``turn``'s bow-plane command under Sandybridge's kernels).  The factor
1000 is the margin for paths that cannot be made here (another vendor's CPU, another
build of the libraries).  :func:`test_slower_paths_stay_within_the_tolerance`
holds two of the most sensitive scenarios within it with every such path switched off.

Bit for bit holds only on one machine: :func:`test_a_scenario_run_twice_is_byte_identical`
runs a scenario twice, in two processes, and compares the files byte for byte.

A scenario added to ``scenarios/`` without recorded values fails, naming it; so do
recorded values whose scenario is gone.  Re-recording (after a deliberate change of the
results, or for a new scenario): run

    SUBPILOT_RECORD_RESULTS=1 python -m pytest tests/master/test_recorded_results.py

which runs every shipped scenario and rewrites ``tests/data/scenario_reference.json``
from scratch (only if every run succeeded); review the diff and commit it on its own,
with the reason.
"""
from __future__ import annotations

import concurrent.futures
import json
import os
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from tests.reference_runs import (RTOL, compare, flatten, largest_relative_difference, make_reference,
                                  metric_values)

ROOT = Path(__file__).resolve().parents[2]
SCENARIO_DIR = ROOT / "scenarios"
REFERENCE_FILE = ROOT / "tests" / "data" / "scenario_reference.json"
RECORD_ENV = "SUBPILOT_RECORD_RESULTS"
RECORD_COMMAND = f"{RECORD_ENV}=1 python -m pytest tests/master/test_recorded_results.py"
WORKERS = 2
RUN_TIMEOUT_S = 600.0
#: the scenario run twice for the bit-for-bit check
TWICE = "turn_depth_change"
#: run with every slower floating-point path (benchmarks/cpu_paths.py's "everything-off")
SLOWER_PATHS = {
    "OPENBLAS_CORETYPE": "Nehalem",
    "NPY_DISABLE_CPU_FEATURES": "X86_V3 X86_V4 AVX512_ICL AVX512_SPR",
    "GLIBC_TUNABLES": "glibc.cpu.hwcaps=-AVX512F,-AVX512DQ,-AVX512BW,-AVX512VL,-AVX2,-FMA,-FMA4,-BMI2",
    "SUBPILOT_BACKEND": "python",
}
PERTURBED = ("turn", "horizontal_zigzag")

SCENARIOS = sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))


def recording() -> bool:
    return os.environ.get(RECORD_ENV, "").strip().lower() in ("1", "true", "yes", "on")


@dataclass
class ScenarioRun:
    name: str
    out: Path
    returncode: int
    output: str
    status: str | None = None
    message: str = ""
    env: dict = field(default_factory=dict)

    def problem(self) -> str | None:
        """Why this run cannot be compared (None: it can)."""
        if self.returncode != 0 or self.status != "ok":
            return (f"scenario {self.name!r} did not run to completion (exit code {self.returncode}, "
                    f"status {self.status!r}, message {self.message!r}); run folder {self.out}\n{self.output}")
        return None


def run_scenario(name: str, out: Path, fmu_dir: Path, extra_env: dict | None = None) -> ScenarioRun:
    """Run one shipped scenario with the command line of this checkout in a fresh process."""
    env = {k: v for k, v in os.environ.items() if not (extra_env and k in extra_env)}
    # this checkout's master and subpilot, whatever is installed, and its built FMUs
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), str(ROOT / "fmus")]
                                        + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    env["SUBPILOT_FMU_DIR"] = str(fmu_dir)
    env.update(extra_env or {})
    cmd = [sys.executable, "-m", "master", "run", str(SCENARIO_DIR / f"{name}.toml"),
           "--out", str(out), "--force", "--no-plots", "--quiet"]
    proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=RUN_TIMEOUT_S)
    run = ScenarioRun(name, out, proc.returncode,
                      f"$ {' '.join(cmd)}\n--- stdout\n{proc.stdout}--- stderr\n{proc.stderr}",
                      env=dict(extra_env or {}))
    if (out / "metrics.json").is_file() and (out / "results.csv").is_file():
        doc = json.loads((out / "metrics.json").read_text(encoding="utf-8"))
        run.status, run.message = doc.get("status"), doc.get("message", "")
    return run


def load_recorded() -> dict[str, dict]:
    if not REFERENCE_FILE.is_file():
        return {}
    return json.loads(REFERENCE_FILE.read_text(encoding="utf-8"))["scenarios"]


def _git_describe() -> str:
    try:
        out = subprocess.run(["git", "describe", "--always", "--dirty", "--abbrev=40"], cwd=ROOT,
                             capture_output=True, text=True, timeout=30)
        return out.stdout.strip() if out.returncode == 0 else "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def write_recorded(runs: dict[str, ScenarioRun]) -> None:
    doc = {
        "about": ("Reference values of each shipped scenario (tests/reference_runs.py: signals at 41 record "
                  "rows with their scales, discrete signals' transitions, metrics), checked by "
                  "tests/master/test_recorded_results.py within its measured tolerance. Re-record: "
                  + RECORD_COMMAND),
        "recorded_at": _git_describe(),
        "scenarios": {name: make_reference(runs[name].out) for name in sorted(runs)},
    }
    REFERENCE_FILE.parent.mkdir(parents=True, exist_ok=True)
    REFERENCE_FILE.write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n", encoding="utf-8")


@pytest.fixture(scope="module")
def scenario_runs(request, built_fmus, tmp_path_factory) -> dict[str, ScenarioRun]:
    """The runs of the scenarios selected in this session (all of them when recording),
    the slower-path runs and the second run of :data:`TWICE`, two processes at a time;
    when recording, the reference file is rewritten here."""
    mine = [item for item in request.session.items if getattr(item, "path", None) == Path(__file__)]
    selected = {(item.originalname, item.callspec.params.get("scenario")) for item in mine
                if hasattr(item, "callspec")}
    names = SCENARIOS if recording() else sorted(s for test, s in selected if test == "test_recorded_results")
    base = tmp_path_factory.mktemp("scenario_runs")
    jobs = {name: (name, base / name, built_fmus, None) for name in names}
    if any(item.originalname == "test_a_scenario_run_twice_is_byte_identical" for item in mine):
        jobs.setdefault(TWICE, (TWICE, base / TWICE, built_fmus, None))
        jobs[f"{TWICE} again"] = (TWICE, base / f"{TWICE}.again", built_fmus, None)
    for name in PERTURBED:
        if ("test_slower_paths_stay_within_the_tolerance", name) in selected:
            jobs[f"{name} slower paths"] = (name, base / f"{name}.slower", built_fmus, SLOWER_PATHS)
    with concurrent.futures.ThreadPoolExecutor(max_workers=WORKERS) as pool:
        futures = {key: pool.submit(run_scenario, *args) for key, args in jobs.items()}
        runs = {key: f.result() for key, f in futures.items()}
    if recording():
        problems = [p for p in (runs[n].problem() for n in names) if p]
        if problems:
            pytest.fail("not recording the results: " + "\n\n".join(problems), pytrace=False)
        write_recorded({n: runs[n] for n in names})
    return runs


def _report(scenario: str, run: ScenarioRun, differences) -> str:
    shown = "\n  ".join(str(d) for d in differences[:12])
    more = f"\n  ... and {len(differences) - 12} more" if len(differences) > 12 else ""
    return (f"scenario {scenario!r}{' with ' + str(run.env) if run.env else ''}: {len(differences)} values "
            f"beyond the tolerance (rtol {RTOL:.3g}) of {REFERENCE_FILE.relative_to(ROOT)}, the largest "
            f"first (run folder {run.out}):\n  {shown}{more}\n"
            f"If the change is deliberate, re-record with: {RECORD_COMMAND}")


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_recorded_results(scenario, scenario_runs):
    run = scenario_runs[scenario]
    problem = run.problem()
    assert problem is None, problem
    recorded = load_recorded().get(scenario)
    assert recorded is not None, (
        f"scenario {scenario!r} (scenarios/{scenario}.toml) has no recorded results in "
        f"{REFERENCE_FILE.relative_to(ROOT)}; if its results are right, re-record with: {RECORD_COMMAND}")
    differences = compare(run.out, recorded)
    assert not differences, _report(scenario, run, differences)


def test_no_recorded_results_without_scenario():
    stale = sorted(set(load_recorded()) - set(SCENARIOS))
    assert not stale, (f"{REFERENCE_FILE.relative_to(ROOT)} records scenarios that are no longer in "
                       f"scenarios/: {stale}; re-record with: {RECORD_COMMAND}")


@pytest.mark.parametrize("scenario", PERTURBED)
def test_slower_paths_stay_within_the_tolerance(scenario, scenario_runs):
    """With OpenBLAS on its Nehalem kernels, numpy without AVX2 and AVX-512, glibc's libm
    without AVX2 and FMA and the plant in plain Python, the scenario still agrees with
    its recorded results (those of the fast paths)."""
    run = scenario_runs[f"{scenario} slower paths"]
    assert run.problem() is None, run.problem()
    differences = compare(run.out, load_recorded()[scenario])
    assert not differences, _report(scenario, run, differences)


def test_a_scenario_run_twice_is_byte_identical(scenario_runs):
    """One machine, two processes, the same scenario: the same bytes of results.csv and
    the same metric values."""
    a, b = scenario_runs[TWICE], scenario_runs[f"{TWICE} again"]
    assert a.problem() is None and b.problem() is None
    assert (a.out / "results.csv").read_bytes() == (b.out / "results.csv").read_bytes()
    docs = [json.loads((r.out / "metrics.json").read_text(encoding="utf-8")) for r in (a, b)]
    assert metric_values(docs[0]) == metric_values(docs[1])
    assert largest_relative_difference(a.out, b.out) == (0.0, "nowhere")


def test_comparison_sees_a_change_beyond_the_tolerance_and_names_it(tmp_path):
    """compare() passes a run against its own reference and a change within the
    tolerance, and names the signal, time and values of one beyond it, and of a
    discrete transition that moved by more than a record interval."""
    run = tmp_path / "run"
    run.mkdir()
    times = [round(0.1 * i, 1) for i in range(101)]
    rows = [f"{t},{1000.0 + t},{0.0},{1.0 if t >= 5.0 else 0.0}" for t in times]
    (run / "results.csv").write_text("time [s],a.x_ft [ft],a.zero [1],a.flag [1]\n" + "\n".join(rows) + "\n")
    (run / "metrics.json").write_text(json.dumps({"peak_ft": 1010.0, "count": 2, "reached_s": 5.0,
                                                  "run": {"step_s": 0.01}, "wall_time_s": 1.0}))
    ref = make_reference(run)
    assert set(ref["continuous"]) == {"a.x_ft"} and set(ref["discrete"]) == {"a.zero", "a.flag"}
    assert ref["discrete"]["a.flag"] == [[0.0, 0.0], [5.0, 1.0]]
    assert compare(run, ref) == []

    def edited(column: int, row: int, value: str) -> None:
        lines = (run / "results.csv").read_text().splitlines()
        cells = lines[row + 1].split(",")
        cells[column] = value
        lines[row + 1] = ",".join(cells)
        (run / "results.csv").write_text("\n".join(lines) + "\n")

    edited(1, 50, repr(1005.0 * (1 + 0.5 * RTOL)))          # within: 0.5 rtol of the value, < rtol of the scale
    assert compare(run, ref) == []
    edited(1, 50, repr(1005.0 + 3 * RTOL * 1010.0))
    (d,) = compare(run, ref)
    assert d.what == "signal a.x_ft" and d.where == "t = 5.0 s" and 2.9 < d.excess < 3.1
    edited(1, 50, "1005.0")
    edited(2, 10, "1e-300")                                  # an exact zero must stay exactly zero
    assert [d.what for d in compare(run, ref)] == ["signal a.zero"]
    edited(2, 10, "0.0")
    edited(3, 50, "0.0")                                     # the flag rises one record row later: allowed
    assert compare(run, ref) == []
    edited(3, 51, "0.0")                                     # two rows later: not
    (d,) = compare(run, ref)
    assert d.what == "signal a.flag" and d.recorded == 5.0 and d.now == 5.2
    edited(3, 50, "1.0")
    edited(3, 51, "1.0")
    doc = json.loads((run / "metrics.json").read_text())
    (run / "metrics.json").write_text(json.dumps(dict(doc, count=3, reached_s=5.0 + 0.005)))
    (d,) = compare(run, ref)                                 # an event time may move by one step, a count not
    assert d.what == "metric count" and (d.recorded, d.now) == (2, 3)


def test_flatten_names_nested_metrics():
    assert flatten({"a": {"b": [1, 2.5]}, "c": [], "d": None}) == {"a.b[0]": 1, "a.b[1]": 2.5, "c": [], "d": None}
