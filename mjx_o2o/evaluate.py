"""`mjx-o2o eval`: score a trained policy again, either in our MJX env (the trainer's own jitted evaluation) or in
the ogbench package's CPU env (the real benchmark, episodes spread over worker processes), and append the result
to the run dir's `eval_ogbench.csv`, so the two numbers for one checkpoint sit side by side.

Heavy modules (the trainer, the envs, ogbench) are imported inside the functions that need them: spawned
workers import this module and should pay only for what a rollout uses.
"""

from __future__ import annotations

import dataclasses
import datetime
import json
import multiprocessing
import os
from pathlib import Path
from typing import Any

import jax
import numpy as np

RESULTS_FILE = "eval_ogbench.csv"
RESULT_COLUMNS = ["date", "sim", "step", "episodes", "deterministic", "success_rate", "episode_return",
                  "episode_length", "workers", "checkpoint_dir"]
SIMS = ("mjx", "ogbench")
OGBENCH_FAMILIES = ("cube-single", "cube-double", "antsoccer-arena")
EVAL_KEY_OFFSET = 10_000_019  # the trainer's evaluation keys: fold_in(PRNGKey(seed), offset + step)


class EvalError(ValueError):
    """Bad input to `mjx-o2o eval`: the message names the problem and the fix in one line."""


@dataclasses.dataclass(frozen=True)
class RunRef:
    """One run of a (possibly batched) program: where its logs and its program's checkpoints live."""

    run_dir: Path
    checkpoint_dir: Path
    label: str
    index: int  # position of this run on the checkpoint's leading run axis
    flags: dict  # the run's flags.json (its own seed and agent values)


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


# --- finding the run and its checkpoint --------------------------------------------------------------------------
def _read_json(path: Path) -> dict:
    return json.loads(path.read_text())


def _resolve(anchor: Path, anchor_setting: str, target_setting: str) -> Path:
    """A directory recorded in the flags (maybe relative to where training ran): as given, else next to `anchor`,
    the directory `anchor_setting` named (e.g. the checkpoint root beside exp/)."""
    target = Path(target_setting)
    if target.is_absolute() or target.exists():
        return target
    anchor_parts, setting_parts = anchor.absolute().parts, Path(anchor_setting).parts
    if not Path(anchor_setting).is_absolute() and anchor_parts[-len(setting_parts):] == setting_parts:
        return Path(*anchor_parts[:-len(setting_parts)]) / target
    return target


def checkpoint_meta(checkpoint_dir: Path, step: int) -> dict:
    import orbax.checkpoint as ocp

    manager = ocp.CheckpointManager(checkpoint_dir.absolute())
    try:
        return manager.restore(step, args=ocp.args.Composite(meta=ocp.args.JsonRestore()))["meta"]
    finally:
        manager.close()


def checkpoint_steps(checkpoint_dir: Path) -> list[int]:
    return sorted(int(p.name) for p in checkpoint_dir.iterdir() if p.is_dir() and p.name.isdigit())


