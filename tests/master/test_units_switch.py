"""``--units native`` on every command that runs scenarios (``run``, ``specs``, ``sweep``,
``report``), and with ``--fmi 3`` on their FMI 3.0 builds: each run loads the native twins where the build has them (the FMU files its
worker loaded, by name and hash, and the told list in the command's own files), the units
without one stay Python and are named, and every figure equals the Python run's within
1e-9 x max(1, |value|) (measured: worst 1.1e-13 on the report's table 11, quick) without
being the same bits throughout (the traced C is not the Python's arithmetic); with
``--fmi 3`` each loads the ``<Name>Native3`` FMUs and gives the FMI 2.0 native run's
figures bit for bit (one build of the same C).

The smallest runs the commands allow: one specification run of 100 s, a sweep of two
80 s points, the quick report's table 11 (its Python twin is the session's
``report_quick_table11``), all started at once."""
from __future__ import annotations

import csv
import hashlib
import importlib.util
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
#: the issue's bound, relative to max(1, |value|)
TOLERANCE = 1e-9


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _close(a, b) -> bool:
    if isinstance(a, bool) or not isinstance(a, float) or not isinstance(b, float):
        return a == b
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    return abs(a - b) <= TOLERANCE * max(1.0, abs(b))


def _agreement(native: dict, python: dict) -> tuple[list, int]:
    """(keys whose values disagree beyond the bound, how many float values differ at all)."""
    assert native.keys() == python.keys()
    bad = [k for k in native if not _close(native[k], python[k])]
    differ = sum(1 for k in native if isinstance(native[k], float) and native[k] != python[k])
    return bad, differ


def _command(*args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "master", *args], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


@pytest.fixture(scope="module")
def runs(built_fmus, tmp_path_factory) -> dict:
    """Every command, native and Python, started at once: name -> (finished process, folder)."""
    tmp = tmp_path_factory.mktemp("units_switch")
    specs = ("specs", "--only", "depth_change_10ft_11kn", "--set", "stop_time_s=100", "--workers", "1", "--quiet")
    sweep = ("sweep", "linear_depth_change", "--vary", "speed_kn=7,11", "--set", "stop_time_s=80",
             "--workers", "1", "--keep-runs", "--quiet")
    commands = {
        "specs_native": specs + ("--units", "native", "--out", str(tmp / "specs_native")),
        "specs_python": specs + ("--out", str(tmp / "specs_python")),
        "sweep_native": sweep + ("--units", "native", "--out", str(tmp / "sweep_native")),
        "sweep_python": sweep + ("--out", str(tmp / "sweep_python")),
        "report_native": ("report", "--quick", "--only", "table11", "--workers", "2", "--quiet", "--units",
                          "native", "--out", str(tmp / "report_native")),
        "specs_fmi3": specs + ("--units", "native", "--fmi", "3", "--out", str(tmp / "specs_fmi3")),
        "sweep_fmi3": sweep + ("--units", "native", "--fmi", "3", "--out", str(tmp / "sweep_fmi3")),
        "report_fmi3": ("report", "--quick", "--only", "table11", "--workers", "2", "--quiet", "--units",
                        "native", "--fmi", "3", "--out", str(tmp / "report_fmi3")),
        "run_native": ("run", "linear_depth_change", "--set", "stop_time_s=20", "--units", "native", "--no-plots",
                       "--quiet", "--out", str(tmp / "run_native")),
    }
    procs = {name: _command(*args) for name, args in commands.items()}
    out = {}
    for name, proc in procs.items():
        stdout, stderr = proc.communicate(timeout=600)
        out[name] = (subprocess.CompletedProcess(proc.args, proc.returncode, stdout, stderr),
                     tmp / name)
    return out


ALL_NATIVE = ("units: native plant (LinearPlantNative), compensator (SteadyStateDecouplingNative), "
              "actuators (PlaneActuatorsNative)")


