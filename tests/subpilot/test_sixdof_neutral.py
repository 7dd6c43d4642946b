"""The physics of subpilot.sixdof is backend-neutral and imports no compiler."""
import math
import subprocess
import sys

from subpilot import sixdof
from subpilot.compiled import rebound
from subpilot.sixdof_compiled import SixDofModel
from subpilot.trim import neutral_trim


def test_the_physics_imports_neither_its_compiler_nor_numba():
    code = ("import sys, subpilot.sixdof; "
            "print(sorted(m for m in sys.modules if m.startswith(('subpilot.sixdof_', 'subpilot.compiled', 'numba'))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_the_equations_call_their_elementary_functions_by_the_names_a_tracer_rebinds():
    """Rebinding ELEMENTARY to counting wrappers of the same functions gives the same
    floats, and every name is called: nothing elementary is reached any other way."""
    calls = dict.fromkeys(sixdof.ELEMENTARY, 0)

    def counting(name):
        fn = getattr(sixdof, name)

        def wrapper(*args):
            calls[name] += 1
            return fn(*args)
        return wrapper

    twins = rebound(vars(sixdof), ("forces", "derivatives", "depth_rate"),
                    {name: counting(name) for name in sixdof.ELEMENTARY})
    model = SixDofModel(10.0, neutral_trim(10.0))
    x = (10.0, 0.3, -0.2, 0.01, -0.02, 0.03, 0.1, -0.05, 0.4, 1.0, 2.0, 3.0)
    assert twins["derivatives"](model.coef, model.ship, x, 0.1, -0.2, 0.3) == \
        sixdof.derivatives(model.coef, model.ship, x, 0.1, -0.2, 0.3)
    assert all(calls.values()), calls
    assert sixdof.sign(-0.0) == 0.0 and sixdof.sign(-2.0) == -1.0 and sixdof.fabs(-2.0) == 2.0
    assert sixdof.sin is math.sin and sixdof.fabs is abs
