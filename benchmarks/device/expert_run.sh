#!/bin/bash
# One antsoccer expert trained in one device call (no Warp: the arena runs on MJX's JAX backend, so no staging
# call), with --time-limit-s keeping it inside the call. Returns to $OUT the expert without its replay-buffer
# state (expert.json, curve.csv, summary.json, policy/: what the navigate collector loads) and the log.
# The arena's model is built from the ogbench package's ant.xml, so ogbench travels too (its CPU bundle).
# Usage, from the repo root on the device (carry [".whl", ".gpu_carry/ogbench_cpu", ".gpu_carry/warp/opt"]):
#   TASK=walker STEPS=1600000 NUM_ENVS=4096 FLAGS="--updates-per-iteration 128" \
#     bash benchmarks/device/expert_run.sh <seconds this call may take>
set -u
BUDGET=${1:?seconds}
T0=$(date +%s)
source ${SETUP:-benchmarks/device/setup.sh}
[ -n "${SETUP:-}" ] || source benchmarks/device/ogbench_cpu_setup.sh || exit 3
export MJX_O2O_EXPERTS=${MJX_O2O_EXPERTS:-/tmp/experts}
OUT=${OUT:-/tmp/out}
TASK=${TASK:-walker}
mkdir -p "$OUT"
nvidia-smi --query-gpu=name,driver_version --format=csv,noheader
LEFT=$(( BUDGET - ($(date +%s) - T0) - ${MARGIN:-60} ))  # margin: the final evaluation, the save, the copy
echo "training for at most ${LEFT}s"
python3 -c "from mjx_o2o.cli import main; main()" experts train --task $TASK --steps ${STEPS:-3000000} \
  --num-envs ${NUM_ENVS:-1024} --out $MJX_O2O_EXPERTS --time-limit-s $LEFT --no-progress ${FLAGS:-} \
  > "$OUT/$TASK.log" 2>&1
RC=$?
echo "experts rc=$RC $(( $(date +%s) - T0 ))s"
# the run's provenance, written here so that no result file is assembled by hand
python3 - "$MJX_O2O_EXPERTS/$TASK/run.json" "$RC" "$(( $(date +%s) - T0 ))" "$BUDGET" <<'PY'
import datetime, json, os, platform, subprocess, sys
import jax, mujoco
path, rc, wall, budget = sys.argv[1:]
try:
    card = subprocess.run(["nvidia-smi", "--query-gpu=name,driver_version", "--format=csv,noheader"],
                          capture_output=True, text=True).stdout.strip().split(", ")
except FileNotFoundError:
    card = [jax.devices()[0].device_kind, "no nvidia-smi"]
env = {k: os.environ.get(k, "") for k in ("TASK", "STEPS", "NUM_ENVS", "FLAGS", "MARGIN")}
json.dump({"date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
           "card": card[0], "driver": card[-1], "jax": jax.__version__, "mujoco": mujoco.__version__,
           "python": platform.python_version(), "command": f"bash benchmarks/device/expert_run.sh {budget}",
           "environment": env, "exit_code": int(rc), "script_wall_s": int(wall)}, open(path, "w"), indent=1)
PY
tail -n 2 "$OUT/$TASK.log" | cut -c1-600
tail -n 4 $MJX_O2O_EXPERTS/$TASK/curve.csv | cut -c1-300
tar czf "$OUT/expert-$TASK.tgz" -C $MJX_O2O_EXPERTS --exclude=$TASK/run $TASK
ls -la "$OUT"
