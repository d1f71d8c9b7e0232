"""The two expert training tasks behind antsoccer's navigate data, on the antsoccer arena's own model.

OGBench's navigate collector drives two SAC experts that it trained elsewhere (an ant walking in a commanded
direction, 'online-ant-xy', and an ant dribbling a ball on an open plane, 'online-antball'); their weights are
not public. We train our own on the arena itself, so the experts see exactly the dynamics they will collect
data in. Both tasks reuse `AntSoccerEnv` whole: its model (walls, ball), its noisy reset and its physics step;
they only change where the agent, ball and goal start, what the policy observes and the reward.

Observations are the ones OGBench's collector feeds its experts (so `navigate.py` and training agree by
construction, through `walker_observation` / `dribbler_observation`):
- walker (29): ant qpos without xy (13) ‖ ant qvel (14) ‖ unit direction to the target. The walker never sees
  the distance, only the heading, as OGBench's ant-xy expert.
- dribbler (42): ant qpos without xy (13) ‖ ball z, quat (5) ‖ all qvel (20) ‖ ball − ant xy ‖ goal − ball xy,
  with the goal pulled to at most 10 from the ball (OGBench's virtual goal: the expert is never asked more).

Rewards are dense, as OGBench's expert tasks: walker = velocity toward the target (displacement along the
direction to the target, / dt — OGBench's ant-xy reward with the direction pointing at the goal, in m/s);
dribbler = OGBench's AntBallEnv reward, 10 · (2.5 · ball-to-goal progress + ant-to-ball progress). Success
(walker: ant within 0.5 of the target; dribbler: ball within 0.5 of the goal) draws a new goal in the same
episode, as the navigate collector does, so the learning curve counts goals reached per episode. Episodes end
when the ant is unhealthy (torso height outside [0.2, 1.0], flipped or jumping, OGBench's AntEnv rule) or at
the time limit (walker 500 steps, dribbler OGBench's 200).
"""

from __future__ import annotations

import abc

import jax
import jax.numpy as jnp

from envs.base import Env, State
from envs.locomotion.antsoccer import AGENT_XY, ARENA_MAX, ARENA_MIN, BALL_RADIUS, BALL_XY, GOAL_TOLERANCE, \
    MAZE_OFFSET, MAZE_UNIT, XY_NOISE, AntSoccerEnv

NQ = 22  # ant 15 (xyz, quat, 8 joints) + ball 7
ACTION_SIZE = 8  # the ant's 8 hip/ankle motors
ANT_QPOS_NO_XY = slice(2, 15)
BALL_QPOS_NO_XY = slice(17, NQ)  # ball z and quaternion
ANT_QVEL = slice(NQ, NQ + 14)
ALL_QVEL = slice(NQ, NQ + 20)
WALKER_OBS_SIZE = 13 + 14 + 2
DRIBBLER_OBS_SIZE = 13 + 5 + 20 + 2 + 2
MAX_DRIBBLE_DISTANCE = 10.0  # OGBench's virtual-goal cap for the dribbling expert
HEALTHY_Z = (0.2, 1.0)  # torso height range of OGBench's AntEnv
DRIBBLER_BALL_OFFSET = 2.0  # ball starts within ± this of the ant (OGBench's AntBallEnv)
# The arena map's free cells (row i, column j), 1..6 each: OGBench's `all_cells` for antsoccer-arena.
FREE_CELLS = jnp.asarray([(i, j) for i in range(1, 7) for j in range(1, 7)], jnp.int32)


def cells_to_xy(cells: jax.Array) -> jax.Array:
    """World xy of cell centres, cells [..., 2] as (i, j) (OGBench's ij_to_xy, vectorised)."""
    cells = cells.astype(jnp.float32)
    return jnp.stack([cells[..., 1] * MAZE_UNIT - MAZE_OFFSET, cells[..., 0] * MAZE_UNIT - MAZE_OFFSET], axis=-1)


def random_cell_xy(rng: jax.Array, noise: float) -> jax.Array:
    """Centre of a uniformly random free cell plus U(±noise) on x and y (OGBench's add_noise: noise 1)."""
    cell_rng, noise_rng = jax.random.split(rng)
    cell = FREE_CELLS[jax.random.randint(cell_rng, (), 0, FREE_CELLS.shape[0])]
    return cells_to_xy(cell) + jax.random.uniform(noise_rng, (2,), minval=-noise, maxval=noise)