def _assert_loaded_native(fmus: dict, build: Path, suffix: str = "Native") -> None:
    """The FMU files a run's worker loaded (provenance): the native twins of the build
    folder ``build`` (their FMI 3.0 builds with ``suffix`` ``Native3``), by hash."""
    for unit, entry in fmus.items():
        name = Path(entry["file"]).name
        assert name.endswith(f"{suffix}.fmu"), (unit, name)
        assert entry["sha256"] == _sha256(build / name), (unit, name)


def test_run_records_the_unit_set_in_metrics_json(runs, built_fmus):
    proc, folder = runs["run_native"]
    assert proc.returncode == 0, proc.stderr
    assert ALL_NATIVE in proc.stderr
    provenance = json.loads((folder / "metrics.json").read_text())["provenance"]
    assert provenance["units"] == {"set": "native", "told": [ALL_NATIVE],
                                   "models": {"plant": ["LinearPlantNative"],
                                              "compensator": ["SteadyStateDecouplingNative"],
                                              "actuators": ["PlaneActuatorsNative"]}}
    _assert_loaded_native(provenance["fmus"], built_fmus)


def test_specs_native_loads_the_twins_and_agrees_with_the_python_units(runs, built_fmus):
    (native, n_dir), (python, p_dir) = runs["specs_native"], runs["specs_python"]
    assert native.returncode == python.returncode, (native.stderr, python.stderr)
    told = ("units: native plant (SubmarinePlantNative), compensator (SteadyStateDecouplingNative), "
            "actuators (PlaneActuatorsNative)")
    assert told in native.stderr and "units:" not in python.stderr
    n_doc, p_doc = (json.loads((d / "specs.json").read_text()) for d in (n_dir, p_dir))
    assert n_doc["units"]["told"] == [told] and n_doc["units"]["set"] == "native"
    assert p_doc["units"] == {"set": "python", "told": ["units: Python (--units python)"],
                              "models": {"plant": ["SubmarinePlant"], "compensator": ["SteadyStateDecoupling"],
                                         "actuators": ["PlaneActuators"]}}
    assert told in (n_dir / "specs.md").read_text()
    (n_row,), (p_row,) = n_doc["results"], p_doc["results"]
    n_metrics = json.loads((n_dir / n_row["folder"] / "metrics.json").read_text())
    _assert_loaded_native(n_metrics["provenance"]["fmus"], built_fmus)
    figures = [k for k, v in p_row.items() if isinstance(v, (int, float)) and k != "run_wall_s"]
    assert "overshoot_ft" in figures and n_row["passed"] == p_row["passed"]
    assert n_row["criteria"].keys() == p_row["criteria"].keys()
    bad, differ = _agreement({k: n_row[k] for k in figures}, {k: p_row[k] for k in figures})
    assert bad == []
    assert differ > 0          # not the Python units' bits: the twins ran


def _rows(path: Path) -> dict[str, dict]:
    with open(path, newline="", encoding="utf-8") as fh:
        return {r["speed_kn"]: r for r in csv.DictReader(fh)}


def _cell(text: str):
    """A sweep.csv cell: a number as a float, anything else (a reason, a verdict) as written."""
    try:
        return float(text)
    except ValueError:
        return text


