#!/bin/bash
# A full-budget run (500K offline + 100K online, $SEEDS (default 0; 0,1 = one program), 250 envs, MuJoCo Warp
# physics) across 10-minute device calls: the first call generates the dataset and starts the run, each later call
# (same warm machine) resumes it. The 1000 + 100 episodes run as one collector call. FQL (alpha 300) on cube-double
# by default; AGENT, AGENT_FLAGS (that agent's own flags, e.g. "--expectile 0.9 --offline-data -1"), TASK_ENV
# (cube-single-play-singletask-task2-v0, ...) and PHYSICS (jax: no Warp staging) pick other runs of the method table.
# BACKEND=ogbench-cpu (the run on OGBench's oracle data) makes the dataset with OGBench's own oracle on the
# machine's cores ($WORKERS, default 16) into /tmp/refdata, and names the run <agent>-<physics>-ogbench-data; carry
# [".gpu_carry/warp/part2", ".gpu_carry/ogbench_cpu", ".gpu_carry/warp/opt", ".gpu_carry/scenes"] (no .whl:
# ogbench_cpu_setup.sh's bundle holds the small wheels, the slim tar mujoco + mujoco-mjx).
# VARIANT=<run name> (an O2O variant) trains only an online phase, `--online-from` this run's finished offline phase
# (e.g. a run made with TRAIN_FLAGS="--online-steps 0", its pieces staged as for a resume); TRAIN_FLAGS then
# holds the variant's own flags ("--offline-data -1 --replay-buffer-capacity 1100000"), and the variant's
# checkpoint is what is packed while it is unfinished (a finished one's curves and scores suffice). A variant
# without --offline-data / --offline-ratio in TRAIN_FLAGS (fql-wsrl, fql-online) makes no dataset (needs_dataset).
# OGBENCH_EPISODES=<n> scores a finished run's final checkpoints in OGBench's own CPU env on the machine's cores
# (`mjx-o2o eval --sim ogbench`, into each run dir's eval_ogbench.csv, returned in exp-full.tgz); it needs ogbench,
# so carry the BACKEND=ogbench-cpu set above.
# Usage, from the repo root on the device:
#   SEEDS=0 [AGENT=ifql AGENT_FLAGS=...] bash benchmarks/device/full_run.sh <seconds this call may take> [--resume]
# Needs wheels + warp (benchmarks/device/setup.sh). Copies the run dirs with the logs and the manifest (one tar: $OUT
# returns files at most two folders down) to $OUT, and the run itself in pieces (run_carry.sh), so a machine taken
# back mid-call loses only that call: a fresh machine resumes from the pieces (benchmarks/device/README.md).
# A CPU dry run (warp-lang on PYTHONPATH; ~10 min, Warp's CPU backend steps ~10 envs/s): SETUP=/dev/null
# NUM_ENVS=2 DATA_FLAGS="--num-episodes 4 --steps-per-episode 50" TRAIN_FLAGS="--preset test --offline-steps 500
# --online-steps 500 --log-interval 500 --eval-interval 500 --save-interval 500 --eval-episodes 2".
set -u
BUDGET=${1:?seconds}
RESUME=${2:-}
T0=$(date +%s)
BACKEND=${BACKEND:-mjx}
if { [ "$BACKEND" = ogbench-cpu ] || [ -n "${OGBENCH_EPISODES:-}" ]; } && [ -z "${SETUP:-}" ]; then
  source benchmarks/device/ogbench_cpu_setup.sh || exit 3
fi
source ${SETUP:-benchmarks/device/setup.sh}
source benchmarks/device/run_carry.sh
OUT=${OUT:-/tmp/out}
AGENT=${AGENT:-fql}
[ "$AGENT" = fql ] && AGENT_FLAGS=${AGENT_FLAGS:---alpha 300}
TASK_ENV=${TASK_ENV:-cube-double-play-singletask-task1-v0}
DATASET=${TASK_ENV/-singletask-task?/}
PHYSICS=${PHYSICS:-warp}
case $BACKEND in
  mjx) export MJX_O2O_DATA=${MJX_O2O_DATA:-/tmp/mjxdata}; RUN_NAME=$AGENT-$PHYSICS ;;
  ogbench-cpu) export MJX_O2O_DATA=${MJX_O2O_DATA:-/tmp/refdata}; RUN_NAME=$AGENT-$PHYSICS-ogbench-data ;;
  *) echo "BACKEND must be mjx or ogbench-cpu, not $BACKEND"; exit 2 ;;
