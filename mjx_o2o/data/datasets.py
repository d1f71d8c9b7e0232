"""OGBench `.npz` datasets: loading (default and compact formats), singletask relabelling, finding or generating.

Files are looked up, in order, in `$MJX_O2O_DATA` (default `~/.cache/mjx_o2o/data`) and OGBench's own
`~/.ogbench/data`; a missing dataset is generated with the env family's scripted collector and cached.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

ACTION_CLIP = 1.0 - 1e-5
REQUIRED_KEYS = ("observations", "actions", "terminals")
ARRAY_DIMS = {"observations": 2, "actions": 2, "qpos": 2, "qvel": 2, "terminals": 1}
OGBENCH_DATA_DIR = Path("~/.ogbench/data").expanduser()


class DatasetError(ValueError):
    """A dataset file is missing, corrupt, or has the wrong keys or shapes."""


def data_dir() -> Path:
    return Path(os.environ.get("MJX_O2O_DATA", Path("~/.cache/mjx_o2o/data").expanduser()))


def read_npz(path: str | Path) -> dict[str, np.ndarray]:
    """Raw arrays of an OGBench-format file, validated: keys, equal lengths, episode ends marked."""
    path = Path(path)
    if not path.is_file():
        raise DatasetError(f"Dataset {path} does not exist; run `mjx-o2o data generate` or pass --dataset-path.")
    try:
        with np.load(path) as file:
            raw = {k: file[k] for k in file.files}
    except Exception as err:  # zip, pickle or truncation errors all mean the same thing to a user
        raise DatasetError(f"Dataset {path} is unreadable ({err}); delete it and regenerate it.") from err
    missing = [k for k in REQUIRED_KEYS if k not in raw]
    if missing:
        raise DatasetError(f"Dataset {path} lacks keys {missing} (has {sorted(raw)}); it is not in OGBench's format.")
    lengths = {k: len(v) for k, v in raw.items()}
    if len(set(lengths.values())) != 1:
        raise DatasetError(f"Dataset {path} has arrays of different lengths {lengths}; the file is corrupt.")
    for key, ndim in ARRAY_DIMS.items():
        if key in raw and raw[key].ndim != ndim:
            raise DatasetError(f"Dataset {path}: {key} must be {ndim}-D (one row per step), got shape "
                               f"{raw[key].shape}; it is not in OGBench's format, regenerate it.")
    for key, values in raw.items():
        if np.issubdtype(values.dtype, np.floating) and not np.isfinite(values).all():
            raise DatasetError(f"Dataset {path}: {key} holds NaN or inf values; regenerate the file.")
    if not raw["terminals"][-1]:
        raise DatasetError(f"Dataset {path}: the last step is not marked terminal; the file is truncated.")
    return raw


def to_transitions(raw: dict[str, np.ndarray], compact: bool = False) -> dict[str, np.ndarray]:
    """OGBench's two in-memory formats.

    Default: drop each episode's last state and pair every other state with its successor
    (`next_observations`); `terminals` then marks each episode's last transition. Compact: keep all states,
    add `valids` (0 on each episode's last state, whose successor is not in the data) and mark terminal the
    last two states of each episode, as OGBench does.
    """
    terminals = raw["terminals"].astype(np.float32)
    out = {"observations": raw["observations"].astype(np.float32),
           "actions": np.clip(raw["actions"].astype(np.float32), -ACTION_CLIP, ACTION_CLIP)}
    info = {k: raw[k] for k in ("qpos", "qvel") if k in raw}
    shifted_terminals = np.concatenate([terminals[1:], [1.0]]).astype(np.float32)
    if compact:
        out["valids"] = 1.0 - terminals
        out["terminals"] = np.minimum(terminals + shifted_terminals, 1.0)
        return {**out, **info}
    keep = ~terminals.astype(bool)
    next_keep = np.concatenate([[False], keep[:-1]])
    out = {"observations": out["observations"][keep], "actions": out["actions"][keep],
           "next_observations": out["observations"][next_keep], "terminals": shifted_terminals[keep]}
    return {**out, **{k: v[keep] for k, v in info.items()}}


def relabel(dataset: dict[str, np.ndarray], env, chunk: int = 65536) -> dict[str, np.ndarray]:
    """Singletask rewards and masks (= 1 − success) from the env's own success function on each state's qpos."""
    if "qpos" not in dataset:
        raise DatasetError("Singletask relabelling needs 'qpos' in the dataset, and this file has none; give a "
                           "dataset with qpos (`mjx-o2o data generate` writes it).")
    score = jax.jit(jax.vmap(env.reward_and_success))
    qpos = dataset["qpos"]
    pieces = [score(jnp.asarray(qpos[i:i + chunk])) for i in range(0, len(qpos), chunk)]
    rewards = np.concatenate([np.asarray(r) for r, _ in pieces]).astype(np.float32)
    successes = np.concatenate([np.asarray(s) for _, s in pieces]).astype(np.float32)
    return {**dataset, "rewards": rewards, "masks": 1.0 - successes}


def check_matches_env(dataset: dict[str, np.ndarray], env, path: str | Path) -> None:
    """The widths the env gives and takes, and the qpos its relabelling reads: checked before relabelling, so that
    a file of another env is refused by name, not by a shape error inside the env's reward."""
    obs_dim, act_dim = dataset["observations"].shape[-1], dataset["actions"].shape[-1]
    if (obs_dim, act_dim) != (env.observation_size, env.action_size):
        raise DatasetError(f"Dataset {path} has obs/action dims {obs_dim}/{act_dim} but the env expects "
                           f"{env.observation_size}/{env.action_size}; it belongs to another env.")
    if "qpos" not in dataset:
        raise DatasetError(f"Dataset {path} has no qpos, which the env's singletask rewards are computed from; give "
                           "a dataset with qpos (`mjx-o2o data generate` writes it).")


def check_batch_fits(transitions: int, batch_size: int, path: str | Path) -> None:
    if batch_size > transitions:
        raise DatasetError(f"The batch size ({batch_size}) exceeds the {transitions} transitions of dataset {path}; "
                           f"give --set batch_size={transitions} or less, or a larger dataset.")


def check_can_generate(env_name: str, dataset_path: str | Path | None) -> None:
    """Where `load_for_env` would generate the dataset (none given, none cached), the data dir must be writable:
    refused before the env is built rather than by a PermissionError after the episodes are collected."""
    from envs.registry import parse
    from mjx_o2o.logging import check_writable

    if dataset_path is None and find_dataset(parse(env_name)[0].dataset_name) is None:
        check_writable(data_dir(), "set $MJX_O2O_DATA to a writable directory or pass --dataset-path")


def find_dataset(dataset_name: str) -> Path | None:
    for directory in (data_dir(), OGBENCH_DATA_DIR):
        candidate = directory / f"{dataset_name}.npz"
        if candidate.is_file():
            return candidate
    return None


def stand_in_dataset(env, size: int) -> dict[str, np.ndarray]:
    """Zeros in the dataset's shapes (read-only views of one zero), for a program that reads no dataset (an
    evaluation, an online phase without offline data): the dataset's size alone shapes the rest of its state, so
    the large, maybe absent file is neither loaded nor generated."""
    from mjx_o2o.data.buffer import transition_shapes

    return {k: np.broadcast_to(np.float32(0), (size, *shape))
            for k, shape in transition_shapes(env.observation_size, env.action_size).items()}


@contextlib.contextmanager
def _exclusive(lock_path: Path):
    """Hold an exclusive lock on `lock_path` (flock: released by the OS if the holder dies)."""
    with open(lock_path, "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


def load_for_env(env_name: str, env, dataset_path: str | Path | None = None, seed: int = 0,
                 generate_if_missing: bool = True, physics: str = "jax",
                 batch_size: int | None = None) -> tuple[dict[str, np.ndarray], Path]:
    """The relabelled training transitions for `env_name`: from `dataset_path`, the caches, or generated (with
    MJX's `physics` backend). The file is checked against the env and against `batch_size` (a training batch
    drawn from it) before relabelling compiles anything."""
    from envs.registry import parse
    from mjx_o2o.data.generate import generate_dataset

    if dataset_path is None:
        spec, _ = parse(env_name)
        dataset_path = find_dataset(spec.dataset_name)
        if dataset_path is None:
            if not generate_if_missing:
                raise DatasetError(f"No {spec.dataset_name}.npz in {data_dir()} or {OGBENCH_DATA_DIR}; run "
                                   f"`mjx-o2o data generate --env {spec.dataset_name}`.")
            backend = "auto" if physics == "jax" else "mjx"  # the run's backend generates too
            data_dir().mkdir(parents=True, exist_ok=True)
            # runs started together on one machine: one generates, the others wait and then find its files
            with _exclusive(data_dir() / f".{spec.dataset_name}.lock"):
                dataset_path = find_dataset(spec.dataset_name) or generate_dataset(
                    env_name, data_dir(), seed=seed, backend=backend, physics=physics)[0]
    raw = read_npz(dataset_path)
    check_matches_env(raw, env, dataset_path)
    transitions = to_transitions(raw)
    if batch_size is not None:
        check_batch_fits(len(transitions["observations"]), batch_size, dataset_path)
    return relabel(transitions, env), Path(dataset_path)
