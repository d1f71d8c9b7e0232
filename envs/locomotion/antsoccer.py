"""OGBench's antsoccer-arena (singletask tasks 1-5) in MJX.

The model is built in code from the `ogbench` package's own `ant.xml`, edited as OGBench's `BallEnv` edits
it (arena walls, floor, goal marker, ball). OGBench's 28 wall boxes form one closed square, so they become 4
boxes (`walls="boxes"`: their exact union, bit-identical trajectories in C MuJoCo) or, by default, 4 planes on
the inner faces (`walls="planes"`: same reachable geometry, nothing gets over 2 m walls, but capsule–plane
contacts differ slightly from capsule–box ones; see docs/fidelity.md). Either way the candidate contact
pairs drop from 419 to 83. Physics stays OGBench's: RK4, dt 0.02, 5 substeps per action (10 Hz), Newton with
pyramidal cones; the solver's iteration caps are the speed knob (`AntSoccerEnv`). Importing this module
installs `mjx_fixes.plane_capsule`, without which MJX's friction pyramids on the ant's legs differ from C's.

Semantics follow OGBench's singletask env: observation = qpos ‖ qvel (42), action = 8 torques in [-1, 1] in
OGBench's actuator order, reward = success − 1, success = ball xy within 0.5 of the goal, computed from the
state *before* the action ('pre' timing), and the episode terminates on success.
"""

from __future__ import annotations

import importlib.util
import os
import xml.etree.ElementTree as ET

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from envs.base import RawStateEnv, State, put_model
from envs.locomotion.mjx_fixes import install_plane_capsule_fix

install_plane_capsule_fix()

MAZE_UNIT = 4.0  # side of one arena cell (OGBench's maze_unit)
MAZE_OFFSET = 4.0  # world xy of cell (0, 0) is (-4, -4)
WALL_HEIGHT = 2.0  # OGBench: maze_height 0.5 × maze_unit
ARENA_CELLS = 8  # 8 × 8 cells, the outer ring is wall
ARENA_MIN = -MAZE_OFFSET + MAZE_UNIT / 2  # inner wall faces: the free square is [ARENA_MIN, ARENA_MAX]^2
ARENA_MAX = (ARENA_CELLS - 1) * MAZE_UNIT - MAZE_OFFSET - MAZE_UNIT / 2
GOAL_TOLERANCE = 0.5
XY_NOISE = 1.0  # agent and ball start uniformly within ± this of their task cell's centre
RESET_NOISE_SCALE = 0.1  # OGBench AntEnv: qpos + U(±0.1), qvel + 0.1·N(0, 1)
BALL_RADIUS = 0.25

# Task i: (agent cell, ball cell, goal cell) as (row i, column j) of the arena map.
TASK_CELLS = {
    1: ((1, 6), (2, 3), (5, 2)),
    2: ((2, 2), (5, 5), (2, 2)),
    3: ((6, 1), (2, 3), (6, 6)),
    4: ((6, 6), (1, 1), (6, 1)),
    5: ((4, 6), (6, 2), (1, 6)),
}

BALL_XY = slice(15, 17)
AGENT_XY = slice(0, 2)


def cell_to_xy(cell: tuple[int, int]) -> tuple[float, float]:
    """World xy of an arena cell's centre (OGBench's ij_to_xy)."""
    i, j = cell
    return j * MAZE_UNIT - MAZE_OFFSET, i * MAZE_UNIT - MAZE_OFFSET


def ogbench_ant_xml_path() -> str:
    """Path of `ogbench/locomaze/assets/ant.xml`, found without importing ogbench (and its gymnasium)."""
    spec = importlib.util.find_spec("ogbench")
    if spec is None or not spec.submodule_search_locations:
        raise ImportError("antsoccer needs the ogbench package for its ant.xml: pip install ogbench==1.2.2")
    return os.path.join(list(spec.submodule_search_locations)[0], "locomaze", "assets", "ant.xml")


