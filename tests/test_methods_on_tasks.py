"""Every method on every task's shapes and config, as the CLI builds it with the course's flags: the task's own
hyper-parameters apply (cube α 300, antsoccer α 10 and γ 0.995, IFQL's N 32 / 64), updates stay finite and acting
returns bounded actions. The learning itself is tested on the point-mass task; this catches a method that
cannot run on a task before a GPU run finds out."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import configs
import envs

TASKS = ("cube-single-play-singletask-task1-v0", "cube-double-play-singletask-task1-v0",
         "antsoccer-arena-navigate-singletask-task1-v0")
# Each method with the flag the course sets for it (`--alpha`, `--expectile`, `--noise-scale`, `--inv-temp`).
COURSE_FLAGS = {"sacbc": {"alpha": 2.5}, "fql": {}, "ifql": {"expectile": 0.9}, "dsrl": {"noise_scale": 0.8},
                "qsm": {"inv_temp": 30.0, "alpha": 30.0}}
TINY = {"hidden_dims": (32, 32), "batch_size": 16}


@pytest.fixture(scope="module")
def task_shapes() -> dict[str, tuple[int, int]]:
    made = {task: envs.make(task) for task in TASKS}
    return {task: (env.observation_size, env.action_size) for task, env in made.items()}


def test_the_tasks_have_ogbench_shapes(task_shapes):
    assert [task_shapes[task] for task in TASKS] == [(28, 5), (37, 5), (42, 8)]


@pytest.mark.parametrize("task", TASKS)
@pytest.mark.parametrize("name", sorted(COURSE_FLAGS))
def test_method_runs_on_task(name, task, task_shapes):
    from mjx_o2o.agents import get_agent

    agent = get_agent(name)
    config = configs.agent_config(name, task, overrides={**COURSE_FLAGS[name], **TINY})
    for field, value in COURSE_FLAGS[name].items():
        assert getattr(config, field) == value
    antsoccer = task.startswith("antsoccer")
    assert config.discount == (0.995 if antsoccer else 0.99)
    if name == "fql":
        assert config.alpha == (10.0 if antsoccer else 300.0)
    if name == "ifql":
        assert config.num_samples == (64 if antsoccer else 32)

    obs_size, action_size = task_shapes[task]
    rng = np.random.default_rng(0)
    batch = {"observations": rng.normal(size=(16, obs_size)), "next_observations": rng.normal(size=(16, obs_size)),
             "actions": rng.uniform(-1, 1, size=(16, action_size)), "rewards": -np.ones(16),
             "terminals": np.zeros(16), "masks": np.ones(16)}
    batch = {k: jnp.asarray(v, jnp.float32) for k, v in batch.items()}
    state = agent.init(jax.random.PRNGKey(0), obs_size, action_size, config)
    update = jax.jit(agent.update)
    for i in range(3):
        state, metrics = update(state, batch, jax.random.PRNGKey(i + 1))
    for key, value in metrics.items():
        assert np.isfinite(np.asarray(value)).all(), key
    for deterministic in (False, True):
        actions = np.asarray(jax.jit(agent.act, static_argnums=3)(state, batch["observations"],
                                                                  jax.random.PRNGKey(9), deterministic))
        assert actions.shape == (16, action_size) and np.all(np.abs(actions) <= 1.0)