def distinct_cells_xy(rng: jax.Array, count: int) -> jax.Array:
    """[count, 2] xy of `count` distinct random free cells, each centre + U(±1) (OGBench's navigate starts)."""
    cell_rng, noise_rng = jax.random.split(rng)
    cells = FREE_CELLS[jax.random.choice(cell_rng, FREE_CELLS.shape[0], (count,), replace=False)]
    return cells_to_xy(cells) + jax.random.uniform(noise_rng, (count, 2), minval=-XY_NOISE, maxval=XY_NOISE)


def unit(vector: jax.Array) -> jax.Array:
    """`vector / (‖vector‖ + 1e-6)`, OGBench's goal direction."""
    return vector / (jnp.linalg.norm(vector, axis=-1, keepdims=True) + 1e-6)


def walker_observation(raw_obs: jax.Array, target_xy: jax.Array) -> jax.Array:
    """What the walker sees: ant qpos without xy ‖ ant qvel ‖ unit direction from the ant to `target_xy`."""
    direction = unit(target_xy - raw_obs[..., AGENT_XY])
    return jnp.concatenate([raw_obs[..., ANT_QPOS_NO_XY], raw_obs[..., ANT_QVEL], direction], axis=-1)


def capped_goal(ball_xy: jax.Array, goal_xy: jax.Array) -> jax.Array:
    """The goal, or the point `MAX_DRIBBLE_DISTANCE` from the ball toward it if farther (OGBench's virtual goal)."""
    offset = goal_xy - ball_xy
    distance = jnp.linalg.norm(offset, axis=-1, keepdims=True)
    return jnp.where(distance > MAX_DRIBBLE_DISTANCE, ball_xy + MAX_DRIBBLE_DISTANCE * offset / distance, goal_xy)


def dribbler_observation(raw_obs: jax.Array, goal_xy: jax.Array) -> jax.Array:
    """What the dribbler sees: ant qpos without xy ‖ ball z, quat ‖ qvel ‖ ball − ant ‖ capped goal − ball."""
    agent_xy, ball_xy = raw_obs[..., AGENT_XY], raw_obs[..., BALL_XY]
    return jnp.concatenate([raw_obs[..., ANT_QPOS_NO_XY], raw_obs[..., BALL_QPOS_NO_XY], raw_obs[..., ALL_QVEL],
                            ball_xy - agent_xy, capped_goal(ball_xy, goal_xy) - ball_xy], axis=-1)


def is_healthy(qpos: jax.Array) -> jax.Array:
    return (qpos[..., 2] >= HEALTHY_Z[0]) & (qpos[..., 2] <= HEALTHY_Z[1])


def walker_reward(prev_qpos: jax.Array, qpos: jax.Array, target_xy: jax.Array, dt: float) -> jax.Array:
    """Velocity toward the target: the ant's displacement along the direction it had to the target, / dt."""
    prev_xy = prev_qpos[..., AGENT_XY]
    return jnp.sum((qpos[..., AGENT_XY] - prev_xy) * unit(target_xy - prev_xy), axis=-1) / dt


def dribbler_reward(prev_qpos: jax.Array, qpos: jax.Array, goal_xy: jax.Array) -> jax.Array:
    """OGBench's AntBallEnv reward: 10 · (2.5 · decrease of ball–goal distance + decrease of ant–ball distance)."""
    def distances(q):
        ball_xy = q[..., BALL_XY]
        return jnp.linalg.norm(ball_xy - goal_xy, axis=-1), jnp.linalg.norm(q[..., AGENT_XY] - ball_xy, axis=-1)

    (prev_ball_goal, prev_agent_ball), (ball_goal, agent_ball) = distances(prev_qpos), distances(qpos)
    return 10.0 * (2.5 * (prev_ball_goal - ball_goal) + (prev_agent_ball - agent_ball))


def walker_success(qpos: jax.Array, target_xy: jax.Array) -> jax.Array:
    return jnp.linalg.norm(qpos[..., AGENT_XY] - target_xy, axis=-1) <= GOAL_TOLERANCE


