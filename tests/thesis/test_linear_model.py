"""Linear vertical-plane model (section II.B): state matrices, the numerical
linearisation of the non-linear model, and Tables 06-10."""
import numpy as np
import pytest

from master.studies.thesis_tables import TABLE_06, TABLE_07, TABLE_08, TABLE_09, TABLE_10  # the printed tables, one copy
from subpilot.analysis import linearize, roots_table
from subpilot.conversions import kn_to_fps
from subpilot.linear import characteristic_roots, state_matrices, transfer_function
from subpilot.plant import LinearPlant

REL = 0.01   # the tables print four digits; 1 % covers their rounding of UC and constants


def _rows():
    return {row["speed_kn"]: row for row in roots_table(range(1, 16))}


def _reals(zeros):
    return sorted((z.real for z in zeros), reverse=True)


def _pair(zeros):
    z = max(zeros, key=lambda z: z.imag)
    return z.real, z.imag


@pytest.mark.parametrize("speed_kn", [3, 9, 15])
def test_linearized_nonlinear_plant_reproduces_state_matrices(speed_kn):
    """Central differences of Appendix A about neutral trim (u held at u_c) give the
    matrices of equation (7) built from the printed A11...B22."""
    lin = linearize(speed_kn)
    A, B = state_matrices(kn_to_fps(speed_kn))
    for got, want in ((np.array(lin["A"]), A), (np.array(lin["B"]), B)):
        for g, w in zip(got.ravel(), want.ravel()):
            if w == 0.0:
                assert abs(g) < 1e-9
            else:
                assert g == pytest.approx(w, rel=REL)


def test_state_matrices_have_thesis_form():
    A, B = state_matrices(15.2)
    assert A[2].tolist() == [0.0, 1.0, 0.0] and B[2].tolist() == [0.0, 0.0]
    assert A[0, 2] == pytest.approx(0.01289 - 1.728e-3 * 15.2 ** 2)
    assert B[1, 1] == pytest.approx(3.190e-6 * 15.2 ** 2)


def test_table_06_characteristic_roots():
    rows = _rows()
    for speed, (real_root, re, im) in TABLE_06.items():
        roots = rows[speed]["characteristic_roots"]
        real = [r.real for r in roots if abs(r.imag) < 1e-12]
        assert real[0] == pytest.approx(real_root, rel=REL), speed
        got_re, got_im = _pair(roots)
        assert got_re == pytest.approx(re, rel=REL), speed
        if speed == 4:
            # misprint: Table 06 prints 0.94245e-1 at 4 kn; the notes give 0.0424
            assert got_im == pytest.approx(0.0424, rel=REL)
            assert abs(got_im - im) / im > 0.5
        else:
            assert got_im == pytest.approx(im, rel=REL), speed


def test_table_07_pitch_ds_and_table_08_pitch_db():
    rows = _rows()
    for key, table in (("pitch_ds", TABLE_07), ("pitch_db", TABLE_08)):
        for speed, (gain, zero) in table.items():
            entry = rows[speed][key]
            assert entry["gain"] == pytest.approx(gain, rel=REL), (key, speed)
            assert entry["zeros"][0].real == pytest.approx(zero, rel=REL), (key, speed)


def test_table_09_depth_ds():
    rows = _rows()
    for speed, (gain, zeros) in TABLE_09.items():
        entry = rows[speed]["depth_ds"]
        if speed == 15:
            # misprint: Table 09 prints gain -0.94278 at 15 kn; B11 UC^2 = -0.4279
            assert entry["gain"] == pytest.approx(-0.4279, rel=REL)
        else:
            assert entry["gain"] == pytest.approx(gain, rel=REL), speed
        if zeros[0] == "c":
            # misprint (1-3 kn): the true zeros are a right-half-plane pair; the table
            # prints the real part with a negative sign
            re, im = _pair(entry["zeros"])
            assert re > 0.0 and re == pytest.approx(-zeros[1], rel=REL), speed
            assert im == pytest.approx(zeros[2], rel=REL), speed
        elif speed == 4:
            # misprint (4 kn): two positive real zeros; the small one is printed
            # negative.  It is a near-cancellation, so its magnitude agrees to 3 %.
            big, small = _reals(entry["zeros"])
            assert big == pytest.approx(zeros[0], rel=REL)
            assert small > 0.0 and small == pytest.approx(-zeros[1], rel=0.03)
        else:
            assert _reals(entry["zeros"]) == pytest.approx(list(zeros), rel=REL), speed


def test_table_10_depth_db():
    rows = _rows()
    for speed, (gain, zeros) in TABLE_10.items():
        entry = rows[speed]["depth_db"]
        assert entry["gain"] == pytest.approx(gain, rel=REL), speed
        if zeros[0] == "c":
            assert _pair(entry["zeros"]) == pytest.approx(zeros[1:], rel=REL), speed
            continue
        got = sorted((z.real for z in entry["zeros"]))
        want = sorted(zeros)
        if speed == 15:
            # misprint: Table 10 prints 0.1734e-3 at 15 kn; the notes give 1.728e-3
            want = sorted((zeros[0], 1.728e-3))
        assert got == pytest.approx(want, rel=REL), speed


def test_gain_is_leading_numerator_coefficient():
    """G(s) = gain prod(s - z) / prod(s - p): the normalisation of Tables 07-10."""
    uc = kn_to_fps(9)
    A, B = state_matrices(uc)
    tf = transfer_function(uc, "pitch", "db")
    s = 0.3j
    direct = np.linalg.solve(s * np.eye(3) - A, B[:, 1])[2]
    assert tf(s) == pytest.approx(direct, rel=1e-9)
    assert tf.gain == pytest.approx(3.190e-6 * uc * uc)
    assert np.allclose(sorted(tf.poles.real), sorted(characteristic_roots(uc).real))


def test_linear_plant_integrates_equation_7():
    """The unit's derivatives are A x + B u of equation (7), with depth_dot = z_dot."""
    plant = LinearPlant(command_speed_kn=9.0, initial_pitch_deg=2.5)
    plant.initialize(0.0, [0.0, 0.0, 0.0])
    x = plant.state_vector()
    assert x[0] == pytest.approx(-kn_to_fps(9.0) * np.sin(np.radians(2.5)))
    A, B = state_matrices(kn_to_fps(9.0))
    u = [3.0, -2.0, 10.0]
    d = plant.derivatives(0.0, x, u)
    assert d[:3] == pytest.approx(A @ x[:3] + B @ np.radians(u[:2]))
    assert d[3] == x[0]
    out = dict(zip(LinearPlant.OUTPUTS, plant.outputs(0.0, u)))
    assert out["speed_kn"] == 9.0 and out["w_fps"] == pytest.approx(x[0] + kn_to_fps(9.0) * x[2])
