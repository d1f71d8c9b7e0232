"""Does an expert trained in our MJX arena still do its task in OGBench's CPU arena (C MuJoCo, Newton 100/50)?

The navigate dataset is only as good as its experts, and they were trained on MJX's cheaper solver (Newton 4 /
line search 8, walls as planes). This runs one expert deterministically from the same start states and goal
sequences in both: in MJX (`mjx_o2o.rollout.rollout`, the rollout `mjx-o2o experts train` evaluates with) and
in the ogbench package's own CPU env (its `step`, frame skip and actuators; only the task's goal/outcome logic is
ours, as it is in the navigate collector). Paired by episode: the start, the goal and the key for each next goal are the
same, so episodes differ only where the physics does.

    python benchmarks/antsoccer_expert_transfer.py --experts .gpu_carry/experts --task walker --episodes 16 \
        --out benchmarks/results/antsoccer-walker-transfer.json
"""

from __future__ import annotations

import argparse
import datetime
import json
import platform
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from envs.locomotion.expert_tasks import TASKS
from mjx_o2o.experts import act_deterministic, load_expert
from mjx_o2o.rollout import rollout

from antsoccer_reference import make_cpu_env


def mjx_episodes(task, agent, starts, length: int) -> dict[str, np.ndarray]:
    """Goals reached per episode (until the ant is unhealthy) in MJX, from the given reset states."""
    act = lambda obs, t: act_deterministic(agent, obs)
    _, episodes = jax.jit(lambda s: rollout(jax.vmap(task.step), act, s, length))(starts)
    return {"goals": np.asarray(episodes.goals), "fell": np.asarray(episodes.ended)}


def cpu_episodes(task, agent, starts, length: int) -> dict[str, np.ndarray]:
    """The same episodes in OGBench's CPU env: its physics step, our task's observation and outcome."""
    cpu_env = make_cpu_env(1)
    observe = jax.jit(lambda raw, goal: act_deterministic(agent, task.observe(raw, goal)))
    outcome = jax.jit(task.outcome)
    goals_reached, fell = [], []
    for i in range(starts.obs.shape[0]):
        qpos, qvel = np.asarray(starts.data.qpos[i], np.float64), np.asarray(starts.data.qvel[i], np.float64)
        goal, rng = starts.info["goal"][i], starts.info["rng"][i]
        cpu_env.set_state(qpos, qvel)
        goals, done = 0.0, False
        for _ in range(length):
            prev_qpos = jnp.asarray(cpu_env.data.qpos, jnp.float32)
            raw = jnp.asarray(np.concatenate([cpu_env.data.qpos, cpu_env.data.qvel]), jnp.float32)
            cpu_env.step(np.asarray(observe(raw, goal)))
            rng, goal_rng = jax.random.split(rng)
            _, success, goal, unhealthy = outcome(goal_rng, prev_qpos, jnp.asarray(cpu_env.data.qpos, jnp.float32),
                                                  goal)
            goals += float(success)
            if float(unhealthy):
                done = True
                break
        goals_reached.append(goals)
        fell.append(done)
    return {"goals": np.asarray(goals_reached), "fell": np.asarray(fell, np.float32)}


def summary(result: dict[str, np.ndarray]) -> dict:
    goals = result["goals"]
    return {"success_rate": float((goals > 0).mean()), "goals_per_episode": float(goals.mean()),
            "goals_std": float(goals.std()), "fell_rate": float(result["fell"].mean()),
            "goals_each": goals.tolist()}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--experts", type=Path, required=True,
                        help="directory holding <task>/expert.json and actor.npz")
    parser.add_argument("--task", choices=sorted(TASKS), default="walker")
    parser.add_argument("--episodes", type=int, default=16)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path)
    args = parser.parse_args(argv)
    stored = json.loads((args.experts / args.task / "expert.json").read_text())
    task = TASKS[args.task](iterations=stored["solver_iterations"], ls_iterations=stored["solver_ls_iterations"])
    agent = load_expert(args.experts, args.task)
    starts = jax.vmap(task.reset)(jax.random.split(jax.random.PRNGKey(args.seed), args.episodes))
    t = time.perf_counter()
    mjx = summary(mjx_episodes(task, agent, starts, task.episode_length))
    mjx_s = time.perf_counter() - t
    t = time.perf_counter()
    cpu = summary(cpu_episodes(task, agent, starts, task.episode_length))
    cpu_s = time.perf_counter() - t
    result = {"date": datetime.date.today().isoformat(), "host": platform.node(), "jax": jax.__version__,
              "command": "python benchmarks/antsoccer_expert_transfer.py " + " ".join(argv or sys.argv[1:]),
              "task": args.task, "episodes": args.episodes, "episode_length": task.episode_length,
              "expert": stored, "mjx": mjx, "ogbench_cpu": cpu, "wall_s": {"mjx": round(mjx_s, 1),
                                                                           "cpu": round(cpu_s, 1)}}
    print(json.dumps({k: result[k] for k in ("mjx", "ogbench_cpu", "wall_s")}, indent=1))
    if args.out:
        if args.out.exists():
            raise SystemExit(f"{args.out} exists; pick another --out (results are not overwritten).")
        args.out.write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main()
