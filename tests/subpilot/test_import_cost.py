"""What an FMU's process imports: every Python FMU imports the whole model package
(its script imports ``subpilot.registry``), and a host starts one process per run, so
an import that only some units need is made where they need it.  scipy.linalg (about
0.2 s of CPU) is imported by :mod:`subpilot.lti` when a compensator's blocks are
composed or discretised, not by the actuators, the signal generator or the registry."""
import subprocess
import sys


def _imported_after(code: str) -> bool:
    """Whether scipy.linalg is in ``sys.modules`` after ``code``, in a fresh interpreter."""
    probe = f"import sys\n{code}\nprint('scipy.linalg' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True).stdout
    return {"True": True, "False": False}[out.strip()]


def test_the_registry_and_the_units_without_filters_do_not_import_scipy_linalg():
    code = """
from subpilot.registry import FMUS
from subpilot.actuator import PlaneActuators
from subpilot.signal_generator import SignalGenerator
# plane commands 1 and 2 deg, rudder 0, 9 kn (15.2 ft/s); the signal generator has no inputs
for unit, inputs in ((PlaneActuators(), [1.0, 2.0, 0.0, 15.2]), (SignalGenerator(kind="step", value=1.0), [])):
    assert len(inputs) == len(unit.INPUTS)
    unit.initialize(0.0, inputs)
    unit.advance(0.0, 0.1, inputs)
    assert all(v == v for v in unit.outputs(0.1, inputs))
"""
    assert not _imported_after(code)


def test_a_compensator_imports_scipy_linalg_when_it_discretises_its_filters():
    code = """
from subpilot.compensators import SteadyStateDecoupling
unit = SteadyStateDecoupling()
inputs = [100.0, 0.0, 0.0, 0.0, 15.2]   # ordered 100 ft and 0 deg from 0 ft and 0 deg, at 15.2 ft/s
assert len(inputs) == len(unit.INPUTS)
unit.initialize(0.0, inputs)
unit.advance(0.0, 0.1, inputs)
"""
    assert _imported_after(code)
