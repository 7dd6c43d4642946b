"""Figures that can be decoded: the root loci say which branches are K1 < 0 and which
K1 > 0, each reference line of ``run --reference`` has a style of its own, and
``compare`` labels its axes as ``run`` does (``DEPTH (FT)``, not ``plant.depth_ft``)."""
from __future__ import annotations

import numpy as np

from master import load_scenario, run
from master.outputs.compare import _axis_label
from master.outputs.plots import _figure, panels, with_reference


def test_root_locus_legend_tells_the_gain_signs_poles_and_zeros():
    from master.studies.analyze import _draw_locus
    gains = np.linspace(-2.0, 2.0, 41)
    loci = np.column_stack([-0.1 + 0.05 * gains + 0.02j * gains, -0.05 - 0.02 * gains + 0j])
    data = {"loci": loci, "gains": gains, "open_loop_poles": [[-0.1, 0.0], [-0.05, 0.0]],
            "open_loop_zeros": [[-0.2, 0.0]]}
    ax = _figure((5.0, 4.0)).subplots()
    _draw_locus(ax, data, "1 + gp11 gc11 = 0, uncompensated (Figs. 70 (K1 < 0), 71 (K1 > 0))")
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == ["k > 0", "k < 0", "open-loop poles", "zeros"]    # one entry per sign, not per branch


def test_each_reference_line_has_a_style_of_its_own(built_fmus):
    res = run(load_scenario("turn", ["stop_time_s=20"]), step_s=0.05)
    for panel in with_reference(panels(res), res):        # the run as its own "reference": every signal
        looks = [(s.style, s.color) for s in panel.series]
        assert len(set(looks)) == len(looks), (panel.key, looks)
    planes = next(p for p in with_reference(panels(res), res) if p.key == "planes")
    assert [s.label for s in planes.series if "REFERENCE" in s.label] == [
        "FAIRWATER (BOW) (REFERENCE)", "STERN (REFERENCE)", "RUDDER (REFERENCE)"]


def test_compare_labels_axes_as_run_does(built_fmus):
    res = run(load_scenario("depth_change", ["stop_time_s=20"]), step_s=0.05)
    ylabels = {p.key: p.ylabel for p in panels(res)}
    assert _axis_label("plant.depth_ft", "ft") == ylabels["depth"] == "DEPTH (FT)"
    assert _axis_label("plant.pitch_deg", "deg") == ylabels["pitch"]
    assert _axis_label("actuators.bow_plane_deg", "deg") == "FAIRWATER (BOW) PLANE (DEG)"
    assert _axis_label("actuators.stern_plane_deg", "deg") == "STERN PLANE (DEG)"
    assert _axis_label("plant.x_ft", "ft") == "plant.x_ft (ft)"        # no thesis name: its own