def dribbler_success(qpos: jax.Array, goal_xy: jax.Array) -> jax.Array:
    return jnp.linalg.norm(qpos[..., BALL_XY] - goal_xy, axis=-1) <= GOAL_TOLERANCE


def place_in_arena(arena: AntSoccerEnv, rng: jax.Array, agent_xy: jax.Array, ball_xy: jax.Array) -> State:
    """The arena's own noisy reset (qpos0 + U(±0.1), qvel 0.1·N(0, 1)) with the ant and ball moved to the given xy.

    Only the raw observation of `arena.reset` is used (its qpos ‖ qvel as sampled), so under `jit` its
    forward pass is dead code and one `reset_to` is all that runs.
    """
    noise_rng, rng = jax.random.split(rng)
    raw = arena.reset(noise_rng).obs
    qpos = raw[:NQ].at[AGENT_XY].set(agent_xy).at[BALL_XY].set(ball_xy)
    return arena.reset_to(rng, qpos, raw[NQ:])


class ArenaExpertTask(Env):
    """A goal task on the antsoccer arena; subclasses define the start, goal, observation, reward and success."""

    observation_size_: int

    def __init__(self, **arena_kwargs):
        self.arena = AntSoccerEnv(1, **arena_kwargs)  # task 1's goal marker is visual only (contype 0)
        self.mj_model, self.mjx_model = self.arena.mj_model, self.arena.mjx_model
        self.dt = float(self.mj_model.opt.timestep) * self.arena.num_substeps

    @property
    def observation_size(self) -> int:
        return self.observation_size_

    @property
    def action_size(self) -> int:
        return self.arena.action_size

    def reward_and_success(self, qpos: jax.Array) -> tuple[jax.Array, jax.Array]:
        raise ValueError("expert tasks draw a goal per episode: use their reward/success functions with the goal "
                         "in state.info['goal'].")

    # Task definition, per subclass.
    @abc.abstractmethod
    def start_positions(self, rng: jax.Array) -> tuple[jax.Array, jax.Array]:
        """(agent xy, ball xy) at reset."""

    @abc.abstractmethod
    def new_goal(self, rng: jax.Array, qpos: jax.Array) -> jax.Array:
        """A goal xy for an episode, or right after a success, given the state's qpos."""

    @abc.abstractmethod
    def observe(self, raw_obs: jax.Array, goal_xy: jax.Array) -> jax.Array:
        """The policy's observation from the arena's qpos ‖ qvel and the goal."""

    @abc.abstractmethod
    def task_reward(self, prev_qpos: jax.Array, qpos: jax.Array, goal_xy: jax.Array) -> jax.Array:
        """Dense reward of the transition prev_qpos -> qpos."""

    @abc.abstractmethod
    def success(self, qpos: jax.Array, goal_xy: jax.Array) -> jax.Array:
        """Whether the goal is reached in this state."""

    # Env protocol.
    def _with_goal(self, raw: State, goal_xy: jax.Array, rng: jax.Array) -> State:
        return raw.replace(obs=self.observe(raw.obs, goal_xy), info={**raw.info, "rng": rng, "goal": goal_xy})

    def reset_to(self, rng: jax.Array, qpos: jax.Array, qvel: jax.Array, goal_xy: jax.Array | None = None) -> State:
        """A state from (qpos, qvel); a goal drawn from the task's distribution unless given."""
        goal_rng, rng = jax.random.split(rng)
        raw = self.arena.reset_to(rng, qpos, qvel)
        goal_xy = self.new_goal(goal_rng, raw.data.qpos) if goal_xy is None else jnp.asarray(goal_xy, jnp.float32)
        state = self._with_goal(raw, goal_xy, rng)
        return state.replace(metrics={"success": jnp.zeros(())})

    def reset(self, rng: jax.Array) -> State:
        start_rng, place_rng, goal_rng, rng = jax.random.split(rng, 4)
        agent_xy, ball_xy = self.start_positions(start_rng)
        raw = place_in_arena(self.arena, place_rng, agent_xy, ball_xy)
        state = self._with_goal(raw, self.new_goal(goal_rng, raw.data.qpos), rng)
        return state.replace(metrics={"success": jnp.zeros(())})

    def outcome(self, rng: jax.Array, prev_qpos: jax.Array, qpos: jax.Array, goal_xy: jax.Array):
        """(reward, success, next goal, done) of the transition prev_qpos -> qpos: a new goal right after a
        success, done when the ant is unhealthy. No physics, so it is testable on constructed states."""
        success = self.success(qpos, goal_xy)
        next_goal = jnp.where(success, self.new_goal(rng, qpos), goal_xy)
        return (self.task_reward(prev_qpos, qpos, goal_xy), success.astype(jnp.float32), next_goal,
                (~is_healthy(qpos)).astype(jnp.float32))

    def step(self, state: State, action: jax.Array) -> State:
        """The arena's physics step, then the task's `outcome`."""
        rng, goal_rng = jax.random.split(state.info["rng"])
        raw = self.arena.step(state, action)
        reward, success, goal_xy, done = self.outcome(goal_rng, state.data.qpos, raw.data.qpos, state.info["goal"])
        stepped = self._with_goal(raw, goal_xy, rng)
        return stepped.replace(reward=reward, done=done, metrics={"success": success})