def test_sweep_native_loads_the_twins_and_agrees_with_the_python_units(runs, built_fmus):
    (native, n_dir), (python, p_dir) = runs["sweep_native"], runs["sweep_python"]
    assert native.returncode == 0 and python.returncode == 0, (native.stderr, python.stderr)
    assert ALL_NATIVE in native.stderr
    manifest = json.loads((n_dir / "sweep.json").read_text())
    assert manifest["options"] == {"units": "native"} and manifest["units"]["told"] == [ALL_NATIVE]
    assert json.loads((p_dir / "sweep.json").read_text())["units"]["set"] == "python"
    n_rows, p_rows = _rows(n_dir / "sweep.csv"), _rows(p_dir / "sweep.csv")
    assert sorted(n_rows) == sorted(p_rows) == ["11", "7"]
    differ = 0
    for speed, n_row in n_rows.items():
        p_row = p_rows[speed]
        assert n_row["run_id"] != p_row["run_id"]     # another unit set: another run, never resumed from one
        metrics = [k for k in p_row if k not in ("run_id", "speed_kn", "status", "message", "wall_time_s")]
        assert "overshoot_ft" in metrics and n_row["status"] == p_row["status"] == "ok"
        bad, d = _agreement({k: _cell(n_row[k]) for k in metrics}, {k: _cell(p_row[k]) for k in metrics})
        assert bad == [], speed
        differ += d
        kept = json.loads((n_dir / "runs" / n_row["run_id"] / "metrics.json").read_text())
        _assert_loaded_native(kept["provenance"]["fmus"], built_fmus)
        assert kept["provenance"]["units"]["told"] == [ALL_NATIVE]
    assert differ > 0


def test_report_native_loads_the_twins_and_agrees_with_the_python_units(runs, built_fmus, report_quick_table11):
    (native, n_dir), (python, p_dir) = runs["report_native"], report_quick_table11
    assert native.returncode == python.returncode == 0, (native.stderr, python.stderr)
    assert ALL_NATIVE in native.stderr
    n_doc, p_doc = (json.loads((d / "report.json").read_text()) for d in (n_dir, p_dir))
    assert n_doc["units"]["told"] == [ALL_NATIVE] and p_doc["units"]["set"] == "python"
    assert ALL_NATIVE in (n_dir / "report.md").read_text().split("## Verdict")[0]
    assert n_doc["verdict"] == p_doc["verdict"] and n_doc["runs"].keys() == p_doc["runs"].keys()
    differ = 0
    for key, n_run in n_doc["runs"].items():
        _assert_loaded_native(n_run["fmus"], built_fmus)
        assert n_run["units"]["told"] == [ALL_NATIVE]
        bad, d = _agreement(n_run["metrics"], p_doc["runs"][key]["metrics"])
        assert bad == [], key
        differ += d
    ours = lambda doc: {(r["key"], r["column"]): r["ours"] for r in doc["tables_11_13"]}
    assert _agreement(ours(n_doc), ours(p_doc))[0] == []
    assert differ > 0
    # benchmarks/units_agreement.py's comparison (the figure of docs/native-fmus.md) on these reports
    worst, script_differ, compared = _units_agreement().compare(n_doc, p_doc)
    assert 0 < worst <= TOLERANCE and script_differ == differ and compared >= differ


