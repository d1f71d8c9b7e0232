#!/bin/bash
# A full-budget FQL run on cube-double (500K offline + 100K online, $SEEDS (default 0; 0,1 = one program), 250 envs,
# MuJoCo Warp physics) across 10-minute device calls: the first call generates the dataset and starts the run,
# each later call (same warm machine) resumes it. Usage, from the repo root on the device:
#   SEEDS=0 bash benchmarks/gpu_full_run.sh <seconds this call may take> [--resume]
# Needs wheels + warp in /tmp/site (.gpu_carry/warp/part2/setup.sh); copies logs and run dirs to $OUT.
set -u
BUDGET=${1:?seconds}
RESUME=${2:-}
T0=$(date +%s)
source .gpu_carry/warp/part2/setup.sh
export MJX_O2O_DATA=/tmp/mjxdata
OUT=${OUT:-/tmp/out}
mkdir -p "$OUT"
nvidia-smi --query-gpu=name,driver_version --format=csv,noheader
if [ ! -f $MJX_O2O_DATA/cube-double-play-v0.manifest.json ]; then
  python3 -c "from mjx_o2o.cli import main; main()" data generate --env cube-double-play-v0 --physics warp \
    --episodes-per-batch 512 > "$OUT/data.log" 2>&1
  echo "data rc=$? $(( $(date +%s) - T0 ))s"; tail -c 600 "$OUT/data.log"
  cp $MJX_O2O_DATA/cube-double-play-v0.manifest.json "$OUT/"
fi
LEFT=$(( BUDGET - ($(date +%s) - T0) - 75 ))  # margin: dataset load before the clock, last chunk, save, copy
echo "training for at most ${LEFT}s"
python3 -c "from mjx_o2o.cli import main; main()" train --env cube-double-play-singletask-task1-v0 --agent fql \
  --alpha 300 --seeds ${SEEDS:-0} --physics warp --num-envs 250 --eval-episodes 50 --run-group full \
  --run-name fql-warp --time-limit-s $LEFT --no-progress $RESUME \
  > "$OUT/train${RESUME:+-resume}-$(date +%H%M%S).log" 2>&1
echo "train rc=$? $(( $(date +%s) - T0 ))s"
tail -n 4 "$OUT"/train*.log | cut -c1-400
mkdir -p "$OUT/exp" && cp -r exp/full "$OUT/exp/" 2>/dev/null
ls checkpoints/full/*/fql-warp 2>/dev/null | tail -3
