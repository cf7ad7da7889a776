"""One episode of the integrated system (Fig. 9): the loop, one control period's parts, the per-step record
and the metrics (numerical core)."""
