"""Gain tuning: the same objective, trial budget and seeded TPE sampler for every mode.

- :mod:`.objective`: the objective (docs/tuning.md), pure over campaign rows
- :mod:`.training`: the training set (scenarios, shortened windows, training seeds) as campaign plans
- :mod:`.study`: Optuna ask/tell in batches, each batch one campaign on the engine's Dask workers
- :mod:`.output`: ``config/controllers/tuned.yaml`` with its provenance header, convergence figures
"""
