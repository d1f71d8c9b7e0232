"""The navigate collector in OGBench's own CPU arena: would its data there look like the data it makes in MJX?

The navigate dataset is collected in our MJX arena (Newton 4 / line search 8, walls as planes). This runs the
same collector (`envs.locomotion.navigate`: its rules, our experts, the action noise) for the same episode keys
in both sims: in MJX (`navigate.rollout_episodes`, one vmapped scan) and in the ogbench package's CPU env (its
`step`, frame skip and actuators; C MuJoCo, Newton 100 / 50) through
`antsoccer_reference.navigate_cpu_rollouts`. The episodes are paired (same start state, noise and goal keys)
until the physics parts them. Both get `navigate_statistics` (ball displacement, goals, touching the ball, time
in each mode), and the per-episode goals and ball displacement with their paired correlation.

    python benchmarks/navigate_transfer.py --episodes 16 \
        --out benchmarks/results/antsoccer-navigate-transfer-cpu.json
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
import numpy as np

import envs
from envs.locomotion import navigate
from envs.locomotion.antsoccer import BALL_XY
from mjx_o2o.experts import experts_dir, load_experts

from antsoccer_reference import make_cpu_env, navigate_cpu_rollouts


def per_episode(steps: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Goals reached and ball displacement (start to end, m) of each episode."""
    ball_xy = np.asarray(steps["qpos"])[..., BALL_XY]
    return {"goals": np.asarray(steps["success"], np.float64).sum(axis=1),
            "ball_displacement": np.linalg.norm(ball_xy[:, -1] - ball_xy[:, 0], axis=-1)}


def paired(mjx: dict[str, np.ndarray], cpu: dict[str, np.ndarray]) -> dict:
    """Per-episode values side by side and their correlation across episodes (None where one side is constant)."""
    result = {}
    for key in mjx:
        with np.errstate(invalid="ignore", divide="ignore"):
            correlation = float(np.corrcoef(mjx[key], cpu[key])[0, 1])
        result[key] = {"mjx": np.round(mjx[key], 3).tolist(), "ogbench_cpu": np.round(cpu[key], 3).tolist(),
                       "correlation": None if np.isnan(correlation) else round(correlation, 3)}
    return result


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=16)
    parser.add_argument("--steps", type=int, default=1001, help="steps per episode (OGBench's navigate: 1001)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path)
    args = parser.parse_args(argv)
    if args.out and args.out.exists():
        raise SystemExit(f"{args.out} exists; pick another --out (results are not overwritten).")
    env = envs.make("antsoccer-arena")
    experts = load_experts()
    apply_fns = tuple(experts[name][0] for name in ("walker", "dribbler"))
    params = tuple(experts[name][1] for name in ("walker", "dribbler"))
    rng = jax.random.PRNGKey(args.seed)
    started = time.perf_counter()
    mjx_steps = jax.device_get(navigate.rollout_episodes(env, apply_fns, params, rng, args.episodes, args.steps))
    mjx_s = time.perf_counter() - started
    started = time.perf_counter()
    cpu_steps = navigate_cpu_rollouts(env, make_cpu_env(1), apply_fns, params, rng, args.episodes, args.steps)
    cpu_s = time.perf_counter() - started
    result = {"date": datetime.date.today().isoformat(), "host": platform.node(), "jax": jax.__version__,
              "command": "python benchmarks/navigate_transfer.py " + " ".join(argv or sys.argv[1:]),
              "experts": str(experts_dir()), "episodes": args.episodes, "steps_per_episode": args.steps,
              "seed": args.seed, "mjx": navigate.navigate_statistics(mjx_steps),
              "ogbench_cpu": navigate.navigate_statistics(cpu_steps),
              "per_episode": paired(per_episode(mjx_steps), per_episode(cpu_steps)),
              "wall_s": {"mjx": round(mjx_s, 1), "ogbench_cpu": round(cpu_s, 1)}}
    print(json.dumps({k: result[k] for k in ("mjx", "ogbench_cpu", "wall_s")}, indent=1))
    if args.out:
        args.out.write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main()
