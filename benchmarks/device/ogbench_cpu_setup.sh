# OGBench's own CPU data collection on the device (benchmarks/device/README.md). Source from the repo root:
#     [OGB_SLIM=<slim mujoco tar>] source benchmarks/device/ogbench_cpu_setup.sh
# Unpacks mujoco + mujoco_mjx 3.17 (the slim tar $OGB_SLIM, default .gpu_carry/warp/opt/mujoco_mjx_slim.tar.xz),
# then .gpu_carry/ogbench_cpu/site.tar.xz (ogbench, trimmed dm_control, gymnasium, lxml, typer, ...; its
# pillow_fallback.tar.xz too if python3 has no PIL) into $OGB_SITE (default /tmp/site), and exports PYTHONPATH and
# a headless MUJOCO_GL. Needs only python3 3.12 with jax/numpy/scipy/flax/optax/orbax/tqdm; no pip, no xz binary,
# no network. Sourced: errors `return`.
_ogb_dir=.gpu_carry/ogbench_cpu
_ogb_slim=${OGB_SLIM:-.gpu_carry/warp/opt/mujoco_mjx_slim.tar.xz}  # not $1: a script sourcing this passes its own
_ogb_site=${OGB_SITE:-/tmp/site}
if [ ! -f "$_ogb_slim" ]; then
  echo "ogbench_cpu_setup.sh: no slim mujoco tar at $_ogb_slim (carry .gpu_carry/warp/opt)"; return 3
fi
if [ ! -f "$_ogb_dir/site.tar.xz" ]; then
  echo "ogbench_cpu_setup.sh: $_ogb_dir/site.tar.xz missing (carry .gpu_carry/ogbench_cpu)"; return 3
fi
mkdir -p "$_ogb_site" || return 3
# Slim mujoco first, then the bundle (which adds mujoco/_simulate*.so: `import mujoco.viewer` in ogbench needs it).
python3 - "$_ogb_site" "$_ogb_slim" "$_ogb_dir/site.tar.xz" <<'PY' || return 3
import importlib.util
import os
import sys
import tarfile
import time

site, *tars = sys.argv[1:]
if sys.version_info[:2] != (3, 12):
    print(f"ogbench_cpu_setup.sh: WARNING python {sys.version.split()[0]}, the bundle's compiled parts are cp312")
t0 = time.time()
if importlib.util.find_spec("PIL") is None:  # brax.io.image imports PIL; most stacks (torchvision, matplotlib) have it
    tars.append(os.path.join(os.path.dirname(tars[-1]), "pillow_fallback.tar.xz"))
for path in tars:
    with tarfile.open(path) as tar:
        tar.extractall(site, filter="data")
print(f"ogbench_cpu_setup.sh: unpacked {', '.join(tars)} into {site} in {time.time() - t0:.1f} s")
PY
export PYTHONPATH=$_ogb_site:$PWD${PYTHONPATH:+:$PYTHONPATH}
# ogbench's data collection never renders: 'disable' keeps dm_control from loading an OpenGL backend
# (PyOpenGL is in the bundle; set MUJOCO_GL=egl afterwards if something must render).
export MUJOCO_GL=disable PYTHONUNBUFFERED=1
unset _ogb_dir _ogb_slim _ogb_site
