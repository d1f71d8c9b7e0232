"""MJX ports of OGBench tasks. Simulation only: nothing here imports mjx_o2o."""

from envs.registry import canonical_name, make, valid_names

__all__ = ["make", "canonical_name", "valid_names"]
