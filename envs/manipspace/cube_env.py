"""OGBench's cube-single / cube-double singletask envs (tasks 1-5) in MJX.

Semantics follow `ogbench.manipspace.envs.cube_env.CubeEnv` in 'task' mode with `success_timing='pre'`,
`terminate_at_goal=True`, `permute_blocks=False` (what `make_env_and_datasets('cube-*-play-singletask-taskN-v0')`
builds): the 5-D relative end-effector action goes through damped-least-squares IK to joint targets held for
25 physics substeps of 2 ms, and reward/success/termination describe the state before the action.
"""

from __future__ import annotations

from typing import Callable

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from envs.base import Env, State, physics_steps, put_model
from envs.manipspace import scene
from envs.manipspace.diff_ik import ArmChain, quat_mul, quat_rotate

ARM_JOINTS = [f"ur5e/{name}_joint" for name in
              ("shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3")]
GRIPPER_OPENING_JOINT = "ur5e/robotiq/right_driver_joint"
PINCH_SITE, ATTACH_SITE, PAD_BODY = "ur5e/robotiq/pinch", "ur5e/attachment_site", "ur5e/robotiq/right_pad"

HOME_QPOS = np.array([-np.pi / 2, -np.pi / 2, np.pi / 2, -np.pi / 2, -np.pi / 2, 0.0])
EFFECTOR_DOWN_QUAT = np.array([0.0, 1.0, 0.0, 0.0])  # pinch frame pointing down, yaw 0
ACTION_SCALE = np.array([0.05, 0.05, 0.05, 0.3, 1.0])
WORKSPACE_BOUNDS = np.array([[0.25, -0.35, 0.02], [0.6, 0.35, 0.35]])
ARM_SAMPLING_BOUNDS = np.array([[0.25, -0.35, 0.20], [0.6, 0.35, 0.35]])
XYZ_CENTER, XYZ_SCALE, GRIPPER_SCALE = np.array([0.425, 0.0, 0.0]), 10.0, 3.0
GOAL_TOLERANCE = 0.04
CUBE_XY_NOISE = 0.01
NUM_SUBSTEPS = 25

# (initial xyz, goal xyz) per cube, per task: OGBench's `CubeEnv.set_tasks`.
TASKS = {
    1: {
        1: ([[0.425, 0.1, 0.02]], [[0.425, -0.1, 0.02]]),
        2: ([[0.35, 0.0, 0.02]], [[0.50, 0.0, 0.02]]),
        3: ([[0.50, 0.0, 0.02]], [[0.35, 0.0, 0.02]]),
        4: ([[0.35, -0.2, 0.02]], [[0.50, 0.2, 0.02]]),
        5: ([[0.35, 0.2, 0.02]], [[0.50, -0.2, 0.02]]),
    },
    2: {
        1: ([[0.425, 0.0, 0.02], [0.425, -0.1, 0.02]], [[0.425, 0.0, 0.02], [0.425, 0.1, 0.02]]),
        2: ([[0.35, -0.1, 0.02], [0.50, -0.1, 0.02]], [[0.35, 0.1, 0.02], [0.50, 0.1, 0.02]]),
        3: ([[0.35, 0.0, 0.02], [0.50, 0.0, 0.02]], [[0.425, -0.2, 0.02], [0.425, 0.2, 0.02]]),
        4: ([[0.425, -0.1, 0.02], [0.425, 0.1, 0.02]], [[0.425, 0.1, 0.02], [0.425, -0.1, 0.02]]),
        5: ([[0.425, -0.2, 0.02], [0.425, 0.2, 0.02]], [[0.425, 0.0, 0.02], [0.425, 0.0, 0.06]]),
    },
}


def yaw_of_quat(q: jax.Array) -> jax.Array:
    """OGBench's `SO3.compute_yaw_radians` (wxyz)."""
    return jnp.arctan2(2 * (q[..., 0] * q[..., 3] + q[..., 1] * q[..., 2]), 1 - 2 * (q[..., 2] ** 2 + q[..., 3] ** 2))


def z_quat(yaw: jax.Array) -> jax.Array:
    return jnp.stack([jnp.cos(yaw / 2), jnp.zeros_like(yaw), jnp.zeros_like(yaw), jnp.sin(yaw / 2)], axis=-1)


