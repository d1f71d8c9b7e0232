"""MJX play episodes replayed open-loop in OGBench's C MuJoCo env; writes results/cube-data-replay-<scene>.json.

Separates the oracle from the physics: the MJX collector's episodes (initial state and actions) are replayed
action for action in the CPU env from the same initial state. Where MJX drops a grasp that C MuJoCo keeps,
the env's physics differs, not the oracle. Per episode: the target cube's peak height in both, and the
gripper's eight finger-linkage joints at the end of the grasp (C MuJoCo keeps left and right symmetric).

    python benchmarks/cube_data_replay.py --scene cube-double --episodes 2 --steps 60
"""

from __future__ import annotations

import argparse
import datetime
import json
import sys
from pathlib import Path

import jax
import numpy as np

import envs
from envs.manipspace import oracle

RESULTS = Path(__file__).resolve().parent / "results"
FINGER_JOINTS = slice(6, 14)


def replay_on_cpu(num_cubes: int, qpos0: np.ndarray, qvel0: np.ndarray, actions: np.ndarray) -> np.ndarray:
    """qpos before every action of an open-loop replay in OGBench's data-collection CPU env."""
    import gymnasium
    import ogbench.manipspace  # noqa: F401

    env = gymnasium.make({1: "cube-single-v0", 2: "cube-double-v0"}[num_cubes], terminate_at_goal=False,
                         mode="data_collection", max_episode_steps=len(actions) + 1)
    env.reset(seed=0)
    base = env.unwrapped
    base._data.ctrl[:] = 0.0  # as the MJX episode starts: held controls zero
    base.set_state(qpos0.astype(np.float64), qvel0.astype(np.float64))
    qpos = []
    for action in actions:
        qpos.append(base._data.qpos.copy())
        env.step(action)
    return np.array(qpos)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scene", default="cube-double")
    parser.add_argument("--episodes", type=int, default=2)
    parser.add_argument("--steps", type=int, default=60)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--overwrite", action="store_true")
    args = parser.parse_args()

    out = RESULTS / f"cube-data-replay-{args.scene}.json"
    if out.exists() and not args.overwrite:
        sys.exit(f"error: {out} exists; pass --overwrite to replace it.")
    env = envs.make(args.scene)
    data = oracle.collect_dataset(env, jax.random.PRNGKey(args.seed), args.episodes, args.steps, with_statistics=True)
    shaped = {k: v.reshape(args.episodes, args.steps, *v.shape[1:]) for k, v in data.items()}
    episodes = []
    for e in range(args.episodes):
        block = int(shaped["oracle/target_block"][e, 0])
        z = slice(14 + 7 * block + 2, 14 + 7 * block + 3)
        mjx_qpos = shaped["qpos"][e]
        cpu_qpos = replay_on_cpu(env.num_cubes, mjx_qpos[0], shaped["qvel"][e, 0], shaped["actions"][e])
        episodes.append({
            "target_block": block, "target_pos": shaped["oracle/target_pos"][e, 0].round(4).tolist(),
            "peak_height_mjx": float(mjx_qpos[:, z].max()), "peak_height_cpu": float(cpu_qpos[:, z].max()),
            "finger_joints_end_mjx": mjx_qpos[-1, FINGER_JOINTS].round(3).tolist(),
            "finger_joints_end_cpu": cpu_qpos[-1, FINGER_JOINTS].round(3).tolist()})
        print(json.dumps(episodes[-1]), flush=True)
    report = {"date": datetime.datetime.now().isoformat(timespec="seconds"), "command": " ".join(["python"] + sys.argv),
              "device": jax.devices()[0].device_kind, "scene": args.scene, "episodes": episodes}
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
