"""Fidelity of the MJX cube envs against OGBench's CPU envs; writes benchmarks/results/cube-fidelity.json.

Three measurements per scene (cube-single task 1, cube-double task 1):
1. observation agreement on many reachable states (OGBench's oracle playing), plus reward/success equality;
2. drift: from the same states, the same 50 oracle actions (recorded in the CPU env) applied open loop in both;
3. OGBench's own `CubePlanOracle`, driven with our observations, doing pick-and-place sub-tasks in our env,
   against the same oracle in the CPU env. Each env draws its own reset states, or with `--paired` our env is
   reset to the CPU env's reset state of each episode, so both run the same starts, sub-tasks and oracle noise.
`--impl warp` measures our env on MJX's MuJoCo Warp backend (needs warp-lang; on a CPU it runs slowly).
`--write-reference PATH` instead stores CPU start states, actions and observations (npz) so that
benchmarks/cube_speed.py can measure solver variants' drift on a machine without ogbench.

    python benchmarks/cube_fidelity.py [--states 256] [--drift 32] [--episodes 50] [--paired]
"""

from __future__ import annotations

import argparse
import datetime
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np

from envs.manipspace.cube_env import CubeEnv
from envs.registry import physics_options

import cube_reference

HORIZON = 50


def oracle_segments(cpu_env, num: int, seed: int) -> dict[str, np.ndarray]:
    """`num` CPU states mid-play and the next HORIZON oracle actions and CPU observations from each."""
    from ogbench.manipspace.oracles.plan.cube_plan import CubePlanOracle

    env = cpu_env.unwrapped
    rng = np.random.default_rng(seed)
    out = {k: [] for k in ("qpos", "qvel", "actions", "obs")}
    episode = 0
    while len(out["qpos"]) < num:
        ob, info = cpu_env.reset(seed=int(seed * 1000 + episode))
        episode += 1
        start = int(rng.integers(0, 30))
        actions, observations = [], []
        block = int(rng.integers(env._num_cubes))
        goal = np.append(rng.uniform(*env._target_sampling_bounds), 0.02)
        info = cube_reference.oracle_info(env, info, block, goal, rng.uniform(0, 2 * np.pi))
        oracle = CubePlanOracle(env=cpu_env, segment_dt=0.4, noise=0.1, noise_smoothing=0.5)
        oracle.reset(ob, info)
        for t in range(start + HORIZON):
            if t == start:
                qpos, qvel = env._data.qpos.copy(), env._data.qvel.copy()
            action = oracle.select_action(ob, info)
            ob, _, _, _, step_info = env.step(action)
            info = {**info, **step_info}
            if t >= start:
                actions.append(action)
                observations.append(ob)
        out["qpos"].append(qpos)
        out["qvel"].append(qvel)
        out["actions"].append(np.stack(actions))
        out["obs"].append(np.stack(observations))
    return {k: np.stack(v) for k, v in out.items()}


def oracle_outcomes(step_fn, reset_fn, num_cubes: int, episodes: int, seed: int, cpu_env) -> list[bool]:
    """Per episode, whether the oracle completes its pick-and-place sub-task: cube within 4 cm of target.

    `reset_fn(episode) -> obs`, `step_fn(action) -> obs`: either env. The oracle sees only what our
    observation holds (rebuilt into its info dict), so both envs drive it the same way.
    """
    from ogbench.manipspace.oracles.plan.cube_plan import CubePlanOracle

    rng = np.random.default_rng(seed)
    successes = []
    for episode in range(episodes):
        obs = reset_fn(episode)
        block = int(rng.integers(num_cubes))
        goal = np.append(rng.uniform([0.3, -0.3], [0.55, 0.3]), 0.02)
        time_s = 0.0
        info = cube_reference.oracle_info(None, cube_reference.info_from_observation(obs, num_cubes, time_s),
                                          block, goal, rng.uniform(0, 2 * np.pi))
        np.random.seed(seed * 1000 + episode)  # the oracle's own noise, identical for both envs
        oracle = CubePlanOracle(env=cpu_env, segment_dt=0.4, noise=0.1, noise_smoothing=0.5)
        oracle.reset(obs, info)
        while not oracle.done:
            obs = step_fn(oracle.select_action(obs, info))
            time_s += 0.05
            info.update(cube_reference.info_from_observation(obs, num_cubes, time_s))
        cube = cube_reference.info_from_observation(obs, num_cubes, time_s)[f"privileged/block_{block}_pos"]
        successes.append(bool(np.linalg.norm(cube - goal) <= 0.04))
    return successes


