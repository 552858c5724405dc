"""The sweep engine: a config's grid expanded into blocks of cases, run on dask, written to Parquet."""
