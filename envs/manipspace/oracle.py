"""OGBench's cube "play" data: a JAX port of its `CubePlanOracle` collector, and the CPU reference collector.

OGBench's play datasets come from a scripted, open-loop oracle in the env's 'data_collection' mode: each
sub-task picks a random top cube and a random target (the floor, or on top of another cube), plans eleven
keyframes (above the cube, down, grasp, up, a random clearance point, above the target, down, release, up,
a random final pose), interpolates them at the 20 Hz control rate, adds Gaussian noise smoothed over time,
and steers the end effector toward the plan with relative actions. A new sub-task starts the step after the
plan ends; episodes never end early. `collect_dataset` runs that in MJX for a batch of episodes inside one
`jit(vmap(scan))`; `collect_reference` drives the `ogbench` package's own oracle in its own CPU env, as
OGBench's data-generation script does, and is the reference the port is compared with.

Numbers below are the `ogbench` package's (manipspace/oracles/plan/, envs/cube_env.py, manipspace_env.py)
and its data-generation script's.
"""

from __future__ import annotations

import math
from typing import Sequence

import jax
import jax.numpy as jnp
import numpy as np

from envs.manipspace.cube_env import (ACTION_SCALE, ARM_SAMPLING_BOUNDS, GOAL_TOLERANCE, CubeEnv,
                                      yaw_of_quat, z_quat)

CONTROL_DT = 0.05  # 25 substeps of 2 ms
SEGMENT_DT = 0.4  # PlanOracle's default duration of one keyframe segment
PLAN_NOISE = 0.1
NOISE_SMOOTHING = 0.5  # std (in control steps) of the Gaussian filter over the plan noise
APPROACH_HEIGHT = (0.1, 0.2)  # above the cube before the pick and above the target before the place
TIMING_JITTER = 0.2  # every keyframe time but the first moves by U(-1, 1) * SEGMENT_DT * TIMING_JITTER
CLEARANCE_OFFSET = (np.array([-0.1, -0.1, 0.0]), np.array([0.1, 0.1, 0.2]))
OBJECT_SAMPLING_BOUNDS = np.array([[0.3, -0.3], [0.55, 0.3]])  # cube xy at an episode's reset
TARGET_SAMPLING_BOUNDS = np.array([[0.3, -0.3], [0.55, 0.3]])  # target xy of a floor sub-task
CUBE_REST_Z = 0.02
STACK_HEIGHT = 0.04
TOP_XY_TOLERANCE = 0.02  # a cube is covered when a higher cube's centre is this close in xy
FIRST_TARGET_P_STACK = 0.5  # the reset's own `set_new_target()` call keeps its default stacking probability
EPISODE_P_STACK = {1: (0.0, 0.0), 2: (0.0, 0.25)}  # later sub-tasks: p_stack ~ U(low, high) per episode

# Keyframes: initial, pick, pick_start, pick_end, postpick, clearance, place, place_start, place_end,
# postplace, final. Segment lengths in SEGMENT_DT; the gripper closes over pick_start -> pick_end and opens
# over place_start -> place_end.
SEGMENTS = np.array([1.0, 1.5, 1.0, 1.0, 1.0, 1.0, 1.5, 1.0, 1.0, 1.0])
GRASPS = np.array([0, 0, 0, 1, 1, 1, 1, 1, 0, 0, 0], np.float32)
NUM_KEYFRAMES = len(GRASPS)
MAX_PLAN_STEPS = math.ceil((SEGMENTS.sum() + TIMING_JITTER) * SEGMENT_DT / CONTROL_DT - 1e-9)

# scipy.ndimage.gaussian_filter1d(sigma=0.5): truncate 4 -> radius int(4 * 0.5 + 0.5) = 2, 'reflect' edges.
_RADIUS = int(4.0 * NOISE_SMOOTHING + 0.5)
_OFFSETS = np.arange(-_RADIUS, _RADIUS + 1)
_KERNEL = np.exp(-0.5 * (_OFFSETS / NOISE_SMOOTHING) ** 2)
_KERNEL = (_KERNEL / _KERNEL.sum()).astype(np.float32)


def wrap_angle(angle: jax.Array) -> jax.Array:
    return jnp.arctan2(jnp.sin(angle), jnp.cos(angle))


def _positive_yaw(yaw: jax.Array) -> jax.Array:
    """PlanOracle's `get_yaw`: the yaw of a z rotation in [0, 2pi)."""
    yaw = wrap_angle(yaw)
    return jnp.where(yaw < 0, yaw + 2 * jnp.pi, yaw)


