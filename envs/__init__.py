"""MJX ports of OGBench tasks. Simulation only: nothing here imports mjx_o2o.

Importing `envs` installs our plane–capsule collider into MJX (see envs/locomotion/mjx_fixes.py), so every env
sees the same, C-faithful contact frames whatever the import order."""

from envs.locomotion.mjx_fixes import install_plane_capsule_fix
from envs.registry import canonical_name, make, valid_names

install_plane_capsule_fix()

__all__ = ["make", "canonical_name", "valid_names"]
