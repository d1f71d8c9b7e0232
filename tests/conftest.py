"""Shared CPU fixtures: one generated point-mass dataset per session, in a temporary data dir."""

import os

import pytest


@pytest.fixture(scope="session", autouse=True)
def data_dir(tmp_path_factory):
    """Datasets are generated once per session into a temp dir, never into the user's cache."""
    path = tmp_path_factory.getbasetemp().parent / "mjx_o2o_data"
    os.environ["MJX_O2O_DATA"] = str(path)
    return path


@pytest.fixture(scope="session")
def pointmass():
    import envs

    return envs.make("pointmass")


@pytest.fixture(scope="session")
def pointmass_dataset(pointmass, data_dir):
    from mjx_o2o.data.datasets import load_for_env

    return load_for_env("pointmass", pointmass)
