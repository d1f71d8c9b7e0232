"""OGBench-format datasets (load, relabel, generate) and the device-resident replay buffer."""