def _wall_geoms():
    """(name, inner-face centre xy, (plane half-sizes, box half-sizes xy), inward normal) of the 4 walls.

    The boxes are the exact union of OGBench's 28 wall cells (7 cells long each side, corners included in the
    west/east walls); the planes lie on their inner faces.
    """
    centre = (ARENA_MIN + ARENA_MAX) / 2
    inner = (ARENA_MAX - ARENA_MIN) / 2
    outer = inner + MAZE_UNIT
    half = MAZE_UNIT / 2
    return (
        ("wall_west", (ARENA_MIN, centre), (inner, inner, half, outer), "1 0 0"),
        ("wall_east", (ARENA_MAX, centre), (inner, inner, half, outer), "-1 0 0"),
        ("wall_south", (centre, ARENA_MIN), (inner, inner, inner, half), "0 1 0"),
        ("wall_north", (centre, ARENA_MAX), (inner, inner, inner, half), "0 -1 0"),
    )


def build_arena_xml(goal_xy: tuple[float, float], iterations: int, ls_iterations: int,
                    max_contact_points: int | None, walls: str = "planes") -> str:
    """OGBench's ball-arena MJCF as an XML string, its 28 wall boxes merged into 4 boxes or 4 planes."""
    if walls not in ("planes", "boxes"):
        raise ValueError(f"walls must be 'planes' or 'boxes', not {walls!r}.")
    tree = ET.parse(ogbench_ant_xml_path())
    root = tree.getroot()
    root.find("option").attrib.update(iterations=str(iterations), ls_iterations=str(ls_iterations))
    if max_contact_points is not None:
        custom = root.find("custom")
        ET.SubElement(custom, "numeric", name="max_contact_points", data=str(max_contact_points))
    worldbody = root.find("worldbody")
    for name, pos, size, normal in _wall_geoms():
        if walls == "planes":
            ET.SubElement(worldbody, "geom", name=name, type="plane", pos=f"{pos[0]} {pos[1]} {WALL_HEIGHT / 2}",
                          zaxis=normal, size=f"{size[0]} {size[1]} 0.1", contype="1", conaffinity="1",
                          material="wall")
        else:
            box_pos = np.asarray(pos) - MAZE_UNIT / 2 * np.asarray([float(c) for c in normal.split()[:2]])
            ET.SubElement(worldbody, "geom", name=name, type="box",
                          pos=f"{box_pos[0]} {box_pos[1]} {WALL_HEIGHT / 2}",
                          size=f"{size[2]} {size[3]} {WALL_HEIGHT / 2}", contype="1", conaffinity="1",
                          material="wall")
    floor_centre = 2 * (ARENA_CELLS - 3)
    floor = worldbody.find("geom[@name='floor']")
    floor.set("pos", f"{floor_centre} {floor_centre} 0")
    floor.set("size", f"{2 * ARENA_CELLS} {2 * ARENA_CELLS} 0.2")
    ET.SubElement(worldbody, "geom", name="target", type="cylinder", size=".5 .05",
                  pos=f"{goal_xy[0]} {goal_xy[1]} .05", material="target", contype="0", conaffinity="0")
    ball = ET.SubElement(worldbody, "body", name="ball", pos="0 0 0.5")
    ET.SubElement(ball, "freejoint", name="ball_root")
    ET.SubElement(ball, "geom", name="ball", size=str(BALL_RADIUS), material="ball", priority="1",
                  conaffinity="1", condim="6")
    ET.SubElement(ball, "light", name="ball_light", pos="0 0 4", mode="trackcom")
    return ET.tostring(root, encoding="unicode")


