"""Parameter sweeps and Monte Carlo runs (:mod:`.sweep`), their resumable results store
(:mod:`.results_store`) and the Dask executor (:mod:`.dask_executor`)."""