esac
CKPT=checkpoints/full/$TASK_ENV/$RUN_NAME
FROM=
if [ -n "${VARIANT:-}" ]; then
  FROM="--online-from $CKPT" RUN_NAME=$VARIANT
fi
EXP=exp/full
STEM=$MJX_O2O_DATA/$DATASET
LOGS=$EXP/logs  # inside the run dirs' tar: $OUT returns 8 files at most, most of them the run's pieces
mkdir -p "$OUT" $LOGS
nvidia-smi --query-gpu=name,driver_version --format=csv,noheader
restore_run $CKPT || exit 4
if [ ! -f $STEM.manifest.json ] && needs_dataset; then
  if [ "$BACKEND" = mjx ]; then
    python3 -c "from mjx_o2o.cli import main; main()" data generate --env $DATASET --backend mjx \
      --physics $PHYSICS --episodes-per-batch 1100 ${DATA_FLAGS:-} > $LOGS/data.log 2>&1
  else  # OUT= : the manifest travels in exp-full.tgz, $OUT's 8 files are for the run's pieces
    OUT= REFDATA=$MJX_O2O_DATA EXTRA="${DATA_FLAGS:-}" bash benchmarks/device/run_refdata.sh $DATASET \
      > $LOGS/data.log 2>&1
  fi
  echo "data rc=$? $(( $(date +%s) - T0 ))s"; tail -c 600 $LOGS/data.log
  cp $STEM.manifest.json $LOGS/
  check_dataset $EXP $STEM
fi
RESERVE=0  # kept after training for the ogbench scoring
[ -n "${OGBENCH_EPISODES:-}" ] && RESERVE=${OGBENCH_S:-60}
# margin: dataset load before the clock, last chunk, save, copy
LEFT=$(( BUDGET - ($(date +%s) - T0) - ${MARGIN:-75} - RESERVE ))
if [ $LEFT -ge ${MIN_TRAIN_S:-90} ]; then  # below that the compile and the step-0 evaluation would be all of it
  echo "training for at most ${LEFT}s"
  progress_start $EXP "$OUT"
  python3 -c "from mjx_o2o.cli import main; main()" train --env $TASK_ENV --agent $AGENT \
    ${AGENT_FLAGS:-} --seeds ${SEEDS:-0} --physics $PHYSICS --num-envs ${NUM_ENVS:-250} --eval-episodes 50 \
    --run-group full --run-name $RUN_NAME --time-limit-s $LEFT --no-progress $RESUME $FROM ${TRAIN_FLAGS:-} \
    > $LOGS/train${RESUME:+-resume}-$(date +%H%M%S).log 2>&1
  echo "train rc=$? $(( $(date +%s) - T0 ))s"
  progress_stop "$OUT"
  grep -v "^Module " $(ls -t $LOGS/train*.log | head -1) | tail -n 4 | cut -c1-400
  tail -n 3 $EXP/*/*/eval.csv 2>/dev/null | cut -c1-300
else  # the dataset stays on the warm machine for the next call
  echo "no training: ${LEFT}s left of the call is under MIN_TRAIN_S; the next call trains (with --resume only" \
    "where an earlier call trained the run)"
fi
if [ -n "${OGBENCH_EPISODES:-}" ] && run_finished $EXP $RUN_NAME; then
  SEEDS=${SEEDS:-0} score_ogbench $(dirname $CKPT)/$RUN_NAME $LOGS/eval-ogbench.log
fi
tar czf "$OUT/exp-full.tgz" $EXP
pack_unless_finished_variant $(dirname $CKPT)/$RUN_NAME $EXP $STEM "$OUT"