def shortest_symmetric_yaw(effector_yaw: jax.Array, cube_yaw: jax.Array) -> jax.Array:
    """The grasp yaw among the cube's 4-fold symmetric ones (k * pi/2, k = -4..4) closest to the effector's."""
    candidates = _positive_yaw(cube_yaw) + jnp.arange(-4, 5) * (jnp.pi / 2)
    return candidates[jnp.argmin(jnp.abs(_positive_yaw(effector_yaw) - candidates))]


def _planar_v(theta: jax.Array) -> jax.Array:
    """The xy block of SE(3)'s left Jacobian V for a rotation by `theta` about z."""
    small = jnp.abs(theta) < 1e-6
    safe = jnp.where(small, 1.0, theta)
    a = jnp.where(small, 1.0, jnp.sin(safe) / safe)
    b = jnp.where(small, 0.0, (1.0 - jnp.cos(safe)) / safe)
    return jnp.array([[a, -b], [b, a]])


def _rotate_z(yaw: jax.Array, xyz: jax.Array) -> jax.Array:
    c, s = jnp.cos(yaw), jnp.sin(yaw)
    return jnp.stack([c * xyz[0] - s * xyz[1], s * xyz[0] + c * xyz[1], xyz[2]])


def se3_midway(pos0: jax.Array, yaw0: jax.Array, pos1: jax.Array, yaw1: jax.Array) -> tuple[jax.Array, jax.Array]:
    """`lie.interpolate(pose0, pose1, 0.5)` for z-rotation poses: halfway along the SE(3) geodesic (a screw
    motion, so the position is not the plain midpoint when the yaws differ)."""
    theta = wrap_angle(yaw1 - yaw0)
    rel = _rotate_z(-yaw0, pos1 - pos0)
    tangent_xy = jnp.linalg.solve(_planar_v(theta), rel[:2])
    half_xy = _planar_v(theta / 2) @ (tangent_xy / 2)
    return pos0 + _rotate_z(yaw0, jnp.concatenate([half_xy, rel[2:] / 2])), yaw0 + theta / 2


def effector_pose(env: CubeEnv, data) -> tuple[jax.Array, jax.Array, jax.Array]:
    """Pinch-site position, yaw and gripper closure (0 open, 1 closed), as OGBench's `compute_ob_info`."""
    mat = data.site_xmat[env.pinch_site_id]
    closure = jnp.clip(data.qpos[env.gripper_opening_qpos_id] / 0.8, 0.0, 1.0)
    return data.site_xpos[env.pinch_site_id], jnp.arctan2(mat[1, 0], mat[0, 0]), closure


def cube_positions(env: CubeEnv, qpos: jax.Array) -> jax.Array:
    return jnp.stack([qpos[adr:adr + 3] for adr in env.cube_qpos_ids])


def cube_yaws(env: CubeEnv, qpos: jax.Array) -> jax.Array:
    return jnp.stack([yaw_of_quat(qpos[adr + 3:adr + 7]) for adr in env.cube_qpos_ids])


def play_reset(env: CubeEnv, rng: jax.Array):
    """OGBench's 'data_collection' reset: random pinch pose (IK from home), cubes uniform on the floor, yaw U."""
    def floor_xyz(xy_rng: jax.Array) -> jax.Array:
        xy = jax.random.uniform(xy_rng, (env.num_cubes, 2), minval=jnp.asarray(OBJECT_SAMPLING_BOUNDS[0], jnp.float32),
                                maxval=jnp.asarray(OBJECT_SAMPLING_BOUNDS[1], jnp.float32))
        return jnp.concatenate([xy, jnp.full((env.num_cubes, 1), CUBE_REST_Z, jnp.float32)], axis=1)
    return env.reset_arm_and_cubes(rng, floor_xyz)


