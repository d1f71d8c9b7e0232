"""OGBench's antsoccer-arena 'navigate' data: two experts take turns, all episodes at once inside `jit`.

Per episode (OGBench's `generate_antsoccer.py`, navigate mode): ant, ball and goal start in three distinct
random free cells (± 1 noise each). Every step the ant walks to the ball while it is more than 2 away, else
dribbles it toward the goal (pulled to ≤ 10 from the ball: the dribbler's virtual goal); the expert's
deterministic action gets N(0, 0.2) noise and is clipped to [-1, 1]. When the ball is at the goal (OGBench's
'pre' success: the state before the action) a new goal is drawn (random free cell ± 1). When the ant has moved
less than 2 from every one of its last 150 positions (after step 150), it walks to a random cell centre
instead until within 0.5 of it (the stuck detector). Episodes never terminate early: `terminals` marks each
episode's last step, as in OGBench's 1000 × 1001 dataset.

The experts are `(apply_fn, params)` pairs, `apply_fn(params, obs) -> action`. They are learned policies, so the
caller brings them (`mjx_o2o.experts.load_experts` reads what `mjx-o2o experts train` wrote; `mjx-o2o data
generate` does that itself): envs/ stays free of the learning code.
"""

from __future__ import annotations

from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from envs.locomotion.antsoccer import AGENT_XY, BALL_XY, GOAL_TOLERANCE, XY_NOISE, AntSoccerEnv
from envs.locomotion.expert_tasks import NQ, distinct_cells_xy, dribbler_observation, dribbler_success, \
    place_in_arena, random_cell_xy, walker_observation

WALK_TO_BALL, DRIBBLE, WALK_TO_VIRTUAL_GOAL = 0, 1, 2
ACTION_NOISE = 0.2
DRIBBLE_DISTANCE = 2.0  # dribble once the ant is within this of the ball
STUCK_WINDOW = 150  # steps of position history the stuck detector looks at
STUCK_RADIUS = 2.0


def select_mode(agent_xy: jax.Array, ball_xy: jax.Array, has_virtual_goal: jax.Array) -> jax.Array:
    """Which expert acts: walk to the virtual goal if one is set, else walk to a ball > 2 away, else dribble."""
    far = jnp.linalg.norm(agent_xy - ball_xy, axis=-1) > DRIBBLE_DISTANCE
    return jnp.where(has_virtual_goal, WALK_TO_VIRTUAL_GOAL, jnp.where(far, WALK_TO_BALL, DRIBBLE))


def is_stuck(step: jax.Array, recent_xy: jax.Array, next_xy: jax.Array, has_virtual_goal: jax.Array) -> jax.Array:
    """OGBench's stuck test: past step 150, no virtual goal, and the new position within 2 of all of the last 150."""
    within = jnp.max(jnp.linalg.norm(recent_xy - next_xy, axis=-1)) <= STUCK_RADIUS
    return (step > STUCK_WINDOW) & ~has_virtual_goal & within


def start_positions(rng: jax.Array) -> tuple[jax.Array, jax.Array, jax.Array]:
    """(agent, ball, goal) xy: three distinct free cells, each centre + U(±1)."""
    xy = distinct_cells_xy(rng, 3)
    return xy[0], xy[1], xy[2]


def ant_and_ball_geoms(model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
    """Geom ids of the ant (every body but the world and the ball) and of the ball, in `model`'s numbering."""
    ball_body = model.geom_bodyid[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "ball")]
    return np.flatnonzero(~np.isin(model.geom_bodyid, [0, ball_body])), np.flatnonzero(model.geom_bodyid == ball_body)


def ant_ball_contact(contact, ant_geoms: np.ndarray, ball_geoms: np.ndarray, xp=jnp):
    """Whether any contact (geom1, geom2, dist) pairs an ant geom with the ball at distance <= 0; `xp` is jnp for
    an MJX state's contacts, np for a C MuJoCo `data.contact`."""
    pairs = (xp.isin(contact.geom1, ant_geoms) & xp.isin(contact.geom2, ball_geoms)) | \
            (xp.isin(contact.geom2, ant_geoms) & xp.isin(contact.geom1, ball_geoms))
    return xp.any(pairs & (contact.dist <= 0.0))


