"""The MJX antsoccer-arena port against OGBench's CPU env: layout, semantics, reset noise, short trajectories.

Compiles two jitted functions (a 10-step rollout and a batched reset) once per session; the rest is C MuJoCo.
"""

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

pytest.importorskip("ogbench")

from envs.locomotion import antsoccer  # noqa: E402

import antsoccer_reference  # noqa: E402

ROLLOUT_STEPS = 10
# Measured with the default solver (Newton 4 / line search 8, float32): ≤ 1e-4 after one step, median ≤ 4e-4
# after 10 (benchmarks/results/antsoccer-fidelity.json). MJX's own plane-capsule frames gave 0.05 at step 10.
FIRST_STEP_QPOS_TOL = 1e-3
TENTH_STEP_QPOS_MEDIAN_TOL = 5e-3


@pytest.fixture(scope="session")
def cpu_env():
    return antsoccer_reference.make_cpu_env(1)


@pytest.fixture(scope="session")
def env():
    import envs

    return envs.make("antsoccer-arena-navigate-singletask-task1-v0")


@pytest.fixture(scope="session")
def rollout(env):
    return antsoccer_reference.make_mjx_rollout(env)


@pytest.fixture(scope="session")
def reset_states(cpu_env):
    return antsoccer_reference.cpu_resets(cpu_env, 6, seed=3)


def test_layout_matches_ogbench(env, cpu_env):
    cpu_model = cpu_env.model
    assert env.observation_size == 42 == cpu_env.observation_space.shape[0]
    assert env.action_size == 8 == cpu_env.action_space.shape[0]
    np.testing.assert_array_equal(env.mj_model.qpos0, cpu_model.qpos0)
    joint = lambda m, i: mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, m.actuator_trnid[i, 0])
    assert [joint(env.mj_model, i) for i in range(8)] == [joint(cpu_model, i) for i in range(8)]
    np.testing.assert_array_equal(env.mj_model.actuator_gear, cpu_model.actuator_gear)
    np.testing.assert_array_equal(env.mj_model.actuator_ctrlrange, cpu_model.actuator_ctrlrange)
    assert env.mj_model.opt.integrator == cpu_model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    assert env.mj_model.opt.timestep == cpu_model.opt.timestep == 0.02
    assert env.episode_length == 1000 and env.num_substeps == cpu_env.frame_skip == 5
    np.testing.assert_allclose(np.asarray(env.goal_xy), cpu_env.cur_goal_xy)


def test_observation_is_qpos_qvel_on_matched_states(env, cpu_env):
    assert antsoccer_reference.observation_gap(env, cpu_env, num_states=4, seed=0) < 1e-5


def test_box_walls_reproduce_ogbench_in_c_mujoco(cpu_env, reset_states):
    """The 4 merged wall boxes are OGBench's 28 cells exactly: C MuJoCo gives the same trajectories."""
    boxes = antsoccer.AntSoccerEnv(1, iterations=100, ls_iterations=50, walls="boxes").mj_model
    data = mujoco.MjData(boxes)
    rng = np.random.default_rng(0)
    for qpos, qvel in zip(*reset_states):
        actions = rng.uniform(-1, 1, (30, 8))
        cpu = antsoccer_reference.cpu_rollout(cpu_env, qpos, qvel, actions)
        data.qpos[:], data.qvel[:] = qpos, qvel
        mujoco.mj_forward(boxes, data)
        obs = []
        for action in actions:
            data.ctrl[:] = action
            mujoco.mj_step(boxes, data, 5)
            obs.append(np.concatenate([data.qpos, data.qvel]))
        np.testing.assert_allclose(np.stack(obs), cpu["obs"], atol=1e-8)


def test_reward_and_success_threshold(env):
    qpos = np.tile(env.mj_model.qpos0, (3, 1))
    goal = np.asarray(env.goal_xy)
    qpos[:, antsoccer.BALL_XY] = goal + np.array([[0.0, 0.0], [0.3, -0.39], [0.36, 0.36]])
    reward, success = env.reward_and_success(jnp.asarray(qpos))
    np.testing.assert_array_equal(np.asarray(success), [1.0, 1.0, 0.0])
    np.testing.assert_array_equal(np.asarray(reward), [0.0, 0.0, -1.0])
    assert reward.dtype == success.dtype == jnp.float32