def new_target(env: CubeEnv, rng: jax.Array, qpos: jax.Array, p_stack: jax.Array) -> tuple[jax.Array, jax.Array, jax.Array]:
    """OGBench's `set_new_target`: a random uncovered cube, to a random floor spot or (with probability
    `p_stack`, when two cubes are uncovered) onto another uncovered cube. Returns (cube index, xyz, yaw)."""
    choice_rng, stack_rng, base_rng, xy_rng, yaw_rng = jax.random.split(rng, 5)
    xyz = cube_positions(env, qpos)
    higher = xyz[None, :, 2] > xyz[:, None, 2]
    near = jnp.linalg.norm(xyz[:, None, :2] - xyz[None, :, :2], axis=-1) < TOP_XY_TOLERANCE
    uncovered = ~jnp.any(higher & near & ~jnp.eye(env.num_cubes, dtype=bool), axis=1)
    block = jax.random.categorical(choice_rng, jnp.where(uncovered, 0.0, -jnp.inf))
    others = uncovered & (jnp.arange(env.num_cubes) != block)
    stack = (jnp.sum(uncovered) >= 2) & (jax.random.uniform(stack_rng) < p_stack)
    base = jax.random.categorical(base_rng, jnp.where(others, 0.0, -jnp.inf))
    floor_xy = jax.random.uniform(xy_rng, (2,), minval=jnp.asarray(TARGET_SAMPLING_BOUNDS[0], jnp.float32),
                                  maxval=jnp.asarray(TARGET_SAMPLING_BOUNDS[1], jnp.float32))
    floor = jnp.concatenate([floor_xy, jnp.array([CUBE_REST_Z])])
    position = jnp.where(stack, xyz[base] + jnp.array([0.0, 0.0, STACK_HEIGHT]), floor)
    return block, position, jax.random.uniform(yaw_rng, (), minval=0.0, maxval=2 * jnp.pi)


def plan_keyframes(rng: jax.Array, effector_pos, effector_yaw, cube_pos, cube_yaw, target_pos, target_yaw) -> dict:
    """`CubePlanOracle.compute_keyframes`: times (11,), xyz (11, 3), yaw (11,), grasp (11,)."""
    pick_h_rng, place_h_rng, final_pos_rng, final_yaw_rng, clear_rng, time_rng = jax.random.split(rng, 6)
    up = lambda h: jnp.array([0.0, 0.0, 1.0]) * h
    pick_yaw = shortest_symmetric_yaw(effector_yaw, cube_yaw)
    place_yaw = shortest_symmetric_yaw(pick_yaw, target_yaw)
    pick = cube_pos + up(jax.random.uniform(pick_h_rng, (), minval=APPROACH_HEIGHT[0], maxval=APPROACH_HEIGHT[1]))
    place = target_pos + up(jax.random.uniform(place_h_rng, (), minval=APPROACH_HEIGHT[0], maxval=APPROACH_HEIGHT[1]))
    arm_bounds = jnp.asarray(ARM_SAMPLING_BOUNDS, jnp.float32)
    final_pos = jax.random.uniform(final_pos_rng, (3,), minval=arm_bounds[0], maxval=arm_bounds[1])
    final_yaw = jax.random.uniform(final_yaw_rng, (), minval=-jnp.pi, maxval=jnp.pi)
    mid_pos, mid_yaw = se3_midway(pick, pick_yaw, place, place_yaw)
    clearance = jnp.concatenate([mid_pos[:2], effector_pos[2:]]) + jax.random.uniform(
        clear_rng, (3,), minval=jnp.asarray(CLEARANCE_OFFSET[0], jnp.float32),
        maxval=jnp.asarray(CLEARANCE_OFFSET[1], jnp.float32))
    xyz = jnp.stack([effector_pos, pick, cube_pos, cube_pos, pick, clearance, place, target_pos, target_pos, place,
                     final_pos])
    yaw = jnp.stack([effector_yaw, pick_yaw, pick_yaw, pick_yaw, pick_yaw, mid_yaw, place_yaw, place_yaw, place_yaw,
                     place_yaw, final_yaw])
    times = jnp.asarray(np.concatenate([[0.0], np.cumsum(SEGMENTS)]) * SEGMENT_DT, jnp.float32)
    jitter = jax.random.uniform(time_rng, (NUM_KEYFRAMES - 1,), minval=-1.0, maxval=1.0) * SEGMENT_DT * TIMING_JITTER
    return {"times": times.at[1:].add(jitter), "xyz": xyz, "yaw": yaw, "grasp": jnp.asarray(GRASPS)}


def plan_length(keyframes: dict) -> jax.Array:
    """Number of plan steps: the control times t = 0, dt, 2dt, ... before the last keyframe."""
    return jnp.ceil(keyframes["times"][-1] / CONTROL_DT).astype(jnp.int32)


