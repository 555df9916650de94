"""batch layer: many main jobs on an executor (local processes or a Dask cluster), reviewed on the client and checkpointed."""
