# Sourced by full_run.sh: a run that outlives its machine. A device machine can be taken back mid-call, and with
# it the run's checkpoints. So each call sends the run back: `pack_run` writes the newest
# checkpoint step, the run dirs and the dataset's checksum as one tar in 15 MiB pieces named run.tar.NN-of-MM
# ($OUT returns files of at most 16 MiB, 8 files and 64 MiB in all; pieces over that wait in $RPENDING for
# `device/ship_rest.sh`, a short call), which `benchmarks/device/keep_run.sh` files into carry folders on the
# local machine. On a fresh machine `stage_run` (a short call per carry folder) copies the carried pieces to
# /tmp/rstage, and `restore_run` unpacks them before the run resumes; the dataset is regenerated from its seed, and
# `check_dataset` says whether it came out identical (Warp's contact solve may not be bit-deterministic).
RSTAGE=${RSTAGE:-/tmp/rstage}
RPENDING=${RPENDING:-/tmp/rpending}  # pieces packed but not yet returned (over what one call returns)
RETURN_BYTES=${RETURN_BYTES:-67108864}  # all files back from one call together: 64 MiB

dataset_sha() {  # one checksum over every array of the train and val files, in key order
  python3 - "$@" <<'PY'
import hashlib, sys
import numpy as np
digest = hashlib.sha256()
for path in sys.argv[1:]:
    with np.load(path) as data:
        for key in sorted(data.files):
            digest.update(key.encode())
            digest.update(np.ascontiguousarray(data[key]).tobytes())
print(digest.hexdigest())
PY
}

pack_run() {  # pack_run <checkpoint dir of the program> <exp dir> <dataset stem> <out dir>
  local ckpt=$1 exp=$2 stem=$3 out=$4 step count piece
  step=$(ls "$ckpt" 2>/dev/null | grep -E '^[0-9]+$' | sort -n | tail -1)
  if [ -z "$step" ]; then echo "pack_run: no checkpoint step in $ckpt"; return 1; fi
  [ -f "$exp/dataset.sha256" ] || dataset_sha "$stem.npz" "$stem-val.npz" > "$exp/dataset.sha256"
  rm -rf "$RPENDING" && mkdir -p "$RPENDING"
  tar cf - "$ckpt/$step" "$exp" | split -b 15M -d -a 2 - "$RPENDING/run.tar."
  count=$(ls "$RPENDING"/run.tar.* | wc -l)
  for piece in "$RPENDING"/run.tar.*; do mv "$piece" "$piece-of-$(printf %02d $count)"; done
  echo "packed step $step of $ckpt: $(du -ch "$RPENDING"/run.tar.* | tail -1 | cut -f1), $count pieces"
  ship_pending "$out"
}

ship_pending() {  # ship_pending <out dir>: move waiting pieces into <out> while a call's files fit what returns
  local out=$1 piece used
  for piece in $(ls "$RPENDING"/run.tar.* 2>/dev/null | sort); do
    used=$(find "$out" -maxdepth 1 -type f -printf '%s\n' | awk '{s += $1} END {print s + 0}')
    if [ $(( used + $(stat -c %s "$piece") )) -gt $RETURN_BYTES ] || [ "$(ls "$out" | wc -l)" -ge 8 ]; then break; fi
    mv "$piece" "$out"/
  done
  if ls "$RPENDING"/run.tar.* >/dev/null 2>&1; then
    echo "pack_run: $(ls "$RPENDING"/run.tar.* | wc -l) pieces wait on this machine (a call returns 8 files," \
      "64 MiB in all): bring them home with a short call at once, \`bash benchmarks/device/ship_rest.sh\`"
  fi
}

