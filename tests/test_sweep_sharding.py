"""A sweep (hyper-parameters × seeds) is one vmapped program with one directory per run, and sharding its run
axis over several devices gives the same results as one device (up to float rounding: each device's
matmuls see a smaller run batch, so XLA's CPU kernels round differently)."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np

SCRIPT = Path(__file__).parent / "scripts" / "sweep_run.py"


def _run(tmp_path, devices: int):
    env = dict(os.environ, XLA_FLAGS=f"--xla_force_host_platform_device_count={devices}", JAX_PLATFORMS="cpu",
               PYTHONPATH=str(Path(__file__).parents[1]))
    result = tmp_path / f"result{devices}.npz"
    subprocess.run([sys.executable, str(SCRIPT), str(tmp_path / f"d{devices}"), str(result)], env=env, check=True,
                   timeout=900)
    return dict(np.load(result))


def test_sharded_sweep_equals_single_device(tmp_path):
    one, four = _run(tmp_path, 1), _run(tmp_path, 4)
    assert int(one["sharded"]) == 1 and int(four["devices"]) == 4 and int(four["sharded"]) == 4
    assert list(four["labels"]) == ["alpha1_seed0", "alpha1_seed1", "alpha10_seed0", "alpha10_seed1"]
    for d in ("alpha1_seed0", "alpha10_seed1"):
        assert (tmp_path / "d4" / "exp" / "default" / "pointmass-noisy-singletask-task1-v0" / f"fql_{d}" /
                "eval.csv").exists()
    params = [k for k in one if k.isdigit()]
    for key in params:  # per-device matmuls batch differently, so float rounding differs (~1e-5 after 1000 steps)
        np.testing.assert_allclose(one[key], four[key], rtol=1e-3, atol=1e-4)
    np.testing.assert_array_equal(one["success"], four["success"])
    kernel = one[params[0]]
    assert not np.allclose(kernel[0], kernel[2])  # the two alphas really trained differently
