"""OGBench's UR5e + Robotiq 2F-85 cube scene, built in code from the `ogbench` package's own MJCF files.

Two models come out of one build:
- `reference`: the scene exactly as OGBench compiles it (same XML, options and post-compilation arm gains); the
  CPU reference our tests compare against when the `ogbench` env itself is not wanted.
- `mjx_ready`: the same bodies, joints, actuators, tendon, equalities, inertias and options, with collision
  geometry MJX can run fast. The changes and why (each is listed with its measured size in docs/fidelity.md):
  * Of the gripper, only the four pad boxes collide (with cubes, the floor and the other finger's pads); its ten
    collision meshes collide with nothing. MJX mesh colliders are slow to compile and run, and a contact census
    in the CPU env shows the pads carry the grasps (OGBench's oracle, 2122 steps: pads only; random actions,
    900 steps: 76 pad contacts, 18 follower/spring-link mesh contacts with a cube). Boxes fitted to the finger meshes stick out
    past the pads and steal the grasp contacts, so they are worse than nothing.
  * The arm capsules and the wrist cylinder collide with nothing (MJX has no cylinder-box/mesh collision; the
    census saw no arm contact in the workspace).
  * The four invisible walls (boxes that collide with cubes only) become inward-facing planes at their inner
    faces: identical for a cube inside the arena, and plane-box is far cheaper than box-box in MJX.
  Contact filtering uses contype/conaffinity bits so that only pairs that can touch get a contact slot.

The ogbench assets are read from the installed package; dm_control's `mjcf` does the attaching, exactly as
OGBench does. Machines without `ogbench`/`dm_control` (the GPU benchmark box) load a compiled copy from the
scene cache (`MJX_O2O_SCENE_CACHE`, default ~/.cache/mjx_o2o/scenes), written by any build on a machine that
has them.
"""

from __future__ import annotations

import dataclasses
import gzip
import importlib.util
import os
import tempfile
from pathlib import Path

import mujoco
import numpy as np

SCENE_VERSION = "3"  # bump when the MJX-ready edits change, so stale caches are not used

# Arm PD gains OGBench writes into the compiled model (`ManipSpaceEnv.post_compilation`).
ARM_KP = np.array([4500.0, 4500.0, 4500.0, 2000.0, 2000.0, 500.0])
ARM_GAINPRM2 = -0.1 * ARM_KP

# Collision bits (geom pairs collide when contype_a & conaffinity_b or contype_b & conaffinity_a).
_FLOOR, _WALL, _CUBE, _GRIPPER, _LEFT_PAD = 1, 2, 8, 4, 16
_COLLISION_BITS = {
    "floor": (_FLOOR, 0),
    "wall": (0, _WALL),
    "cube": (_WALL | _CUBE, _FLOOR | _GRIPPER | _CUBE),
    "left_pad": (_GRIPPER | _LEFT_PAD, _FLOOR),
    "right_pad": (_GRIPPER, _FLOOR | _LEFT_PAD),
    "none": (0, 0),
}


@dataclasses.dataclass(frozen=True)
class SceneModels:
    reference: mujoco.MjModel | None  # None when loaded from the cache (no ogbench on this machine)
    mjx_ready: mujoco.MjModel


def _descriptions_dir() -> Path:
    spec = importlib.util.find_spec("ogbench")
    if spec is None or spec.origin is None:
        raise ImportError("The cube scene is built from the `ogbench` package's MJCF files: `pip install ogbench`, "
                          f"or point MJX_O2O_SCENE_CACHE at a folder with a cached build ({_cache_dir()}).")
    return Path(spec.origin).parent / "manipspace" / "descriptions"


def _scene_xml(num_cubes: int) -> tuple[str, dict]:
    """The scene's XML and assets as OGBench's `CubeEnv.build_mjcf_model` assembles them (state observations)."""
    from dm_control import mjcf

    desc = _descriptions_dir()
    arena = mjcf.from_path((desc / "floor_wall.xml").as_posix())
    arena.model = "ur5e_arena"
    arm = mjcf.from_path((desc / "universal_robots_ur5e" / "ur5e.xml").as_posix(), escape_separators=True)
    arm.model = "ur5e"
    for light in arm.find_all("light"):
        light.remove()
    gripper = mjcf.from_path((desc / "robotiq_2f85" / "2f85.xml").as_posix(), escape_separators=True)
    gripper.model = "robotiq"
    arm.find("site", "attachment_site").attach(gripper)
    arena.attach(arm)
    for key in arena.find_all("key"):
        key.remove()
    arena.include_copy(mjcf.from_path((desc / "cube_outer.xml").as_posix()))
    spacing = 0.05
    for i in range(num_cubes):
        cube = mjcf.from_path((desc / "cube_inner.xml").as_posix())
        y = -spacing * (num_cubes - 1) + 2 * spacing * i
        cube.find("body", "object_0").pos[1] = y
        cube.find("body", "object_target_0").pos[1] = y
        for tag in ("body", "joint", "geom", "site"):
            for element in cube.find_all(tag):
                if getattr(element, "name", None) and element.name.endswith("_0"):
                    element.name = element.name[:-2] + f"_{i}"
        arena.include_copy(cube)
    xml = arena.to_xml_string(precision=17, zero_threshold=0.0)
    assets = {}
    for name, payload in arena.get_assets().items():
        assets[name] = payload
    return xml, assets


def _set_ogbench_gains(model: mujoco.MjModel) -> None:
    arm = np.arange(6)
    model.actuator_gainprm[arm, 0] = ARM_KP
    model.actuator_gainprm[arm, 2] = ARM_GAINPRM2
    model.actuator_biasprm[arm, 1] = -ARM_KP


