"""MJX physics of the cube grasp against C MuJoCo (CPU): the contact solve and the gripper servo's integration.

mujoco-mjx 3.17's elliptic-cone line search turned a float32-rounded negative squared tangential residual into
a NaN cost, which stopped the constraint solve at its warm start; in cube-double the resting second cube's
floor contacts triggered it in most grasps, twisting the finger linkages (envs/manipspace/mjx_fixes.py). Its
`implicitfast` also damped force-saturated servos, which C MuJoCo leaves free (same file).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from mujoco import mjx
from mujoco.mjx._src import solver

import envs  # noqa: F401  (installs the MJX fixes)

BOX_ON_PLANE = """<mujoco><option cone="elliptic" impratio="10"/><worldbody><geom type="plane" size="1 1 0.1"/>
<body pos="0 0 0.0199"><freejoint/><geom type="box" size="0.02 0.02 0.02"/></body></worldbody></mujoco>"""

# OGBench oracle episodes whose first grasp failed in MJX without the fix within GRASP_STEPS env steps (of 25
# physics steps) in a 16-episode batch: seeds 2, 6, 14 twisted a finger linkage by 0.30-0.44 rad, seed 0's cube
# was 9 cm from C's. Which ones fail depends on float32 rounding, hence several: in this batch of 4, seeds 2
# and 6 twist by 0.41 rad without the fix.
GRASP_SEEDS = (0, 2, 6, 14)
GRASP_STEPS = 4
COUPLERS = [7, 11]  # qpos of the right/left coupler joints: ~0 in a grasp in C MuJoCo
CUBE_XYZ = [14, 15, 16, 21, 22, 23]


def test_line_search_treats_a_rounded_negative_tangent_square_as_zero():
    mx = mjx.put_model(mujoco.MjModel.from_xml_string(BOX_ON_PLANE))

    @jax.jit
    def line_point(uv):
        """The line search at alpha = 1 for the resting box's contacts with UU = VV = 1 and UV = uv."""
        d = mjx.forward(mx, mjx.make_data(mx))
        ctx = solver.Context.create(mx, d)
        ones, nefc = jnp.ones(d._impl.contact.dist.shape[0]), d._impl.efc_J.shape[0]
        return solver._LSPoint.create(mx, d, ctx, jnp.float32(1.0), jnp.zeros(nefc), jnp.zeros((nefc, 3)),
                                      jnp.zeros(3), ones, 0 * ones, uv * ones, ones)

    # UU + 2 UV + VV with UV^2 > UU VV: what float32 rounding makes of a tangential residual the step cancels.
    rounded, exact = line_point(-1.000001), line_point(-1.0)
    for field in ("cost", "deriv_0", "deriv_1"):
        assert np.isfinite(getattr(rounded, field)), field
        np.testing.assert_allclose(getattr(rounded, field), getattr(exact, field), rtol=1e-6)


# A position servo (kp 100, kv 10, force range ±5 N, as the gripper's) on a free hinge, under implicitfast.
SERVO = """<mujoco><option integrator="implicitfast"/><worldbody><body>
<joint name="hinge" type="hinge" damping="0.1"/><geom type="capsule" size="0.02" fromto="0 0 0 0.2 0 0" mass="0.1"/>
</body></worldbody><actuator><position joint="hinge" kp="100" kv="10" forcerange="-5 5"/></actuator></mujoco>"""


@pytest.mark.parametrize("target", [3.0, 0.01])
def test_implicit_integration_of_a_saturated_servo_is_c_mujocos(target):
    """Driven 3 rad away, the servo sits at its force limit for most of 50 steps: C MuJoCo then drops its -kv
    from the implicit damping. Without the fix MJX ends 0.81 rad behind C; near its target (0.01) the servo
    never saturates and nothing changes."""
    model = mujoco.MjModel.from_xml_string(SERVO)
    data = mujoco.MjData(model)
    data.ctrl[:] = target
    for _ in range(50):
        mujoco.mj_step(model, data)
    mx = mjx.put_model(model)
    ours = jax.jit(lambda d: jax.lax.fori_loop(0, 50, lambda _, x: mjx.step(mx, x), d))(
        mjx.make_data(mx).replace(ctrl=jnp.full(1, target, jnp.float32)))
    np.testing.assert_allclose(ours.qpos, data.qpos, atol=1e-5)
    np.testing.assert_allclose(ours.qvel, data.qvel, rtol=1e-5, atol=1e-5)


