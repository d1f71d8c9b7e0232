#!/bin/bash
# A full-budget FQL run on cube-double (500K offline + 100K online, $SEEDS (default 0; 0,1 = one program), 250 envs,
# MuJoCo Warp physics) across 10-minute device calls: the first call generates the dataset and starts the run,
# each later call (same warm machine) resumes it. The 1000 + 100 episodes run as one collector call.
# Usage, from the repo root on the device:
#   SEEDS=0 bash benchmarks/device/full_run.sh <seconds this call may take> [--resume]
# Needs wheels + warp (benchmarks/device/setup.sh). Copies the logs, the manifest and the run dirs (one tar: $OUT
# returns files at most two folders down) to $OUT. The machine can be taken back mid-call, losing what it held.
# A CPU dry run (warp-lang on PYTHONPATH; ~10 min, Warp's CPU backend steps ~10 envs/s): SETUP=/dev/null
# NUM_ENVS=2 DATA_FLAGS="--num-episodes 4 --steps-per-episode 50" TRAIN_FLAGS="--preset test --offline-steps 500
# --online-steps 500 --log-interval 500 --eval-interval 500 --save-interval 500 --eval-episodes 2".
set -u
BUDGET=${1:?seconds}
RESUME=${2:-}
T0=$(date +%s)
source ${SETUP:-benchmarks/device/setup.sh}
export MJX_O2O_DATA=${MJX_O2O_DATA:-/tmp/mjxdata}
OUT=${OUT:-/tmp/out}
mkdir -p "$OUT"
nvidia-smi --query-gpu=name,driver_version --format=csv,noheader
if [ ! -f $MJX_O2O_DATA/cube-double-play-v0.manifest.json ]; then
  python3 -c "from mjx_o2o.cli import main; main()" data generate --env cube-double-play-v0 --backend mjx \
    --physics warp --episodes-per-batch 1100 ${DATA_FLAGS:-} > "$OUT/data.log" 2>&1
  echo "data rc=$? $(( $(date +%s) - T0 ))s"; tail -c 600 "$OUT/data.log"
  cp $MJX_O2O_DATA/cube-double-play-v0.manifest.json "$OUT/"
fi
LEFT=$(( BUDGET - ($(date +%s) - T0) - ${MARGIN:-75} ))  # margin: dataset load before the clock, last chunk, save, copy
echo "training for at most ${LEFT}s"
python3 -c "from mjx_o2o.cli import main; main()" train --env cube-double-play-singletask-task1-v0 --agent fql \
  --alpha 300 --seeds ${SEEDS:-0} --physics warp --num-envs ${NUM_ENVS:-250} --eval-episodes 50 --run-group full \
  --run-name fql-warp --time-limit-s $LEFT --no-progress $RESUME ${TRAIN_FLAGS:-} \
  > "$OUT/train${RESUME:+-resume}-$(date +%H%M%S).log" 2>&1
echo "train rc=$? $(( $(date +%s) - T0 ))s"
grep -v "^Module " "$OUT"/train*.log | tail -n 4 | cut -c1-400
tail -n 3 exp/full/*/*/eval.csv | cut -c1-300
tar czf "$OUT/exp-full.tgz" exp/full
ls checkpoints/full/*/fql-warp 2>/dev/null | tail -3