def plan_point(keyframes: dict, step: jax.Array) -> jax.Array:
    """The noiseless plan at control step `step`: xyz (linear), yaw (slerp of z rotations), grasp (linear)."""
    times, t = keyframes["times"], step * CONTROL_DT
    seg = jnp.clip(jnp.searchsorted(times, t, side="right") - 1, 0, NUM_KEYFRAMES - 2)
    alpha = jnp.clip((t - times[seg]) / (times[seg + 1] - times[seg]), 0.0, 1.0)
    lerp = lambda v: v[seg] + alpha * (v[seg + 1] - v[seg])
    yaw = wrap_angle(keyframes["yaw"][seg] + alpha * wrap_angle(keyframes["yaw"][seg + 1] - keyframes["yaw"][seg]))
    return jnp.concatenate([lerp(keyframes["xyz"]), yaw[None], lerp(keyframes["grasp"])[None]])


def smoothed_noise(raw: jax.Array, step: jax.Array, length: jax.Array) -> jax.Array:
    """Row `step` of `gaussian_filter1d(raw[:length], sigma=NOISE_SMOOTHING, axis=0)` ('reflect' edges)."""
    index = step + jnp.asarray(_OFFSETS)
    index = jnp.where(index < 0, -index - 1, index)
    index = jnp.where(index >= length, 2 * length - 1 - index, index)
    return jnp.asarray(_KERNEL) @ raw[index]


def start_subtask(env: CubeEnv, rng: jax.Array, data, target: tuple) -> dict:
    """A fresh plan (keyframes, raw noise, length, step 0) from the current state toward `target`."""
    block, target_pos, target_yaw = target
    key_rng, noise_rng = jax.random.split(rng)
    effector_pos, effector_yaw, _ = effector_pose(env, data)
    keyframes = plan_keyframes(key_rng, effector_pos, effector_yaw, cube_positions(env, data.qpos)[block],
                               cube_yaws(env, data.qpos)[block], target_pos, target_yaw)
    noise = jax.random.normal(noise_rng, (MAX_PLAN_STEPS, 5)) * jnp.asarray(ACTION_SCALE, jnp.float32) * PLAN_NOISE
    return {"keyframes": keyframes, "noise": noise, "length": plan_length(keyframes),
            "step": jnp.zeros((), jnp.int32), "block": block, "target_pos": target_pos, "target_yaw": target_yaw}


def oracle_action(env: CubeEnv, plan: dict, data) -> tuple[jax.Array, jax.Array]:
    """`PlanOracle.select_action`: (plan - current) / action scale, clipped; and whether the plan ends here.
    As in OGBench the yaw difference is not wrapped (a plan yaw across +-pi saturates the yaw action)."""
    target = plan_point(plan["keyframes"], plan["step"]) + smoothed_noise(plan["noise"], plan["step"], plan["length"])
    effector_pos, effector_yaw, closure = effector_pose(env, data)
    current = jnp.concatenate([effector_pos, effector_yaw[None], closure[None]])
    action = jnp.clip((target - current) / jnp.asarray(ACTION_SCALE, jnp.float32), -1.0, 1.0)
    return action, plan["step"] >= plan["length"] - 1


def play_episode(env: CubeEnv, rng: jax.Array, steps_per_episode: int) -> dict:
    """One play episode of `steps_per_episode` steps: per-step arrays (observation and state before the action)."""
    reset_rng, p_rng, target_rng, plan_rng, rng = jax.random.split(rng, 5)
    state = play_reset(env, reset_rng)
    low, high = EPISODE_P_STACK[env.num_cubes]
    p_stack = jax.random.uniform(p_rng, (), minval=low, maxval=high)
    plan = start_subtask(env, plan_rng, state.data,
                         new_target(env, target_rng, state.data.qpos, jnp.asarray(FIRST_TARGET_P_STACK)))

    def body(carry, step_rng):
        state, plan = carry
        action, plan_done = oracle_action(env, plan, state.data)
        next_state = env.step(state, action)
        cube = cube_positions(env, next_state.data.qpos)[plan["block"]]
        reached = jnp.linalg.norm(cube - plan["target_pos"]) <= GOAL_TOLERANCE
        target_rng, plan_rng = jax.random.split(step_rng)
        fresh = start_subtask(env, plan_rng, next_state.data,
                              new_target(env, target_rng, next_state.data.qpos, p_stack))
        continued = {**plan, "step": plan["step"] + 1}
        next_plan = jax.tree.map(lambda a, b: jnp.where(plan_done, a, b), fresh, continued)
        record = {"observations": state.obs, "actions": action, "qpos": state.data.qpos, "qvel": state.data.qvel,
                  "oracle/target_block": plan["block"].astype(jnp.int32), "oracle/target_pos": plan["target_pos"],
                  "oracle/subtask_done": plan_done, "oracle/subtask_success": plan_done & reached}
        return (next_state, next_plan), record

    _, records = jax.lax.scan(body, (state, plan), jax.random.split(rng, steps_per_episode))
    return records


