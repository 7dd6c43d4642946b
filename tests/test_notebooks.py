"""The notebooks of ``examples/`` run, compute what they say, draw their figures, and are
stored with the outputs of such a run.

Each notebook runs once per suite (:func:`ran`), top to bottom in a fresh kernel of this
Python, in a scratch folder, by ``examples/execute_notebooks.py``'s :func:`execute`, the
function that stores them; a probe cell appended to the run copy prints, as JSON, the
numbers the notebook computed, and the tests hold those to the physics and to the figures
the notebook's text and the README state.  The stored notebooks carry their outputs (the
docs site shows them without running anything): every code cell executed, in order, and
its numbers those of the fresh run, within one unit of the last printed digit.
"""
from __future__ import annotations

import base64
import importlib.util
import io
import json
import math
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
NAMES = ["depth_change", "speed_sweep", "out_of_trim_monte_carlo", "swapping_a_unit"]
PROBE_MARK = "PROBE "

#: per notebook, the expression (in the notebook's namespace) whose value the probe prints
PROBES = {
    "depth_change": "{'metrics': res.metrics, 'verdict': verdict, 'rows': len(df), "
                    "'units': df.attrs['units'], 'paths': [str(p) for p in paths]}",
    "speed_sweep": "{'rows': outcome.rows, 'ok': outcome.ok, 'compare': str(out), "
                   "'folders': [str(r.path) for r in runs]}",
    "out_of_trim_monte_carlo": "{'rows': outcome.rows, 'ok': outcome.ok, 'fits': fits}",
    "swapping_a_unit": "{'metrics': {n: r.metrics for n, r in results.items()}, "
                       "'failed': {n: v['failed'] for n, v in verdicts.items()}, "
                       "'peaks': {n: v['peak_bow_plane_command_deg'] for n, v in verdicts.items()}, "
                       "'fmus': {n: u['fmu'] for n, u in native.scenario.document['units'].items()}, "
                       "'native_minus_python': {s: float(np.max(np.abs(native[s] - python[s]))) "
                       "for s in ('plant.depth_ft', 'plant.pitch_deg')}}",
}


