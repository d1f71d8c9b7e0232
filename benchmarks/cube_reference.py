"""OGBench's CPU cube env as the reference for our MJX cube env: the same states and actions in both.

Imported by tests/test_cube_env.py (a few states and steps) and benchmarks/cube_fidelity.py (many): scripts run
as `python benchmarks/<script>.py` find it beside them, pytest through the `pythonpath` entry in pyproject.toml.
Needs the `ogbench` package (the CPU reference); the env itself does not.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from envs.manipspace.cube_env import CubeEnv


def ogbench_env(num_cubes: int, task_id: int):
    """The CPU reference env: exactly what `make_env_and_datasets(..., env_only=True)` builds."""
    import ogbench

    family = {1: "cube-single", 2: "cube-double"}[num_cubes]
    return ogbench.make_env_and_datasets(f"{family}-play-singletask-task{task_id}-v0", env_only=True)


def cpu_set_state(cpu_env, qpos: np.ndarray, qvel: np.ndarray, ctrl: np.ndarray | None = None) -> np.ndarray:
    """Put the CPU env in (qpos, qvel, ctrl) and return its observation, contact forces included.

    OGBench's `set_state` runs `mj_forward` only, which leaves the pad-contact observation stale; we add the
    `mj_rnePostConstraint` its `step` runs so both sides observe the same state.
    """
    env = cpu_env.unwrapped
    env._data.ctrl[:] = 0.0 if ctrl is None else ctrl
    env.set_state(np.asarray(qpos, np.float64), np.asarray(qvel, np.float64))
    mujoco.mj_rnePostConstraint(env._model, env._data)
    env.post_step()
    return env.compute_observation()


def cpu_reset_state(cpu_env, seed: int) -> tuple[np.ndarray, ...]:
    """`cpu_env.reset(seed=seed)`: its observation and the (qpos, qvel, ctrl) it leaves, for our env's `reset_to`."""
    obs, _ = cpu_env.reset(seed=seed)
    data = cpu_env.unwrapped._data
    return obs, data.qpos.copy(), data.qvel.copy(), data.ctrl.copy()


def cpu_rollout(cpu_env, actions: np.ndarray) -> dict[str, np.ndarray]:
    """Step the CPU env through `actions`; per step: obs, reward, terminated, success, qpos."""
    out = {"obs": [], "reward": [], "terminated": [], "success": [], "qpos": []}
    for action in actions:
        obs, reward, terminated, _, info = cpu_env.unwrapped.step(action)
        for key, value in (("obs", obs), ("reward", reward), ("terminated", terminated),
                           ("success", info["success"]), ("qpos", info["qpos"])):
            out[key].append(np.asarray(value, np.float64))
    return {k: np.stack(v) for k, v in out.items()}


def play_states(cpu_env, num_states: int, seed: int, steps_between: int = 7) -> tuple[np.ndarray, ...]:
    """Reachable (qpos, qvel, ctrl) triples: OGBench task resets followed by its own pick-and-place oracle.

    The oracle grasps, lifts, carries and places cubes, so the states include gripper-cube contact, held
    cubes, moving arms and cubes at rest, which random actions alone rarely reach. Its waypoint noise comes
    from numpy's global generator, so that is seeded here (and restored after): unseeded, the states depended
    on whatever had drawn from it before, and a test's states changed with the tests run before it.
    """
    from ogbench.manipspace.oracles.plan.cube_plan import CubePlanOracle

    env = cpu_env.unwrapped
    rng = np.random.default_rng(seed)
    qpos, qvel, ctrl = [], [], []
    episode = 0
    global_state = np.random.get_state()
    np.random.seed(seed)
    try:
        while len(qpos) < num_states:
            ob, info = cpu_env.reset(seed=int(seed * 1000 + episode))
            episode += 1
            for block in rng.permutation(env._num_cubes):
                oracle = CubePlanOracle(env=cpu_env, segment_dt=0.4, noise=0.1, noise_smoothing=0.5)
                info = oracle_info(env, info, block, goal_yaw=rng.uniform(0, 2 * np.pi),
                                   goal_xyz=np.append(rng.uniform(*env._target_sampling_bounds), 0.02))
                oracle.reset(ob, info)
                t = 0
                while not oracle.done and len(qpos) < num_states:
                    ob, _, _, _, step_info = cpu_env.step(oracle.select_action(ob, info))
                    info = {**info, **step_info}
                    t += 1
                    if t % steps_between == 0:
                        qpos.append(env._data.qpos.copy())
                        qvel.append(env._data.qvel.copy())
                        ctrl.append(env._data.ctrl.copy())
    finally:
        np.random.set_state(global_state)
    return np.stack(qpos), np.stack(qvel), np.stack(ctrl)


