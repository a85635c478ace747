"""Fault-diagnosis campaigns over scenario sets, on Dask (see README.md)."""
