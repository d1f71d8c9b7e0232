"""Rebuild the device payloads (`.whl/`, `.gpu_carry/...`) from PyPI wheels; see benchmarks/device/README.md.

    python benchmarks/device/build_payloads.py [--out ROOT] [--parts whl,warp,opt,scenes,ogbench_cpu]

Writes under ROOT (default: the repo root) and prints each file's size and sha256. Needs pip and network to
PyPI; `scenes` also needs this Python to import the repo's env code with mujoco 3.17.0, ogbench and dm_control
(the dev venv). Wheels are downloaded once into --cache (cp312, manylinux_2_28_x86_64, no deps). Files are
overwritten in place; nothing else under ROOT is removed.

  whl          .whl/: the wheels the device installs into /tmp/site (mujoco, mujoco-mjx 3.17, brax, ...).
  warp         .gpu_carry/warp/part1/warp.so.xz.00 + part2/warp.so.xz.01: warp-lang 1.18.0's warp/bin/warp.so,
               xz -9, split at 60,000,000 B (one call carries at most 64 MiB); part2/warp_py.tar.xz: the rest
               of the warp package without tests/, examples/, bin/, *.cpp, *.cu, *.pyi. warp-clang.so (the CPU
               backend) is dropped. The wheel is a 149 MB download; xz takes a few minutes.
  opt          .gpu_carry/warp/opt/mujoco_mjx_slim.tar.xz: mujoco + mujoco-mjx 3.17 without experimental/,
               include/, sysid/, testdata/, usd/, _render_filament, _simulate, mjx/test_data, *_test.py.
  scenes       .gpu_carry/scenes/: the compiled cube scenes (envs/manipspace/scene.py's MJX_O2O_SCENE_CACHE).
  ogbench_cpu  .gpu_carry/ogbench_cpu/site.tar.xz: `pip install --target` of ogbench 1.2.2, dm_control (only
               _render, mjcf, mujoco, rl, utils, viewer; no tests or test assets), gymnasium, lxml (no
               headers/Cython sources), typer, .whl's small wheels (PyOpenGL without its Windows DLLs), plus
               mujoco's _simulate module (`import mujoco.viewer` needs it; the slim tar lacks it).
               pillow_fallback.tar.xz: pillow, unpacked on the device only if it has no PIL.
"""

from __future__ import annotations

import argparse
import base64
import hashlib
import lzma
import os
import re
import shutil
import subprocess
import sys
import tarfile
import tempfile
import time
import zipfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
TARGET = ["--python-version", "3.12", "--platform", "manylinux_2_28_x86_64", "--implementation", "cp",
          "--abi", "cp312", "--only-binary=:all:", "--no-deps"]
MUJOCO = ["mujoco==3.17.0", "mujoco-mjx==3.17.0"]
SMALL = ["brax==0.14.2", "glfw==2.11.1", "jaxopt==0.8.5", "ml_collections==1.1.0", "PyOpenGL==3.1.10",
         "tensorboardX==2.6.5", "trimesh==5.2.4"]
WARP = "warp-lang==1.18.0"
OGBENCH = ["ogbench==1.2.2", "dm_control==1.0.50", "gymnasium==1.4.0", "cloudpickle==3.1.3",
           "Farama-Notifications==0.0.6", "dm-env==1.6", "absl-py==2.5.1", "lxml==6.2.1",
           # typer 0.24 is the newest that does not import pydantic at run time
           "typer==0.24.0", "click==8.5.1", "shellingham==1.5.4", "annotated-doc==0.0.7"] + SMALL
PILLOW = "pillow==13.0.0"
PARTS = ("whl", "warp", "opt", "scenes", "ogbench_cpu")
SPLIT = 60_000_000
SIMULATE = "mujoco/_simulate.cpython-312-x86_64-linux-gnu.so"
DM_CONTROL_KEEP = {"__init__.py", "_render", "mjcf", "mujoco", "rl", "utils", "viewer"}
OGBENCH_PICTURES = ["robotiq_2f85/2f85.png", "universal_robots_ur5e/ur5e.png"]  # only the READMEs use them


def _norm(name: str) -> str:
    return re.sub(r"[-_.]+", "_", name).lower()


def fetch(cache: Path, specs: list[str]) -> dict[str, Path]:
    """Download the pinned wheels into `cache` (pip skips those already there); spec -> wheel path."""
    cache.mkdir(parents=True, exist_ok=True)
    subprocess.run([sys.executable, "-m", "pip", "download", "-q", "--disable-pip-version-check", "-d", str(cache),
                    *TARGET, *specs], check=True)
    found = {}
    for spec in specs:
        name, version = spec.split("==")
        hits = [p for p in cache.glob("*.whl")
                if _norm(p.name.split("-")[0]) == _norm(name) and p.name.split("-")[1] == version]
        if len(hits) != 1:
            sys.exit(f"expected one wheel for {spec} in {cache}, found {[p.name for p in hits]}")
        found[spec] = hits[0]
    return found


def report(path: Path, out: Path) -> None:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    print(f"  {path.stat().st_size:>12,}  {digest.hexdigest()}  {path.relative_to(out)}", flush=True)


