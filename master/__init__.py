"""The co-simulation master of the subpilot study (FMI 2.0 co-simulation via fmpy).

Python API::

    from master import load_scenario, run
    sc = load_scenario("depth_change", ["speed_kn=9"])   # a shipped name or a path
    sc = sc.override(depth_change_ft=50.0)                 # scenarios are values
    res = run(sc, algorithm="jacobi", step_s=0.02)        # master.outputs.results.RunResults
    res.time, res["plant.depth_ft"], res.status
    res.metrics, res.plot(), res.to_dataframe()            # metrics.json's values, a Figure, pandas

Layers, each importing only the ones below it (``tests/test_layers.py``):

* :mod:`master.errors`: exit codes and the shared errors (the bottom);
* :mod:`master.cosim`: FMI layer, system, algorithms, generated step, signals,
  execution and observers (no TOML, no files, no command line);
* :mod:`master.scenario`: scenario documents, schema, expressions, SSP, loading,
  :func:`run`;
* :mod:`master.outputs`: run folder, result files, metrics, plots, provenance;
* :mod:`master.studies`: sweep, report, bench, the monolithic reference;
* :mod:`master.cli`: ``python -m master`` (the top; only ``__main__`` imports it).
"""
import importlib

#: the public API, imported when first used (``import master.cosim`` alone loads no
#: scenario code: each layer imports only the ones below it)
_API = {"Results": "master.cosim.execution", "RunResults": "master.outputs.results",
        "Scenario": "master.scenario.document", "ScenarioError": "master.scenario.schema",
        "load_scenario": "master.scenario.loader", "run": "master.outputs.results"}

__all__ = ["Scenario", "ScenarioError", "Results", "RunResults", "load_scenario", "run"]


def __getattr__(name: str):
    if name in _API:
        return getattr(importlib.import_module(_API[name]), name)
    raise AttributeError(f"module 'master' has no attribute {name!r}")


def __dir__():
    return sorted(list(globals()) + list(_API))