class WalkerTask(ArenaExpertTask):
    """Walk to a random goal anywhere in the arena (ant, goal: random free cell ± 1; the ball parked in another cell)."""

    episode_length = 500
    observation_size_ = WALKER_OBS_SIZE

    def start_positions(self, rng):
        agent_xy, ball_xy = distinct_cells_xy(rng, 2)
        return agent_xy, ball_xy

    def new_goal(self, rng, qpos):
        return random_cell_xy(rng, XY_NOISE)

    def observe(self, raw_obs, goal_xy):
        return walker_observation(raw_obs, goal_xy)

    def task_reward(self, prev_qpos, qpos, goal_xy):
        return walker_reward(prev_qpos, qpos, goal_xy, self.dt)

    def success(self, qpos, goal_xy):
        return walker_success(qpos, goal_xy)


class DribblerTask(ArenaExpertTask):
    """Push the ball to a goal ≤ 10 away: ant at a random free cell ± 1, ball within ± 2 of it, goal a random
    free cell ± 1 pulled to at most 10 from the ball (the goals the navigate collector asks for)."""

    episode_length = 200
    observation_size_ = DRIBBLER_OBS_SIZE

    def start_positions(self, rng):
        agent_rng, ball_rng = jax.random.split(rng)
        agent_xy = random_cell_xy(agent_rng, XY_NOISE)
        offset = jax.random.uniform(ball_rng, (2,), minval=-DRIBBLER_BALL_OFFSET, maxval=DRIBBLER_BALL_OFFSET)
        ball_xy = jnp.clip(agent_xy + offset, ARENA_MIN + BALL_RADIUS, ARENA_MAX - BALL_RADIUS)
        return agent_xy, ball_xy

    def new_goal(self, rng, qpos):
        return capped_goal(qpos[BALL_XY], random_cell_xy(rng, XY_NOISE))

    def observe(self, raw_obs, goal_xy):
        return dribbler_observation(raw_obs, goal_xy)

    def task_reward(self, prev_qpos, qpos, goal_xy):
        return dribbler_reward(prev_qpos, qpos, goal_xy)

    def success(self, qpos, goal_xy):
        return dribbler_success(qpos, goal_xy)


TASKS = {"walker": WalkerTask, "dribbler": DribblerTask}


def make_task(name: str, **arena_kwargs) -> ArenaExpertTask:
    """`walker` or `dribbler`; kwargs (iterations, ls_iterations, walls, ...) go to the arena's AntSoccerEnv."""
    if name not in TASKS:
        raise ValueError(f"unknown expert task {name!r}; use one of {', '.join(TASKS)}.")
    return TASKS[name](**arena_kwargs)


def make_walker(task_id: int = 1, **arena_kwargs) -> WalkerTask:
    """Registry factory (`antsoccer-walker-expert`); kwargs go to the arena's AntSoccerEnv."""
    return WalkerTask(**arena_kwargs)


def make_dribbler(task_id: int = 1, **arena_kwargs) -> DribblerTask:
    """Registry factory (`antsoccer-dribbler-expert`); kwargs go to the arena's AntSoccerEnv."""
    return DribblerTask(**arena_kwargs)
