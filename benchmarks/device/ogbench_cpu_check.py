"""Device smoke test after `source benchmarks/device/ogbench_cpu_setup.sh`: imports, versions, one short reference
episode per cube scene in this process (OGBench's own oracle in its CPU env), transitions/s. ~10 s."""
import os
import sys
import time

t0 = time.time()
import gymnasium
import jax
import mujoco
import ogbench
from dm_control import mjcf  # noqa: F401

import envs.manipspace.oracle  # noqa: F401  (the project's collector module, as the workers import it)
from envs.manipspace.oracle import collect_reference
from jax._src import xla_bridge

print(f"python {sys.version.split()[0]}  jax {jax.__version__}  mujoco {mujoco.__version__}  ogbench from "
      f"{os.path.dirname(ogbench.__file__)}  gymnasium {gymnasium.__version__}  "
      f"MUJOCO_GL={os.environ.get('MUJOCO_GL')}  cpus {os.cpu_count()}  imports {time.time() - t0:.1f} s")
for cubes, steps in ((1, 200), (2, 200)):
    t = time.time()
    out = collect_reference(cubes, [(0, 0)], steps_per_episode=steps)
    dt = time.time() - t
    print(f"{cubes} cube(s): " + ", ".join(f"{k} {v.shape} {v.dtype}" for k, v in out.items())
          + f"; {steps / dt:.0f} transitions/s incl. env build ({dt:.1f} s)")
print("jax backend initialised by the collector:", xla_bridge.backends_are_initialized(), "(should be False)")
print("ogbench_cpu check ok")
