"""MJX cube envs against OGBench's CPU envs (CPU only).

Each jitted function is compiled once per session (an MJX arm-scene compile is minutes on a 2-core CPU):
vmapped `reset`, `reset_to` and `step` of cube-single task 1. cube-double is checked without compiling
physics (model, sizes, reward/success semantics).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

pytest.importorskip("ogbench")

from envs import registry  # noqa: E402
from envs.manipspace.cube_env import ARM_SAMPLING_BOUNDS, make_cube_double, make_cube_single  # noqa: E402

import cube_reference  # noqa: E402

pytestmark = pytest.mark.slow


@pytest.fixture(scope="session")
def single():
    env = make_cube_single(1)
    return {"env": env, "cpu": cube_reference.ogbench_env(1, 1), "reset": jax.jit(jax.vmap(env.reset)),
            "reset_to": jax.jit(jax.vmap(env.reset_to)), "step": jax.jit(jax.vmap(env.step))}


@pytest.fixture(scope="session")
def double():
    return {"env": make_cube_double(1), "cpu": cube_reference.ogbench_env(2, 1)}


@pytest.fixture(scope="session")
def play(single):
    return cube_reference.play_states(single["cpu"], 12, seed=0)


def _batch(*arrays):
    return [jnp.asarray(a, jnp.float32) for a in arrays]


def test_sizes_and_registry(single, double):
    for env, obs, length in ((single["env"], 28, 200), (double["env"], 37, 500)):
        assert (env.observation_size, env.action_size, env.episode_length) == (obs, 5, length)
    made = registry.make("cube-double-play-singletask-task4-v0")
    assert (made.num_cubes, made.task_id) == (2, 4)
    with pytest.raises(ValueError, match="tasks"):
        make_cube_single(6)


def test_scene_is_ogbench_model(single, double):
    for scene_env in (single, double):
        theirs, ours = scene_env["cpu"].unwrapped._model, scene_env["env"]
        for field in ("qpos0", "body_mass", "body_inertia", "body_pos", "body_quat", "jnt_range", "dof_damping",
                      "dof_armature", "actuator_gainprm", "actuator_biasprm", "actuator_forcerange", "eq_data",
                      "geom_size", "geom_friction", "geom_solref"):
            np.testing.assert_array_equal(getattr(ours.reference_model, field), getattr(theirs, field), err_msg=field)
        for field in ("qpos0", "body_mass", "body_inertia", "actuator_gainprm", "actuator_biasprm", "eq_data"):
            np.testing.assert_array_equal(getattr(ours.mj_model, field), getattr(theirs, field), err_msg=field)
        assert ours.mj_model.opt.integrator == theirs.opt.integrator
        assert (ours.mj_model.opt.iterations, ours.mj_model.opt.ls_iterations) == (100, 50)
        assert ours.mj_model.opt.timestep == theirs.opt.timestep == 0.002


def test_play_states_do_not_depend_on_numpy_global_draws(single):
    """OGBench's oracle draws from numpy's global generator; the harness's states must not follow it."""
    first = cube_reference.play_states(single["cpu"], 3, seed=0)
    np.random.seed(123)
    np.random.uniform(size=7)
    after = np.random.get_state()[1].copy()
    for a, b in zip(first, cube_reference.play_states(single["cpu"], 3, seed=0)):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(np.random.get_state()[1], after)  # and the caller's generator is left as it was


def test_observation_matches_cpu_env(single, play):
    qpos, qvel, ctrl = play
    state = single["reset_to"](jax.random.split(jax.random.PRNGKey(0), len(qpos)), *_batch(qpos, qvel, ctrl))
    theirs = np.stack([cube_reference.cpu_set_state(single["cpu"], p, v, c) for p, v, c in zip(qpos, qvel, ctrl)])
    ours = np.asarray(state.obs)
    assert ours.shape == theirs.shape == (12, 28)
    np.testing.assert_allclose(np.delete(ours, 18, axis=1), np.delete(theirs, 18, axis=1), atol=1e-4)
    # Pad contact force: MJX's float32 constraint solve vs C MuJoCo's float64 one (docs/fidelity.md).
    np.testing.assert_allclose(ours[:, 18], theirs[:, 18], atol=0.15)
    assert (theirs[:, 18] > 0.5).any(), "play states should include grasps"
    reward, success = jax.vmap(single["env"].reward_and_success)(jnp.asarray(qpos, jnp.float32))
    for i, (p, v) in enumerate(zip(qpos, qvel)):
        cube_reference.cpu_set_state(single["cpu"], p, v)
        assert reward[i] == single["cpu"].unwrapped.compute_reward()
        assert success[i] == single["cpu"].unwrapped._success


def test_reset_to_cpu_reset_state_gives_cpu_observation(single):
    # benchmarks/cube_fidelity.py --paired starts both envs so; 12 states with ctrl reuse the compile above.
    cpu_obs, *states = zip(*(cube_reference.cpu_reset_state(single["cpu"], seed) for seed in range(12)))
    state = single["reset_to"](jax.random.split(jax.random.PRNGKey(0), 12), *_batch(*map(np.stack, states)))
    np.testing.assert_allclose(np.asarray(state.obs), np.stack(cpu_obs), atol=1e-4)