def locate_run(path: str | Path, run_label: str | None = None) -> RunRef:
    """A run dir (has flags.json) or a checkpoint dir (has step folders; `run_label` picks one of its runs)."""
    path = Path(path)
    if not path.is_dir():
        raise EvalError(f"{path} is not a directory; give a run dir (exp/<group>/<env>/<run>) or its checkpoint "
                        "dir (checkpoints/<group>/<env>/<name>).")
    if (path / "flags.json").exists():
        flags = _read_json(path / "flags.json")
        run, name = flags["run"], flags["run_name"]
        label = path.name[len(name) + 1:]
        if not path.name.startswith(f"{name}_") or label not in flags["runs"]:
            raise EvalError(f"{path} is not named <run name>_<label> with a label of {flags['runs']}; was it moved?")
        if run_label not in (None, label):
            raise EvalError(f"{path} is run {label}, not --run {run_label}; drop --run or give the checkpoint dir.")
        checkpoint_root = _resolve(path.parents[2], run["exp_dir"], run["checkpoint_dir"])
        checkpoint_dir = checkpoint_root / run["run_group"] / path.parent.name / name
        if not checkpoint_dir.is_dir() or not checkpoint_steps(checkpoint_dir):
            raise EvalError(f"No checkpoint for {path} in {checkpoint_dir}; pass the checkpoint dir instead "
                            f"(with --run {label}).")
        return RunRef(path, checkpoint_dir, label, flags["runs"].index(label), flags)
    steps = checkpoint_steps(path)
    if not steps:
        raise EvalError(f"{path} holds neither flags.json (a run dir) nor checkpoint steps (a checkpoint dir).")
    program = checkpoint_meta(path, steps[-1])["flags"]
    labels = program["runs"]
    if run_label is None and len(labels) == 1:
        run_label = labels[0]
    if run_label not in labels:
        raise EvalError(f"{path} holds runs {labels}; pick one with --run <label>.")
    run = program["run"]
    exp_root = _resolve(path.parents[2], run["checkpoint_dir"], run["exp_dir"])
    run_dir = exp_root / run["run_group"] / path.parent.name / f"{program['run_name']}_{run_label}"
    if not (run_dir / "flags.json").exists():
        raise EvalError(f"The run dir {run_dir} of {path} is missing; results are written there, so restore it "
                        "or run from the directory you trained in.")
    return locate_run(run_dir)


def choose_step(checkpoint_dir: Path, step: str | int) -> int:
    steps = checkpoint_steps(checkpoint_dir)
    if str(step) == "latest":
        return steps[-1]
    if not str(step).isdigit() or int(step) not in steps:
        raise EvalError(f"--step {step}: {checkpoint_dir} has checkpoints at steps {steps} (or use latest).")
    return int(step)


def ogbench_env_name(env_name: str) -> str:
    """OGBench's dataset-qualified name of our env (ogbench.make_env_and_datasets drops the dataset word)."""
    from envs.registry import parse

    spec, _ = parse(env_name)
    if spec.family not in OGBENCH_FAMILIES:
        raise EvalError(f"{env_name} has no ogbench counterpart; evaluate it with --sim mjx.")
    return env_name


# --- loading one run's policy --------------------------------------------------------------------------------------
def build_trainer(ref: RunRef, eval_episodes: int | None = None, eval_deterministic: bool | None = None):
    """The run's trainer, rebuilt from its flags; its evaluation uses the given episode count and action mode."""
    from mjx_o2o.agents import get_agent
    from mjx_o2o.agents.common import config_from_dict
    from mjx_o2o.data.datasets import load_for_env, stand_in_dataset
    from mjx_o2o.train.config import RunConfig
    from mjx_o2o.train.run import make_env
    from mjx_o2o.train.trainer import Trainer

    config = RunConfig(**{**ref.flags["run"], "seeds": tuple(ref.flags["run"]["seeds"])})
    config = dataclasses.replace(config, eval_episodes=eval_episodes or config.eval_episodes,
                                 eval_deterministic=(config.eval_deterministic if eval_deterministic is None
                                                     else eval_deterministic))
    agent = get_agent(config.agent)
    agent_config = config_from_dict(agent.Config, ref.flags["agent"])
    env = make_env(config, len(ref.flags["runs"]))
    size = dataset_size_of_state(ref)
    if size is not None:
        dataset = stand_in_dataset(env, size)
    else:
        dataset_path = ref.flags.get("dataset_path")
        dataset, _ = load_for_env(config.env_name, env, dataset_path if dataset_path and Path(dataset_path).exists()
                                  else config.dataset_path, generate_if_missing=False)
    return Trainer(config, agent, agent_config, env, dataset)


def dataset_size_of_state(ref: RunRef) -> int | None:
    """A dataset size that gives the run's checkpointed state its shapes, where known without the dataset: only a
    run that retained offline data (`--offline-data`) holds them in its online buffer, and its flags record the
    size; for any other run every size serves (1)."""
    if ref.flags["run"].get("offline_data", 0) == 0:
        return 1
    return ref.flags.get("dataset_transitions")