def test_pre_success_timing_and_termination_match_cpu(env, cpu_env, rollout, reset_states):
    """Ball inside the goal but rolling out fast: 'pre' timing scores the first step only, as OGBench."""
    qpos, qvel = reset_states[0][0].copy(), reset_states[1][0].copy()
    qpos[antsoccer.BALL_XY] = np.asarray(env.goal_xy) + [0.45, 0.0]
    qvel[15:18] = [6.0, 0.0, 0.0]
    actions = np.zeros((ROLLOUT_STEPS, 8))
    ours, cpu = rollout(qpos, qvel, actions), antsoccer_reference.cpu_rollout(cpu_env, qpos, qvel, actions)
    np.testing.assert_array_equal(ours["reward"], cpu["reward"])
    np.testing.assert_array_equal(ours["terminated"], cpu["terminated"])
    assert ours["reward"][0] == 0.0 and ours["terminated"][0] and not ours["terminated"][1:].any()
    assert np.linalg.norm(ours["obs"][0, antsoccer.BALL_XY] - np.asarray(env.goal_xy)) > antsoccer.GOAL_TOLERANCE


def test_short_trajectory_matches_cpu(rollout, cpu_env, reset_states):
    rng = np.random.default_rng(1)
    first_step_gap, last_step_gap = [], []
    for qpos, qvel in zip(*reset_states):
        actions = rng.uniform(-1, 1, (ROLLOUT_STEPS, 8))
        ours, cpu = rollout(qpos, qvel, actions), antsoccer_reference.cpu_rollout(cpu_env, qpos, qvel, actions)
        gap = np.abs(ours["obs"][:, :22] - cpu["obs"][:, :22]).max(axis=1)
        first_step_gap.append(gap[0])
        last_step_gap.append(gap[-1])
        np.testing.assert_array_equal(ours["reward"], cpu["reward"])
        np.testing.assert_array_equal(ours["terminated"], cpu["terminated"])
        assert np.isfinite(ours["obs"]).all()
    assert max(first_step_gap) < FIRST_STEP_QPOS_TOL
    assert np.median(last_step_gap) < TENTH_STEP_QPOS_MEDIAN_TOL


def test_reset_noise_matches_ogbench(env, cpu_env):
    stats = antsoccer_reference.reset_statistics(env, cpu_env, num_resets=300, seed=0)
    mean, std = np.asarray(stats["mjx_mean"]), np.asarray(stats["mjx_std"])
    low, high = np.asarray(stats["mjx_min"]), np.asarray(stats["mjx_max"])
    qpos0 = env.mj_model.qpos0
    xy = np.r_[0:2, 15:17]
    xy_centre = np.r_[np.asarray(env.agent_start_xy), np.asarray(env.ball_start_xy)]
    other = np.setdiff1d(np.arange(22), xy)
    assert np.all(low[xy] >= xy_centre - 1) and np.all(high[xy] <= xy_centre + 1)
    assert np.all(low[other] >= qpos0[other] - 0.1 - 1e-6) and np.all(high[other] <= qpos0[other] + 0.1 + 1e-6)
    np.testing.assert_allclose(std[xy], 2 / np.sqrt(12), rtol=0.15)  # U(-1, 1)
    np.testing.assert_allclose(std[other], 0.2 / np.sqrt(12), rtol=0.15)  # U(-0.1, 0.1)
    np.testing.assert_allclose(std[22:], 0.1, rtol=0.15)  # 0.1 N(0, 1)
    assert stats["max_mean_gap"] < 0.25 and stats["max_std_gap"] < 0.15  # vs 300 CPU resets


def test_bad_input_errors():
    with pytest.raises(ValueError, match="tasks"):
        antsoccer.make_antsoccer_arena(6)
    with pytest.raises(ValueError, match="walls"):
        antsoccer.make_antsoccer_arena(1, walls="cylinders")


def test_reset_to_rejects_batched_state(env):
    with pytest.raises(ValueError, match="vmap"):
        env.reset_to(jax.random.PRNGKey(0), np.zeros((2, 22)), np.zeros((2, 20)))


@pytest.mark.parametrize("task_id", [1, 2, 3, 4, 5])
def test_task_definitions_match_ogbench(task_id):
    import ogbench

    cpu = ogbench.make_env_and_datasets(f"antsoccer-arena-navigate-singletask-task{task_id}-v0",
                                        env_only=True).unwrapped
    info = cpu.task_infos[task_id - 1]
    ours = antsoccer.AntSoccerEnv(task_id)
    np.testing.assert_allclose(np.asarray(ours.agent_start_xy), info["agent_init_xy"])
    np.testing.assert_allclose(np.asarray(ours.ball_start_xy), info["ball_init_xy"])
    np.testing.assert_allclose(np.asarray(ours.goal_xy), info["goal_xy"])
    np.testing.assert_allclose(ours.mj_model.geom("target").pos[:2], info["goal_xy"])
