#!/bin/bash
# Reference cube datasets with OGBench's own oracle in its CPU env, on the device's cores (benchmarks/device/README.md).
# From the repo root, after `source benchmarks/device/ogbench_cpu_setup.sh`:
#     bash benchmarks/device/run_refdata.sh [DATASET ...]    (default: cube-single-play-v0 cube-double-play-v0)
# Env: WORKERS (default 16), REFDATA (default /tmp/refdata), EXTRA (more `data generate` flags, e.g.
# "--num-episodes 64 --steps-per-episode 200" for a dry run). Writes the full 1000 x 1001 (+ 100-episode -val)
# datasets; prints wall times, the manifest timings and the arrays; copies manifests and a summary to $OUT when
# $OUT is set (the .npz files are too big to return). A full-size dataset's episodes are checked against
# benchmarks/results/<dataset>-ogbench-cpu-hashes.json where one is kept (another machine's run, same seed).
set -o pipefail
WORKERS=${WORKERS:-16}
REFDATA=${REFDATA:-/tmp/refdata}
[ $# -gt 0 ] || set -- cube-single-play-v0 cube-double-play-v0
echo "host cpus: $(nproc)  python: $(python3 -V 2>&1)  workers: $WORKERS  out: $REFDATA"
for ds in "$@"; do
  t0=$(date +%s.%N)
  # JAX_PLATFORMS=cpu: neither the parent nor the workers use JAX here; keep 16 processes off the GPU anyway.
  # One BLAS/OpenMP thread per worker: the oracle's numpy work is tiny, MuJoCo is single-threaded.
  TQDM_MININTERVAL=20 JAX_PLATFORMS=cpu OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1 \
    python3 -m mjx_o2o.cli data generate --env "$ds" --backend ogbench-cpu --workers "$WORKERS" \
    --out "$REFDATA" --overwrite $EXTRA 2>&1 \
    | grep -v "gym.logger.warn\|precision lowered\|import warp\|module named 'warp'" | tr '\r' '\n' \
    | awk '!/%\|/ || /100%\|/' || { echo "GENERATION FAILED: $ds"; exit 1; }
  t1=$(date +%s.%N)
  python3 - "$REFDATA" "$ds" "$t0" "$t1" <<'PY'
import json, os, shutil, sys
import numpy as np
out_dir, ds, t0, t1 = sys.argv[1], sys.argv[2], float(sys.argv[3]), float(sys.argv[4])
man = json.load(open(os.path.join(out_dir, f"{ds}.manifest.json")))
summary = {"dataset": ds, "wall_s": round(t1 - t0, 1), "workers": man.get("workers"), "cpus": os.cpu_count(),
           "timing": man.get("timing"), "files": {}}
steps = 0
for name in (ds, f"{ds}-val"):
    path = os.path.join(out_dir, f"{name}.npz")
    with np.load(path) as z:
        arrays = {k: "x".join(map(str, z[k].shape)) + " " + str(z[k].dtype) for k in z.files}
        episodes = int(z["terminals"].sum())
        steps += len(z["terminals"])
    summary["files"][name] = {"bytes": os.path.getsize(path), "episodes": episodes, "arrays": arrays}
summary["transitions_per_s_wall"] = round(steps / (t1 - t0))
print("SUMMARY", json.dumps(summary))
if os.environ.get("OUT"):
    shutil.copy(os.path.join(out_dir, f"{ds}.manifest.json"), os.environ["OUT"])
    json.dump(summary, open(os.path.join(os.environ["OUT"], f"{ds}.summary.json"), "w"), indent=1)
PY
  # The same seed must give the same episodes on any machine's C MuJoCo: check against the kept hashes.
  hashes=benchmarks/results/$ds-ogbench-cpu-hashes.json
  if [ -f "$hashes" ] && [ -z "$EXTRA" ]; then
    echo "episodes against $hashes: $(python3 benchmarks/episode_hashes.py "$REFDATA/$ds.npz" --compare "$hashes")"
  fi
done
