"""``python -m master analyze`` (master/studies/analyze.py): the linear analysis in
python-control against the thesis's printed roots, the margins of the design, the
command's files."""
import importlib.util
import json
import warnings

import numpy as np
import pytest

# skipped without python-control, which is imported by the tests that run (not at
# collection, which every pytest-xdist worker does: scipy.signal, about 1 s)
pytestmark = pytest.mark.skipif(importlib.util.find_spec("control") is None, reason="python-control is not installed")

from master.cli import main
from master.studies import analyze as an
from master.studies import thesis_tables as thesis
from master.studies.report import checks
from subpilot import analysis
from tests.helpers import assert_png


@pytest.fixture(autouse=True)
def _quiet():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        yield


def test_plant_roots_are_tables_06_to_10(monkeypatch):
    """The analysis's own plant (python-control) gives the printed roots, zeros and gains
    of Tables 06-10, judged by the report's comparison (same tolerance, same misprints)."""
    monkeypatch.setattr(analysis, "roots_table", lambda speeds: an.plant_roots_table(list(speeds)))
    rows = checks.compare_roots()
    assert len(rows) > 100
    failed = [r for r in rows if not r["pass"]]
    assert not failed, failed[:3]


def test_plant_roots_equal_master_roots():
    """... and the numbers of ``master roots`` (subpilot.analysis.roots_table) themselves."""
    ours, theirs = an.plant_roots_table(range(1, 16)), analysis.roots_table(range(1, 16))
    for a, b in zip(ours, theirs):
        for key in ("characteristic_roots",):
            assert np.allclose(sorted(a[key], key=lambda z: (z.real, z.imag)),
                               sorted(b[key], key=lambda z: (z.real, z.imag)), rtol=1e-9, atol=1e-12)
        for key in ("pitch_ds", "pitch_db", "depth_ds", "depth_db"):
            assert a[key]["gain"] == pytest.approx(b[key]["gain"], rel=1e-9)
            za, zb = (sorted(x[key]["zeros"], key=lambda z: (z.real, z.imag)) for x in (a, b))
            assert np.allclose(za, zb, rtol=1e-6, atol=1e-9), (a["speed_kn"], key)


def test_thesis_loci_at_9_kn():
    """The loci of section IV.B.4 start where the tables say: 1 + gp11 gc11 from the poles
    of Table 06 and the origin to the zeros of Table 10; det(Gp)/gp22 has the poles 0 and
    the zero of Table 07; Geq's gain is K_eq = -0.3385e-2 (the text); and the roots of
    1 + Geq gc22 at the design are the closed loop's poles (plant and compensator)."""
    import control
    point = an.operating_point(9.0, "steady_state")
    loci = point["thesis_loci"]
    real, re, im = thesis.TABLE_06[9]
    key = lambda z: (round(z.real, 9), z.imag)
    poles = sorted((complex(*p) for p in loci["gp11"]["uncompensated"]["open_loop_poles"]), key=key)
    printed = sorted([complex(real), complex(re, im), complex(re, -im), 0j], key=key)
    assert np.allclose(poles, printed, rtol=0.01, atol=1e-9)
    zeros = sorted(p[0] for p in loci["gp11"]["uncompensated"]["open_loop_zeros"])
    assert zeros == pytest.approx(sorted(thesis.TABLE_10[9][1]), rel=0.01)
    det_poles = sorted(p[0] for p in loci["det_gp22"]["uncompensated"]["open_loop_poles"])
    assert det_poles == pytest.approx([thesis.TABLE_07[9][1], 0.0], rel=0.01, abs=1e-12)
    assert loci["K_eq"] == pytest.approx(-0.3385e-2, rel=0.01)
    closed = control.poles(control.feedback(an.plant_ss(9.0), point["systems"]["K"], sign=1))
    at_design = [complex(*r) for r in loci["geq"]["compensated"]["roots_at_design"]]
    for p in closed:
        assert min(abs(p - r) for r in at_design) < 1e-6 * max(1.0, abs(p))


