"""Notebook use: what ``from master import run`` returns (the notebooks of ``examples/`` run in
``tests/test_notebooks.py``; ``examples/depth_change.ipynb`` is what ``examples/notebook.py`` was)."""
from __future__ import annotations

import json

import numpy as np
import pytest

from master import load_scenario, run
from master.cli import main as cli_main



@pytest.fixture(scope="module")
def short(built_fmus):
    return run(load_scenario("depth_change", ["stop_time_s=30"]))


def test_metrics_are_those_of_metrics_json(short, tmp_path, built_fmus):
    assert cli_main(["run", "depth_change", "--set", "stop_time_s=30", "--out", str(tmp_path / "r"),
                     "--no-plots", "--quiet"]) == 0
    written = json.loads((tmp_path / "r" / "metrics.json").read_text())
    for key, value in short.metrics.items():
        assert written[key] == value, key


def test_dataframe_has_every_signal_indexed_by_time(short):
    pd = pytest.importorskip("pandas")
    df = short.to_dataframe()
    assert isinstance(df, pd.DataFrame) and list(df.columns) == short.names
    np.testing.assert_array_equal(df.index.to_numpy(), short.time)
    np.testing.assert_array_equal(df["plant.depth_ft"].to_numpy(), short["plant.depth_ft"])
    assert df.attrs["units"]["plant.depth_ft"] == "ft"


def test_plot_returns_a_figure_with_a_panel_per_quantity(short):
    fig = short.plot()
    assert type(fig).__name__ == "Figure"
    assert sum(ax.get_visible() for ax in fig.axes) >= 4     # depth, pitch, planes, speed
