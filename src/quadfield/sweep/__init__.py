"""Sweeps: many variants of a scenario flown in batches, locally or on a Dask cluster, their
results one row per run (design §18)."""