def _executor():
    spec = importlib.util.spec_from_file_location("execute_notebooks", EXAMPLES / "execute_notebooks.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


_RUNS: dict[str, tuple] = {}


@pytest.fixture(autouse=True)
def _fmus_of_this_source(built_fmus):
    """The FMUs built from the source the kernels import (a notebook that imports
    ``subpilot`` and runs FMUs of another build gets only failed runs)."""


def ran(name: str, tmp_path_factory):
    """``examples/<name>.ipynb`` executed (once per suite): (the executed notebook, the
    probe's values, its working folder)."""
    if name not in _RUNS:
        pytest.importorskip("nbclient")
        pytest.importorskip("ipykernel")
        workdir = tmp_path_factory.mktemp(f"nb_{name}")
        probe = f"import json as _json\nprint({PROBE_MARK!r} + _json.dumps({PROBES[name]}, default=float))"
        book = _executor().execute(EXAMPLES / f"{name}.ipynb", workdir, [probe])
        text = "".join(o.get("text", "") for o in book.cells[-1].outputs if o.output_type == "stream")
        values = json.loads(text[text.index(PROBE_MARK) + len(PROBE_MARK):])
        book.cells.pop()  # the probe: not the notebook's
        _RUNS[name] = (book, values, workdir)
    return _RUNS[name]


def _stored(name: str):
    import nbformat
    return nbformat.read(EXAMPLES / f"{name}.ipynb", as_version=4)


def _pngs(book) -> list[bytes]:
    return [base64.b64decode(o.data["image/png"]) for c in book.cells if c.cell_type == "code"
            for o in c.outputs if "image/png" in o.get("data", {})]


def _decoded(png: bytes):
    """The image's pixels (rows, columns, channels): the bytes are a whole PNG."""
    import matplotlib.image
    return matplotlib.image.imread(io.BytesIO(png), format="png")


def _assert_figures(book, workdir: Path, files: list[str], n_inline: int) -> None:
    images = [_decoded(png) for png in _pngs(book)]
    assert len(images) == n_inline
    for image in images:
        assert image.shape[0] >= 300 and image.shape[1] >= 500 and image.std() > 0.01  # drawn, not blank
    for name in files:
        path = workdir / name
        assert path.stat().st_size > 10_000, path
        assert _decoded(path.read_bytes()).shape[1] >= 800, path


def test_every_example_notebook_is_tested():
    assert sorted(p.stem for p in EXAMPLES.glob("*.ipynb")) == sorted(NAMES) == sorted(PROBES)


@pytest.mark.parametrize("name", NAMES)
def test_stored_with_the_outputs_of_a_whole_run(name):
    """The rule: stored executed, top to bottom (execution counts 1, 2, ...), no error and
    no stderr (``execute_notebooks.py`` prints it instead), a figure among the outputs, the
    kernel a plain ``python3``."""
    import nbformat
    book = _stored(name)
    nbformat.validate(book)
    code = [c for c in book.cells if c.cell_type == "code"]
    assert [c.execution_count for c in code] == list(range(1, len(code) + 1))
    assert not [o for c in code for o in c.outputs if o.output_type == "error"]
    assert not [o for c in code for o in c.outputs if o.output_type == "stream" and o.name == "stderr"]
    assert _pngs(book)
    assert book.metadata["kernelspec"]["name"] == "python3"


_NUMBER = re.compile(r"-?\d+(?:\.(\d+))?(?:e[-+]?\d+)?")


def _texts(book) -> list[list[str]]:
    """Per code cell, its outputs as text (stdout, text/plain), stderr left out (warnings
    a loaded machine may print), and a marker for each image."""
    out = []
    for c in book.cells:
        if c.cell_type != "code":
            continue
        texts = []
        for o in c.outputs:
            if o.output_type == "stream" and o.name == "stdout":
                texts.append(o.text)
            elif o.output_type in ("execute_result", "display_data"):
                texts.append(o.data.get("text/plain", "") + (" [image]" if "image/png" in o.data else ""))
        out.append(texts)
    return out


def _same_printed(stored: str, fresh: str) -> bool:
    """The same text, each number within one unit of the last digit the stored one prints."""
    if _NUMBER.sub("#", stored) != _NUMBER.sub("#", fresh):
        return False
    for a, b in zip(_NUMBER.finditer(stored), _NUMBER.finditer(fresh)):
        x, y = float(a.group()), float(b.group())
        unit = 10.0 ** -len(a.group(1) or "") * (10.0 ** int(a.group().split("e")[1]) if "e" in a.group() else 1)
        if not math.isclose(x, y, rel_tol=1e-9, abs_tol=unit * 1.0001):
            return False
    return True


@pytest.mark.parametrize("name", NAMES)
def test_stored_outputs_are_those_of_a_fresh_run(name, tmp_path_factory):
    book, _, _ = ran(name, tmp_path_factory)
    stored, fresh = _texts(_stored(name)), _texts(book)
    assert len(stored) == len(fresh)
    for k, (s, f) in enumerate(zip(stored, fresh), 1):
        assert len(s) == len(f), (name, k, s, f)
        for a, b in zip(s, f):
            assert _same_printed(a, b), f"{name} cell {k}: stored\n{a}\nfresh\n{b}\n(python examples/execute_notebooks.py {name}.ipynb stores a fresh run)"


def test_same_printed_tells_a_changed_figure():
    assert _same_printed("depth 92.564 s", "depth 92.565 s")
    assert not _same_printed("depth 92.564 s", "depth 92.570 s")
    assert not _same_printed("depth 92.564 s", "depth 92.564 s, 1 more")
    assert _same_printed("slope 3.38e-04", "slope 3.39e-04") and not _same_printed("3.38e-04", "3.41e-04")


def test_depth_change_notebook(tmp_path_factory):
    book, v, workdir = ran("depth_change", tmp_path_factory)
    m = v["metrics"]
    # the README's figures of the same run (printed to 3 decimals)
    for key, readme in {"depth_reached_s": 92.564, "overshoot_ft": 2.645, "max_pitch_deg": 1.135,
                        "max_bow_plane_deg": 27.314, "max_stern_plane_deg": 3.451, "max_speed_loss_kn": 1.091}.items():
        assert m[key] == pytest.approx(readme, abs=5.1e-4), key
    verdict = v["verdict"]
    assert verdict["failed"] == ["plane_schedule", "plane_limit"] and not verdict["passed"]
    assert verdict["criteria"]["time"]["required"] == 100.0 and verdict["criteria"]["overshoot"]["required"] == 5.0
    assert verdict["criteria"]["plane_limit"]["value"] > 35.0 * 10   # the command, not the clamped angle
    assert v["rows"] == 4001 and v["units"]["plant.depth_ft"] == "ft"   # 400 s at 0.1 s, both ends
    assert sorted(Path(p).name for p in v["paths"]) == ["depth.png", "pitch.png", "planes.png", "speed.png"]
    _assert_figures(book, workdir, ["runs/depth_change/depth.png", "runs/depth_change/pitch.png",
                                    "runs/depth_change/all.png"], n_inline=3)


def test_speed_sweep_notebook(tmp_path_factory):
    book, v, workdir = ran("speed_sweep", tmp_path_factory)
    rows = v["rows"]
    assert v["ok"] == 3 and [r["speed_kn"] for r in rows] == [5, 9, 13] and {r["status"] for r in rows} == {"ok"}
    reached = [r["depth_reached_s"] for r in rows]
    overshoot = [r["overshoot_ft"] for r in rows]
    assert reached == sorted(reached, reverse=True) and overshoot == sorted(overshoot, reverse=True)
    slow, nine, fast = rows
    # what its text says against section III
    assert slow["depth_reached_s"] <= 240 and slow["overshoot_ft"] > 5
    assert 100 < nine["depth_reached_s"] < 102 and nine["overshoot_ft"] <= 5
    assert fast["depth_reached_s"] <= 100 and fast["overshoot_ft"] <= 5
    # the kept folders are the rows' runs
    for row, folder in zip(rows, v["folders"]):
        written = json.loads((workdir / folder / "metrics.json").read_text())
        assert written["depth_reached_s"] == row["depth_reached_s"]
    assert (workdir / "runs/speed_sweep/sweep.csv").read_text().count("\n") == 4
    _assert_figures(book, workdir, [v["compare"]], n_inline=1)


def test_monte_carlo_notebook(tmp_path_factory):
    book, v, workdir = ran("out_of_trim_monte_carlo", tmp_path_factory)
    import numpy as np
    rows = v["rows"]
    assert v["ok"] == 8 == len(rows)
    # the draws are those of the seed, sample by sample
    rng = np.random.default_rng(1976)
    for row in rows:
        assert row["weight_error_lb"] == rng.uniform(-2000, 2000)
        assert row["forward_trim_lb"] == rng.uniform(-800, 800)
    # no integral action: a trim moment leaves a standing pitch error of the opposite sign,
    # a weight error (heavy) a standing depth error below the order
    pitch, depth = v["fits"]["final_pitch_error_deg"], v["fits"]["final_depth_error_ft"]
    assert pitch["r"] < -0.8 and pitch["slope"] < 0
    assert depth["r"] > 0.4 and depth["slope"] > 0
    assert all(abs(r["final_depth_error_ft"]) < 2 and abs(r["final_pitch_error_deg"]) < 0.5 for r in rows)
    assert (workdir / "runs/out_of_trim_mc/sweep.csv").read_text().count("\n") == 9
    _assert_figures(book, workdir, [], n_inline=1)
    assert (workdir / "runs/out_of_trim_mc/scatter.png").stat().st_size > 10_000


def test_swapping_a_unit_notebook(tmp_path_factory):
    book, v, workdir = ran("swapping_a_unit", tmp_path_factory)
    failed = v["failed"]
    assert failed == {"steady_state": ["plane_schedule", "plane_limit"],
                      "total_decoupling": ["plane_schedule", "plane_limit"], "designed": []}
    peaks = v["peaks"]   # the bow command: K1 times the depth error; 46.6 deg (docs/guide/specs.md); inside
    assert peaks["steady_state"] > 1000 and 40 < peaks["total_decoupling"] < 50 and peaks["designed"] < 35
    m = v["metrics"]
    for name, metrics in m.items():
        assert metrics["depth_reached_s"] < 100 and metrics["overshoot_ft"] < 5 and metrics["max_pitch_deg"] < 2, name
    # the shipped depth change's compensator is the steady-state decoupling with its defaults:
    # the same run (to 200 s) as the README's
    assert m["steady_state"]["depth_reached_s"] == pytest.approx(92.564, abs=5.1e-4)
    assert m["designed"]["depth_reached_s"] < m["steady_state"]["depth_reached_s"] < m["total_decoupling"]["depth_reached_s"]
    assert [v["fmus"][u] for u in ("stern_actuator", "bow_actuator", "rudder_actuator")] == ["PlaneActuatorNative"] * 3
    # the native twins' results are the Python unit's (0 on this machine; bit for bit is
    # tests/subpilot/test_native_actuator.py's)
    assert max(v["native_minus_python"].values()) < 1e-9
    _assert_figures(book, workdir, ["compensators.png"], n_inline=1)


def test_a_cells_printing_in_pieces_is_one_output():
    """The kernel sends a cell's printing in pieces as its flush timer fires (more of them on
    a loaded machine): :func:`execute` joins consecutive pieces of one stream, so that a
    stored and a fresh run have the same outputs."""
    from nbformat.v4 import new_output
    pieces = [new_output("stream", name="stdout", text="ok "), new_output("stream", name="stdout", text="92.564\n"),
              new_output("stream", name="stderr", text="a warning\n"), new_output("stream", name="stdout", text="2\n"),
              new_output("display_data", data={"text/plain": "<Figure>"}), new_output("stream", name="stdout", text="3\n")]
    joined = _executor()._joined_streams(pieces)
    assert [(o.output_type, o.get("name"), o.get("text")) for o in joined] == [
        ("stream", "stdout", "ok 92.564\n"), ("stream", "stderr", "a warning\n"), ("stream", "stdout", "2\n"),
        ("display_data", None, None), ("stream", "stdout", "3\n")]
