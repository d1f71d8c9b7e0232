"""JAX damped-least-squares inverse kinematics, equal to OGBench's `DiffIKController` on the arm-only UR5e.

OGBench solves IK on a separate model of the bare arm (`ur5e.xml`) for its `attachment_site`. That model's
kinematic chain is the scene's first six hinge bodies, so we read the chain from the scene model and evaluate it
in closed form: forward kinematics of six hinges plus the geometric Jacobian (what `mj_jacSite` returns).
Same damping (1e-12), update cap (45 degrees), iteration limit (20) and stopping tolerances (1e-4 m, 1e-4 rad).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from flax import struct

DAMPING = 1e-12
MAX_ANGLE_CHANGE = np.radians(45.0)
MAX_ITERS = 20
POS_TOLERANCE = 1e-4
ORI_TOLERANCE = 1e-4


def quat_mul(a: jax.Array, b: jax.Array) -> jax.Array:
    w0, x0, y0, z0 = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    w1, x1, y1, z1 = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    return jnp.stack([w0 * w1 - x0 * x1 - y0 * y1 - z0 * z1,
                      w0 * x1 + x0 * w1 + y0 * z1 - z0 * y1,
                      w0 * y1 - x0 * z1 + y0 * w1 + z0 * x1,
                      w0 * z1 + x0 * y1 - y0 * x1 + z0 * w1], axis=-1)


def quat_conj(q: jax.Array) -> jax.Array:
    return q * jnp.array([1.0, -1.0, -1.0, -1.0], q.dtype)


def quat_rotate(q: jax.Array, v: jax.Array) -> jax.Array:
    w, u = q[0], q[1:]
    return v + 2.0 * jnp.cross(u, jnp.cross(u, v) + w * v)


def quat_to_rotvec(q: jax.Array) -> jax.Array:
    """MuJoCo's `mju_quat2Vel(q, 1)`: the rotation vector, with the angle wrapped to (-pi, pi]."""
    axis = q[1:]
    sin_half = jnp.linalg.norm(axis)
    angle = 2.0 * jnp.arctan2(sin_half, q[0])
    angle = jnp.where(angle > jnp.pi, angle - 2.0 * jnp.pi, angle)
    safe = jnp.where(sin_half > 0, sin_half, 1.0)
    return jnp.where(sin_half > 0, axis * angle / safe, jnp.zeros(3, q.dtype))


def axis_angle_quat(axis: jax.Array, angle: jax.Array) -> jax.Array:
    return jnp.concatenate([jnp.cos(angle / 2)[None], jnp.sin(angle / 2) * axis])


@struct.dataclass
class ArmChain:
    """The arm's six hinge bodies (local frames, joint anchors and axes) and the IK site, as constants."""

    root_pos: jax.Array  # world pose of the chain's fixed root (the arm base body)
    root_quat: jax.Array
    body_pos: jax.Array  # (6, 3) each hinge body's frame relative to its parent
    body_quat: jax.Array  # (6, 4)
    joint_pos: jax.Array  # (6, 3) joint anchor in its body frame
    joint_axis: jax.Array  # (6, 3)
    site_pos: jax.Array  # IK site in the last body's frame
    site_quat: jax.Array

    @classmethod
    def from_model(cls, model: mujoco.MjModel, joint_names: list[str], site_name: str) -> "ArmChain":
        joints = [model.joint(name).id for name in joint_names]
        bodies = [int(model.jnt_bodyid[j]) for j in joints]
        for parent, child in zip(bodies[:-1], bodies[1:]):
            if model.body_parentid[child] != parent:
                raise ValueError("The IK joints must form a serial chain, each body the parent of the next.")
        if any(model.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE for j in joints):
            raise ValueError("The IK chain supports hinge joints only.")
        data = mujoco.MjData(model)
        mujoco.mj_kinematics(model, data)
        root = int(model.body_parentid[bodies[0]])
        site = model.site(site_name).id
        if model.site_bodyid[site] != bodies[-1]:
            raise ValueError(f"Site {site_name!r} must sit on the chain's last body.")
        f32 = lambda x: jnp.asarray(np.asarray(x), jnp.float32)
        return cls(root_pos=f32(data.xpos[root]), root_quat=f32(data.xquat[root]),
                   body_pos=f32(model.body_pos[bodies]), body_quat=f32(model.body_quat[bodies]),
                   joint_pos=f32(model.jnt_pos[joints]), joint_axis=f32(model.jnt_axis[joints]),
                   site_pos=f32(model.site_pos[site]), site_quat=f32(model.site_quat[site]))

    def forward(self, qpos: jax.Array) -> tuple[jax.Array, jax.Array, jax.Array]:
        """Site position, site quaternion, and the (6, 6) geometric Jacobian [translational; rotational]."""
        pos, quat = self.root_pos, self.root_quat
        anchors, axes = [], []
        for i in range(6):  # static unroll over the six links, not a per-step Python loop over data
            pos = pos + quat_rotate(quat, self.body_pos[i])
            quat = quat_mul(quat, self.body_quat[i])
            anchor = pos + quat_rotate(quat, self.joint_pos[i])
            axis = quat_rotate(quat, self.joint_axis[i])
            quat = quat_mul(quat, axis_angle_quat(self.joint_axis[i], qpos[i]))
            pos = anchor - quat_rotate(quat, self.joint_pos[i])
            anchors.append(anchor)
            axes.append(axis)
        site_pos = pos + quat_rotate(quat, self.site_pos)
        site_quat = quat_mul(quat, self.site_quat)
        axes, anchors = jnp.stack(axes), jnp.stack(anchors)
        jac_pos = jnp.cross(axes, site_pos - anchors).T
        return site_pos, site_quat, jnp.concatenate([jac_pos, axes.T], axis=0)

    def solve(self, target_pos: jax.Array, target_quat: jax.Array, qpos: jax.Array) -> jax.Array:
        """Joint angles that put the site at the target pose, starting from `qpos` (OGBench's algorithm)."""

        def error(q):
            site_pos, site_quat, jac = self.forward(q)
            err = jnp.concatenate([target_pos - site_pos, quat_to_rotvec(quat_mul(target_quat, quat_conj(site_quat)))])
            reached = (jnp.linalg.norm(err[:3]) <= POS_TOLERANCE) & (jnp.linalg.norm(err[3:]) <= ORI_TOLERANCE)
            return err, jac, reached

        def cond(carry):
            i, _, reached = carry
            return (i < MAX_ITERS) & ~reached

        def body(carry):
            i, q, _ = carry
            err, jac, reached = error(q)
            hessian = jac @ jac.T + DAMPING * jnp.eye(6, dtype=q.dtype)
            update = jac.T @ jnp.linalg.solve(hessian, err)
            biggest = jnp.max(jnp.abs(update))
            update = jnp.where(biggest > MAX_ANGLE_CHANGE, update * (MAX_ANGLE_CHANGE / biggest), update)
            return i + 1, jnp.where(reached, q, q + update), reached

        _, qpos, _ = jax.lax.while_loop(cond, body, (jnp.zeros((), jnp.int32), qpos, jnp.zeros((), bool)))
        return qpos
