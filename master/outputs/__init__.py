"""What a run leaves: the run folder and result files (:mod:`.files`), metrics
(:mod:`.metrics`), plots (:mod:`.plots`) and provenance (:mod:`.provenance`).
Above :mod:`master.scenario`."""
