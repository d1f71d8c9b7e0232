"""Generate OGBench-format datasets with an env family's scripted collector, in MJX, in episode batches.

Writes `<dataset>.npz`, `<dataset>-val.npz` (10 % as many episodes, another seed) and `<dataset>.manifest.json`
(generator, version, seed, sizes, config hash) so a cached file can be traced back to what made it.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import jax
import numpy as np
from tqdm.auto import tqdm

from mjx_o2o import __version__


def collect(env_name: str, num_episodes: int, steps_per_episode: int, seed: int, episodes_per_batch: int,
            desc: str) -> dict[str, np.ndarray]:
    from envs.registry import collector, make

    env, collect_fn = make(env_name), collector(env_name)
    rng = jax.random.PRNGKey(seed)
    parts = []
    with tqdm(total=num_episodes, desc=desc, unit="ep") as bar:
        for start in range(0, num_episodes, episodes_per_batch):
            count = min(episodes_per_batch, num_episodes - start)
            parts.append(collect_fn(env, jax.random.fold_in(rng, start), count, steps_per_episode))
            bar.update(count)
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


def generate_dataset(env_name: str, out_dir: str | Path, seed: int = 0, num_episodes: int | None = None,
                     steps_per_episode: int | None = None, episodes_per_batch: int = 256,
                     overwrite: bool = False) -> tuple[Path, Path]:
    """Write the train and validation files for the dataset `env_name` uses; returns their paths."""
    from envs.registry import parse

    spec, _ = parse(env_name)
    num_episodes = num_episodes or spec.dataset_episodes
    steps_per_episode = steps_per_episode or spec.dataset_steps
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    train_path = out_dir / f"{spec.dataset_name}.npz"
    val_path = out_dir / f"{spec.dataset_name}-val.npz"
    if not overwrite and (train_path.exists() or val_path.exists()):
        raise FileExistsError(f"{train_path} already exists; pass --overwrite to replace it or --out another dir.")

    settings = {"generator": f"mjx_o2o.data.generate:{spec.collector}", "version": __version__,
                "dataset": spec.dataset_name, "env": spec.env_name(1), "seed": seed,
                "num_episodes": num_episodes, "steps_per_episode": steps_per_episode,
                "val_episodes": max(1, num_episodes // 10), "backend": "mjx"}
    settings["config_hash"] = hashlib.sha256(json.dumps(settings, sort_keys=True).encode()).hexdigest()[:16]
    for path, episodes, split_seed in ((train_path, num_episodes, seed),
                                       (val_path, settings["val_episodes"], seed + 1_000_003)):
        arrays = collect(spec.env_name(1), episodes, steps_per_episode, split_seed, episodes_per_batch,
                         desc=f"generating {path.name}")
        tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp.npz")  # atomic, even with parallel writers
        np.savez_compressed(tmp, **arrays)
        tmp.replace(path)
    (out_dir / f"{spec.dataset_name}.manifest.json").write_text(json.dumps(settings, indent=2))
    return train_path, val_path