stage_run() {  # in each staging call: copy this call's carried pieces to $RSTAGE
  mkdir -p "$RSTAGE" && cp .gpu_carry/run/*/run.tar.* "$RSTAGE"/ && ls "$RSTAGE"
}

restore_run() {  # restore_run <checkpoint dir of the program>: unpack the staged pieces where the run left them
  local ckpt=$1 count
  if [ -d "$ckpt" ] || ! ls "$RSTAGE"/run.tar.* >/dev/null 2>&1; then return 0; fi
  count=$(ls "$RSTAGE"/run.tar.* | head -1 | sed 's/.*-of-//')
  if [ "$(ls "$RSTAGE"/run.tar.* | wc -l)" != "$((10#$count))" ]; then
    echo "restore_run: $(ls "$RSTAGE"/run.tar.* | wc -l) of $count pieces staged: stage the rest first"; return 1
  fi
  cat "$RSTAGE"/run.tar.* | tar xf - && echo "restored $(ls "$ckpt") of $ckpt from $RSTAGE"
}

check_dataset() {  # check_dataset <exp dir> <dataset stem>: the regenerated dataset against the packed checksum
  local exp=$1 stem=$2 now
  [ -f "$exp/dataset.sha256" ] || return 0
  now=$(dataset_sha "$stem.npz" "$stem-val.npz")
  if [ "$now" = "$(cat "$exp/dataset.sha256")" ]; then echo "dataset identical to the run's"; else
    echo "dataset differs from the run's (regenerated: $now): the resumed run trains on the new one"; fi
}

progress_start() {  # progress_start <exp dir> <out dir>: the run dirs so far as <out>/progress.tgz every $PROGRESS_S
  # seconds, so a command killed at its limit (at once, pipeline and all, no time to pack) still returns its curves
  local exp=$1 out=$2
  ( while sleep ${PROGRESS_S:-30}; do
      tar czf "$out/progress.tgz.part" "$exp" 2>/dev/null && mv "$out/progress.tgz.part" "$out/progress.tgz"
    done ) &
  PROGRESS_PID=$!
}

progress_stop() {  # progress_stop <out dir>: end the loop (and its sleep or tar) and drop its file: the pack follows
  kill -STOP $PROGRESS_PID 2>/dev/null; pkill -KILL -P $PROGRESS_PID 2>/dev/null; kill -KILL $PROGRESS_PID 2>/dev/null
  wait $PROGRESS_PID 2>/dev/null
  rm -f "$1/progress.tgz" "$1/progress.tgz.part"
}

run_finished() {  # run_finished <exp dir> <run name>: a seed of the run wrote timing.json with "finished": true
  # (its seeds are one program, so they finish together)
  grep -qs '"finished": true' "$1"/*/"$2"_seed*/timing.json
}

score_ogbench() {  # score_ogbench <checkpoint dir of the program> <log>: with OGBENCH_EPISODES set, each of $SEEDS'
  # final checkpoints in OGBench's own CPU env on the machine's cores (appended to each run dir's eval_ogbench.csv)
  local ckpt=$1 log=$2 seed
  for seed in $(echo ${SEEDS:-0} | tr , ' '); do
    python3 -c "from mjx_o2o.cli import main; main()" eval --sim ogbench "$ckpt" --run seed$seed \
      --episodes $OGBENCH_EPISODES --workers $(nproc) >> "$log" 2>&1
    echo "ogbench eval seed$seed rc=$? $(( $(date +%s) - T0 ))s"
  done
  grep "success" "$log" | cut -c1-200
}

needs_dataset() {  # whether this call's run trains on the dataset: not a VARIANT whose TRAIN_FLAGS give no
  # --offline-data / --offline-ratio (plain fine-tuning, WSRL), which `mjx-o2o train` runs without one
  [ -z "${VARIANT:-}" ] || [[ " ${TRAIN_FLAGS:-} " =~ \ --offline[-_](data|ratio) ]]
}

pack_unless_finished_variant() {  # same arguments as pack_run: a finished VARIANT is not packed, its replay buffer
  # can hold the whole dataset (hundreds of MB), and its curves and scores travel in the run dirs' tar
  if [ -n "${VARIANT:-}" ] && run_finished "$2" "$(basename "$1")"; then
    echo "the finished variant is not packed: its curves and scores are in the run dirs' tar"
  else
    pack_run "$@"
  fi
}
