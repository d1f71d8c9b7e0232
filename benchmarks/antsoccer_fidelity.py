"""Agreement of the MJX antsoccer port with OGBench's CPU env; writes antsoccer-fidelity.json (+ reference npz).

Measured on CPU: observations on matched states, reset-noise statistics, MJX-vs-CPU qpos drift under identical
uniform random actions for each model variant (walls / Newton iterations / line-search iterations), and, in
C MuJoCo alone, what the wall geometry changes (4 merged boxes, 4 planes) do to the trajectories. The reference
npz holds the CPU rollouts so `antsoccer_speed.py --reference` can measure drift on a GPU.

    python benchmarks/antsoccer_fidelity.py
"""

from __future__ import annotations

import argparse
import datetime
import json
import platform
import sys
from pathlib import Path

import jax
import mujoco
import numpy as np

from envs.locomotion.antsoccer import AntSoccerEnv

import antsoccer_reference


def c_mujoco_rollout(model: mujoco.MjModel, qpos, qvel, actions) -> np.ndarray:
    data = mujoco.MjData(model)
    data.qpos[:], data.qvel[:] = qpos, qvel
    mujoco.mj_forward(model, data)
    obs = []
    for action in actions:
        data.ctrl[:] = action
        mujoco.mj_step(model, data, AntSoccerEnv.num_substeps)
        obs.append(np.concatenate([data.qpos, data.qvel]))
    return np.stack(obs)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--num-states", type=int, default=8)
    parser.add_argument("--num-steps", type=int, default=50)
    parser.add_argument("--num-resets", type=int, default=500)
    parser.add_argument("--num-wall-states", type=int, default=40, help="C-only wall comparison (cheap)")
    parser.add_argument("--variants", default="planes/4/8,planes/100/50,boxes/4/8,planes/2/4")
    parser.add_argument("--out-dir", type=Path, default=Path(__file__).parent / "results")
    args = parser.parse_args()
    cpu_env = antsoccer_reference.make_cpu_env(1)
    results = {"date": datetime.datetime.now().isoformat(timespec="seconds"), "command": " ".join(sys.argv),
               "machine": platform.processor() or platform.machine(), "jax_backend": jax.default_backend(),
               "versions": {"jax": jax.__version__, "mujoco": mujoco.__version__}, "task": 1}
    out = args.out_dir / "antsoccer-fidelity.json"
    out.parent.mkdir(parents=True, exist_ok=True)

    def save():
        out.write_text(json.dumps(results, indent=1))

    default_env = AntSoccerEnv(1)
    results["observation_max_abs_gap"] = antsoccer_reference.observation_gap(default_env, cpu_env, 16, seed=0)
    stats = antsoccer_reference.reset_statistics(default_env, cpu_env, args.num_resets, seed=0)
    results["reset_statistics"] = {k: v for k, v in stats.items() if not k.endswith(("_min", "_max"))}
    save()

    qpos0, qvel0 = antsoccer_reference.cpu_resets(cpu_env, args.num_states, seed=1)
    actions = np.random.default_rng(1).uniform(-1, 1, (args.num_states, args.num_steps, 8))
    cpu = [antsoccer_reference.cpu_rollout(cpu_env, q, v, a) for q, v, a in zip(qpos0, qvel0, actions)]
    cpu_obs = np.stack([c["obs"] for c in cpu])
    np.savez(args.out_dir / "antsoccer-fidelity-reference.npz", qpos=qpos0, qvel=qvel0, actions=actions,
             obs=cpu_obs)
    steps = sorted({0, 4, 9, args.num_steps - 1})

    def summarise(obs):
        gap = np.abs(obs[..., :22] - cpu_obs[..., :22]).max(axis=-1)
        return {f"step{s + 1}": {"qpos_max_abs": float(gap[:, s].max()), "qpos_median_abs": float(np.median(gap[:, s]))}
                for s in steps}

    # Task 1 starts the ant within ~0.2 m of the east wall's reach, so many of these rollouts touch a wall.
    wall_qpos, wall_qvel = antsoccer_reference.cpu_resets(cpu_env, args.num_wall_states, seed=2)
    wall_actions = np.random.default_rng(2).uniform(-1, 1, (args.num_wall_states, args.num_steps, 8))
    wall_cpu = np.stack([antsoccer_reference.cpu_rollout(cpu_env, q, v, a)["obs"]
                         for q, v, a in zip(wall_qpos, wall_qvel, wall_actions)])
    results["c_mujoco_walls_vs_ogbench"] = {}
    for walls in ("boxes", "planes"):
        model = AntSoccerEnv(1, iterations=100, ls_iterations=50, walls=walls).mj_model
        obs = np.stack([c_mujoco_rollout(model, q, v, a) for q, v, a in zip(wall_qpos, wall_qvel, wall_actions)])
        gap = np.abs(obs[..., :22] - wall_cpu[..., :22]).max(axis=-1)
        differing = gap.max(axis=1) > 1e-6
        first = [int(np.argmax(g > 1e-6)) + 1 for g in gap[differing]]
        results["c_mujoco_walls_vs_ogbench"][walls] = {
            "rollouts_differing": f"{differing.sum()}/{len(differing)}", "first_differing_step": first,
            "qpos_max_abs_at_last_step": float(gap[:, -1].max()),
            "qpos_median_abs_at_last_step_of_differing": float(np.median(gap[differing, -1])) if differing.any() else 0.0,
            "qpos_max_abs_one_step_after_first_difference": max(
                (float(g[min(f, len(g) - 1)]) for g, f in zip(gap[differing], first)), default=0.0)}
    save()

    results["mjx_vs_ogbench_cpu"] = {}
    for variant in args.variants.split(","):
        walls, iterations, ls_iterations = variant.split("/")
        env = AntSoccerEnv(1, iterations=int(iterations), ls_iterations=int(ls_iterations), walls=walls)
        rollout = antsoccer_reference.make_mjx_rollout(env)
        ours = [rollout(q, v, a) for q, v, a in zip(qpos0, qvel0, actions)]
        agree = all(np.array_equal(o["reward"], c["reward"]) and np.array_equal(o["terminated"], c["terminated"])
                    for o, c in zip(ours, cpu))
        results["mjx_vs_ogbench_cpu"][variant] = {**summarise(np.stack([o["obs"] for o in ours])),
                                                  "reward_and_termination_agree": agree}
        print(variant, json.dumps(results["mjx_vs_ogbench_cpu"][variant]), flush=True)
        save()
    print("wrote", out)


if __name__ == "__main__":
    main()
