#!/bin/bash
# The navigate data and FQL on it across device calls: the 1000 x 1001 dataset (+ val) with `mjx-o2o
# data generate` (wherever this machine has none; its manifest holds the collector's statistics and
# transitions/s; STAT_EPISODES=<n> adds benchmarks/navigate_stats.py on n episodes), then FQL (configs/fql.py:
# alpha 10, discount 0.995 on antsoccer) offline on it, $SEEDS as one program, for what is left of the call
# (--time-limit-s; later calls go on with RESUME=--resume). Like full_run.sh, every call sends the run back in
# pieces (run_carry.sh: a machine taken back mid-call loses only that call): `keep_run.sh <files_at>` files them
# on the local machine, and on a fresh machine, after one `stage_run` call per carry folder, the resume restores
# the run and regenerates the dataset from its seed (check_dataset says whether it came out identical).
# The experts come from $MJX_O2O_EXPERTS (default /tmp/experts, where device/expert_run.sh trains them, so an
# expert trained by the call before on the same warm machine counts), from a carried .gpu_carry/experts/
# (expert_run.sh's expert-<task>.tgz unpacked there on the local machine), or from git:
# mjx_o2o/assets/experts/<task>/{expert.json, actor.npz} (~0.3 MB each, so they travel anywhere).
# Usage, from the repo root on the device (carry [".whl", ".gpu_carry/ogbench_cpu", ".gpu_carry/warp/opt"],
# plus ".gpu_carry/experts" where experts were carried rather than kept in git):
#   [RESUME=--resume] [SPEED_S=<s>] bash benchmarks/device/navigate_run.sh <seconds this call may take>
# SPEED_S keeps that many seconds after training for antsoccer_speed.py's env-steps/s sweep (into exp-nav.tgz).
# VARIANT=<run name> trains an online phase instead (an O2O variant): `--online-from` the staged offline run (its pieces
# restored as for a resume), ONLINE_STEPS (default 100000) env steps, TRAIN_FLAGS the variant's own flags (e.g.
# "--offline-data -1 --num-envs 250 --eval-interval 50000"); an unfinished variant's checkpoint is what is packed
# (a finished one is not packed: its curves and scores suffice). Without --offline-data / --offline-ratio in
# TRAIN_FLAGS it makes no dataset (needs_dataset).
# OGBENCH_EPISODES=<n> scores a finished run's final checkpoints in OGBench's own CPU env on the machine's cores
# (`mjx-o2o eval --sim ogbench`, into each run dir's eval_ogbench.csv, returned in exp-nav.tgz).
set -u
BUDGET=${1:?seconds}
T0=$(date +%s)
source ${SETUP:-benchmarks/device/setup.sh}
[ -n "${SETUP:-}" ] || source benchmarks/device/ogbench_cpu_setup.sh || exit 3
source benchmarks/device/run_carry.sh
export MJX_O2O_EXPERTS=${MJX_O2O_EXPERTS:-/tmp/experts} MJX_O2O_DATA=${MJX_O2O_DATA:-/tmp/navdata}
OUT=${OUT:-/tmp/out}
EXP=exp/nav
CKPT=checkpoints/nav/antsoccer-arena-navigate-singletask-task1-v0/fql
RUN_NAME=fql ONLINE="--online-steps 0"
if [ -n "${VARIANT:-}" ]; then
  RUN_NAME=$VARIANT ONLINE="--online-steps ${ONLINE_STEPS:-100000} --online-from $CKPT"
fi
STEM=$MJX_O2O_DATA/antsoccer-arena-navigate-v0
mkdir -p "$OUT" $EXP $MJX_O2O_EXPERTS
restore_run $CKPT || exit 4
# experts trained by an earlier call on this machine first, then carried ones, then those kept in git
for kept in .gpu_carry/experts/*/ mjx_o2o/assets/experts/*/; do
  [ -d "$kept" ] && [ ! -d "$MJX_O2O_EXPERTS/$(basename $kept)" ] && cp -r "$kept" "$MJX_O2O_EXPERTS/"
