"""Results digests: every shipped scenario, bit for bit, against recorded digests.

Each ``scenarios/*.toml`` is run as shipped by the command line, in a fresh process
(``python -m master run scenarios/NAME.toml --out DIR --force --no-plots --quiet``;
two at a time), and two digests of its run folder are compared with the ones
recorded in ``tests/data/result_digests.json``:

* ``results_csv_sha256``: SHA-256 of the bytes of ``results.csv``;
* ``metrics_sha256``: SHA-256 of the metric values of ``metrics.json`` only, as
  canonical JSON (sorted keys, no spaces, ASCII; see :func:`metric_values` and
  :func:`canonical_json`).  Left out are the keys that describe the run rather than
  its result or that depend on the machine or the time: ``status`` and ``message``
  (the status is asserted to be ``"ok"`` instead), ``wall_time_s``, ``run`` (which
  master step ran), ``provenance`` (paths, FMU hashes, package versions) and
  ``reference`` (not written without ``--reference``).

A refactor that must keep every result bit for bit keeps both digests.  A scenario
added to ``scenarios/`` without a recorded digest fails, naming the scenario; so does
a recorded digest whose scenario is gone.

Re-recording (after a deliberate change of the results, or for a new scenario): run

    SUBPILOT_RECORD_DIGESTS=1 python -m pytest tests/test_digests.py

which runs every shipped scenario and rewrites ``tests/data/result_digests.json``
from scratch (only if every run succeeded); review and commit the diff.
"""
from __future__ import annotations

import concurrent.futures
import hashlib
import json
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SCENARIO_DIR = ROOT / "scenarios"
DIGEST_FILE = ROOT / "tests" / "data" / "result_digests.json"
RECORD_ENV = "SUBPILOT_RECORD_DIGESTS"
RECORD_COMMAND = f"{RECORD_ENV}=1 python -m pytest tests/test_digests.py"
#: keys of metrics.json that are not metric values (run description, machine or time dependent)
NON_METRIC_KEYS = frozenset({"status", "message", "wall_time_s", "run", "provenance", "reference", "definitions"})
WORKERS = 2
RUN_TIMEOUT_S = 600.0

SCENARIOS = sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))


def recording() -> bool:
    return os.environ.get(RECORD_ENV, "").strip().lower() in ("1", "true", "yes", "on")


def metric_values(metrics_doc: dict) -> dict:
    """The metrics part of a ``metrics.json`` document: every key but :data:`NON_METRIC_KEYS`."""
    return {k: v for k, v in metrics_doc.items() if k not in NON_METRIC_KEYS}