_COLLECTORS: dict = {}


def batch_collector(env: CubeEnv, steps_per_episode: int):
    """The jitted `vmap(play_episode)` over a batch of keys. Envs with the same scene and solver settings share
    one, so a dataset's train and validation splits (and repeated calls) compile once."""
    opt = env.mj_model.opt
    key = (env.num_cubes, env.task_id, int(opt.iterations), int(opt.ls_iterations), int(opt.integrator),
           int(steps_per_episode), env.impl, tuple(sorted(getattr(env, "warp_sizes", {}).items())))
    if key not in _COLLECTORS:
        _COLLECTORS[key] = jax.jit(jax.vmap(lambda rng: play_episode(env, rng, steps_per_episode)))
    return _COLLECTORS[key]


def _check_sizes(num_episodes: int, steps_per_episode: int) -> None:
    if num_episodes < 1 or steps_per_episode < 2:
        raise ValueError(f"need num_episodes >= 1 and steps_per_episode >= 2, got {num_episodes} and "
                         f"{steps_per_episode}; pass larger --num-episodes / --steps-per-episode.")


def _finish(records: dict, num_episodes: int, steps_per_episode: int, with_statistics: bool) -> dict[str, np.ndarray]:
    """Flatten (episode, step) arrays to OGBench's layout, terminal on each episode's last step."""
    flat = lambda x: np.asarray(x).reshape(num_episodes * steps_per_episode, *np.shape(x)[2:])
    terminals = np.zeros((num_episodes, steps_per_episode), bool)
    terminals[:, -1] = True
    out = {"observations": flat(records["observations"]).astype(np.float32),
           "actions": flat(records["actions"]).astype(np.float32), "terminals": terminals.reshape(-1),
           "qpos": flat(records["qpos"]).astype(np.float32), "qvel": flat(records["qvel"]).astype(np.float32)}
    if with_statistics:
        out.update({k: flat(v).astype(np.float32) if np.issubdtype(np.asarray(v).dtype, np.floating) else flat(v)
                    for k, v in records.items() if k.startswith("oracle/")})
    return out


def collect_dataset(env: CubeEnv, rng: jax.Array, num_episodes: int, steps_per_episode: int,
                    with_statistics: bool = False) -> dict[str, np.ndarray]:
    """OGBench-format arrays of `num_episodes` play episodes, all in parallel in MJX.

    `with_statistics` adds per-step 'oracle/target_block', 'oracle/target_pos', 'oracle/subtask_done' (the
    plan ends with this step's action) and 'oracle/subtask_success' (the target cube is within 4 cm of its
    target after it) for statistics; OGBench's files have none of them.
    """
    if not isinstance(env, CubeEnv):
        raise TypeError(f"the play oracle drives cube envs (envs.manipspace.cube_env.CubeEnv), not {type(env).__name__}.")
    _check_sizes(num_episodes, steps_per_episode)
    records = batch_collector(env, steps_per_episode)(jax.random.split(rng, num_episodes))
    return _finish(records, num_episodes, steps_per_episode, with_statistics)


# Observation layout the statistics read: pinch point, right-pad contact, then per cube 9 dims from its xyz.
XYZ_CENTER = np.array([0.425, 0.0, 0.0])
PINCH_OBS, CONTACT_OBS, CUBE_OBS, CUBE_OBS_STRIDE = slice(12, 15), 18, 19, 9
GRASP_CONTACT, GRASP_DISTANCE = 0.2, 0.03


