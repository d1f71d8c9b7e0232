"""A sweep (hyper-parameters × seeds) is one vmapped program with one directory per run. Sharding its run axis
over several devices, or a single run's env axis, or running it as several `jax.distributed` processes, gives the
same results as one device (up to float rounding: each device's matmuls see a smaller batch, so XLA's CPU
kernels round differently)."""

import contextlib
import os
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

SCRIPT = Path(__file__).parent / "scripts" / "sweep_run.py"
SWEEP_LABELS = ["alpha1_seed0", "alpha1_seed1", "alpha10_seed0", "alpha10_seed1"]


def _env(devices: int) -> dict:
    return dict(os.environ, XLA_FLAGS=f"--xla_force_host_platform_device_count={devices}", JAX_PLATFORMS="cpu",
                PYTHONPATH=str(Path(__file__).parents[1]))


def _results(results_dir: Path) -> dict[str, dict]:
    return {path.stem: dict(np.load(path)) for path in results_dir.glob("*.npz")}


def _run(out_dir: Path, devices: int, cases: str) -> dict[str, dict]:
    subprocess.run([sys.executable, str(SCRIPT), str(out_dir), str(out_dir / "results"), cases], env=_env(devices),
                   check=True, timeout=900)
    return _results(out_dir / "results")


@contextlib.contextmanager
def _reserved_port():
    """A port the OS picked, held for as long as the block runs: a port released before the coordinator binds it
    may be taken by another program in between. The held socket is bound with SO_REUSEPORT and never listens, so
    gRPC's coordinator (which binds with SO_REUSEPORT on Linux) binds the port beside it and gets its connections,
    while a program without the option cannot take it."""
    with socket.socket() as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEPORT, 1)
        s.bind(("localhost", 0))
        yield s.getsockname()[1]


def _assert_same_training(one: dict, other: dict) -> None:
    params = [k for k in one if k.isdigit()]
    assert params
    for key in params:  # per-device matmuls batch differently, so float rounding differs (~1e-5 after 1000 steps)
        np.testing.assert_allclose(one[key], other[key], rtol=1e-3, atol=1e-4)
    np.testing.assert_array_equal(one["success"], other["success"])


@pytest.fixture(scope="module")
def one_device(tmp_path_factory):
    return _run(tmp_path_factory.mktemp("one"), 1, "sweep,single")


@pytest.fixture(scope="module")
def four_devices(tmp_path_factory):
    out_dir = tmp_path_factory.mktemp("four")
    return out_dir, _run(out_dir, 4, "sweep,single")


def test_sweep_sharded_over_runs_equals_single_device(one_device, four_devices):
    out_dir, four = four_devices
    one, four = one_device["sweep"], four["sweep"]
    assert int(one["sharded"]) == 1 and str(one["axis"]) == "None"
    assert int(four["devices"]) == 4 and int(four["sharded"]) == 4 and str(four["axis"]) == "runs"
    assert list(four["labels"]) == SWEEP_LABELS
    for label in ("alpha1_seed0", "alpha10_seed1"):
        assert (out_dir / "exp" / "sweep" / "pointmass-noisy-singletask-task1-v0" / f"fql_{label}" /
                "eval.csv").exists()
    _assert_same_training(one, four)
    kernel = one["0"]
    assert not np.allclose(kernel[0], kernel[2])  # the two alphas really trained differently


def test_checkpoint_saved_over_four_devices_evaluates_on_one(four_devices):
    """`mjx-o2o eval` in a one-device process (a laptop) restores a checkpoint saved across other devices (a GPU
    machine) and reproduces that run's own final evaluation."""
    from mjx_o2o.evaluate import evaluate_run
    from mjx_o2o.logging import read_rows

    run_dir = four_devices[0] / "exp" / "sweep" / "pointmass-noisy-singletask-task1-v0" / "fql_alpha10_seed1"
    final = read_rows(run_dir / "eval.csv")[-1]
    row = evaluate_run(run_dir, sim="mjx")
    assert row["success_rate"] == pytest.approx(float(final["eval/success_rate"]), abs=1e-6)
    assert row["episode_return"] == pytest.approx(float(final["eval/episode_return"]), rel=1e-4)


def test_one_run_sharded_over_envs_equals_single_device(one_device, four_devices):
    one, four = one_device["single"], four_devices[1]["single"]
    assert int(four["sharded"]) == 4 and str(four["axis"]) == "envs"
    _assert_same_training(one, four)


def test_two_processes_equal_one_process(one_device, tmp_path):
    """2 `jax.distributed` processes on localhost, 2 CPU devices each: the 4 runs spread over both processes'
    devices, and only process 0 writes the run directories."""
    with _reserved_port() as port:
        command = [sys.executable, str(SCRIPT), str(tmp_path), str(tmp_path / "results"), "sweep",
                   f"localhost:{port}", "2"]
        processes = [subprocess.Popen(command + [str(i)], env=_env(2)) for i in range(2)]
        assert [p.wait(timeout=900) for p in processes] == [0, 0]
    two = _results(tmp_path / "results")["sweep"]
    assert int(two["devices"]) == 4 and int(two["sharded"]) == 4 and str(two["axis"]) == "runs"
    env_dir = tmp_path / "exp" / "sweep" / "pointmass-noisy-singletask-task1-v0"
    run_dirs = sorted(p.name for p in env_dir.iterdir() if p.is_dir())
    assert run_dirs == sorted(f"fql_{label}" for label in SWEEP_LABELS)
    assert [p.name for p in (tmp_path / "ckpt" / "sweep" / "pointmass-noisy-singletask-task1-v0").iterdir()] == ["fql"]
    _assert_same_training(one_device["sweep"], two)
