"""Studies made of many runs: parameter sweeps (:mod:`.sweep`), the thesis report
(:mod:`.report`, :mod:`.thesis_tables`), timings (:mod:`.bench`) and the monolithic
reference (:mod:`.reference`).  Above :mod:`master.outputs`."""