def _tarinfo(name: str, mode: int, size: int = 0, mtime: float = 0.0, is_dir: bool = False) -> tarfile.TarInfo:
    info = tarfile.TarInfo(name)
    info.type = tarfile.DIRTYPE if is_dir else tarfile.REGTYPE
    info.mode, info.size, info.mtime = mode, size, mtime
    info.uname = info.gname = "root"
    return info


def tar_from_wheels(dest: Path, wheels: list[Path], keep) -> None:
    """tar.xz of the wheels' files for which keep(name) holds, with their parent directories."""
    tmp = dest.with_name(dest.name + ".tmp")
    dest.parent.mkdir(parents=True, exist_ok=True)
    now = time.time()
    with tarfile.open(tmp, "w:xz", preset=9) as tar:
        dirs = set()
        for wheel in wheels:
            with zipfile.ZipFile(wheel) as z:
                for entry in sorted(z.infolist(), key=lambda e: e.filename):
                    if entry.is_dir() or not keep(entry.filename):
                        continue
                    parts = entry.filename.split("/")
                    for i in range(1, len(parts)):
                        parent = "/".join(parts[:i])
                        if parent not in dirs:
                            dirs.add(parent)
                            tar.addfile(_tarinfo(parent, 0o755, mtime=now, is_dir=True))
                    mode = (entry.external_attr >> 16) & 0o777 or 0o644  # as unzip restores it
                    mtime = time.mktime(entry.date_time + (0, 0, -1))
                    with z.open(entry) as f:
                        tar.addfile(_tarinfo(entry.filename, mode, entry.file_size, mtime), f)
    os.replace(tmp, dest)


def tar_dir(dest: Path, root: Path) -> None:
    """tar.xz of a staged directory, members named ./..., as the device's setup script unpacks them."""
    def owner(info):
        info.uid = info.gid = 0
        info.uname = info.gname = "root"
        return info

    tmp = dest.with_name(dest.name + ".tmp")
    dest.parent.mkdir(parents=True, exist_ok=True)
    with tarfile.open(tmp, "w:xz", preset=9) as tar:
        tar.add(root, arcname=".", filter=owner)
    os.replace(tmp, dest)


def build_whl(out: Path, cache: Path) -> None:
    dest = out / ".whl"
    dest.mkdir(parents=True, exist_ok=True)
    for wheel in fetch(cache, MUJOCO + SMALL).values():
        shutil.copyfile(wheel, dest / wheel.name)
        report(dest / wheel.name, out)


def _record_sha256(z: zipfile.ZipFile, member: str) -> str:
    record = next(n for n in z.namelist() if n.endswith(".dist-info/RECORD"))
    for line in z.read(record).decode().splitlines():
        name, digest, _ = line.rsplit(",", 2)
        if name == member:
            algo, b64 = digest.split("=", 1)
            assert algo == "sha256", digest
            return base64.urlsafe_b64decode(b64 + "=" * (-len(b64) % 4)).hex()
    raise KeyError(member)


def build_warp(out: Path, cache: Path) -> None:
    wheel = fetch(cache, [WARP])[WARP]
    base = out / ".gpu_carry" / "warp"
    pieces = [base / "part1" / "warp.so.xz.00", base / "part2" / "warp.so.xz.01"]
    for p in pieces:
        p.parent.mkdir(parents=True, exist_ok=True)
    t0 = time.time()
    with zipfile.ZipFile(wheel) as z:
        expected = _record_sha256(z, "warp/bin/warp.so")
        comp = lzma.LZMACompressor(preset=9)
        files = [open(p.with_name(p.name + ".tmp"), "wb") for p in pieces]
        written = 0

        def emit(data: bytes) -> None:  # first SPLIT bytes to part1, the rest to part2
            nonlocal written
            head = max(0, min(len(data), SPLIT - written))
            files[0].write(data[:head])
            files[1].write(data[head:])
            written += len(data)

        with z.open("warp/bin/warp.so") as f:
            for block in iter(lambda: f.read(1 << 22), b""):
                emit(comp.compress(block))
        emit(comp.flush())
        for f in files:
            f.close()
        for p in pieces:
            os.replace(p.with_name(p.name + ".tmp"), p)
        print(f"  warp.so xz -9: {time.time() - t0:.0f} s", flush=True)
    # The device joins the two pieces and unpacks them with Python's lzma: check that gives the wheel's warp.so.
    digest, dec = hashlib.sha256(), lzma.LZMADecompressor()
    for p in pieces:
        with open(p, "rb") as f:
            for block in iter(lambda: f.read(1 << 22), b""):
                digest.update(dec.decompress(block))
    if digest.hexdigest() != expected:
        sys.exit(f"joined warp.so sha256 {digest.hexdigest()} != the wheel's RECORD {expected}")
    print(f"  joined warp.so sha256 {expected} = the wheel's", flush=True)
    for p in pieces:
        report(p, out)

    def keep(name: str) -> bool:
        return not (name.startswith(("warp/tests/", "warp/examples/", "warp/bin/"))
                    or name.endswith((".cpp", ".cu", ".pyi", ".dist-info/RECORD")))

    tar_from_wheels(base / "part2" / "warp_py.tar.xz", [wheel], keep)
    report(base / "part2" / "warp_py.tar.xz", out)