def test_steady_state_margins_at_the_design_speed():
    """9 kn, the design point: both loops (actuators in, the other loop closed) have
    positive gain and phase margins, no open-loop unstable pole, the loop is stable."""
    point = an.operating_point(9.0, "steady_state")
    for loop in an.LOOPS:
        m = point["loops"][loop]
        assert m["gain_increase_margin_db"] > 20.0 and m["gain_reduction_margin_db"] is None, (loop, m)
        assert 30.0 < m["phase_margin_deg"] < 90.0, (loop, m)
        assert m["open_loop_rhp_poles"] == 0
    assert point["closed_loop"]["stable"] and not point["closed_loop"]["hidden_modes"]


def test_steady_state_above_14_kn_the_stern_loop_is_conditionally_stable():
    """What the table shows away from 9 kn: the loop stays stable to 20 kn, but from 14 kn
    on the bow loop alone is unstable, so the stern loop (bow loop closed) has an open-loop
    right-half-plane pole and a gain-reduction margin as well as its gain-increase margin."""
    rows = {r["speed_kn"]: r for r in an.speed_table("steady_state", speeds=[9.0, 13.0, 14.0, 20.0])}
    assert all(r["stable"] for r in rows.values())
    assert rows[13.0]["stern_loop"]["open_loop_rhp_poles"] == 0
    for v in (14.0, 20.0):
        s = rows[v]["stern_loop"]
        assert s["open_loop_rhp_poles"] == 1 and s["gain_reduction_margin_db"] < 0.0 < s["gain_increase_margin_db"]


def test_total_decoupling_hides_its_redundant_states():
    """Total decoupling's realisation keeps a state per element: the two integrators
    (and two lags) fed by one error leave hidden modes, which are not closed-loop poles."""
    point = an.operating_point(9.0, "total_decoupling")
    cl = point["closed_loop"]
    assert cl["stable"] and point["thesis_loci"] is None
    hidden = sorted(h[0] for h in cl["hidden_modes"])
    assert hidden == pytest.approx([-0.4, -0.4, 0.0], abs=1e-9)


def test_command_writes_figures_and_json(tmp_path, capsys):
    out = tmp_path / "an"
    assert main(["analyze", "--compensator", "steady_state", "--compensator", "total_decoupling",
                 "--out", str(out)]) == 0
    doc = json.loads((out / "analysis.json").read_text())
    assert set(doc["compensators"]) == {"steady_state", "total_decoupling"}
    assert [r["speed_kn"] for r in doc["compensators"]["steady_state"]["speed_table"]] == list(range(3, 21))
    # each figure decodes, its figsize (in) at 110 dpi: the diagonal compensator's loci
    # are the thesis's six panels, the total decoupling's two
    sizes = {"steady_state_root_locus.png": (13.0, 8.4), "total_decoupling_root_locus.png": (10.0, 4.8),
             "steady_state_bode.png": (11.0, 6.8), "total_decoupling_bode.png": (11.0, 6.8),
             "steady_state_poles.png": (11.0, 4.6), "total_decoupling_poles.png": (11.0, 4.6),
             "margins_vs_speed.png": (14.0, 4.2)}
    assert sorted(doc["figures"]) == sorted(sizes)
    for name in doc["figures"]:
        assert_png(out / name, sizes[name], 110)
    poles = doc["compensators"]["steady_state"]["at_speed"]["closed_loop"]["poles"]
    assert len(poles) == 4 + 2 + 3 and all(p["re"] < 0 for p in poles)   # plant, actuators, compensator
    printed = capsys.readouterr().out
    assert "steady_state: closed loop stable" in printed


def test_every_named_compensator_is_looked_up_in_the_registry():
    """One table of the names (subpilot.registry.COMPENSATORS): analyze's unit class is the
    registry row's, so the designed compensator (subpilot.designed) is found too."""
    from subpilot.registry import COMPENSATORS, FMUS
    assert an.COMPENSATORS is COMPENSATORS
    for name, model in COMPENSATORS.items():
        assert an.compensator_class(name) is FMUS[model].unit
    assert an.available_compensators() == ["steady_state", "total_decoupling", "designed"]


