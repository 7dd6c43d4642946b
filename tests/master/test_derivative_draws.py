"""The plant's robustness draw through the scenario: the FMU parameter
``plant.derivative_seed`` reaches the co-simulation's and the monolithic reference's
plant alike (the reference builds the very same unit)."""
import pytest

from master.scenario.loader import load_scenario
from master.studies.reference import MonolithicSystem
from subpilot.coefficients import load_coefficients, perturbed_coefficients


def test_reference_builds_the_perturbed_plant(built_fmus):  # checks against the built model descriptions
    nominal = MonolithicSystem(load_scenario("depth_change"))
    drawn = MonolithicSystem(load_scenario("depth_change", ["plant.derivative_seed=3",
                                                            "plant.derivative_spread=0.1"]))
    assert nominal.units["plant"].model.coef is load_coefficients()
    assert drawn.units["plant"].model.coef == perturbed_coefficients(3, 0.1)
    assert drawn.units["plant"].tanks != nominal.units["plant"].tanks


@pytest.mark.parametrize("bad, word", [("plant.derivative_seed=-1", "derivative_seed"),
                                       ("plant.derivative_spread=1.5", "derivative_spread")])
def test_out_of_range_draw_is_refused_before_the_run(bad, word, built_fmus):
    with pytest.raises(Exception, match=word):
        MonolithicSystem(load_scenario("depth_change", [bad]))
