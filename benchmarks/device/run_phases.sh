#!/bin/bash
# Device call 2 of 2, after the Warp staging call (benchmarks/device/README.md): cube-double data generation
# throughput and the trainer's online phase + evaluation on the Warp backend, then XLA's concurrent CUDA-graph
# regions A/B with the time left. END=<seconds> (default 575) shortens the call. Results go to $OUT.
cd "$(dirname "$0")/../.."
source benchmarks/device/setup.sh
T0=$(date +%s)
END=${END:-575}
timeout 170 python3 benchmarks/cube_data_speed.py --scenes cube-double --batches 1000 --steps 1001 --physics warp \
  --out $OUT/cube-data-speed-warp.json > $OUT/data.log 2>&1
echo "data rc=$? $(( $(date +%s) - T0 ))s"; grep -v "^Module " $OUT/data.log | tail -4 | cut -c1-500
REM=$(( END - ($(date +%s) - T0) ))
timeout $(( REM < 330 ? REM : 330 )) python3 benchmarks/train_speed.py --parts cube-double --physics warp \
  --num-envs 256,1 --out $OUT > $OUT/train.log 2>&1
echo "train rc=$? $(( $(date +%s) - T0 ))s"; grep -v "^Module " $OUT/train.log | tail -6 | cut -c1-500
source benchmarks/device/levers_ab.sh
levers_ab 1/256/4,8/256/4