PARTS = ("observation", "drift", "oracle")


def measure(num_cubes: int, args) -> dict:
    import jax
    import jax.numpy as jnp

    scene = {1: "cube-single", 2: "cube-double"}[num_cubes]
    env = CubeEnv(num_cubes, 1, **physics_options(scene, args.impl, max(args.states, args.drift, 1)))
    cpu = cube_reference.ogbench_env(num_cubes, 1)
    jitted = cube_reference.JittedEnv(env)
    result = {}

    if "observation" in args.parts:
        qpos, qvel, ctrl = cube_reference.play_states(cpu, args.states, seed=1)
        started = time.time()
        errors = cube_reference.observation_errors(jitted, cpu, qpos, qvel, ctrl)
        per_dim = errors["obs_error"]
        result["observation"] = {
            "num_states": len(qpos), "max_abs_error": float(per_dim.max()),
            "max_abs_error_without_contact_dim": float(np.delete(per_dim, 18, axis=1).max()),
            "contact_dim_max_abs_error": float(per_dim[:, 18].max()),
            "fraction_states_all_dims_within_1e-4": float((per_dim.max(1) <= 1e-4).mean()),
            "reward_equal_fraction": float(errors["reward_equal"].mean()),
            "success_equal_fraction": float(errors["success_equal"].mean()),
            "seconds": time.time() - started}
        print(num_cubes, result["observation"], flush=True)

    if "drift" in args.parts:
        segments = oracle_segments(cpu, args.drift, seed=2)
        state = jitted.batch_reset_to(jax.random.split(jax.random.PRNGKey(0), args.drift),
                                      jnp.asarray(segments["qpos"], jnp.float32),
                                      jnp.asarray(segments["qvel"], jnp.float32))
        ours = []
        for t in range(HORIZON):
            state = jitted.batch_step(state, jnp.asarray(segments["actions"][:, t], jnp.float32))
            ours.append(np.asarray(state.obs))
        ours = np.stack(ours, 1)
        result["drift"] = drift_summary(ours, segments["obs"], num_cubes)
        print(num_cubes, "drift at 10/50:", result["drift"]["pinch_mean_m"][9], result["drift"]["cube_mean_m"][49],
              flush=True)

    if "oracle" in args.parts:
        start_errors = []

        def mjx_reset(episode):
            nonlocal mjx_state
            if args.paired:
                cpu_obs, *cpu_state = cube_reference.cpu_reset_state(cpu, episode)
                mjx_state = jitted.reset_to(jax.random.PRNGKey(episode), *cpu_state)
                start_errors.append(np.abs(np.asarray(mjx_state.obs, np.float64) - cpu_obs))
            else:
                mjx_state = jitted.reset(jax.random.PRNGKey(episode))
            return np.asarray(mjx_state.obs, np.float64)

        def mjx_step(action):
            nonlocal mjx_state
            mjx_state = jitted.step(mjx_state, jnp.asarray(action, jnp.float32))
            return np.asarray(mjx_state.obs, np.float64)

        mjx_state = None
        cpu_reset = lambda episode: cpu.reset(seed=episode)[0]
        cpu_step = lambda action: cpu.unwrapped.step(action)[0]
        ours = oracle_outcomes(mjx_step, mjx_reset, num_cubes, args.episodes, 3, cpu)
        theirs = oracle_outcomes(cpu_step, cpu_reset, num_cubes, args.episodes, 3, cpu)
        oracle = {"episodes": args.episodes, "mode": "paired" if args.paired else "independent",
                  "mjx": float(np.mean(ours)), "cpu": float(np.mean(theirs)), "mjx_per_episode": ours,
                  "cpu_per_episode": theirs}
        if args.paired:
            pairs = list(zip(ours, theirs))
            oracle["paired_counts"] = {"both": pairs.count((True, True)), "only_mjx": pairs.count((True, False)),
                                       "only_cpu": pairs.count((False, True)), "neither": pairs.count((False, False))}
            errors = np.stack(start_errors)
            oracle["start_obs_max_abs_error_without_contact_dim"] = float(np.delete(errors, 18, axis=1).max())
            oracle["start_obs_contact_dim_max_abs_error"] = float(errors[:, 18].max())
        result["oracle_subtask_success"] = oracle
        print(num_cubes, oracle, flush=True)
    return result