def oracle_info(env, info: dict, block: int, goal_xyz: np.ndarray, goal_yaw: float) -> dict:
    """The privileged info OGBench's data-collection mode gives its oracle, for a pick-and-place of `block`."""
    return {**info, "privileged/target_block": block, "privileged/target_block_pos": np.asarray(goal_xyz),
            "privileged/target_block_yaw": np.array([goal_yaw])}


def info_from_observation(obs: np.ndarray, num_cubes: int, time: float) -> dict:
    """Rebuild the oracle's info dict from one of our observations (the inverse of OGBench's scaling)."""
    obs = np.asarray(obs, np.float64)
    center = np.array([0.425, 0.0, 0.0])
    info = {"proprio/effector_pos": obs[12:15] / 10.0 + center,
            "proprio/effector_yaw": np.array([np.arctan2(obs[16], obs[15])]),
            "proprio/gripper_opening": np.array([obs[17] / 3.0]), "time": np.array([time])}
    for i in range(num_cubes):
        base = 19 + 9 * i
        info[f"privileged/block_{i}_pos"] = obs[base:base + 3] / 10.0 + center
        info[f"privileged/block_{i}_yaw"] = np.array([np.arctan2(obs[base + 8], obs[base + 7])])
    return info


class JittedEnv:
    """`reset_to` and `step` of one env, jitted once (compiles are minutes on CPU), single or batched."""

    def __init__(self, env: CubeEnv):
        self.env = env
        self.reset = jax.jit(env.reset)
        self.reset_to = jax.jit(env.reset_to)
        self.step = jax.jit(env.step)
        self.batch_reset_to = jax.jit(jax.vmap(env.reset_to))
        self.batch_step = jax.jit(jax.vmap(env.step))
        self.batch_observe_from = jax.jit(jax.vmap(
            lambda qpos, qvel, ctrl: env.reset_to(jax.random.PRNGKey(0), qpos, qvel, ctrl).obs))


def observation_errors(jitted: JittedEnv, cpu_env, qpos: np.ndarray, qvel: np.ndarray,
                       ctrl: np.ndarray) -> dict[str, np.ndarray]:
    """Per-state, per-dim |obs_ours - obs_cpu| and reward/success agreement on given states."""
    ours = np.asarray(jitted.batch_observe_from(*(jnp.asarray(x, jnp.float32) for x in (qpos, qvel, ctrl))))
    theirs = np.stack([cpu_set_state(cpu_env, p, v, c) for p, v, c in zip(qpos, qvel, ctrl)])
    reward, success = jax.vmap(jitted.env.reward_and_success)(jnp.asarray(qpos, jnp.float32))
    cpu_reward, cpu_success = [], []
    for p, v in zip(qpos, qvel):
        cpu_set_state(cpu_env, p, v)
        cpu_reward.append(cpu_env.unwrapped.compute_reward())
        cpu_success.append(float(cpu_env.unwrapped._success))
    return {"obs_error": np.abs(ours - theirs), "reward_equal": np.asarray(reward) == np.asarray(cpu_reward),
            "success_equal": np.asarray(success) == np.asarray(cpu_success)}
