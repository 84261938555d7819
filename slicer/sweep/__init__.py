"""Parameter sweeps over scene keys, in-process or on Dask. Usage: ``docs/sweeps.md``."""