def test_a_compensator_absent_from_the_build_is_one_line_exit_2(tmp_path, capsys, monkeypatch):
    from subpilot.registry import FMUS
    monkeypatch.delitem(FMUS, "DesignedCompensator")
    assert "designed" not in an.available_compensators()
    assert main(["analyze", "--compensator", "designed", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "DesignedCompensator" in err[0]


#: the designed compensator's margins, the linear plant, as analyze prints them (dB, deg):
#: speed -> stern (GM+, PM), bow (GM+, GM-, PM); GM- is None without an open-loop RHP pole
DESIGNED_MARGINS = {3.0: ((19.2, 55.0), (24.9, None, 61.8)),
                    9.0: ((10.7, 41.8), (15.6, -46.8, 53.0)),
                    15.0: ((9.6, 40.5), (14.1, -47.8, 54.6))}


@pytest.mark.parametrize("speed_kn", sorted(DESIGNED_MARGINS))
def test_designed_is_stable_with_positive_margins(speed_kn):
    """DesignedCompensator (30 of the suite's 31 runs pass) at 3, 9 and 15 kn on the
    thesis's linear plant: the closed loop is stable, both loops have positive gain and
    phase margins.  From 5 kn on, the bow loop (stern loop closed) has one open-loop RHP
    pole: it is conditionally stable, its gain may also not fall by more than its
    gain-reduction margin (-46.8 dB at 9 kn).  Its slowest pole, -0.00667 1/s (150 s),
    is a real one at every speed."""
    point = an.operating_point(speed_kn, "designed")
    cl = point["closed_loop"]
    assert cl["stable"] and all(p["re"] < 0.0 for p in cl["poles"])
    assert len(cl["poles"]) == 4 + 2 + 10 - len(cl["hidden_modes"])   # plant, actuators, compensator
    assert cl["dominant"]["re"] == pytest.approx(-0.00667, abs=2e-5) and cl["dominant"]["im"] == 0.0
    (s_gm, s_pm), (b_gm, b_gm_minus, b_pm) = DESIGNED_MARGINS[speed_kn]
    stern, bow = point["loops"]["stern"], point["loops"]["bow"]
    for m, key, want in ((stern, "gain_increase_margin_db", s_gm), (stern, "phase_margin_deg", s_pm),
                         (bow, "gain_increase_margin_db", b_gm), (bow, "phase_margin_deg", b_pm)):
        assert m[key] > 0.0 and m[key] == pytest.approx(want, abs=0.05), (key, m)
    if b_gm_minus is None:
        assert bow["gain_reduction_margin_db"] is None and bow["open_loop_rhp_poles"] == 0
    else:
        assert bow["gain_reduction_margin_db"] < 0.0
        assert bow["gain_reduction_margin_db"] == pytest.approx(b_gm_minus, abs=0.05)
        assert bow["open_loop_rhp_poles"] == 1
    assert point["thesis_loci"] is None          # not diagonal: the thesis's loci are not its


def test_designed_margins_vs_speed_are_positive_from_3_to_20_kn():
    """The margins-vs-speed table of the designed compensator: stable at every speed
    3-20 kn, gain-increase margins at least 9.5 dB (the least, 9.5 dB in the stern loop
    at 13-14 kn), phase margins at least 39.6 deg (stern, 13 kn); where a loop has an
    open-loop RHP pole (bow 5-16 kn, stern from 14 kn) its gain-reduction margin is
    negative, at most -35 dB (stern, 20 kn)."""
    rows = an.speed_table("designed")
    assert [r["speed_kn"] for r in rows] == list(range(3, 21))
    assert all(r["stable"] for r in rows)
    loops = [(r["speed_kn"], loop, r[f"{loop}_loop"]) for r in rows for loop in an.LOOPS]
    assert min(m["gain_increase_margin_db"] for _, _, m in loops) == pytest.approx(9.5, abs=0.05)
    assert min(m["phase_margin_deg"] for _, _, m in loops) == pytest.approx(39.6, abs=0.05)
    for v, loop, m in loops:
        assert m["gain_increase_margin_db"] > 0.0 and m["phase_margin_deg"] > 0.0, (v, loop, m)
        if m["open_loop_rhp_poles"]:
            assert m["gain_reduction_margin_db"] <= -35.0, (v, loop, m)
        else:
            assert m["gain_reduction_margin_db"] is None, (v, loop, m)
    rhp = {loop: [v for v, lp, m in loops if lp == loop and m["open_loop_rhp_poles"]] for loop in an.LOOPS}
    assert rhp == {"stern": list(range(14, 21)), "bow": list(range(5, 17))}


def test_designed_closed_loop_is_the_design_studys(monkeypatch):
    """analyze's loop of the designed compensator on the linearised plant has the poles
    master.studies.design.closed_loop_poles computes by its own closure."""
    from master.studies import design
    for v in (3.0, 9.0, 15.0):
        cl = an.operating_point(v, "designed", plant="linearized")["closed_loop"]
        ours = [complex(p["re"], p["im"]) for p in cl["poles"]] + [complex(*h) for h in cl["hidden_modes"]]
        theirs = design.closed_loop_poles(v)
        assert len(ours) == len(theirs)
        for p in theirs:
            assert min(abs(p - q) for q in ours) < 1e-6 * max(1.0, abs(p)), (v, p)


def test_analyze_designed_from_the_command_line(tmp_path, capsys):
    """python -m master analyze --compensator designed --out DIR: exit 0, its figures and
    the plant's roots at 9 kn (Table 06, whatever the compensator)."""
    out = tmp_path / "an"
    assert main(["analyze", "--compensator", "designed", "--out", str(out)]) == 0
    doc = json.loads((out / "analysis.json").read_text())
    assert list(doc["compensators"]) == ["designed"]
    assert {"designed_bode.png", "designed_poles.png", "margins_vs_speed.png"} <= set(doc["figures"])
    real, re, im = thesis.TABLE_06[9]
    key = lambda z: (round(z.real, 9), z.imag)
    roots = sorted((complex(*z) for z in doc["plant_roots"][0]["characteristic_roots"]), key=key)
    assert np.allclose(roots, sorted([complex(real), complex(re, im), complex(re, -im)], key=key), rtol=0.01)
    printed = capsys.readouterr().out
    assert "designed: closed loop stable, dominant pole -0.006669 +- j0 1/s" in printed
    assert "stern loop: gain margin 10.7 dB, phase margin 41.8 deg" in printed


def test_speed_outside_the_envelope_is_exit_2(tmp_path, capsys):
    assert main(["analyze", "--speed-kn", "25", "--out", str(tmp_path / "x")]) == 2
    assert "--speed-kn" in capsys.readouterr().err


def test_the_model_package_never_imports_python_control():
    """The FMUs bundle subpilot: python-control stays in master/studies/analyze.py."""
    import ast
    from pathlib import Path
    import subpilot
    for path in Path(subpilot.__file__).parent.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else \
                [node.module or ""] if isinstance(node, ast.ImportFrom) else []
            assert not any(n == "control" or n.startswith("control.") for n in names), path.name


def test_every_speeds_loci_start_at_the_tables_roots():
    """At 1-15 kn the loci's open-loop poles and zeros are the rows that pass Tables 06-10
    (test_plant_roots_are_tables_06_to_10): 1 + gp11 gc11 from the characteristic roots
    and the origin to the depth/db zeros; 1 + det(Gp)/gp22 gc11 from the origin and the
    pitch/ds zero; Geq's gain K_eq is the pitch/ds gain (the text's -0.3385e-2 at 9 kn)."""
    key = lambda z: (round(z.real, 12), round(z.imag, 12))
    for row in an.plant_roots_table(range(1, 16)):
        v = float(row["speed_kn"])
        k_rad = an.compensator_rad(an.compensator_ss("steady_state", v))
        loci = an.thesis_loci(an.plant_ss(v, degrees=False), k_rad)
        got = sorted((complex(*p) for p in loci["gp11"]["uncompensated"]["open_loop_poles"]), key=key)
        want = sorted(list(row["characteristic_roots"]) + [0j], key=key)
        assert np.allclose(got, want, rtol=1e-6, atol=1e-12), v
        got = sorted((complex(*p) for p in loci["gp11"]["uncompensated"]["open_loop_zeros"]), key=key)
        assert np.allclose(got, sorted(row["depth_db"]["zeros"], key=key), rtol=1e-6, atol=1e-12), v
        got = sorted(complex(*p).real for p in loci["det_gp22"]["uncompensated"]["open_loop_poles"])
        assert got == pytest.approx(sorted([row["pitch_ds"]["zeros"][0].real, 0.0]), rel=1e-6, abs=1e-12), v
        assert loci["K_eq"] == pytest.approx(row["pitch_ds"]["gain"], rel=1e-6)