def drift_summary(ours: np.ndarray, theirs: np.ndarray, num_cubes: int) -> dict:
    """Per-step mean and 90th percentile of pinch and cube position gaps (metres) and arm joint gaps (rad)."""
    pinch = np.linalg.norm(ours[..., 12:15] - theirs[..., 12:15], axis=-1) / 10.0
    cube = np.stack([np.linalg.norm(ours[..., 19 + 9 * c:22 + 9 * c] - theirs[..., 19 + 9 * c:22 + 9 * c], axis=-1)
                     for c in range(num_cubes)], -1).max(-1) / 10.0
    joint = np.abs(ours[..., :6] - theirs[..., :6]).max(-1)
    summary = {"num_segments": int(ours.shape[0])}
    for name, gap in (("pinch", pinch), ("cube", cube), ("joint", joint)):
        unit = "rad" if name == "joint" else "m"
        summary[f"{name}_mean_{unit}"] = gap.mean(0).round(6).tolist()
        summary[f"{name}_p90_{unit}"] = np.percentile(gap, 90, axis=0).round(6).tolist()
    return summary


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--states", type=int, default=256)
    parser.add_argument("--drift", type=int, default=32)
    parser.add_argument("--episodes", type=int, default=50)
    parser.add_argument("--scenes", default="1,2", help="comma-separated cube counts")
    parser.add_argument("--write-reference", type=Path, help="store CPU oracle segments (npz) and exit")
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "cube-fidelity.json")
    parser.add_argument("--parts", default=",".join(PARTS), help=f"which of {','.join(PARTS)} to measure")
    parser.add_argument("--impl", choices=("jax", "warp"), default="jax", help="our env's MJX physics backend")
    parser.add_argument("--paired", action="store_true",
                        help="oracle part: reset our env to the CPU env's reset state of each episode")
    args = parser.parse_args()
    args.parts = args.parts.split(",")
    if not args.parts or set(args.parts) - set(PARTS):
        parser.error(f"--parts {','.join(args.parts)}: give some of {','.join(PARTS)}.")
    scenes = [int(s) for s in args.scenes.split(",")]
    if args.write_reference:
        arrays = {}
        for num_cubes in scenes:
            for key, value in oracle_segments(cube_reference.ogbench_env(num_cubes, 1), args.drift, seed=2).items():
                arrays[f"cube{num_cubes}_{key}"] = value
        args.write_reference.parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(args.write_reference, **arrays)
        print("wrote", args.write_reference)
        return
    if args.out.exists():
        raise SystemExit(f"{args.out} exists; move it away or pass --out to keep both.")
    import jax
    import mujoco
    import ogbench

    results = {"command": " ".join(sys.argv), "date": datetime.datetime.now().isoformat(timespec="seconds"),
               "machine": platform.processor() or platform.machine(), "device": str(jax.devices()[0]),
               "versions": {"jax": jax.__version__, "mujoco": mujoco.__version__, "ogbench": ogbench.__version__
                            if hasattr(ogbench, "__version__") else "1.2.2"},
               "impl": args.impl, "scenes": {}}
    for num_cubes in scenes:
        results["scenes"][{1: "cube-single-task1", 2: "cube-double-task1"}[num_cubes]] = measure(num_cubes, args)
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(results, indent=1))
    print("wrote", args.out)


if __name__ == "__main__":
    main()
