#!/bin/bash
# One device call, JAX physics, no Warp (carry .whl and .gpu_carry/scenes; benchmarks/device/README.md): XLA's
# concurrent CUDA-graph regions vs the default in the same call, then train_speed.py's cube-double pieces with the
# time left. END=<seconds> (default 400) bounds the call. Results go to $OUT.
cd "$(dirname "$0")/../.."
T0=$(date +%s)
END=${END:-400}
source benchmarks/device/setup.sh
nvidia-smi --query-gpu=name,driver_version --format=csv,noheader; echo "setup $(( $(date +%s) - T0 ))s"
source benchmarks/device/levers_ab.sh
MIN_S=40 levers_ab 1/256/4,8/256/4
cut -c1-600 $OUT/fql-levers.jsonl
REM=$(( END - ($(date +%s) - T0) ))
[ $REM -gt 60 ] && timeout $REM python3 benchmarks/train_speed.py --parts cube-double --physics jax \
  --num-envs 256,1 --out $OUT > $OUT/train.log 2>&1
echo "train rc=$? $(( $(date +%s) - T0 ))s"; grep "^{" $OUT/train.log | cut -c1-400
