"""The run layer (I/O): the Hydra task, execution of one run, its folder and summary, caches, the MLflow mirror."""
