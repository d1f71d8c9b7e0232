"""antsoccer's two experts (walker, dribbler), the policies behind the navigate dataset, as the navigate
collector loads them: SAC actors (`agents.sacbc` with BC weight 0 and the min of two critics: OGBench's experts'
SAC, 2 critics, min-Q, target entropy −|A|/2), each in `<dir>/<task>/` as `expert.json` (the network's sizes and
the task's solver) and `actor.npz` (the acting network alone, ~0.3 MB: small enough to keep in git, so a dataset
can be collected without the training's files). `mjx_o2o.train.experts` trains them.
"""

from __future__ import annotations

import json
import os
import zipfile
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from flax import traverse_util

from envs.locomotion.expert_tasks import ACTION_SIZE, TASKS
from mjx_o2o.agents import sacbc
from mjx_o2o.agents.common import AgentState
from mjx_o2o.checkpoint import CheckpointError

EXPERTS_ENV_VAR = "MJX_O2O_EXPERTS"
DEFAULT_EXPERTS_DIR = "checkpoints/experts"
PACKAGED_EXPERTS_DIR = Path(__file__).resolve().parent / "assets" / "experts"  # expert.json + actor.npz per task
ACTOR_FILE = "actor.npz"
# OGBench's expert SAC as `sacbc` settings; the network's sizes and the optimiser come with each expert
EXPERT_SAC = dict(alpha=0.0, q_agg="min", num_critics=2, target_entropy_scale=0.5, init_entropy_coef=1.0,
                  actor_layer_norm=False, tau=0.005)
NETWORK_DEFAULTS = dict(hidden_dims=(256, 256), batch_size=1024, lr=3e-4, discount=0.99)


def check_task(task: str) -> str:
    """`task`, if it names an expert; else the one-line error that lists them."""
    if task not in TASKS:
        raise ValueError(f"unknown expert task {task!r}; use --task {' or '.join(TASKS)}.")
    return task


def sac_overrides(**network) -> dict:
    """The `sacbc` values of an expert's SAC; `network` sets hidden_dims, batch_size, lr or discount."""
    unknown = sorted(set(network) - set(NETWORK_DEFAULTS))
    if unknown:
        raise ValueError(f"{unknown} are not expert network settings; give {', '.join(NETWORK_DEFAULTS)}.")
    return {**NETWORK_DEFAULTS, **EXPERT_SAC, **{k: v for k, v in network.items() if v is not None}}


def sac_config(**network) -> sacbc.Config:
    """The expert's `sacbc.Config` (see `sac_overrides`)."""
    values = sac_overrides(**network)
    return sacbc.Config(**{**values, "hidden_dims": tuple(values["hidden_dims"])})


def act_deterministic(agent: AgentState, obs: jax.Array) -> jax.Array:
    """The expert's action tanh(mean) (OGBench's collector samples its experts at temperature 0)."""
    return sacbc.act(agent, obs, None, deterministic=True)


def experts_dir(directory: str | Path | None = None, *, writing: bool = False) -> Path:
    """Where the experts are: `directory`, else $MJX_O2O_EXPERTS, else checkpoints/experts.

    Reading (the default), a checkpoints/experts that lacks an `expert.json` for either task gives way to the
    two experts this package ships (`PACKAGED_EXPERTS_DIR`), so the navigate collector works from a plain
    install. Writing (`mjx-o2o experts train`) never falls back: training goes to checkpoints/experts, not
    into the installed package."""
    explicit = directory or os.environ.get(EXPERTS_ENV_VAR)
    if explicit or writing:
        return Path(explicit or DEFAULT_EXPERTS_DIR)
    trained = Path(DEFAULT_EXPERTS_DIR)
    return trained if all((trained / task / "expert.json").exists() for task in TASKS) else PACKAGED_EXPERTS_DIR


def load_expert(directory: str | Path | None, task: str) -> AgentState:
    """The trained `task` expert under `directory` (see `experts_dir`) as an acting state: its `actor.npz`, in
    the network `expert.json` describes (`_load_actor`)."""
    root = experts_dir(directory)
    task_dir = root / task
    if not (task_dir / "expert.json").exists() or not (task_dir / ACTOR_FILE).exists():
        raise CheckpointError(f"no {task} expert in {task_dir}; train it with `mjx-o2o experts train --task {task} "
                              f"--out {root}` (or set ${EXPERTS_ENV_VAR} to the directory holding walker/ and "
                              "dribbler/).")
    stored = json.loads((task_dir / "expert.json").read_text())
    config = sac_config(**{k: stored[k] for k in NETWORK_DEFAULTS if k in stored})
    like = sacbc.init(jax.random.PRNGKey(0), TASKS[task].observation_size_, ACTION_SIZE, config)
    return like.replace(params={**like.params, "actor": _load_actor(task_dir / ACTOR_FILE, like.params["actor"])})


def _load_actor(path: Path, like: dict) -> dict:
    """The actor parameters of an `actor.npz`, checked against the network `expert.json` describes (`like`).

    An expert loaded this way can act (all the navigate collector and the transfer check do); its critics and
    optimiser state are a fresh initialisation, so it cannot be trained further."""
    expected = traverse_util.flatten_dict(like, sep="/")
    try:
        with np.load(path) as stored:
            arrays = {key: stored[key] for key in stored.files}
    except (OSError, ValueError, zipfile.BadZipFile) as error:
        raise CheckpointError(f"{path} is not a readable actor file ({error}); copy it again from the run that "
                              "trained it, or retrain the expert.") from error
    shapes = lambda tree: {key: tuple(np.shape(value)) for key, value in tree.items()}
    if shapes(arrays) != shapes(expected):
        raise CheckpointError(f"{path} holds a network of other sizes than {path.parent / 'expert.json'} describes "
                              f"({shapes(arrays)} vs {shapes(expected)}); keep each actor.npz with its own "
                              "expert.json.")
    return traverse_util.unflatten_dict({key: jnp.asarray(value, expected[key].dtype)
                                         for key, value in arrays.items()}, sep="/")


def load_experts(directory: str | Path | None = None) -> dict[str, tuple]:
    """Both experts as the navigate collector takes them: {"walker": (act_deterministic, agent), "dribbler": ...}."""
    return {task: (act_deterministic, load_expert(directory, task)) for task in TASKS}