def touches_ball(env: AntSoccerEnv, data) -> jax.Array:
    """Whether any ant geom is in contact (distance <= 0) with the ball in this MJX state."""
    return ant_ball_contact(data._impl.contact, *ant_and_ball_geoms(env.mj_model))


class Rules(NamedTuple):
    """The collector's own state between steps: the goal, the stuck detector's virtual goal and position history."""
    goal_xy: jax.Array
    virtual_goal_xy: jax.Array
    has_virtual_goal: jax.Array
    recent_xy: jax.Array
    rng: jax.Array


def start_episode(env: AntSoccerEnv, rng: jax.Array):
    """An episode's first MJX state (ant and ball in distinct random cells) and its rules (goal in a third)."""
    rng, start_rng, place_rng = jax.random.split(rng, 3)
    agent_xy, ball_xy, goal_xy = start_positions(start_rng)
    state = place_in_arena(env, place_rng, agent_xy, ball_xy)
    return state, Rules(goal_xy, jnp.zeros(2), jnp.zeros((), bool), jnp.zeros((STUCK_WINDOW, 2)), rng)


def choose_action(apply_fns: tuple, params: tuple, rules: Rules, raw_obs: jax.Array):
    """The noisy action for the state with raw observation qpos ‖ qvel, its mode, the goal's success before the
    action (OGBench's 'pre' success), and the keys `advance_rules` draws new goals with."""
    (walker_apply, dribbler_apply), (walker_params, dribbler_params) = apply_fns, params
    rng, noise_rng, goal_rng, virtual_rng = jax.random.split(rules.rng, 4)
    qpos = raw_obs[:NQ]
    mode = select_mode(qpos[AGENT_XY], qpos[BALL_XY], rules.has_virtual_goal)
    walk_target = jnp.where(mode == WALK_TO_VIRTUAL_GOAL, rules.virtual_goal_xy, qpos[BALL_XY])
    walk = walker_apply(walker_params, walker_observation(raw_obs, walk_target))
    dribble = dribbler_apply(dribbler_params, dribbler_observation(raw_obs, rules.goal_xy))
    action = jnp.where(mode == DRIBBLE, dribble, walk)
    action = jnp.clip(action + ACTION_NOISE * jax.random.normal(noise_rng, action.shape), -1.0, 1.0)
    return action, mode, dribbler_success(qpos, rules.goal_xy), (rng, goal_rng, virtual_rng)


def advance_rules(rules: Rules, keys: tuple, step: jax.Array, agent_xy: jax.Array, next_agent_xy: jax.Array,
                  success: jax.Array) -> Rules:
    """The rules after a step: a new goal on success, the virtual goal set when stuck and cleared when reached."""
    rng, goal_rng, virtual_rng = keys
    has_virtual_goal = rules.has_virtual_goal & (
        jnp.linalg.norm(rules.virtual_goal_xy - next_agent_xy) > GOAL_TOLERANCE)
    goal_xy = jnp.where(success, random_cell_xy(goal_rng, XY_NOISE), rules.goal_xy)
    stuck = is_stuck(step, rules.recent_xy, next_agent_xy, has_virtual_goal)
    virtual_goal_xy = jnp.where(stuck, random_cell_xy(virtual_rng, 0.0), rules.virtual_goal_xy)
    recent_xy = rules.recent_xy.at[step % STUCK_WINDOW].set(agent_xy)
    return Rules(goal_xy, virtual_goal_xy, has_virtual_goal | stuck, recent_xy, rng)


@partial(jax.jit, static_argnums=(0, 1, 4, 5))
def rollout_episodes(env: AntSoccerEnv, apply_fns: tuple, params: tuple, rng: jax.Array, num_episodes: int,
                     steps_per_episode: int) -> dict[str, jax.Array]:
    """[episodes, steps] arrays of observations, actions, qpos, qvel, and for statistics the acting mode
    (`select_mode`), the goal success of the state and whether the ant touches the ball."""

    def episode(rng):
        def body(carry, step):
            state, rules = carry
            raw_obs = state.obs
            action, mode, success, keys = choose_action(apply_fns, params, rules, raw_obs)
            next_state = env.step(state, action)
            rules = advance_rules(rules, keys, step, raw_obs[AGENT_XY], next_state.obs[AGENT_XY], success)
            # qpos, qvel as the observation holds them: at an episode's start OGBench's too are unnormalised
            return (next_state, rules), {"observations": raw_obs, "actions": action, "qpos": raw_obs[:NQ],
                                         "qvel": raw_obs[NQ:], "modes": mode, "success": success,
                                         "touching_ball": touches_ball(env, state.data)}

        _, steps = jax.lax.scan(body, start_episode(env, rng), jnp.arange(steps_per_episode))
        return steps

    return jax.vmap(episode)(jax.random.split(rng, num_episodes))


