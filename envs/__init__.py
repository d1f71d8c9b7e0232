"""MJX ports of OGBench tasks. Simulation only: nothing here imports mjx_o2o.

Importing `envs` installs three fixes into MJX, so every env sees C-faithful physics whatever the import order: our
plane–capsule collider (envs/locomotion/mjx_fixes.py), the float32-safe elliptic-cone line search and the
implicit integrator's skipping of force-saturated actuators (envs/manipspace/mjx_fixes.py)."""

from envs.locomotion.mjx_fixes import install_plane_capsule_fix
from envs.manipspace.mjx_fixes import install_elliptic_linesearch_fix, install_saturated_actuator_derivative_fix
from envs.registry import canonical_name, make, physics_options, valid_names

install_plane_capsule_fix()
install_elliptic_linesearch_fix()
install_saturated_actuator_derivative_fix()

__all__ = ["make", "canonical_name", "physics_options", "valid_names"]