def dataset_statistics(data: dict, num_episodes: int, steps: int) -> dict:
    """Play-data statistics of `collect_dataset` / `collect_reference` arrays made `with_statistics` (flat,
    episode after episode): action moments and clipping, sub-tasks per episode, their length and completion
    rate, cube path length and net displacement per episode, and the fraction of steps grasping (right-pad
    contact >= 10 N with a cube centre within 3 cm of the pinch point)."""
    obs = data["observations"].reshape(num_episodes, steps, -1)
    num_cubes = (obs.shape[-1] - CUBE_OBS) // CUBE_OBS_STRIDE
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
    rate = float(success.mean()) if success.size else None  # None, not NaN: manifests are strict JSON
    return {
        "episodes": num_episodes, "steps_per_episode": steps,
        "action_mean": actions.mean(axis=0, dtype=np.float64).round(4).tolist(),
        "action_std": actions.std(axis=0, dtype=np.float64).round(4).tolist(),
        "action_clipped_fraction": (np.abs(actions) >= 0.999).mean(axis=0).round(4).tolist(),
        "subtasks_completed_per_episode": float(done.sum() / num_episodes),
        "subtask_length_mean": float(lengths.mean()) if lengths.size else None,
        "subtask_completion_rate": rate,
        "subtask_completion_stderr": float(np.sqrt(rate * (1 - rate) / success.size)) if success.size else None,
        "stack_target_fraction": float(stacked.mean()),
        "cube_path_length_per_episode": float(path.mean()), "cube_path_length_std": float(path.std()),
        "cube_net_displacement_per_episode": float(net.mean()), "cube_net_displacement_std": float(net.std()),
        "grasping_fraction": float(grasping.mean()),
        "grasping_fraction_episode_std": float(grasping.mean(axis=1).std()),
    }


# --- the reference: ogbench's own oracle in its own CPU env ---

_REFERENCE_ENVS: dict = {}


def _reference_env(num_cubes: int, steps_per_episode: int):
    """OGBench's data-collection env, built once per worker process."""
    key = (num_cubes, steps_per_episode)
    if key not in _REFERENCE_ENVS:
        import gymnasium
        import ogbench.manipspace  # noqa: F401  (registers the envs)

        name = {1: "cube-single-v0", 2: "cube-double-v0"}[num_cubes]
        _REFERENCE_ENVS[key] = gymnasium.make(name, terminate_at_goal=False, mode="data_collection",
                                              max_episode_steps=steps_per_episode)
    return _REFERENCE_ENVS[key]


def collect_reference(num_cubes: int, episode_seeds: Sequence[Sequence[int]], steps_per_episode: int,
                      with_statistics: bool = False) -> dict[str, np.ndarray]:
    """Play episodes from the `ogbench` package's `CubePlanOracle` in its CPU env, one per seed, in OGBench's
    format. Each episode seeds the env and numpy's global generator (which the oracle draws from) from its own
    seed, so the data does not depend on how episodes are spread over worker processes."""
    from ogbench.manipspace.oracles.plan.cube_plan import CubePlanOracle

    if num_cubes not in EPISODE_P_STACK:
        raise ValueError(f"the reference play collector covers cube-single and cube-double, not {num_cubes} cubes.")
    _check_sizes(len(episode_seeds), steps_per_episode)
    env = _reference_env(num_cubes, steps_per_episode)
    keys = ("observations", "actions", "qpos", "qvel", "oracle/target_block", "oracle/target_pos",
            "oracle/subtask_done", "oracle/subtask_success")
    records = {k: [] for k in keys}
    for seed in episode_seeds:
        env_seed, numpy_seed = np.random.SeedSequence(list(seed)).generate_state(2)
        np.random.seed(numpy_seed)
        ob, info = env.reset(seed=int(env_seed))
        p_stack = np.random.uniform(*EPISODE_P_STACK[num_cubes])
        oracle = CubePlanOracle(env=env, segment_dt=SEGMENT_DT, noise=PLAN_NOISE, noise_smoothing=NOISE_SMOOTHING)
        oracle.reset(ob, info)
        target = info
        for _ in range(steps_per_episode):
            action = np.clip(oracle.select_action(ob, info), -1, 1)
            next_ob, _, _, _, info = env.step(action)
            for k, v in (("observations", ob), ("actions", action), ("qpos", info["prev_qpos"]),
                         ("qvel", info["prev_qvel"]), ("oracle/target_block", target["privileged/target_block"]),
                         ("oracle/target_pos", target["privileged/target_block_pos"]),
                         ("oracle/subtask_done", oracle.done), ("oracle/subtask_success", oracle.done and info["success"])):
                records[k].append(v)
            if oracle.done:
                _, target = env.unwrapped.set_new_target(p_stack=p_stack)
                oracle.reset(next_ob, target)
            ob = next_ob
    num_episodes = len(episode_seeds)
    shaped = {k: np.asarray(v).reshape(num_episodes, steps_per_episode, *np.shape(v[0])) for k, v in records.items()}
    shaped["oracle/target_block"] = shaped["oracle/target_block"].astype(np.int32)
    return _finish(shaped, num_episodes, steps_per_episode, with_statistics)
