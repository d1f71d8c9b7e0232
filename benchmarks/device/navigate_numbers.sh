#!/bin/bash
# Issue #5's GPU numbers that fit one short call, without the dataset or FQL (navigate_run.sh does those):
# the navigate collector's statistics and transitions/s on 256 episodes of 1001 steps (navigate_stats.py, the
# experts from git), then the arena's env-steps/s at the batch sizes not measured yet (antsoccer_speed.py,
# planes/4/8 as the trainer runs it), each under what is left of the call. Results go to $OUT.
# Usage, from the repo root on the device (carry [".whl", ".gpu_carry/ogbench_cpu", ".gpu_carry/warp/opt"]):
#   bash benchmarks/device/navigate_numbers.sh <seconds this call may take>
set -u
BUDGET=${1:?seconds}
T0=$(date +%s)
source ${SETUP:-benchmarks/device/setup.sh}  # SETUP=/dev/null: a dry run where all is installed
[ -n "${SETUP:-}" ] || source benchmarks/device/ogbench_cpu_setup.sh || exit 3  # the arena's ant.xml
export MJX_O2O_EXPERTS=${MJX_O2O_EXPERTS:-benchmarks/results/antsoccer-experts}
OUT=${OUT:-/tmp/out}
mkdir -p "$OUT"
nvidia-smi --query-gpu=name,driver_version --format=csv,noheader | tee "$OUT/card.txt"
timeout $(( BUDGET / 2 )) python3 benchmarks/navigate_stats.py --episodes ${STAT_EPISODES:-256} --steps 1001 \
  --out "$OUT/navigate-stats.json" > "$OUT/stats.log" 2>&1
echo "stats rc=$? $(( $(date +%s) - T0 ))s"; grep -v "^Module " "$OUT/stats.log" | tail -n 16
timeout $(( BUDGET - ($(date +%s) - T0) - 10 )) python3 benchmarks/antsoccer_speed.py \
  --batches ${BATCHES:-1,64,512,8,2048} --variants planes/4/8 --budget-s 3 --out-dir "$OUT" > "$OUT/speed.log" 2>&1
echo "speed rc=$? $(( $(date +%s) - T0 ))s"; grep -v "^Module " "$OUT/speed.log" | tail -n 8 | cut -c1-300
ls -la "$OUT"