class AntSoccerEnv(RawStateEnv):
    """Ant pushes a ball to a fixed goal in OGBench's 24 m × 24 m arena (one singletask task).

    `iterations` / `ls_iterations` cap MJX's Newton solver (OGBench's C env: 100 / 50; 4 / 8 is ~1e-4 off per
    step and far faster), `max_contact_points` optionally keeps only the deepest contacts per condim group.
    """

    episode_length = 1000
    num_substeps = 5  # OGBench's frame_skip

    def __init__(self, task_id: int = 1, iterations: int = 4, ls_iterations: int = 8,
                 max_contact_points: int | None = None, walls: str = "planes"):
        if task_id not in TASK_CELLS:
            raise ValueError(f"antsoccer-arena has tasks {sorted(TASK_CELLS)}, not {task_id}.")
        self.task_id = task_id
        agent_cell, ball_cell, goal_cell = TASK_CELLS[task_id]
        self.agent_start_xy = jnp.asarray(cell_to_xy(agent_cell), jnp.float32)
        self.ball_start_xy = jnp.asarray(cell_to_xy(ball_cell), jnp.float32)
        self.goal_xy = jnp.asarray(cell_to_xy(goal_cell), jnp.float32)
        self.mj_model = mujoco.MjModel.from_xml_string(
            build_arena_xml(cell_to_xy(goal_cell), iterations, ls_iterations, max_contact_points, walls))
        self.mjx_model = put_model(self.mj_model)
        self._qpos0 = jnp.asarray(self.mj_model.qpos0, jnp.float32)

    @property
    def observation_size(self) -> int:
        return self.mj_model.nq + self.mj_model.nv

    @property
    def action_size(self) -> int:
        return self.mj_model.nu

    def reward_and_success(self, qpos: jax.Array) -> tuple[jax.Array, jax.Array]:
        distance = jnp.linalg.norm(qpos[..., BALL_XY] - self.goal_xy, axis=-1)
        success = (distance <= GOAL_TOLERANCE).astype(jnp.float32)
        return success - 1.0, success

    def reset_to(self, rng: jax.Array, qpos: jax.Array, qvel: jax.Array) -> State:
        qpos, qvel = jnp.asarray(qpos, jnp.float32), jnp.asarray(qvel, jnp.float32)
        if qpos.shape != self._qpos0.shape or qvel.shape != (self.mj_model.nv,):
            raise ValueError(f"reset_to needs qpos {self._qpos0.shape} and qvel ({self.mj_model.nv},), got "
                             f"{qpos.shape} and {qvel.shape}; vmap it for batches.")
        data = mjx.forward(self.mjx_model, mjx.make_data(self.mjx_model).replace(qpos=qpos, qvel=qvel))
        _, success = self.reward_and_success(data.qpos)
        # MJX normalises the quaternions inside data.qpos; OGBench's first observation keeps them as given.
        obs = jnp.concatenate([qpos, qvel])
        return State(data=data, obs=obs, reward=jnp.zeros(()), done=jnp.zeros(()),
                     metrics={"success": success}, info={"rng": rng})

    def reset(self, rng: jax.Array) -> State:
        """OGBench's reset: qpos0 + U(±0.1), qvel 0.1·N(0, 1), then agent and ball xy = task cell + U(±1)."""
        rng, qpos_rng, qvel_rng, agent_rng, ball_rng = jax.random.split(rng, 5)
        nq, nv = self.mj_model.nq, self.mj_model.nv
        qpos = self._qpos0 + jax.random.uniform(qpos_rng, (nq,), minval=-RESET_NOISE_SCALE,
                                                maxval=RESET_NOISE_SCALE)
        qvel = RESET_NOISE_SCALE * jax.random.normal(qvel_rng, (nv,))
        agent_xy = self.agent_start_xy + jax.random.uniform(agent_rng, (2,), minval=-XY_NOISE, maxval=XY_NOISE)
        ball_xy = self.ball_start_xy + jax.random.uniform(ball_rng, (2,), minval=-XY_NOISE, maxval=XY_NOISE)
        qpos = qpos.at[AGENT_XY].set(agent_xy).at[BALL_XY].set(ball_xy)
        return self.reset_to(rng, qpos, qvel)


def make_antsoccer_arena(task_id: int = 1, **kwargs) -> AntSoccerEnv:
    """Registry factory; kwargs (iterations, ls_iterations, max_contact_points, walls) go to AntSoccerEnv."""
    return AntSoccerEnv(task_id, **kwargs)
