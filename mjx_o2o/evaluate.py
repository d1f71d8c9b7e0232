"""`mjx-o2o eval`: score a trained policy again, either in our MJX env (the trainer's own jitted evaluation) or in
the ogbench package's CPU env (the real benchmark, episodes spread over worker processes), and append the result
to the run dir's `eval_ogbench.csv`, so the two numbers for one checkpoint sit side by side.

Finding the run, its checkpoint and its trainer is `train/run_dirs.py`'s. Spawned rollout workers import this
module (the trainer and the envs with it); ogbench itself is imported by the worker's function alone.
"""

from __future__ import annotations

import dataclasses
import datetime
import multiprocessing
import os
from pathlib import Path
from typing import Any

import jax
import numpy as np

from envs.registry import parse
from mjx_o2o.logging import CsvLog
from mjx_o2o.train.run_dirs import EvalError, RunRef, build_trainer, choose_step, eval_key, load_agent_state, locate_run

RESULTS_FILE = "eval_ogbench.csv"
RESULT_COLUMNS = ["date", "sim", "step", "episodes", "deterministic", "success_rate", "episode_return",
                  "episode_length", "workers", "checkpoint_dir"]
SIMS = ("mjx", "ogbench")
OGBENCH_FAMILIES = ("cube-single", "cube-double", "antsoccer-arena")


@dataclasses.dataclass(frozen=True)
class RolloutTask:
    """What one worker process needs, all picklable: the agent state travels as a numpy pytree."""

    env_name: str
    agent: str
    agent_state: Any
    observation_size: int
    episode_ids: tuple[int, ...]
    seed: int
    deterministic: bool
    max_steps: int | None = None


def ogbench_env_name(env_name: str) -> str:
    """OGBench's dataset-qualified name of our env (ogbench.make_env_and_datasets drops the dataset word)."""
    spec, _ = parse(env_name)
    if spec.family not in OGBENCH_FAMILIES:
        raise EvalError(f"{env_name} has no ogbench counterpart; evaluate it with --sim mjx.")
    return env_name


# --- the two simulators --------------------------------------------------------------------------------------------
def evaluate_mjx(trainer, agent_state, seed: int, step: int) -> dict[str, float]:
    """The trainer's jitted evaluation with the key the run itself used at `step`, so it reproduces eval.csv."""
    key = eval_key(seed, step)
    batched = jax.tree.map(lambda x: x[None], agent_state)
    results = jax.device_get(trainer.evaluate(batched, key[None]))
    return {k.removeprefix("eval/"): float(v[0]) for k, v in results.items()}


def _use_cpu() -> None:
    """Pool initializer: workers roll out on the CPU whatever accelerator the parent holds."""
    jax.config.update("jax_platforms", "cpu")


def rollout_episodes(task: RolloutTask) -> list:
    """Worker: roll `task.episode_ids` in ogbench's own env with the jitted policy, one `rollout.Episodes` each;
    a step's success is ogbench's `info['success']`, recorded as the MJX evaluation records it."""
    import jax.numpy as jnp
    import ogbench

    from mjx_o2o import rollout
    from mjx_o2o.agents import get_agent

    env = ogbench.make_env_and_datasets(task.env_name, env_only=True)
    if env.observation_space.shape != (task.observation_size,):
        raise EvalError(f"ogbench's {task.env_name} observes {env.observation_space.shape}, the policy "
                        f"({task.observation_size},); the MJX port and ogbench disagree.")
    agent = get_agent(task.agent)
    agent_state = jax.tree.map(jnp.asarray, task.agent_state)
    act = jax.jit(lambda state, obs, key: agent.act(state, obs[None], key, task.deterministic)[0])
    episodes = []
    for episode_id in task.episode_ids:
        reset_seed = int(np.random.SeedSequence([task.seed, episode_id]).generate_state(1)[0])
        obs, info = env.reset(seed=reset_seed)
        key = jax.random.fold_in(jax.random.PRNGKey(task.seed), episode_id)
        episode = rollout.no_steps(0.0)
        while not episode.ended:
            steps = int(episode.length)
            action = act(agent_state, jnp.asarray(obs, jnp.float32), jax.random.fold_in(key, steps))
            obs, reward, terminated, truncated, info = env.step(np.clip(np.asarray(action), -1, 1))
            done = terminated or truncated or (task.max_steps is not None and steps + 1 >= task.max_steps)
            episode = rollout.record_step(episode, float(reward), float(info["success"]), float(done))
        episodes.append(episode)
    env.close()
    return episodes


