"""The edges to files: the TOML sweep config and the Parquet dataset."""