def canonical_json(obj) -> bytes:
    """Canonical JSON: sorted keys, no whitespace, ASCII, no NaN (metrics.json writes null)."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), ensure_ascii=True,
                      allow_nan=False).encode("ascii")


def sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


@dataclass
class ScenarioRun:
    name: str
    out: Path
    returncode: int
    output: str
    status: str | None = None
    message: str = ""
    digests: dict | None = None

    def problem(self) -> str | None:
        """Why this run cannot be compared (None: it can)."""
        if self.returncode != 0 or self.status != "ok" or self.digests is None:
            return (f"scenario {self.name!r} did not run to completion (exit code {self.returncode}, "
                    f"status {self.status!r}, message {self.message!r}); run folder {self.out}\n{self.output}")
        return None


def run_scenario(name: str, out: Path, fmu_dir: Path) -> ScenarioRun:
    """Run one shipped scenario with the command line of this checkout in a fresh process
    and digest its run folder."""
    env = dict(os.environ)
    # this checkout's master and subpilot, whatever is installed, and its built FMUs
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), str(ROOT / "fmus")]
                                        + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    env["SUBPILOT_FMU_DIR"] = str(fmu_dir)
    cmd = [sys.executable, "-m", "master", "run", str(SCENARIO_DIR / f"{name}.toml"),
           "--out", str(out), "--force", "--no-plots", "--quiet"]
    proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=RUN_TIMEOUT_S)
    run = ScenarioRun(name, out, proc.returncode,
                      f"$ {' '.join(cmd)}\n--- stdout\n{proc.stdout}--- stderr\n{proc.stderr}")
    if not (out / "metrics.json").is_file() or not (out / "results.csv").is_file():
        return run
    doc = json.loads((out / "metrics.json").read_text(encoding="utf-8"))
    run.status, run.message = doc.get("status"), doc.get("message", "")
    run.digests = {
        "results_csv_sha256": sha256((out / "results.csv").read_bytes()),
        "metrics_sha256": sha256(canonical_json(metric_values(doc))),
    }
    return run


def run_scenarios(names, base: Path, fmu_dir: Path) -> dict[str, ScenarioRun]:
    with concurrent.futures.ThreadPoolExecutor(max_workers=WORKERS) as pool:
        futures = {name: pool.submit(run_scenario, name, base / name, fmu_dir) for name in names}
        return {name: f.result() for name, f in futures.items()}


def load_recorded() -> dict[str, dict]:
    if not DIGEST_FILE.is_file():
        return {}
    return json.loads(DIGEST_FILE.read_text(encoding="utf-8"))["scenarios"]


def _git_describe() -> str:
    try:
        out = subprocess.run(["git", "describe", "--always", "--dirty", "--abbrev=40"], cwd=ROOT,
                             capture_output=True, text=True, timeout=30)
        return out.stdout.strip() if out.returncode == 0 else "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def write_recorded(runs: dict[str, ScenarioRun]) -> None:
    doc = {
        "about": ("SHA-256 digests of each shipped scenario's results.csv and of the metric values of its "
                  "metrics.json (canonical JSON), checked by tests/test_digests.py. Re-record: "
                  + RECORD_COMMAND),
        "recorded_at": _git_describe(),
        "scenarios": {name: runs[name].digests for name in sorted(runs)},
    }
    DIGEST_FILE.parent.mkdir(parents=True, exist_ok=True)
    DIGEST_FILE.write_text(json.dumps(doc, indent=2, sort_keys=True) + "\n", encoding="utf-8")


@pytest.fixture(scope="module")
def digest_runs(request, built_fmus, tmp_path_factory) -> dict[str, ScenarioRun]:
    """The runs of the scenarios selected in this session (all of them when recording),
    two processes at a time; when recording, the digest file is rewritten here."""
    if recording():
        names = SCENARIOS
    else:
        names = sorted({item.callspec.params["scenario"] for item in request.session.items
                        if getattr(item, "path", None) == Path(__file__)
                        and "scenario" in getattr(getattr(item, "callspec", None), "params", {})})
    runs = run_scenarios(names, tmp_path_factory.mktemp("digest_runs"), built_fmus)
    if recording():
        problems = [p for p in (r.problem() for r in runs.values()) if p]
        if problems:
            pytest.fail("not recording the digests: " + "\n\n".join(problems), pytrace=False)
        write_recorded(runs)
    return runs


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_results_digest(scenario, digest_runs):
    run = digest_runs[scenario]
    problem = run.problem()
    assert problem is None, problem
    recorded = load_recorded().get(scenario)
    assert recorded is not None, (
        f"scenario {scenario!r} (scenarios/{scenario}.toml) has no recorded digest in "
        f"{DIGEST_FILE.relative_to(ROOT)}; if its results are right, re-record with: {RECORD_COMMAND}")
    changed = [f"{key}: recorded {recorded.get(key)}, now {value}"
               for key, value in run.digests.items() if recorded.get(key) != value]
    assert not changed, (
        f"scenario {scenario!r}: results differ from the recorded digests (run folder {run.out}):\n  "
        + "\n  ".join(changed)
        + f"\nIf the change is deliberate, re-record with: {RECORD_COMMAND}")


def test_no_recorded_digest_without_scenario():
    stale = sorted(set(load_recorded()) - set(SCENARIOS))
    assert not stale, (f"{DIGEST_FILE.relative_to(ROOT)} records digests of scenarios that are no longer "
                       f"in scenarios/: {stale}; re-record with: {RECORD_COMMAND}")


def test_metric_digest_ignores_run_description():
    """The metrics digest is that of the metric values alone: it does not see the
    wall time, the provenance, the master step, nor the order of the keys."""
    a = {"overshoot_ft": 3.25, "depth_reached_s": 85.5, "max_pitch_difference_deg": None,
         "status": "ok", "message": "", "wall_time_s": 2.03, "run": {"master_step": "native"},
         "provenance": {"versions": {"python": "3.11.7"}}}
    b = {"depth_reached_s": 85.5, "max_pitch_difference_deg": None, "overshoot_ft": 3.25,
         "status": "ok", "message": "", "wall_time_s": 9.9, "run": {"master_step": "python"},
         "provenance": {"versions": {"python": "3.12.0"}}}
    assert canonical_json(metric_values(a)) == canonical_json(metric_values(b)) == (
        b'{"depth_reached_s":85.5,"max_pitch_difference_deg":null,"overshoot_ft":3.25}')
    assert canonical_json(metric_values(dict(a, overshoot_ft=3.2500000000000004))) != canonical_json(
        metric_values(a))
