#!/bin/bash
# Device call 2 of 2, after the Warp staging call (benchmarks/device/README.md), the Warp speed sweep: the smoke
# test (check_warp.py), then cube_speed.py --impl warp on cube-double; falls back to the JAX-physics sweep if the
# smoke test fails. Also carry .gpu_carry/segments.npz (the drift reference).
cd "$(dirname "$0")/../.."
source benchmarks/device/setup.sh
nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv
T0=$(date +%s)
timeout 150 python3 benchmarks/device/check_warp.py > $OUT/check_warp.log 2>&1
echo "check_warp rc=$? $(( $(date +%s) - T0 ))s"; grep -v "^Module " $OUT/check_warp.log | tail -15
if grep -q "qpos after" $OUT/check_warp.log; then
  timeout 390 python3 benchmarks/cube_speed.py --impl warp --scenes 2 --batches 64,4096,16384,1,512 \
    --variants 100/50/implicitfast --repeats 3 --reference .gpu_carry/segments.npz --out-dir $OUT \
    > $OUT/warp_speed.log 2>&1
  echo "warp speed rc=$? $(( $(date +%s) - T0 ))s"; grep -v "^Module " $OUT/warp_speed.log | tail -25 | cut -c1-700
else
  timeout 400 python3 benchmarks/cube_speed.py --scenes 2 --batches 1,64,512,16384 --variants 100/50/implicitfast \
    --repeats 2 --out-dir $OUT > $OUT/jax_speed.log 2>&1
  echo "jax speed rc=$? $(( $(date +%s) - T0 ))s"; tail -8 $OUT/jax_speed.log | cut -c1-700
fi
