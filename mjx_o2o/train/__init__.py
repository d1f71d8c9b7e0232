"""Offline phase, online phase and evaluation as jitted chunks (trainer.py), driven from the host (run.py)."""