def load_agent_state(trainer, ref: RunRef, step: int):
    """This run's agent state at `step`, cut out of the checkpoint of its whole batched program."""
    from mjx_o2o.checkpoint import Checkpointer

    num_runs = len(ref.flags["runs"])
    like = jax.eval_shape(trainer.init_states, np.zeros(num_runs, np.int32))
    checkpointer = Checkpointer(ref.checkpoint_dir)
    try:
        states, _ = checkpointer.restore(like, step)
    finally:
        checkpointer.close()
    return jax.tree.map(lambda x: x[ref.index], states.agent)


# --- the two simulators --------------------------------------------------------------------------------------------
def evaluate_mjx(trainer, agent_state, seed: int, step: int) -> dict[str, float]:
    """The trainer's jitted evaluation with the key the run itself used at `step`, so it reproduces eval.csv."""
    key = jax.random.fold_in(jax.random.PRNGKey(seed), EVAL_KEY_OFFSET + step)
    batched = jax.tree.map(lambda x: x[None], agent_state)
    results = jax.device_get(trainer.evaluate(batched, key[None]))
    return {k.removeprefix("eval/"): float(v[0]) for k, v in results.items()}


def _use_cpu() -> None:
    """Pool initializer: workers roll out on the CPU whatever accelerator the parent holds."""
    jax.config.update("jax_platforms", "cpu")


def rollout_episodes(task: RolloutTask) -> list[dict[str, float]]:
    """Worker: roll `task.episode_ids` in ogbench's own env with the jitted policy; success is the final step's
    `info['success']`, as OGBench scores it."""
    import jax.numpy as jnp
    import ogbench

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
        episode_return, length, done = 0.0, 0, False
        while not done:
            action = act(agent_state, jnp.asarray(obs, jnp.float32), jax.random.fold_in(key, length))
            obs, reward, terminated, truncated, info = env.step(np.clip(np.asarray(action), -1, 1))
            episode_return, length = episode_return + float(reward), length + 1
            done = terminated or truncated or (task.max_steps is not None and length >= task.max_steps)
        episodes.append({"success": float(info["success"]), "episode_return": episode_return,
                         "episode_length": float(length)})
    env.close()
    return episodes


def evaluate_ogbench(env_name: str, agent: str, agent_state, observation_size: int, episodes: int, workers: int,
                     seed: int, deterministic: bool, max_steps: int | None = None) -> dict[str, float]:
    """`episodes` episodes over `workers` spawned processes (spawn: a forked JAX runtime is not safe)."""
    numpy_state = jax.device_get(agent_state)
    chunks = [tuple(ids) for ids in np.array_split(np.arange(episodes), min(workers, episodes)) if len(ids)]
    tasks = [RolloutTask(ogbench_env_name(env_name), agent, numpy_state, observation_size,
                         tuple(int(i) for i in ids), seed, deterministic, max_steps) for ids in chunks]
    with multiprocessing.get_context("spawn").Pool(len(tasks), initializer=_use_cpu) as pool:
        results = [episode for chunk in pool.map(rollout_episodes, tasks) for episode in chunk]
    return {"success_rate": float(np.mean([r["success"] for r in results])),
            "episode_return": float(np.mean([r["episode_return"] for r in results])),
            "episode_length": float(np.mean([r["episode_length"] for r in results])),
            "episodes": len(results)}


# --- the command -------------------------------------------------------------------------------------------------
def evaluate_run(path: str | Path | RunRef, sim: str = "mjx", episodes: int | None = None, workers: int | None = None,
                 step: str | int = "latest", deterministic: bool | None = None, run_label: str | None = None,
                 max_steps: int | None = None) -> dict:
    """Evaluate one run's checkpoint in `sim` and append the result row to its run dir's eval_ogbench.csv.

    `path` is a run or checkpoint dir, or a run `locate_run` has already found (the CLI reads its flags first)."""
    from mjx_o2o.logging import CsvLog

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
