"""A fix to MJX's plane–capsule contact frame so that its pyramidal friction cones match C MuJoCo's.

C MuJoCo (`mjc_PlaneCapsule` + `mju_makeFrame`) takes the contact's first tangent as the capsule axis projected
on the plane, for any capsule not exactly normal to it. mujoco-mjx 3.17 falls back to a world axis whenever
that projection is shorter than 0.5, i.e. for capsules steeper than 60° — the ant's lower legs, most of the
time. A 4-edge pyramid is not rotation invariant, so the friction forces differed: 0.02-0.07 rad of qpos
drift after 5 env steps, in float64 too. With this collider MJX and C agree to < 1e-6 over 10 env steps in
float64. Installing it changes MJX's collision table for the whole process, toward C MuJoCo's behaviour.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from mujoco.mjx._src import collision_driver, collision_primitive, math
from mujoco.mjx._src.types import GeomType

_DEGENERATE = 1e-6  # projection length below which the capsule is normal to the plane (C: zero vector)


@collision_primitive.collider(ncon=2)
def plane_capsule(plane, cap):
    """Two sphere–plane contacts at the capsule's ends, frames aligned with the projected capsule axis."""
    normal, axis = plane.mat[:, 2], cap.mat[:, 2]
    tangent, length = math.normalize_with_norm(axis - normal * jnp.dot(normal, axis))
    world_y, world_z = jnp.array([0.0, 1.0, 0.0]), jnp.array([0.0, 0.0, 1.0])
    fallback = jnp.where((-0.5 < normal[1]) & (normal[1] < 0.5), world_y, world_z)
    tangent = jnp.where(length < _DEGENERATE, fallback, tangent)
    frame = jnp.array([[normal, tangent, jnp.cross(normal, tangent)]])
    segment = axis * cap.size[1]
    contacts = []
    for offset in (segment, -segment):
        dist, pos = collision_primitive._plane_sphere(normal, plane.pos, cap.pos + offset, cap.size[0])
        contacts.append((dist[None], pos[None], frame))
    return jax.tree.map(lambda *x: jnp.concatenate(x), *contacts)


def install_plane_capsule_fix() -> None:
    """Route MJX's plane–capsule pairs through `plane_capsule`; idempotent, takes effect at the next trace."""
    collision_driver._COLLISION_FUNC[(GeomType.PLANE, GeomType.CAPSULE)] = plane_capsule