done
ls $MJX_O2O_EXPERTS
nvidia-smi --query-gpu=name,driver_version --format=csv,noheader
if [ -n "${STAT_EPISODES:-}" ] && [ -z "${RESUME:-}" ]; then
  python3 benchmarks/navigate_stats.py --episodes $STAT_EPISODES --steps ${STAT_STEPS:-1001} \
    --out $EXP/navigate-stats.json > $EXP/stats.log 2>&1
  echo "stats rc=$? $(( $(date +%s) - T0 ))s"; tail -n 14 $EXP/stats.log
fi
# 1100 episodes as 2 calls of 550: the arena runs far below the GPU's width at the default 220 (5 calls of 1001
# sequential steps), and the second call gives the rate after the compile
if [ ! -f $STEM.manifest.json ] && needs_dataset; then
  python3 -c "from mjx_o2o.cli import main; main()" data generate --env antsoccer-arena-navigate-v0 --backend mjx \
    ${DATA_FLAGS:---episodes-per-batch 550} > $EXP/data.log 2>&1
  echo "data rc=$? $(( $(date +%s) - T0 ))s"; tail -c 400 $EXP/data.log
  cp $STEM.manifest.json $EXP/
  cp $STEM.manifest.json "$OUT/navigate-manifest.json"  # returned at once: statistics and rate; the tar has it too
  check_dataset $EXP $STEM
fi
RESERVE=${SPEED_S:-0}  # kept after training: the speed sweep, and OGBENCH_S (default 60) for the ogbench scoring
[ -n "${OGBENCH_EPISODES:-}" ] && RESERVE=$(( RESERVE + ${OGBENCH_S:-60} ))
LEFT=$(( BUDGET - ($(date +%s) - T0) - ${MARGIN:-60} - RESERVE ))
if [ $LEFT -ge ${MIN_TRAIN_S:-90} ]; then  # below that the compile and the step-0 evaluation would be all of it
  echo "training for at most ${LEFT}s"
  progress_start $EXP "$OUT"
  python3 -c "from mjx_o2o.cli import main; main()" train --agent fql \
    --env antsoccer-arena-navigate-singletask-task1-v0 --seeds ${SEEDS:-0,1} $ONLINE --run-group nav \
    --run-name $RUN_NAME --time-limit-s $LEFT --no-progress ${RESUME:-} ${TRAIN_FLAGS:-} > $EXP/train-$(date +%H%M%S).log 2>&1
  echo "train rc=$? $(( $(date +%s) - T0 ))s"
  progress_stop "$OUT"
  grep -v "^Module " $(ls -t $EXP/train*.log | head -1) | tail -n 4 | cut -c1-400
  tail -n 3 $EXP/*/*/eval.csv 2>/dev/null | cut -c1-300
else
  echo "no training: ${LEFT}s left of the call is under MIN_TRAIN_S"
fi
if [ -n "${OGBENCH_EPISODES:-}" ] && run_finished $EXP $RUN_NAME; then
  SEEDS=${SEEDS:-0,1} score_ogbench $(dirname $CKPT)/$RUN_NAME $EXP/eval-ogbench.log
fi
if [ "${SPEED_S:-0}" -gt 0 ]; then  # the arena's env-steps/s at the small batch sizes
  timeout $SPEED_S python3 benchmarks/antsoccer_speed.py --batches ${BATCHES:-1,64,512,8,2048} \
    --variants planes/4/8 --budget-s 3 --out-dir $EXP > $EXP/speed.log 2>&1
  echo "speed rc=$? $(( $(date +%s) - T0 ))s"; grep -v "^Module " $EXP/speed.log | tail -n 8 | cut -c1-300
fi
rm -f "$OUT/navigate-manifest.json"
tar czf "$OUT/exp-nav.tgz" $EXP
pack_unless_finished_variant $(dirname $CKPT)/$RUN_NAME $EXP $STEM "$OUT"
ls -la "$OUT"