def test_reward_and_success_semantics(single, double):
    env1, env2 = single["env"], double["env"]
    base1, base2 = env1.mj_model.qpos0.copy(), env2.mj_model.qpos0.copy()
    goal1, goals2 = env1.goal_xyzs[0], env2.goal_xyzs
    cases1 = []
    for offset, expected in ((0.0, (0.0, 1.0)), (0.039, (0.0, 1.0)), (0.041, (-1.0, 0.0)), (0.2, (-1.0, 0.0))):
        q = base1.copy()
        q[14:17] = goal1 + np.array([offset, 0.0, 0.0])
        cases1.append((q, expected))
    q_one, q_both = base2.copy(), base2.copy()
    q_one[14:17], q_one[21:24] = goals2[0], goals2[0] + 0.1  # cube 0 at its goal (task 1 starts so), cube 1 away
    q_both[14:17], q_both[21:24] = goals2[0], goals2[1]
    for env, cpu, cases in ((env1, single["cpu"], cases1),
                            (env2, double["cpu"], [(q_one, (-1.0, 0.0)), (q_both, (0.0, 1.0))])):
        for q, expected in cases:
            reward, success = env.reward_and_success(jnp.asarray(q, jnp.float32))
            assert reward.dtype == success.dtype == jnp.float32
            assert (float(reward), float(success)) == expected
            cube_reference.cpu_set_state(cpu, q, np.zeros(env.mj_model.nv))
            assert (cpu.unwrapped.compute_reward(), float(cpu.unwrapped._success)) == expected


def test_reset_distribution_matches_cpu_env(single):
    env, cpu = single["env"], single["cpu"]
    num = 256
    state = single["reset"](jax.random.split(jax.random.PRNGKey(1), num))
    obs, qpos, qvel = np.asarray(state.obs), np.asarray(state.data.qpos), np.asarray(state.data.qvel)
    cpu_obs = np.stack([cpu.reset(seed=s)[0] for s in range(64)])
    assert np.all(qvel == 0) and np.all(np.asarray(state.done) == 0) and np.all(np.asarray(state.reward) == 0)
    assert np.all(np.asarray(state.metrics["success"]) == 0)
    pinch = obs[:, 12:15] / 10 + np.array([0.425, 0, 0])
    assert np.all(pinch >= ARM_SAMPLING_BOUNDS[0] - 1e-3) and np.all(pinch <= ARM_SAMPLING_BOUNDS[1] + 1e-3)
    cpu_pinch = cpu_obs[:, 12:15] / 10 + np.array([0.425, 0, 0])
    # Uniform box: means agree within ~4 standard errors of the 64 CPU samples.
    tolerance = 4 * (ARM_SAMPLING_BOUNDS[1] - ARM_SAMPLING_BOUNDS[0]) / np.sqrt(12 * 64)
    assert np.all(np.abs(pinch.mean(0) - cpu_pinch.mean(0)) <= tolerance), (pinch.mean(0), cpu_pinch.mean(0))
    cube_offset = qpos[:, 14:16] - env.init_xyzs[0, :2]
    assert np.all(np.abs(cube_offset) <= 0.01 + 1e-6) and np.abs(cube_offset).max() > 0.008
    np.testing.assert_allclose(qpos[:, 16], 0.02, atol=1e-6)
    cpu_offset = cpu_obs[:, 19:21] / 10 + np.array([0.425, 0]) - env.init_xyzs[0, :2]
    assert np.all(np.abs(cpu_offset) <= 0.01 + 1e-6)
    for yaw_cos_sin in (obs[:, 26:28], obs[:, 15:17]):  # cube yaw and pinch yaw: uniform on the circle
        assert np.abs(yaw_cos_sin.mean(0)).max() < 0.15
    np.testing.assert_array_equal(obs[:, 17:19], 0.0)  # gripper open, no contact, as OGBench
    np.testing.assert_array_equal(cpu_obs[:, 17:19], 0.0)
    np.testing.assert_array_equal(obs[:, 6:12], 0.0)  # joint velocities zero, as the CPU env's
    np.testing.assert_array_equal(cpu_obs[:, 6:12], 0.0)


def test_step_matches_cpu_env_and_uses_pre_timing(single, play):
    env, cpu = single["env"], single["cpu"]
    qpos, qvel, _ = play
    starts_q, starts_v = qpos[:4].copy(), qvel[:4].copy()
    starts_q[3, 14:17] = env.goal_xyzs[0]  # a state whose cube sits on its goal: terminates on the next step
    starts_v[3] = 0.0
    actions = np.random.default_rng(0).uniform(-1, 1, (4, 3, 5))
    state = single["reset_to"](jax.random.split(jax.random.PRNGKey(0), 4), *_batch(starts_q, starts_v))
    ours = []
    for t in range(3):
        state = single["step"](state, jnp.asarray(actions[:, t], jnp.float32))
        ours.append((np.asarray(state.obs), np.asarray(state.reward), np.asarray(state.done),
                     np.asarray(state.metrics["success"])))
    for i in range(4):
        cube_reference.cpu_set_state(cpu, starts_q[i], starts_v[i])
        theirs = cube_reference.cpu_rollout(cpu, actions[i])
        for t in range(3):
            obs, reward, done, success = (x[i] for x in ours[t])
            assert reward == theirs["reward"][t] and done == theirs["terminated"][t] == success
            assert done == theirs["success"][t]
            pinch_gap = np.linalg.norm(obs[12:15] - theirs["obs"][t][12:15]) / 10
            cube_gap = np.linalg.norm(obs[19:22] - theirs["obs"][t][19:22]) / 10
            assert pinch_gap < 5e-3 and cube_gap < 1e-2, (i, t, pinch_gap, cube_gap)
            np.testing.assert_allclose(obs[:6], theirs["obs"][t][:6], atol=0.05)
    assert ours[0][2][3] == 1.0 and ours[0][1][3] == 0.0  # pre timing: the goal state's own step ends it
    assert np.all(ours[0][2][:3] == 0.0)


def test_reset_to_rejects_bad_shapes(single):
    with pytest.raises(ValueError, match="qpos of shape"):
        single["env"].reset_to(jax.random.PRNGKey(0), np.zeros(5), np.zeros(20))