def _first_grasps(seeds):
    """C MuJoCo states where OGBench's oracle starts closing the gripper (its command crosses 100 of 255) in
    the first pick of cube-double play episodes, with the controls of the next GRASP_STEPS env steps and C's
    qpos after each."""
    import gymnasium
    import ogbench.manipspace  # noqa: F401  (registers the envs)
    from ogbench.manipspace.oracles.plan.cube_plan import CubePlanOracle

    from envs.manipspace import oracle

    env = gymnasium.make("cube-double-v0", terminate_at_goal=False, mode="data_collection", max_episode_steps=10**4)
    data = env.unwrapped._data
    grasps = []
    for seed in seeds:
        np.random.seed(seed)
        ob, info = env.reset(seed=seed)
        plan = CubePlanOracle(env=env, segment_dt=oracle.SEGMENT_DT, noise=oracle.PLAN_NOISE,
                              noise_smoothing=oracle.NOISE_SMOOTHING)
        plan.reset(ob, info)
        start, ctrls, qpos = None, [], []
        while len(ctrls) < GRASP_STEPS:
            state = (data.qpos.copy(), data.qvel.copy(), data.qacc_warmstart.copy())
            ob, _, _, _, info = env.step(np.clip(plan.select_action(ob, info), -1, 1))
            if start is None and data.ctrl[6] > 100:
                start = state
            if start is not None:
                ctrls.append(data.ctrl.copy())
                qpos.append(data.qpos.copy())
        grasps.append((*start, np.array(ctrls), np.array(qpos)))
    return [np.stack(x) for x in zip(*grasps)]


@pytest.mark.slow
def test_cube_double_grasps_hold_like_c_mujoco():
    """From C MuJoCo mid-grasp states, MJX float32 physics with C's controls keeps the fingers untwisted and
    the cubes within 5 mm of C's (with the fix: <= 0.03 rad and 1.3 mm on 16 seeds' first grasps)."""
    pytest.importorskip("ogbench")
    from envs.base import physics_steps
    from envs.manipspace.cube_env import NUM_SUBSTEPS, make_cube_double

    env = make_cube_double()
    model = env.mj_model
    qpos, qvel, warmstart, ctrls, c_qpos = _first_grasps(GRASP_SEEDS)
    data = []
    for state in zip(qpos, qvel, warmstart):
        d = mujoco.MjData(model)
        d.qpos[:], d.qvel[:], d.qacc_warmstart[:] = state
        mujoco.mj_forward(model, d)
        data.append(mjx.put_data(model, d))
    data = jax.tree.map(lambda *x: jnp.stack(x), *data)

    def env_step(d, ctrl):
        d = physics_steps(env.mjx_model, d.replace(ctrl=ctrl), NUM_SUBSTEPS)
        return d, d.qpos

    run = jax.jit(jax.vmap(lambda d, c: jax.lax.scan(env_step, d, c)[1]))
    ours = np.asarray(run(data, jnp.asarray(ctrls, jnp.float32)))
    assert np.abs(c_qpos[..., COUPLERS]).max() < 0.05  # C MuJoCo: the fingers stay untwisted
    twist = np.abs(ours[..., COUPLERS]).max(axis=(1, 2))
    cube_gap = np.linalg.norm((ours[:, -1, CUBE_XYZ] - c_qpos[:, -1, CUBE_XYZ]).reshape(-1, 2, 3), axis=-1)
    assert np.all(twist < 0.05), twist
    assert np.all(cube_gap < 0.005), cube_gap