def _collision_role(model: mujoco.MjModel, geom: int) -> str:
    """Which collision group an original (contype/conaffinity != 0) geom of OGBench's scene falls in."""
    name = model.geom(geom).name
    if name == "floor":
        return "floor"
    if name.startswith("wall_"):
        return "wall"
    if name.startswith("object_"):
        return "cube"
    if name in ("ur5e/robotiq/left_pad1", "ur5e/robotiq/left_pad2"):
        return "left_pad"
    if name in ("ur5e/robotiq/right_pad1", "ur5e/robotiq/right_pad2"):
        return "right_pad"
    return "none"


def _drop_visuals(spec: mujoco.MjSpec, reference: mujoco.MjModel) -> None:
    """Delete the mesh geoms that collide with nothing, then all meshes and textures.

    They only draw the scene, but their vertices and the textures are 60 MB of the compiled model: without them
    the cached scene is small enough to travel to a GPU box. Bodies whose inertia came from those meshes get
    the reference's compiled inertia written explicitly, so the dynamics stay the same (checked below).
    """
    for body in spec.bodies[1:]:
        bid = reference.body(body.name).id
        body.explicitinertial = True
        body.mass = reference.body_mass[bid]
        body.ipos = reference.body_ipos[bid]
        body.iquat = reference.body_iquat[bid]
        body.inertia = reference.body_inertia[bid]
    for geom in [g for g in spec.geoms if g.type == mujoco.mjtGeom.mjGEOM_MESH]:
        if geom.contype == 0 and geom.conaffinity == 0:
            spec.delete(geom)
    for mesh in list(spec.meshes):
        spec.delete(mesh)
    for material in spec.materials:
        material.textures = [""] * len(material.textures)
    for texture in list(spec.textures):
        spec.delete(texture)


def _mjx_ready(xml: str, assets: dict, reference: mujoco.MjModel) -> mujoco.MjModel:
    spec = mujoco.MjSpec.from_string(xml, assets)
    spec.assets = assets
    geoms = {g.name: g for g in spec.geoms}
    for gid in range(reference.ngeom):
        if reference.geom_contype[gid] == 0 and reference.geom_conaffinity[gid] == 0:
            continue
        geom = geoms[reference.geom(gid).name]
        role = _collision_role(reference, gid)
        if role == "wall":
            # Inward-facing plane at the wall's inner face; the arena centre is (0.425, 0).
            pos = reference.geom_pos[gid].copy()
            half = reference.geom_size[gid]
            axis = 0 if half[0] < half[1] else 1
            inward = np.sign(np.array([0.425, 0.0])[axis] - pos[axis])
            pos[axis] += inward * half[axis]
            normal = np.zeros(3)
            normal[axis] = inward
            quat = np.zeros(4)
            mujoco.mju_quatZ2Vec(quat, normal)
            geom.type = mujoco.mjtGeom.mjGEOM_PLANE
            geom.size = (half[1 - axis] if axis == 0 else half[0], half[2], 0.01)
            geom.pos, geom.quat = pos, quat
        geom.contype, geom.conaffinity = _COLLISION_BITS[role]
    _drop_visuals(spec, reference)
    model = spec.compile()
    model.opt.timestep = reference.opt.timestep
    _set_ogbench_gains(model)
    for field in ("body_mass", "body_inertia", "body_ipos", "body_iquat", "qpos0", "dof_armature",
                  "dof_damping", "actuator_gainprm", "actuator_biasprm", "eq_data"):
        if not np.allclose(getattr(model, field), getattr(reference, field)):
            raise RuntimeError(f"MJX-ready scene differs from OGBench's in {field}; the collision edits must not "
                               "change dynamics.")
    return model


def _cache_dir() -> Path:
    return Path(os.environ.get("MJX_O2O_SCENE_CACHE", Path.home() / ".cache" / "mjx_o2o" / "scenes"))


def _cache_path(num_cubes: int) -> Path:
    return _cache_dir() / f"cube{num_cubes}-mujoco{mujoco.__version__}-v{SCENE_VERSION}-mjx.mjb.gz"


def _save(model: mujoco.MjModel, path: Path) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        raw = Path(tmp) / "model.mjb"
        mujoco.mj_saveModel(model, str(raw), None)
        path.write_bytes(gzip.compress(raw.read_bytes(), compresslevel=1))


def _load(path: Path) -> mujoco.MjModel:
    with tempfile.TemporaryDirectory() as tmp:
        raw = Path(tmp) / "model.mjb"
        raw.write_bytes(gzip.decompress(path.read_bytes()))
        return mujoco.MjModel.from_binary_path(str(raw))


def build_scene(num_cubes: int) -> SceneModels:
    """Compile OGBench's cube scene with `num_cubes` cubes, reference and MJX-ready (cached on disk)."""
    if num_cubes not in (1, 2):
        raise ValueError(f"cube scenes have 1 (cube-single) or 2 (cube-double) cubes, not {num_cubes}.")
    cache = _cache_path(num_cubes)
    if importlib.util.find_spec("ogbench") is None or importlib.util.find_spec("dm_control") is None:
        if cache.exists():
            return SceneModels(None, _load(cache))
        _descriptions_dir()  # raises the install hint
        raise ImportError("Building the cube scene needs `dm_control` (a dependency of ogbench): "
                          "`pip install dm_control`.")
    xml, assets = _scene_xml(num_cubes)
    reference = mujoco.MjModel.from_xml_string(xml, assets)
    reference.opt.timestep = 0.002
    _set_ogbench_gains(reference)
    models = SceneModels(reference, _mjx_ready(xml, assets, reference))
    try:
        cache.parent.mkdir(parents=True, exist_ok=True)
        if not cache.exists():
            _save(models.mjx_ready, cache)
    except OSError:
        pass  # a read-only home only costs a rebuild next time
    return models