def _units_agreement():
    spec = importlib.util.spec_from_file_location("units_agreement", ROOT / "benchmarks" / "units_agreement.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


FMI3_TOLD = ("fmi: 3.0 plant (LinearPlantNative3), compensator (SteadyStateDecouplingNative3), "
             "actuators (PlaneActuatorsNative3)")


def test_specs_fmi3_loads_the_native3_builds_and_equals_the_fmi2_run_bit_for_bit(runs, built_fmus):
    (fmi3, f_dir), (fmi2, n_dir) = runs["specs_fmi3"], runs["specs_native"]
    assert fmi3.returncode == fmi2.returncode, (fmi3.stderr, fmi2.stderr)
    told = ("fmi: 3.0 plant (SubmarinePlantNative3), compensator (SteadyStateDecouplingNative3), "
            "actuators (PlaneActuatorsNative3)")
    assert told in fmi3.stderr and "fmi:" not in fmi2.stderr
    f_doc, n_doc = (json.loads((d / "specs.json").read_text()) for d in (f_dir, n_dir))
    assert f_doc["fmi"] == {"version": "3", "told": [told],
                            "models": {"plant": ["SubmarinePlantNative3"],
                                       "compensator": ["SteadyStateDecouplingNative3"],
                                       "actuators": ["PlaneActuatorsNative3"]}}
    assert n_doc["fmi"]["version"] == "2" and n_doc["fmi"]["told"][0].startswith("fmi: 3.0 none; ")
    (f_row,), (n_row,) = f_doc["results"], n_doc["results"]
    kept = json.loads((f_dir / f_row["folder"] / "metrics.json").read_text())
    _assert_loaded_native(kept["provenance"]["fmus"], built_fmus, "Native3")
    assert kept["provenance"]["fmi"]["told"] == [told]
    same = {k: v for k, v in f_row.items() if k not in ("run_wall_s", "folder")}
    assert same == {k: v for k, v in n_row.items() if k not in ("run_wall_s", "folder")}
    assert isinstance(same["overshoot_ft"], float) and same["overshoot_ft"] > 0
    assert (f_dir / f_row["folder"] / "results.csv").read_bytes() == (n_dir / n_row["folder"] / "results.csv").read_bytes()


def test_sweep_fmi3_loads_the_native3_builds_and_equals_the_fmi2_run_bit_for_bit(runs, built_fmus):
    (fmi3, f_dir), (fmi2, n_dir) = runs["sweep_fmi3"], runs["sweep_native"]
    assert fmi3.returncode == fmi2.returncode == 0, (fmi3.stderr, fmi2.stderr)
    assert FMI3_TOLD in fmi3.stderr and ALL_NATIVE in fmi3.stderr
    manifest = json.loads((f_dir / "sweep.json").read_text())
    assert manifest["options"] == {"units": "native", "fmi": "3"} and manifest["fmi"]["told"] == [FMI3_TOLD]
    assert json.loads((n_dir / "sweep.json").read_text())["fmi"]["version"] == "2"
    f_rows, n_rows = _rows(f_dir / "sweep.csv"), _rows(n_dir / "sweep.csv")
    assert sorted(f_rows) == sorted(n_rows) == ["11", "7"]
    for speed, f_row in f_rows.items():
        n_row = n_rows[speed]
        assert f_row["run_id"] != n_row["run_id"]     # another FMI version: another run, never resumed from one
        drop = ("run_id", "wall_time_s")
        assert {k: v for k, v in f_row.items() if k not in drop} == {k: v for k, v in n_row.items() if k not in drop}
        assert f_row["status"] == "ok" and float(f_row["overshoot_ft"]) > 0
        kept = json.loads((f_dir / "runs" / f_row["run_id"] / "metrics.json").read_text())
        _assert_loaded_native(kept["provenance"]["fmus"], built_fmus, "Native3")
        assert kept["provenance"]["fmi"]["told"] == [FMI3_TOLD]


def test_report_fmi3_loads_the_native3_builds_and_equals_the_fmi2_run_bit_for_bit(runs, built_fmus):
    (fmi3, f_dir), (fmi2, n_dir) = runs["report_fmi3"], runs["report_native"]
    assert fmi3.returncode == fmi2.returncode == 0, (fmi3.stderr, fmi2.stderr)
    assert FMI3_TOLD in fmi3.stderr
    f_doc, n_doc = (json.loads((d / "report.json").read_text()) for d in (f_dir, n_dir))
    assert f_doc["fmi"]["told"] == [FMI3_TOLD] and n_doc["fmi"]["version"] == "2"
    assert FMI3_TOLD in (f_dir / "report.md").read_text().split("## Verdict")[0]
    assert f_doc["verdict"] == n_doc["verdict"] and f_doc["runs"].keys() == n_doc["runs"].keys()
    for key, f_run in f_doc["runs"].items():
        _assert_loaded_native(f_run["fmus"], built_fmus, "Native3")
        assert f_run["fmi"]["told"] == [FMI3_TOLD]
        assert f_run["metrics"] == n_doc["runs"][key]["metrics"], key
    ours = lambda doc: {(r["key"], r["column"]): r["ours"] for r in doc["tables_11_13"]}
    assert ours(f_doc) == ours(n_doc) and len(ours(f_doc)) > 0
