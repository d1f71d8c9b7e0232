"""On-device SAC for antsoccer's two experts (walker, dribbler), the policies behind the navigate dataset.

Brax's SAC/PPO trainers call `jax.device_put_replicated`, which JAX removed, so this is a compact trainer of our
own: `num_envs` auto-resetting MJX envs and the SAC updates run together in one jitted `lax.scan` per chunk,
with the replay buffer on the device. The agent is `agents.sacbc` with BC weight 0 and the min of two critics
(OGBench's experts: SAC, 2 critics, min-Q, target entropy −|A|/2), i.e. SAC without the entropy term in the
backup. Each chunk is a row of the learning curve (`curve.csv`).

Output directory `<out>/<task>/`: `expert.json` (config), `curve.csv`, `summary.json` (written at every stop,
with the deterministic policy's evaluation), `policy/` (Orbax: the agent state, what `load_experts` and the
navigate collector read), `actor.npz` (the acting network alone, ~0.3 MB: small enough to keep in git, so a
dataset can be collected in another session than the one that trained its experts) and `run/` (Orbax: the
whole training state with replay buffer, for `--resume`, so a long training can span several time-limited calls).
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import os
import time
import zipfile
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct, traverse_util
from tqdm.auto import tqdm

from envs.base import State, wrap_for_eval, wrap_for_training
from envs.locomotion.expert_tasks import ACTION_SIZE, TASKS, make_task
from mjx_o2o.agents import sacbc
from mjx_o2o.agents.common import AgentState
from mjx_o2o.checkpoint import CheckpointError, Checkpointer
from mjx_o2o.data import buffer as replay

EXPERTS_ENV_VAR = "MJX_O2O_EXPERTS"
DEFAULT_EXPERTS_DIR = "checkpoints/experts"
ACTOR_FILE = "actor.npz"
UPDATE_COLUMNS = ("critic/loss", "critic/q_mean", "actor/entropy", "entropy/coef")
# goals_per_1k_steps counts every goal reached in the chunk: with all envs started together, whole chunks can
# pass without an episode ending, and the per-episode columns are then empty (0 over 0 episodes).
CURVE_COLUMNS = ("env_steps", "updates", "wall_s", "env_steps_per_s", "reward_per_step", "goals_per_1k_steps",
                 "episodes", "success_rate", "goals_per_episode") + UPDATE_COLUMNS


@dataclasses.dataclass(frozen=True)
class ExpertConfig:
    """One expert training. Env steps count transitions over all envs; one iteration steps every env once."""

    task: str
    total_steps: int = 5_000_000
    num_envs: int = 1024
    steps_per_chunk: int = 102_400  # env steps per jitted call = one curve row
    random_steps: int = 100_000  # uniform random actions, no updates, until this many env steps (SAC seed steps)
    updates_per_iteration: int = 32  # gradient steps per iteration (per num_envs transitions)
    buffer_capacity: int = 1_000_000
    hidden_dims: tuple[int, ...] = (256, 256)
    batch_size: int = 1024
    lr: float = 3e-4
    discount: float = 0.99
    save_interval: int = 1_000_000  # env steps between checkpoints (and always at the end)
    eval_episodes: int = 256  # deterministic episodes after training; 0 skips
    seed: int = 0
    solver_iterations: int = 4  # the arena's Newton caps (AntSoccerEnv's defaults)
    solver_ls_iterations: int = 8

    def __post_init__(self):
        if self.task not in TASKS:
            raise ValueError(f"unknown expert task {self.task!r}; use --task {' or '.join(TASKS)}.")
        if self.num_envs < 1 or self.steps_per_chunk % self.num_envs:
            raise ValueError(f"--steps-per-chunk ({self.steps_per_chunk}) must be a positive multiple of "
                             f"--num-envs ({self.num_envs}).")
        if self.buffer_capacity < self.num_envs or self.total_steps < 1:
            raise ValueError("--steps must be >= 1 and the buffer capacity >= --num-envs.")

    @property
    def iterations_per_chunk(self) -> int:
        return self.steps_per_chunk // self.num_envs


def sac_config(config: ExpertConfig) -> sacbc.Config:
    """SAC as `sacbc` with BC weight 0: min of 2 critics, target entropy −|A|/2 (OGBench's expert SAC)."""
    return sacbc.Config(hidden_dims=tuple(config.hidden_dims), lr=config.lr, batch_size=config.batch_size,
                        discount=config.discount, tau=0.005, alpha=0.0, num_critics=2, q_agg="min",
                        target_entropy_scale=0.5, init_entropy_coef=1.0, actor_layer_norm=False)


@struct.dataclass
class ExpertRun:
    agent: AgentState
    buffer: replay.ReplayBuffer
    env_state: State  # the num_envs training envs
    rng: jax.Array
    env_steps: jax.Array


class ExpertTrainer:
    """Compiles the training chunk for one config; `init` → `chunk` (repeat) → `evaluate`."""

    def __init__(self, config: ExpertConfig):
        self.config = config
        self.task = make_task(config.task, iterations=config.solver_iterations,
                              ls_iterations=config.solver_ls_iterations)
        self.train_env = wrap_for_training(self.task)
        self.sac = sac_config(config)
        self.chunk = jax.jit(self._chunk)
        self.evaluate = jax.jit(self._evaluate, static_argnums=2)

    def init(self) -> ExpertRun:
        agent_rng, env_rng, rng = jax.random.split(jax.random.PRNGKey(self.config.seed), 3)

        def build():
            return ExpertRun(
                agent=sacbc.init(agent_rng, self.task.observation_size, self.task.action_size, self.sac),
                buffer=replay.empty(self.task.observation_size, self.task.action_size, self.config.buffer_capacity),
                env_state=self.train_env.reset(jax.random.split(env_rng, self.config.num_envs)), rng=rng,
                env_steps=jnp.zeros((), jnp.int32))

        return jax.jit(build)()

    def _updates(self, agent: AgentState, buffer: replay.ReplayBuffer, rng: jax.Array):
        def update_step(agent, key):
            batch_rng, step_rng = jax.random.split(key)
            return sacbc.update(agent, replay.sample(buffer, batch_rng, self.sac.batch_size), step_rng)

        agent, metrics = jax.lax.scan(update_step, agent, jax.random.split(rng, self.config.updates_per_iteration))
        return agent, jax.tree.map(lambda m: m.mean(), metrics)

    def _iteration(self, run: ExpertRun, _):
        """Step every env once (random actions during the seed steps), store the transitions, then update."""
        rng, act_rng, random_rng, update_rng = jax.random.split(run.rng, 4)
        ready = run.env_steps >= self.config.random_steps
        policy_actions = sacbc.act(run.agent, run.env_state.obs, act_rng)
        random_actions = jax.random.uniform(random_rng, policy_actions.shape, minval=-1.0, maxval=1.0)
        actions = jnp.where(ready, policy_actions, random_actions)
        next_state = self.train_env.step(run.env_state, actions)
        buffer = replay.insert(run.buffer, replay.step_transitions(run.env_state, actions, next_state))
        update_shapes = jax.eval_shape(self._updates, run.agent, buffer, update_rng)[1]
        skip = lambda agent, *_: (agent, jax.tree.map(lambda s: jnp.zeros(s.shape, s.dtype), update_shapes))
        agent, update_metrics = jax.lax.cond(ready, self._updates, skip, run.agent, buffer, update_rng)
        done = next_state.done
        goals = next_state.info["episode_metrics"]["success"]
        metrics = {"reward": next_state.reward.mean(), "goal_events": next_state.metrics["success"].sum(),
                   "episodes": done.sum(),
                   "successes": (done * (goals > 0)).sum(), "goals": (done * goals).sum(),
                   "updated": ready.astype(jnp.float32), **update_metrics}
        run = run.replace(agent=agent, buffer=buffer, env_state=next_state, rng=rng,
                          env_steps=run.env_steps + self.config.num_envs)
        return run, metrics

    def _chunk(self, run: ExpertRun):
        return jax.lax.scan(self._iteration, run, None, length=self.config.iterations_per_chunk)

    def _evaluate(self, agent: AgentState, rng: jax.Array, episodes: int) -> dict[str, jax.Array]:
        """`episodes` deterministic episodes in parallel, each to its end; success = at least one goal reached."""
        env = wrap_for_eval(self.task)
        _, _, goals = count_goals(env.step, agent, env.reset(jax.random.split(rng, episodes)),
                                  self.task.episode_length)
        return {"success_rate": (goals > 0).mean(), "goals_per_episode": goals.mean()}


def count_goals(step, agent: AgentState, state: State, length: int) -> tuple[State, jax.Array, jax.Array]:
    """Run the expert deterministically for `length` steps of the batched `step` from `state`: the last state,
    and per episode whether it ended (the ant fell) and the goals reached until then (each success draws a new
    goal). Shared by the training's evaluation and the MJX side of the OGBench transfer check."""

    def body(carry, _):
        state, finished, goals = carry
        state = step(state, act_deterministic(agent, state.obs))
        goals = goals + (1.0 - finished) * state.metrics["success"]
        return (state, jnp.maximum(finished, state.done), goals), None

    batch = state.obs.shape[0]
    return jax.lax.scan(body, (state, jnp.zeros(batch), jnp.zeros(batch)), None, length=length)[0]


def _curve_row(metrics: dict, env_steps: int, updates: int, wall_s: float, steps: int) -> dict:
    """One CSV row from a chunk's per-iteration metrics: counts summed, losses averaged over updating iterations."""
    m = {k: np.asarray(v, np.float64) for k, v in metrics.items()}
    episodes, updated = m["episodes"].sum(), m["updated"].sum()
    over_updates = lambda key: float((m[key] * m["updated"]).sum() / max(updated, 1.0))
    return {"env_steps": env_steps, "updates": updates, "wall_s": round(wall_s, 3),
            "env_steps_per_s": round(steps / max(wall_s, 1e-9), 1), "reward_per_step": float(m["reward"].mean()),
            "goals_per_1k_steps": float(1000.0 * m["goal_events"].sum() / steps), "episodes": int(episodes),
            "success_rate": float(m["successes"].sum() / max(episodes, 1.0)),
            "goals_per_episode": float(m["goals"].sum() / max(episodes, 1.0)),
            **{key: over_updates(key) for key in UPDATE_COLUMNS}}


def _save(task_dir: Path, run: ExpertRun, config: ExpertConfig, obs_size: int, action_size: int) -> None:
    step = int(run.env_steps)
    meta = {"env_steps": step, "config": dataclasses.asdict(config), "obs_size": obs_size,
            "action_size": action_size}
    for name, tree in (("run", run), ("policy", run.agent)):
        checkpointer = Checkpointer(task_dir / name, max_to_keep=1)
        checkpointer.save(step, tree, meta)
        checkpointer.close()
    actor = traverse_util.flatten_dict(jax.device_get(run.agent.params["actor"]), sep="/")
    tmp = task_dir / f".actor.{os.getpid()}.tmp.npz"
    np.savez(tmp, **actor)
    tmp.replace(task_dir / ACTOR_FILE)


def train_expert(config: ExpertConfig, out_dir: str | Path, resume: bool = False, overwrite: bool = False,
                 time_limit_s: float | None = None, progress: bool = True) -> dict:
    """Train (or, with `resume`, continue to `config.total_steps`) one expert in `<out_dir>/<task>/`.

    On resume every setting but `total_steps` comes from the stored `expert.json`. `time_limit_s` stops before
    a chunk that would cross it at the last one's pace, with a checkpoint, so a later `resume` call goes on.
    Returns a summary dict.
    """
    task_dir = Path(out_dir) / config.task
    config_path = task_dir / "expert.json"
    if resume:
        if not config_path.exists():
            raise CheckpointError(f"nothing to resume in {task_dir}; drop --resume to start a new training.")
        stored = json.loads(config_path.read_text())
        config = ExpertConfig(**{**stored, "hidden_dims": tuple(stored["hidden_dims"]),
                                 "total_steps": config.total_steps})
        finished = _finished_summary(task_dir, config.total_steps)
        if finished is not None:
            return finished
        if not _has_checkpoint(task_dir / "run"):
            raise CheckpointError(f"nothing to resume in {task_dir}: its training stopped before its first "
                                  "checkpoint; drop --resume to start it again.")
    elif config_path.exists() and not overwrite and _has_checkpoint(task_dir / "run"):
        raise FileExistsError(f"{task_dir} already holds an expert; pass --resume to continue it, --overwrite to "
                              "replace it, or another --out.")
    task_dir.mkdir(parents=True, exist_ok=True)
    config_path.write_text(json.dumps(dataclasses.asdict(config), indent=2))
    trainer = ExpertTrainer(config)
    obs_size, action_size = trainer.task.observation_size, trainer.task.action_size
    run = trainer.init()
    curve_path = task_dir / "curve.csv"
    if resume:
        checkpointer = Checkpointer(task_dir / "run")
        run, _ = checkpointer.restore(run)
        checkpointer.close()
    elif curve_path.exists():
        curve_path.unlink()

    start_time, last_save = time.monotonic(), int(run.env_steps)
    num_chunks = max(0, math.ceil((config.total_steps - int(run.env_steps)) / config.steps_per_chunk))
    with tqdm(total=config.total_steps, initial=int(run.env_steps), desc=f"{config.task} SAC", unit="step",
              disable=not progress) as bar, open(curve_path, "a", newline="") as curve_file:
        writer = csv.DictWriter(curve_file, fieldnames=CURVE_COLUMNS)
        if curve_file.tell() == 0:
            writer.writeheader()
        for _ in range(num_chunks):
            chunk_start = time.monotonic()
            run, metrics = trainer.chunk(run)
            env_steps = int(run.env_steps)  # blocks until the chunk is done
            row = _curve_row(jax.device_get(metrics), env_steps, int(run.agent.step),
                             time.monotonic() - chunk_start, config.steps_per_chunk)
            writer.writerow(row)
            curve_file.flush()
            bar.update(config.steps_per_chunk)
            bar.set_postfix(success=f"{row['success_rate']:.2f}", reward=f"{row['reward_per_step']:.2f}")
            now = time.monotonic()  # stop where one more chunk at this one's pace would pass the limit
            ahead = now - chunk_start
            out_of_time = time_limit_s is not None and now - start_time + ahead > time_limit_s
            if env_steps - last_save >= config.save_interval or out_of_time:
                _save(task_dir, run, config, obs_size, action_size)
                last_save = env_steps
            if out_of_time:
                break
    if int(run.env_steps) != last_save:
        _save(task_dir, run, config, obs_size, action_size)
    summary = {"task": config.task, "env_steps": int(run.env_steps), "updates": int(run.agent.step),
               "finished": int(run.env_steps) >= config.total_steps, "dir": str(task_dir)}
    if config.eval_episodes > 0:  # also on a time-limited stop: a call that cannot resume still learns its score
        result = trainer.evaluate(run.agent, jax.random.PRNGKey(config.seed + 1), config.eval_episodes)
        summary.update({k: float(v) for k, v in result.items()}, eval_episodes=config.eval_episodes)
    (task_dir / "summary.json").write_text(json.dumps(summary, indent=2))
    return summary


def _has_checkpoint(directory: Path) -> bool:
    """Whether a training got as far as its first save: a start that failed before it (say, a missing package)
    leaves only expert.json, which holds nothing to keep, so starting again need not ask for --overwrite."""
    if not directory.is_dir():
        return False
    checkpointer = Checkpointer(directory)
    step = checkpointer.latest_step()
    checkpointer.close()
    return step is not None


def _finished_summary(task_dir: Path, total_steps: int) -> dict | None:
    """The stored summary of an expert already trained to `total_steps` (and evaluated, where it asked for
    episodes): resuming it has nothing to do, so it should not compile the trainer and evaluate again."""
    path = task_dir / "summary.json"
    if not path.exists():
        return None
    summary = json.loads(path.read_text())
    # a time-limited stop wrote it with finished = false; a --steps it already reached finishes it
    return {**summary, "finished": True} if summary.get("env_steps", 0) >= total_steps else None


def act_deterministic(agent: AgentState, obs: jax.Array) -> jax.Array:
    """The expert's action tanh(mean) (OGBench's collector samples its experts at temperature 0)."""
    return sacbc.act(agent, obs, None, deterministic=True)


def experts_dir(directory: str | Path | None = None) -> Path:
    """`directory`, else $MJX_O2O_EXPERTS, else checkpoints/experts."""
    return Path(directory or os.environ.get(EXPERTS_ENV_VAR) or DEFAULT_EXPERTS_DIR)


def load_expert(directory: str | Path | None, task: str) -> AgentState:
    """The trained `task` expert's agent state under `directory` (see `experts_dir`): from its `policy/`
    checkpoint, or, where only `expert.json` and `actor.npz` were kept, an acting-only state (`_load_actor`)."""
    root = experts_dir(directory)
    task_dir = root / task
    fix = (f"train it with `mjx-o2o experts train --task {task} --out {root}` (or set ${EXPERTS_ENV_VAR} to "
           "the directory holding walker/ and dribbler/).")
    has_policy = (task_dir / "policy").is_dir()
    if not (task_dir / "expert.json").exists() or not (has_policy or (task_dir / ACTOR_FILE).exists()):
        raise CheckpointError(f"no {task} expert in {task_dir}; {fix}")
    stored = json.loads((task_dir / "expert.json").read_text())
    config = ExpertConfig(**{**stored, "hidden_dims": tuple(stored["hidden_dims"])})
    like = sacbc.init(jax.random.PRNGKey(0), TASKS[task].observation_size_, ACTION_SIZE, sac_config(config))
    if not has_policy:
        return like.replace(params={**like.params, "actor": _load_actor(task_dir / ACTOR_FILE, like.params["actor"])})
    checkpointer = Checkpointer(task_dir / "policy")
    if checkpointer.latest_step() is None:
        raise CheckpointError(f"no {task} expert checkpoint in {task_dir / 'policy'}; {fix}")
    agent, _ = checkpointer.restore(like)
    checkpointer.close()
    return agent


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
