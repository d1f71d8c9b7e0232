"""OGBench's CPU antsoccer env as the reference for our MJX port: agreement on matched states and actions.

Each function takes our env and an `ogbench` CPU env of the same task and returns plain numbers or arrays, so
tests/test_antsoccer*.py assert on them and benchmarks/antsoccer_fidelity.py, navigate_transfer.py and
antsoccer_expert_transfer.py record them (scripts find this module beside them, pytest through the `pythonpath`
entry in pyproject.toml). The CPU env is driven through its unwrapped gymnasium env: `set_state` places it on a
given (qpos, qvel), `step` applies OGBench's own reward, success and termination.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from envs.locomotion import navigate
from envs.locomotion.antsoccer import AGENT_XY, AntSoccerEnv
from envs.locomotion.expert_tasks import NQ


def make_cpu_env(task_id: int) -> Any:
    """OGBench's CPU env for the task (no dataset download), reset once so its goal is set."""
    import ogbench

    env = ogbench.make_env_and_datasets(f"antsoccer-arena-navigate-singletask-task{task_id}-v0", env_only=True)
    env.reset(seed=0)
    return env.unwrapped


def cpu_resets(cpu_env: Any, num_resets: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(qpos, qvel) of `num_resets` OGBench resets; ogbench draws its xy noise from numpy's global rng."""
    np.random.seed(seed)
    states = []
    for k in range(num_resets):
        cpu_env.reset(seed=seed + k)
        states.append((cpu_env.data.qpos.copy(), cpu_env.data.qvel.copy()))
    qpos, qvel = zip(*states)
    return np.stack(qpos), np.stack(qvel)


def cpu_rollout(cpu_env: Any, qpos: np.ndarray, qvel: np.ndarray, actions: np.ndarray) -> dict[str, np.ndarray]:
    """Step the CPU env from (qpos, qvel) through `actions`; per step obs, reward, terminated."""
    cpu_env.set_state(qpos, qvel)
    obs, rewards, terminated = [], [], []
    for action in actions:
        ob, reward, term, _, _ = cpu_env.step(action)
        obs.append(ob)
        rewards.append(reward)
        terminated.append(term)
    return {"obs": np.stack(obs), "reward": np.asarray(rewards, np.float32),
            "terminated": np.asarray(terminated, bool)}


def make_mjx_rollout(env: AntSoccerEnv):
    """Jitted (qpos, qvel, actions[T, 8]) -> per-step obs, reward, done of our env: compiles once per env."""

    @jax.jit
    def rollout(qpos, qvel, actions):
        state = env.reset_to(jax.random.PRNGKey(0), qpos, qvel)

        def body(state, action):
            state = env.step(state, action)
            return state, (state.obs, state.reward, state.done)

        _, (obs, reward, done) = jax.lax.scan(body, state, actions)
        return {"obs": obs, "reward": reward, "terminated": done.astype(bool)}

    return lambda qpos, qvel, actions: jax.tree.map(np.asarray, rollout(jnp.asarray(qpos, jnp.float32),
                                                                        jnp.asarray(qvel, jnp.float32),
                                                                        jnp.asarray(actions, jnp.float32)))


def observation_gap(env: AntSoccerEnv, cpu_env: Any, num_states: int, seed: int) -> float:
    """Max |obs_MJX − obs_CPU| with both envs placed on the same OGBench reset states."""
    qpos, qvel = cpu_resets(cpu_env, num_states, seed)
    ours = np.asarray(jax.jit(jax.vmap(lambda q, v: env.reset_to(jax.random.PRNGKey(0), q, v).obs))(
        jnp.asarray(qpos, jnp.float32), jnp.asarray(qvel, jnp.float32)))
    cpu_obs = np.concatenate([qpos, qvel], axis=1)
    return float(np.abs(ours - cpu_obs).max())


def reset_statistics(env: AntSoccerEnv, cpu_env: Any, num_resets: int, seed: int) -> dict[str, Any]:
    """Mean and std per qpos/qvel coordinate of MJX and CPU resets, and their largest differences."""
    cpu_qpos, cpu_qvel = cpu_resets(cpu_env, num_resets, seed)
    states = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(seed), num_resets))
    ours = np.asarray(states.obs)  # qpos ‖ qvel as sampled (data.qpos holds MJX's normalised quaternions)
    cpu = np.concatenate([cpu_qpos, cpu_qvel], axis=1)
    return {"mjx_mean": ours.mean(0).tolist(), "cpu_mean": cpu.mean(0).tolist(),
            "mjx_std": ours.std(0).tolist(), "cpu_std": cpu.std(0).tolist(),
            "max_mean_gap": float(np.abs(ours.mean(0) - cpu.mean(0)).max()),
            "max_std_gap": float(np.abs(ours.std(0) - cpu.std(0)).max()),
            "mjx_min": ours.min(0).tolist(), "mjx_max": ours.max(0).tolist(),
            "cpu_min": cpu.min(0).tolist(), "cpu_max": cpu.max(0).tolist(), "num_resets": num_resets}


def navigate_cpu_rollouts(env: AntSoccerEnv, cpu_env: Any, apply_fns: tuple, params: tuple, rng: jax.Array,
                          num_episodes: int, steps_per_episode: int) -> dict[str, np.ndarray]:
    """The navigate collector stepped in OGBench's CPU env: `navigate.rollout_episodes`' actions and statistics
    arrays ([episodes, steps]) for the same episode keys. Each episode starts from the MJX episode's start state
    and draws its noise and goals from the same keys, so the two are paired until the physics parts them."""
    ant_geoms, ball_geoms = navigate.ant_and_ball_geoms(cpu_env.model)
    states, rules = jax.jit(jax.vmap(lambda key: navigate.start_episode(env, key)))(
        jax.random.split(rng, num_episodes))
    choose = jax.jit(lambda rule, raw_obs: navigate.choose_action(apply_fns, params, rule, raw_obs))
    advance = jax.jit(navigate.advance_rules)
    episodes = []
    for i in range(num_episodes):
        rule = jax.tree.map(lambda x: x[i], rules)
        start = np.asarray(states.obs[i], np.float64)
        cpu_env.set_state(start[:NQ], start[NQ:])
        steps = {key: [] for key in ("actions", "qpos", "success", "modes", "touching_ball")}
        for step in range(steps_per_episode):
            raw_obs = np.concatenate([cpu_env.data.qpos, cpu_env.data.qvel]).astype(np.float32)
            steps["touching_ball"].append(bool(navigate.ant_ball_contact(cpu_env.data.contact, ant_geoms,
                                                                          ball_geoms, xp=np)))
            action, mode, success, keys = choose(rule, raw_obs)
            cpu_env.step(np.asarray(action, np.float64))
            rule = advance(rule, keys, step, raw_obs[AGENT_XY], cpu_env.data.qpos[AGENT_XY].astype(np.float32),
                           success)
            for key, value in (("actions", action), ("qpos", raw_obs[:NQ]), ("success", success), ("modes", mode)):
                steps[key].append(np.asarray(value))
        episodes.append(steps)
    return {key: np.stack([np.stack(e[key]) for e in episodes]) for key in episodes[0]}
