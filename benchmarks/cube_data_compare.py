"""Cube play data of the two backends side by side; writes results/cube-data-compare.json.

Both backends run the same settings (scene, episodes, steps per episode): `mjx` is our JAX port of the
oracle in the MJX env (`envs.manipspace.oracle.collect_dataset`), `ogbench-cpu` the `ogbench` package's own
oracle in its CPU env (`collect_reference`, the reference). `--reference-episodes` adds a larger
ogbench-cpu sample (cheap on CPU) to show how much the small matched sample's statistics scatter.

Statistics, from the stored observations and the oracle's targets:
- action mean / std per dimension, and the fraction of clipped (|a| >= 0.999) entries;
- sub-tasks: how many start per episode, their length, and the completion rate (target cube within 4 cm of
  its target when the plan ends), with its binomial standard error;
- cube displacement per episode: path length and start-to-end distance, per cube;
- fraction of time grasping: right-pad contact observation >= 0.2 (10 N) with a cube centre within 3 cm of
  the pinch point.

    python benchmarks/cube_data_compare.py --episodes 4 --steps 250 --reference-episodes 50
"""

from __future__ import annotations

import argparse
import datetime
import json
import sys
import time
from pathlib import Path

import jax
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import envs  # noqa: E402
from envs.manipspace import oracle  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
XYZ_CENTER = np.array([0.425, 0.0, 0.0])
PINCH_OBS, CONTACT_OBS, CUBE_OBS, CUBE_OBS_STRIDE = slice(12, 15), 18, 19, 9
GRASP_CONTACT, GRASP_DISTANCE = 0.2, 0.03


def statistics(data: dict, num_cubes: int, num_episodes: int, steps: int) -> dict:
    """Dataset statistics of one backend's arrays (with the oracle's per-step info)."""
    obs = data["observations"].reshape(num_episodes, steps, -1)
    actions = data["actions"]
    pinch = obs[..., PINCH_OBS] / 10 + XYZ_CENTER
    cubes = np.stack([obs[..., CUBE_OBS + CUBE_OBS_STRIDE * i:CUBE_OBS + CUBE_OBS_STRIDE * i + 3] / 10 + XYZ_CENTER
                      for i in range(num_cubes)], axis=2)  # (episodes, steps, cubes, 3)
    near = np.linalg.norm(cubes - pinch[:, :, None], axis=-1).min(axis=-1) < GRASP_DISTANCE
    grasping = (obs[..., CONTACT_OBS] >= GRASP_CONTACT) & near
    path = np.linalg.norm(np.diff(cubes, axis=1), axis=-1).sum(axis=1)  # (episodes, cubes)
    net = np.linalg.norm(cubes[:, -1] - cubes[:, 0], axis=-1)
    done = data["oracle/subtask_done"].reshape(num_episodes, steps)
    success = data["oracle/subtask_success"].reshape(num_episodes, steps)[done]
    ends = [np.flatnonzero(row) for row in done]
    lengths = np.concatenate([np.diff(np.r_[-1, e]) for e in ends])
    stacked = data["oracle/target_pos"].reshape(num_episodes, steps, 3)[..., 2] > 0.03
    rate = float(success.mean()) if success.size else float("nan")
    return {
        "episodes": num_episodes, "steps_per_episode": steps,
        "action_mean": actions.mean(axis=0, dtype=np.float64).round(4).tolist(),
        "action_std": actions.std(axis=0, dtype=np.float64).round(4).tolist(),
        "action_clipped_fraction": (np.abs(actions) >= 0.999).mean(axis=0).round(4).tolist(),
        "subtasks_completed_per_episode": float(done.sum() / num_episodes),
        "subtask_length_mean": float(lengths.mean()) if lengths.size else float("nan"),
        "subtask_completion_rate": rate,
        "subtask_completion_stderr": float(np.sqrt(rate * (1 - rate) / max(1, success.size))),
        "stack_target_fraction": float(stacked.mean()),
        "cube_path_length_per_episode": float(path.mean()), "cube_path_length_std": float(path.std()),
        "cube_net_displacement_per_episode": float(net.mean()), "cube_net_displacement_std": float(net.std()),
        "grasping_fraction": float(grasping.mean()),
        "grasping_fraction_episode_std": float(grasping.mean(axis=1).std()),
    }


def run_mjx(scene: str, episodes: int, steps: int, seed: int) -> tuple[dict, float]:
    env = envs.make(scene)
    started = time.time()
    data = oracle.collect_dataset(env, jax.random.PRNGKey(seed), episodes, steps, with_oracle_info=True)
    return data, time.time() - started


def run_reference(num_cubes: int, episodes: int, steps: int, seed: int) -> tuple[dict, float]:
    started = time.time()
    data = oracle.collect_reference(num_cubes, [(seed, i) for i in range(episodes)], steps, with_oracle_info=True)
    return data, time.time() - started


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenes", default="cube-single,cube-double")
    parser.add_argument("--episodes", type=int, default=4)
    parser.add_argument("--steps", type=int, default=250)
    parser.add_argument("--reference-episodes", type=int, default=50,
                        help="episodes of the larger ogbench-cpu sample (0: none)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default=str(RESULTS / "cube-data-compare.json"))
    parser.add_argument("--overwrite", action="store_true")
    args = parser.parse_args()

    out = Path(args.out)
    if out.exists() and not args.overwrite:
        sys.exit(f"error: {out} exists; pass --overwrite to replace it or --out another file.")
    report = {"date": datetime.datetime.now().isoformat(timespec="seconds"),
              "command": " ".join(["python"] + sys.argv), "device": jax.devices()[0].device_kind,
              "jax": jax.__version__, "scenes": {}}
    for scene in args.scenes.split(","):
        num_cubes = envs.make(scene).num_cubes
        entry = report["scenes"][scene] = {}
        runs = [("ogbench-cpu", lambda: run_reference(num_cubes, args.episodes, args.steps, args.seed)),
                ("mjx", lambda: run_mjx(scene, args.episodes, args.steps, args.seed))]
        if args.reference_episodes:
            runs.append(("ogbench-cpu-large", lambda: run_reference(num_cubes, args.reference_episodes, args.steps,
                                                                    args.seed + 1)))
        for name, run in runs:
            data, seconds = run()
            episodes = len(data["terminals"]) // args.steps
            entry[name] = {**statistics(data, num_cubes, episodes, args.steps), "wall_s": round(seconds, 1)}
            print(scene, name, json.dumps(entry[name]), flush=True)
            out.parent.mkdir(parents=True, exist_ok=True)
            out.write_text(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