def evaluate_ogbench(env_name: str, agent: str, agent_state, observation_size: int, episodes: int, workers: int,
                     seed: int, deterministic: bool, max_steps: int | None = None) -> dict[str, float]:
    """`episodes` episodes over `workers` spawned processes (spawn: a forked JAX runtime is not safe)."""
    from mjx_o2o import rollout

    numpy_state = jax.device_get(agent_state)
    chunks = [tuple(ids) for ids in np.array_split(np.arange(episodes), min(workers, episodes)) if len(ids)]
    tasks = [RolloutTask(ogbench_env_name(env_name), agent, numpy_state, observation_size,
                         tuple(int(i) for i in ids), seed, deterministic, max_steps) for ids in chunks]
    with multiprocessing.get_context("spawn").Pool(len(tasks), initializer=_use_cpu) as pool:
        results = [episode for chunk in pool.map(rollout_episodes, tasks) for episode in chunk]
    stacked = jax.tree.map(lambda *values: np.asarray(values, np.float64), *results)
    means = rollout.summary(stacked, "final")
    return {**{k: float(v) for k, v in means.items()}, "episodes": len(results)}


# --- the command -------------------------------------------------------------------------------------------------
def evaluate_run(path: str | Path | RunRef, sim: str = "mjx", episodes: int | None = None, workers: int | None = None,
                 step: str | int = "latest", deterministic: bool | None = None, run_label: str | None = None,
                 max_steps: int | None = None) -> dict:
    """Evaluate one run's checkpoint in `sim` and append the result row to its run dir's eval_ogbench.csv.

    `path` is a run or checkpoint dir, or a run `locate_run` has already found (the CLI reads its flags first)."""
    if sim not in SIMS:
        raise EvalError(f"--sim {sim}: choose one of {', '.join(SIMS)}.")
    if episodes is not None and episodes <= 0:
        raise EvalError("--episodes must be positive.")
    if isinstance(path, RunRef) and run_label not in (None, path.label):
        raise EvalError(f"run_label {run_label!r} differs from the located run's {path.label!r}: pass one of them.")
    ref = path if isinstance(path, RunRef) else locate_run(path, run_label)
    if sim == "ogbench":
        ogbench_env_name(ref.flags["run"]["env_name"])
    chosen_step = choose_step(ref.checkpoint_dir, step)
    trainer = build_trainer(ref, episodes, deterministic)
    agent_state = load_agent_state(trainer, ref, chosen_step)
    config, seed = trainer.config, int(ref.flags["seed"])
    workers = 1 if sim == "mjx" else min(workers or os.cpu_count() or 1, config.eval_episodes)
    if sim == "mjx":
        stats = evaluate_mjx(trainer, agent_state, seed, chosen_step)
    else:
        stats = evaluate_ogbench(config.env_name, config.agent, agent_state, trainer.env.observation_size,
                                 config.eval_episodes, workers, seed, config.eval_deterministic, max_steps)
    row = {"date": datetime.datetime.now().isoformat(timespec="seconds"), "sim": sim, "step": chosen_step,
           "episodes": config.eval_episodes, "deterministic": config.eval_deterministic,
           "success_rate": stats["success_rate"], "episode_return": stats["episode_return"],
           "episode_length": stats["episode_length"], "workers": workers,
           "checkpoint_dir": str(ref.checkpoint_dir)}
    CsvLog(ref.run_dir / RESULTS_FILE, RESULT_COLUMNS).write(row)
    return {**row, "results_file": str(ref.run_dir / RESULTS_FILE)}