def navigate_statistics(steps: dict[str, jax.Array]) -> dict[str, float]:
    """Dataset statistics of `rollout_episodes` output: ball displacement per episode (start to end, m), goals
    reached per episode, and the fractions of steps touching the ball and in each mode."""
    ball_xy = np.asarray(steps["qpos"])[..., BALL_XY]
    goals = np.asarray(steps["success"], np.float64).sum(axis=1)  # each success moves the goal
    modes = np.asarray(steps["modes"])
    return {"ball_displacement_per_episode": float(np.linalg.norm(ball_xy[:, -1] - ball_xy[:, 0], axis=-1).mean()),
            "goals_per_episode": float(goals.mean()),
            "touching_ball_fraction": float(np.asarray(steps["touching_ball"]).mean()),
            "walk_to_ball_fraction": float((modes == WALK_TO_BALL).mean()),
            "dribble_fraction": float((modes == DRIBBLE).mean()),
            "walk_to_virtual_goal_fraction": float((modes == WALK_TO_VIRTUAL_GOAL).mean())}


STATISTICS_KEYS = ("modes", "success", "touching_ball")  # per-step collector info, "navigate/<key>" in the arrays


def dataset_statistics(arrays: dict[str, np.ndarray], num_episodes: int, steps_per_episode: int) -> dict[str, float]:
    """`navigate_statistics` of `collect_dataset(..., with_statistics=True)` arrays (flat, episode after episode),
    so `mjx-o2o data generate` records them in the manifest without a second rollout."""
    episodes = lambda v: np.asarray(v).reshape(num_episodes, steps_per_episode, *np.shape(v)[1:])
    return navigate_statistics({"qpos": episodes(arrays["qpos"]),
                                **{key: episodes(arrays[f"navigate/{key}"]) for key in STATISTICS_KEYS}})


def collect_dataset(env: AntSoccerEnv, rng: jax.Array, num_episodes: int, steps_per_episode: int,
                    experts: dict, with_statistics: bool = False) -> dict[str, np.ndarray]:
    """OGBench-format arrays of `num_episodes` × `steps_per_episode` navigate steps.

    `experts`: {"walker": (apply_fn, params), "dribbler": (apply_fn, params)}. `with_statistics` adds the
    per-step 'navigate/modes', 'navigate/success' and 'navigate/touching_ball' that `dataset_statistics` reads;
    OGBench's files have none of them.
    """
    if not isinstance(env, AntSoccerEnv):
        raise ValueError(f"the navigate collector drives the antsoccer arena, not {type(env).__name__}; make it "
                         "with envs.make('antsoccer-arena').")
    if set(experts) != {"walker", "dribbler"}:
        raise ValueError(f"the navigate collector needs a 'walker' and a 'dribbler' expert, got {sorted(experts)}; "
                         "load them with mjx_o2o.experts.load_experts().")
    (walker_apply, walker_params), (dribbler_apply, dribbler_params) = experts["walker"], experts["dribbler"]
    steps = rollout_episodes(env, (walker_apply, dribbler_apply), (walker_params, dribbler_params), rng,
                             num_episodes, steps_per_episode)
    flat = lambda key: np.asarray(steps[key], np.float32).reshape(num_episodes * steps_per_episode, -1)
    terminals = np.zeros((num_episodes, steps_per_episode), bool)
    terminals[:, -1] = True
    arrays = {"observations": flat("observations"), "actions": flat("actions"), "terminals": terminals.reshape(-1),
              "qpos": flat("qpos"), "qvel": flat("qvel")}
    if with_statistics:
        arrays.update({f"navigate/{key}": np.asarray(steps[key]).reshape(-1) for key in STATISTICS_KEYS})
    return arrays