def build_opt(out: Path, cache: Path) -> None:
    wheels = fetch(cache, MUJOCO)
    drop = tuple(f"mujoco/{d}/" for d in ("experimental", "include", "sysid", "testdata", "usd", "mjx/test_data"))

    def keep(name: str) -> bool:
        return not (name.startswith(drop) or name.startswith(("mujoco/_render_filament", "mujoco/_simulate"))
                    or name.endswith(("_test.py", ".dist-info/RECORD")))

    dest = out / ".gpu_carry" / "warp" / "opt" / "mujoco_mjx_slim.tar.xz"
    tar_from_wheels(dest, list(wheels.values()), keep)
    report(dest, out)


def build_scenes(out: Path) -> None:
    dest = out / ".gpu_carry" / "scenes"
    dest.mkdir(parents=True, exist_ok=True)
    mujoco_version = MUJOCO[0].split("==")[1]
    code = ("import mujoco, sys\n"
            f"if mujoco.__version__ != {mujoco_version!r}: sys.exit(f'scenes need mujoco {mujoco_version}, "
            "this Python has {mujoco.__version__}')\n"
            "from envs.manipspace.scene import build_scene\nbuild_scene(1)\nbuild_scene(2)\n")
    with tempfile.TemporaryDirectory() as tmp:  # build afresh: build_scene keeps a cache file that exists
        env = dict(os.environ, MJX_O2O_SCENE_CACHE=tmp, JAX_PLATFORMS="cpu")
        subprocess.run([sys.executable, "-c", code], cwd=REPO, env=env, check=True)
        for path in sorted(Path(tmp).iterdir()):
            shutil.copyfile(path, dest / path.name)
            report(dest / path.name, out)


def _pip_target(site: Path, wheels: list[Path]) -> None:
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--disable-pip-version-check", "--no-index",
                    "--no-compile", "--target", str(site), *TARGET, *map(str, wheels)], check=True)


def _trim_site(site: Path) -> None:
    shutil.rmtree(site / "bin")  # console scripts, with this machine's interpreter path
    shutil.rmtree(site / "OpenGL" / "DLLS")
    dm = site / "dm_control"
    for path in dm.iterdir():
        if path.name not in DM_CONTROL_KEEP:
            shutil.rmtree(path) if path.is_dir() else path.unlink()
    shutil.rmtree(dm / "mjcf" / "test_assets")
    shutil.rmtree(dm / "mujoco" / "testing")
    for path in dm.rglob("*_test.py"):
        path.unlink()
    shutil.rmtree(site / "lxml" / "includes")
    for path in list((site / "lxml").rglob("*")):
        if path.suffix in (".pxi", ".pyx", ".pxd", ".h", ".c"):
            path.unlink()
    for picture in OGBENCH_PICTURES:
        (site / "ogbench" / "manipspace" / "descriptions" / picture).unlink()


def build_ogbench_cpu(out: Path, cache: Path) -> None:
    wheels = fetch(cache, OGBENCH + [MUJOCO[0], PILLOW])
    dest = out / ".gpu_carry" / "ogbench_cpu"
    with tempfile.TemporaryDirectory() as tmp:
        site = Path(tmp) / "site"
        _pip_target(site, [wheels[s] for s in OGBENCH])
        _trim_site(site)
        (site / "mujoco").mkdir()
        with zipfile.ZipFile(wheels[MUJOCO[0]]) as z:
            (site / SIMULATE).write_bytes(z.read(SIMULATE))
        tar_dir(dest / "site.tar.xz", site)
        report(dest / "site.tar.xz", out)
        fallback = Path(tmp) / "pillow"
        _pip_target(fallback, [wheels[PILLOW]])
        tar_dir(dest / "pillow_fallback.tar.xz", fallback)
        report(dest / "pillow_fallback.tar.xz", out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", type=Path, default=REPO, help="root to write .whl/ and .gpu_carry/ under")
    parser.add_argument("--parts", default=",".join(PARTS), help=f"comma-separated, of {','.join(PARTS)}")
    parser.add_argument("--cache", type=Path, default=Path.home() / ".cache" / "mjx_o2o" / "payload_wheels",
                        help="where the downloaded wheels are kept")
    args = parser.parse_args()
    parts = args.parts.split(",")
    if unknown := set(parts) - set(PARTS):
        parser.error(f"unknown parts {sorted(unknown)}")
    out, cache = args.out.resolve(), args.cache.resolve()
    builders = {"whl": lambda: build_whl(out, cache), "warp": lambda: build_warp(out, cache),
                "opt": lambda: build_opt(out, cache), "scenes": lambda: build_scenes(out),
                "ogbench_cpu": lambda: build_ogbench_cpu(out, cache)}
    for part in PARTS:
        if part in parts:
            t0 = time.time()
            print(f"{part}:", flush=True)
            builders[part]()
            print(f"  ({time.time() - t0:.0f} s)", flush=True)


if __name__ == "__main__":
    main()
