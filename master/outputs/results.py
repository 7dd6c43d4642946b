"""Results for notebooks and scripts: what ``from master import run`` returns.

:class:`RunResults` is :class:`master.cosim.execution.Results` (the recorded
signals as arrays) with what a user of a notebook asks of a run: its metrics (the
very dictionary ``metrics.json`` holds, :func:`master.outputs.metrics.scenario_metrics`),
a figure of it, and its signals as a pandas DataFrame (pandas is optional:
``pip install pandas``).  It lives here, above the scenario layer, because metrics
and plots are outputs: the co-simulation core knows neither.
"""
from __future__ import annotations

import dataclasses
from typing import Any

from master.cosim.execution import Results
from master.outputs.metrics import scenario_metrics
from master.outputs.plots import panels, _draw, title_of
from master.scenario import simulate


@dataclasses.dataclass
class RunResults(Results):
    """A run's recorded signals, its metrics, a figure and a DataFrame."""

    @property
    def metrics(self) -> dict[str, Any]:
        """The run's metrics by its scenario's ``[metrics]`` kind (every key of that
        kind, null where n/a): the values ``python -m master run`` writes to
        ``metrics.json``.  Their definitions: :data:`master.outputs.metrics.DEFINITIONS`
        where documented, and the README's metrics table."""
        return scenario_metrics(self)

    def to_dataframe(self):
        """The recorded signals as a :class:`pandas.DataFrame` indexed by time (s),
        one column per signal ``unit.variable``; each column's unit in
        ``df.attrs["units"]``."""
        try:
            import pandas as pd
        except ImportError:
            raise ImportError("Results.to_dataframe needs pandas: pip install pandas "
                              "(or pip install -e '.[notebook]')") from None
        df = pd.DataFrame(self.data, index=pd.Index(self.time, name="time_s"), columns=list(self.names))
        df.attrs["units"] = dict(zip(self.names, self.units))
        return df

    def plot(self):
        """A matplotlib Figure of the run: depth, pitch, planes, speed (and the track
        of a turn), one panel each, as the run folder's PNGs draw them."""
        import matplotlib.pyplot as plt

        ps = panels(self)
        cols = 2 if len(ps) > 1 else 1
        rows = (len(ps) + cols - 1) // cols
        fig, axes = plt.subplots(rows, cols, figsize=(5.5 * cols, 3.3 * rows), squeeze=False)
        for ax, panel in zip(axes.flat, ps):
            _draw(ax, self, panel)
        for ax in list(axes.flat)[len(ps):]:
            ax.set_visible(False)
        fig.suptitle(title_of(self), fontsize=10)
        fig.tight_layout()
        return fig


def run(*args, **kwargs) -> RunResults:
    """:func:`master.scenario.simulate.run` (same arguments), its results as
    :class:`RunResults`."""
    res = simulate.run(*args, **kwargs)
    return RunResults(**{f.name: getattr(res, f.name) for f in dataclasses.fields(Results)})