class CubeEnv(Env):
    """One cube scene and task. Options: `solver_iterations`, `ls_iterations` (MJX Newton solver; OGBench
    uses 100 / 50), `integrator` ('implicitfast' as OGBench, or 'euler') and `impl`, MJX's backend: 'jax', or
    'warp' (MuJoCo Warp through MJX's FFI; needs warp-lang, runs on CUDA or, slowly, CPU).

    With 'warp', a jax.vmap of reset/step batches into one Warp call over all worlds, whose contacts share one
    pool: `warp_worlds` is the largest batch the env will be vmapped over (the pool holds `warp_nconmax`
    contacts per world; contacts past it are dropped and `data._impl.overflow` is set), and `warp_njmax` the
    constraint rows per world. Merge warp states with `mjx.Data.where`, not `jax.tree.map(jnp.where, ...)`,
    which would give the shared contact pool a batch axis (so `AutoResetWrapper` is for 'jax' only)."""

    def __init__(self, num_cubes: int, task_id: int, solver_iterations: int = 100, ls_iterations: int = 50,
                 integrator: str = "implicitfast", impl: str = "jax", warp_worlds: int = 1, warp_nconmax: int = 48,
                 warp_njmax: int = 128):
        if num_cubes not in TASKS:
            raise ValueError(f"num_cubes must be 1 (cube-single) or 2 (cube-double), not {num_cubes}.")
        if task_id not in TASKS[num_cubes]:
            raise ValueError(f"cube scenes have tasks {sorted(TASKS[num_cubes])}, not {task_id}.")
        integrators = {"implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST, "euler": mujoco.mjtIntegrator.mjINT_EULER}
        if integrator not in integrators:
            raise ValueError(f"integrator must be one of {sorted(integrators)}, not {integrator!r}.")
        self.num_cubes, self.task_id = num_cubes, task_id
        self.episode_length = 200 if num_cubes == 1 else 500
        models = scene.build_scene(num_cubes)
        self.reference_model = models.reference
        self.mj_model = models.mjx_ready
        self.mj_model.opt.iterations = solver_iterations
        self.mj_model.opt.ls_iterations = ls_iterations
        self.mj_model.opt.integrator = integrators[integrator]
        if impl not in ("jax", "warp"):
            raise ValueError(f"impl must be 'jax' or 'warp', not {impl!r}.")
        self.impl = impl
        if impl == "jax":
            self.mjx_model = put_model(self.mj_model)
        else:
            self.warp_sizes = {"naconmax": warp_worlds * warp_nconmax, "njmax": warp_njmax}
            self.mjx_model = mjx.put_model(self.mj_model, impl="warp")
            # MuJoCo Warp computes cfrc_ext (the pad-contact observation) inside step/forward when this static
            # option is on; it is used for the last substep of an env step and for resets only.
            opt = self.mjx_model.opt
            rne_opt = opt.replace(_impl=opt._impl.replace(run_rne_postconstraint=True))
            self._rne_model = self.mjx_model.replace(opt=rne_opt)

        model = self.mj_model
        self.arm_qpos_ids = np.array([model.jnt_qposadr[model.joint(n).id] for n in ARM_JOINTS])
        self.arm_qvel_ids = np.array([model.jnt_dofadr[model.joint(n).id] for n in ARM_JOINTS])
        self.gripper_opening_qpos_id = int(model.jnt_qposadr[model.joint(GRIPPER_OPENING_JOINT).id])
        self.cube_qpos_ids = np.array([model.jnt_qposadr[model.joint(f"object_joint_{i}").id] for i in range(num_cubes)])
        self.target_mocap_ids = np.array([model.body(f"object_target_{i}").mocapid[0] for i in range(num_cubes)])
        self.pinch_site_id = model.site(PINCH_SITE).id
        self.pad_body_id = model.body(PAD_BODY).id
        self.arm_actuator_ids = np.arange(6)
        self.gripper_actuator_id = model.actuator("ur5e/robotiq/fingers_actuator").id
        self.arm_chain = ArmChain.from_model(model, ARM_JOINTS, ATTACH_SITE)
        self.pinch_to_attach_pos, self.pinch_to_attach_quat = self._pinch_to_attach(model)
        init_xyzs, goal_xyzs = TASKS[num_cubes][task_id]
        self.init_xyzs = np.asarray(init_xyzs, np.float32)
        self.goal_xyzs = np.asarray(goal_xyzs, np.float32)

    @staticmethod
    def _pinch_to_attach(model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
        """The fixed pinch-site -> attachment-site transform, as OGBench computes it at qpos0."""
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        quats = []
        for name in (PINCH_SITE, ATTACH_SITE):
            quat = np.zeros(4)
            mujoco.mju_mat2Quat(quat, data.site(name).xmat)
            quats.append(quat)
        (q_p, q_a), (p_p, p_a) = quats, (data.site(PINCH_SITE).xpos, data.site(ATTACH_SITE).xpos)
        q_p_inv = q_p * np.array([1, -1, -1, -1])
        rel_quat = np.asarray(quat_mul(jnp.asarray(q_p_inv), jnp.asarray(q_a)))
        rel_pos = np.asarray(quat_rotate(jnp.asarray(q_p_inv), jnp.asarray(p_a - p_p)))
        return rel_pos.astype(np.float32), rel_quat.astype(np.float32)

    @property
    def observation_size(self) -> int:
        return 19 + 9 * self.num_cubes

    @property
    def action_size(self) -> int:
        return 5

    # --- task ---

    def cube_successes(self, qpos: jax.Array) -> jax.Array:
        cube_pos = jnp.stack([qpos[..., i:i + 3] for i in self.cube_qpos_ids], axis=-2)
        return jnp.linalg.norm(cube_pos - self.goal_xyzs, axis=-1) <= GOAL_TOLERANCE

    def reward_and_success(self, qpos: jax.Array) -> tuple[jax.Array, jax.Array]:
        at_goal = self.cube_successes(qpos)
        reward = jnp.sum(at_goal, axis=-1).astype(jnp.float32) - self.num_cubes
        return reward, jnp.all(at_goal, axis=-1).astype(jnp.float32)

    # --- observation ---

    def observe(self, data: mjx.Data) -> jax.Array:
        """OGBench's state observation (28 dims for one cube, 37 for two)."""
        center = jnp.asarray(XYZ_CENTER, jnp.float32)
        pinch_mat = data.site_xmat[self.pinch_site_id]
        pinch_yaw = jnp.arctan2(pinch_mat[1, 0], pinch_mat[0, 0])
        opening = jnp.clip(data.qpos[self.gripper_opening_qpos_id] / 0.8, 0.0, 1.0)
        contact = jnp.clip(jnp.linalg.norm(data._impl.cfrc_ext[self.pad_body_id]) / 50.0, 0.0, 1.0)
        parts = [data.qpos[self.arm_qpos_ids], data.qvel[self.arm_qvel_ids],
                 (data.site_xpos[self.pinch_site_id] - center) * XYZ_SCALE,
                 jnp.stack([jnp.cos(pinch_yaw), jnp.sin(pinch_yaw), opening * GRIPPER_SCALE, contact])]
        for adr in self.cube_qpos_ids:
            pos, quat = data.qpos[adr:adr + 3], data.qpos[adr + 3:adr + 7]
            yaw = yaw_of_quat(quat)
            parts += [(pos - center) * XYZ_SCALE, quat, jnp.stack([jnp.cos(yaw), jnp.sin(yaw)])]
        return jnp.concatenate(parts).astype(jnp.float32)

    # --- control ---

    def _attach_target(self, pinch_pos: jax.Array, pinch_yaw: jax.Array) -> tuple[jax.Array, jax.Array]:
        """World pose of the attachment site when the pinch site is at `pinch_pos`, pointing down, at `pinch_yaw`."""
        pinch_quat = quat_mul(z_quat(pinch_yaw), jnp.asarray(EFFECTOR_DOWN_QUAT, jnp.float32))
        pos = pinch_pos + quat_rotate(pinch_quat, jnp.asarray(self.pinch_to_attach_pos))
        return pos, quat_mul(pinch_quat, jnp.asarray(self.pinch_to_attach_quat))

    def control(self, data: mjx.Data, action: jax.Array) -> jax.Array:
        """OGBench's `set_control`: relative pinch pose / gripper action -> joint targets (IK) and gripper command."""
        action = jnp.clip(action, -1.0, 1.0) * jnp.asarray(ACTION_SCALE, jnp.float32)
        pinch_mat = data.site_xmat[self.pinch_site_id]
        pinch_yaw = jnp.arctan2(pinch_mat[1, 0], pinch_mat[0, 0])
        opening = jnp.clip(data.qpos[self.gripper_opening_qpos_id] / 0.8, 0.0, 1.0)
        target_pos = jnp.clip(data.site_xpos[self.pinch_site_id] + action[:3],
                              jnp.asarray(WORKSPACE_BOUNDS[0], jnp.float32), jnp.asarray(WORKSPACE_BOUNDS[1], jnp.float32))
        target_yaw = jnp.arctan2(jnp.sin(pinch_yaw + action[3]), jnp.cos(pinch_yaw + action[3]))
        attach_pos, attach_quat = self._attach_target(target_pos, target_yaw)
        arm_target = self.arm_chain.solve(attach_pos, attach_quat, data.qpos[self.arm_qpos_ids])
        gripper = 255.0 * jnp.clip(opening + action[4], 0.0, 1.0)
        ctrl = data.ctrl.at[self.arm_actuator_ids].set(arm_target)
        return ctrl.at[self.gripper_actuator_id].set(gripper)

    # --- Env protocol ---

    def _state(self, data: mjx.Data, rng: jax.Array) -> State:
        _, success = self.reward_and_success(data.qpos)
        return State(data=data, obs=self.observe(data), reward=jnp.zeros((), jnp.float32),
                     done=jnp.zeros((), jnp.float32), metrics={"success": success}, info={"rng": rng})

    def reset_to(self, rng: jax.Array, qpos: jax.Array, qvel: jax.Array, ctrl: jax.Array | None = None) -> State:
        """State at (qpos, qvel). `ctrl` (the held controls) only changes the pad-contact observation: the
        gripper's squeeze force depends on it. Without it, controls are zero, as in a fresh MuJoCo state."""
        qpos, qvel = jnp.asarray(qpos, jnp.float32), jnp.asarray(qvel, jnp.float32)
        if qpos.shape != (self.mj_model.nq,) or qvel.shape != (self.mj_model.nv,):
            raise ValueError(f"reset_to needs qpos of shape ({self.mj_model.nq},) and qvel ({self.mj_model.nv},), "
                             f"got {qpos.shape} and {qvel.shape}.")
        ctrl = jnp.zeros(self.mj_model.nu, jnp.float32) if ctrl is None else jnp.asarray(ctrl, jnp.float32)
        blank = (mjx.make_data(self.mjx_model) if self.impl == "jax"
                 else mjx.make_data(self.mj_model, impl="warp", **self.warp_sizes))
        data = blank.replace(
            qpos=qpos, qvel=qvel, ctrl=ctrl,
            mocap_pos=jnp.asarray(self.goal_xyzs), mocap_quat=jnp.tile(jnp.array([1.0, 0, 0, 0]), (self.num_cubes, 1)))
        if self.impl == "jax":
            data = mjx.rne_postconstraint(self.mjx_model, mjx.forward(self.mjx_model, data))
        else:
            data = mjx.forward(self._rne_model, data)
        return self._state(data, rng)

    def reset(self, rng: jax.Array) -> State:
        """OGBench's task reset: random pinch pose solved by IK from home, cubes at the task start +-1 cm, yaw U."""
        def task_start_xyz(xy_rng: jax.Array) -> jax.Array:
            noise = jax.random.uniform(xy_rng, (self.num_cubes, 2), minval=-CUBE_XY_NOISE, maxval=CUBE_XY_NOISE)
            return jnp.asarray(self.init_xyzs).at[:, :2].add(noise)
        return self.reset_arm_and_cubes(rng, task_start_xyz)

    def reset_arm_and_cubes(self, rng: jax.Array, cube_xyz: Callable[[jax.Array], jax.Array]) -> State:
        """The reset OGBench's task and data-collection modes share: a random pinch pose solved by IK from home,
        the cubes at `cube_xyz(key)` (num_cubes x 3) with uniform yaws. One key split, so both stay reproducible."""
        rng, pos_rng, yaw_rng, xy_rng, cube_yaw_rng = jax.random.split(rng, 5)
        bounds = jnp.asarray(ARM_SAMPLING_BOUNDS, jnp.float32)
        pinch_pos = jax.random.uniform(pos_rng, (3,), minval=bounds[0], maxval=bounds[1])
        pinch_yaw = jax.random.uniform(yaw_rng, (), minval=-jnp.pi, maxval=jnp.pi)
        attach_pos, attach_quat = self._attach_target(pinch_pos, pinch_yaw)
        arm_qpos = self.arm_chain.solve(attach_pos, attach_quat, jnp.asarray(HOME_QPOS, jnp.float32))
        xyz = cube_xyz(xy_rng)
        cube_quat = z_quat(jax.random.uniform(cube_yaw_rng, (self.num_cubes,), minval=0.0, maxval=2 * jnp.pi))
        qpos = jnp.asarray(self.mj_model.qpos0, jnp.float32).at[self.arm_qpos_ids].set(arm_qpos)
        for i, adr in enumerate(self.cube_qpos_ids):
            qpos = qpos.at[adr:adr + 3].set(xyz[i]).at[adr + 3:adr + 7].set(cube_quat[i])
        return self.reset_to(rng, qpos, jnp.zeros(self.mj_model.nv, jnp.float32))

    def step(self, state: State, action: jax.Array) -> State:
        reward, success = self.reward_and_success(state.data.qpos)  # 'pre' timing, as OGBench
        data = state.data.replace(ctrl=self.control(state.data, action))
        if self.impl == "jax":
            data = physics_steps(self.mjx_model, data, NUM_SUBSTEPS)
            data = mjx.rne_postconstraint(self.mjx_model, data)
        else:
            data = mjx.step(self._rne_model, physics_steps(self.mjx_model, data, NUM_SUBSTEPS - 1))
        return state.replace(data=data, obs=self.observe(data), reward=reward, done=success,
                             metrics={**state.metrics, "success": success})


def make_cube_single(task_id: int = 1, **kwargs) -> CubeEnv:
    return CubeEnv(1, task_id, **kwargs)


def make_cube_double(task_id: int = 1, **kwargs) -> CubeEnv:
    return CubeEnv(2, task_id, **kwargs)
