"""Device smoke test for MJX's Warp backend, after `source benchmarks/device/setup.sh`: imports, versions, and
201 steps of jit(mjx.step) with impl='warp' on a falling box (the first step includes Warp's kernel compile)."""
import time

import warp as wp

wp.init()  # first, so the Warp/CUDA line prints even if the JAX imports fail
print("warp", wp.config.version, "devices", [str(d) for d in wp.get_devices()])
import jax  # noqa: E402
import mujoco  # noqa: E402
import mujoco.mjx.warp as mw  # noqa: E402
from mujoco import mjx  # noqa: E402

print("jax", jax.__version__, jax.devices(), "mujoco", mujoco.__version__, "WARP_INSTALLED", mw.WARP_INSTALLED)
xml = """<mujoco><worldbody><geom type="plane" size="1 1 .1"/>
<body pos="0 0 .5"><freejoint/><geom type="box" size=".1 .1 .1"/></body></worldbody></mujoco>"""
m = mujoco.MjModel.from_xml_string(xml)
mx = mjx.put_model(m, impl="warp")
dx = mjx.make_data(m, impl="warp")
step = jax.jit(mjx.step)
t = time.time()
dx = step(mx, dx)
jax.block_until_ready(dx.qpos)
print("first step (compile) %.1fs" % (time.time() - t))
for _ in range(200):
    dx = step(mx, dx)
print("qpos after 201 steps", dx.qpos)
