"""mjx_o2o: offline-to-online RL on OGBench-style MJX tasks, end to end on one accelerator."""

__version__ = "0.1.0"
