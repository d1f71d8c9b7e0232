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


def pytest_collection_modifyitems(items):
    """Under `--dist loadgroup` (the README's test command), the tests that share a module- or session-scoped
    fixture of their own module (a compiled env, a trained run) run on one worker, so it is built once, not once
    per worker; the other tests spread over the workers one by one."""
    for item in items:
        module = item.nodeid.split("::")[0]
        if any(defs[-1].scope in ("module", "session") and defs[-1].baseid == module
               for defs in item._fixtureinfo.name2fixturedefs.values()):
            item.add_marker(pytest.mark.xdist_group(module))
