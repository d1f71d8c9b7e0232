"""Shared CPU fixtures: one generated point-mass dataset per session, in a temporary data dir."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


@pytest.fixture(scope="session", autouse=True)
def data_dir(tmp_path_factory):
    """Datasets are generated once per session into a temp dir, never into the user's cache."""
    path = tmp_path_factory.getbasetemp().parent / "mjx_o2o_data"
    os.environ["MJX_O2O_DATA"] = str(path)
    return path


@pytest.fixture(scope="session", autouse=True)
def compile_cache_dir(tmp_path_factory):
    """One persistent compilation cache for the session's workers and subprocesses, in a temp dir: tests build
    the same small programs many times (each Run compiles its own), and a program loaded from the cache is the
    program compiled (-28 % wall time for three of test_train.py's tests with an empty cache at the start)."""
    import jax

    path = tmp_path_factory.getbasetemp().parent / "mjx_o2o_jax"
    os.environ["JAX_COMPILATION_CACHE_DIR"] = str(path)  # subprocesses; the CLI's own cache defers to it
    jax.config.update("jax_compilation_cache_dir", str(path))
    return path


@pytest.fixture(scope="session")
def pointmass():
    import envs

    return envs.make("pointmass")


@pytest.fixture(scope="session")
def pointmass_dataset(pointmass, data_dir):
    from mjx_o2o.data.datasets import load_for_env

    return load_for_env("pointmass", pointmass)


@pytest.fixture(scope="session")
def run_benchmark():
    """Runs a benchmarks/ script as a user runs it, its output captured."""
    def run(script: str, *args) -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, str(BENCHMARKS / script), *map(str, args)], capture_output=True,
                              text=True)
    return run
