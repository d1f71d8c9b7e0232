#!/bin/bash
# One device call, no Warp: this trainer's offline FQL updates/s (1 run, then vmapped runs) beside the public FQL
# reference's own agent.update (fql_reference_speed.py), under the default XLA flags and under XLA's concurrent
# CUDA-graph regions, with the GEMM autotuning pinned across the processes (as levers_ab.sh pins it), so that the
# parameter hashes of `ours/1` tell whether the flag changes the arithmetic (`default-again` repeats the default).
# With 100 s or more left, one evaluation round on cube-double and on antsoccer (train_speed.py --parts eval; the
# arena's ant.xml from .ref/ogbench_xml/ogbench/locomaze/assets, a copy of ogbench 1.2.2's). Carry [".whl", ".ref",
# ".gpu_carry/scenes"] (.ref/fql: a checkout of github.com/seohongpark/fql). COMMIT=<this repo's commit>,
# END=<seconds> (default 520) bounds the call; RUNS=<vmapped run counts> (default 8,16,32,64). Results:
# $OUT/fql-reference-speed.jsonl, one line per case as it is measured, and one log per flag set.
cd "$(dirname "$0")/../.."
T0=$(date +%s)
END=${END:-520}
source ${SETUP:-benchmarks/device/setup.sh}  # SETUP=/dev/null EXTRA="--quick --updates 3": a CPU dry run
nvidia-smi --query-gpu=name,driver_version,clocks.max.sm --format=csv,noheader | tee $OUT/card.txt
echo "setup $(( $(date +%s) - T0 ))s"
PIN=/tmp/reference-autotune.pb
SCALE=$(echo ${RUNS:-8,16,32,64} | sed 's#\([0-9]\+\)#ours/\1#g')
flag_set() {  # flag_set <label> <concurrent: true|false> <cases> [<repeats>]
  local rem=$(( END - ($(date +%s) - T0) )) flags="--xla_gpu_triton_gemm_any=true"
  [ $rem -lt 45 ] && { echo "skip $1: ${rem}s left"; return; }
  flags="$flags --xla_gpu_graph_enable_concurrent_region=$2"
  if [ -f $PIN ]; then flags="$flags --xla_gpu_load_autotune_results_from=$PIN"
  else flags="$flags --xla_gpu_dump_autotune_results_to=$PIN"; fi
  XLA_FLAGS="$flags" timeout $rem python3 benchmarks/fql_reference_speed.py --ref-dir .ref/fql --label $1 \
    --cases "$3" --repeats ${4:-3} --commit "${COMMIT:-}" --out $OUT/fql-reference-speed.jsonl ${EXTRA:-} > $OUT/$1.log 2>&1
  echo "$1 rc=$? $(( $(date +%s) - T0 ))s"; grep -v '^{' $OUT/$1.log | tail -n 3 | cut -c1-300
}
flag_set default false ours/1,ref-host,ref-device,ours-loop
flag_set concurrent-region true ours/1,ref-host,ref-device,$SCALE 2
flag_set default-again false ours/1,ours/64 2
REM=$(( END - ($(date +%s) - T0) ))  # then, with the time left, one evaluation round of each task (JAX physics)
[ $REM -ge 100 ] && PYTHONPATH=$PYTHONPATH:$PWD/.ref/ogbench_xml timeout $REM python3 benchmarks/train_speed.py \
  --parts eval --eval-envs cube-double,antsoccer-arena --out $OUT ${EXTRA_EVAL:-} > $OUT/eval.log 2>&1
echo "eval rc=$? $(( $(date +%s) - T0 ))s"; grep '^{' $OUT/eval.log | cut -c1-300
python3 - $OUT/fql-reference-speed.jsonl <<'PY'
import json, sys
for line in open(sys.argv[1]):
    e = json.loads(line)
    print(f"{e['label']:18} {e['case']:10} runs {e['runs']:3} {e['updates_per_s_per_run']:9.1f}/s per run "
          f"{e['updates_per_s_total']:10.1f}/s total compile {e['compile_s']:6.1f}s {e.get('params_sha256', '')}")
PY
echo "done $(( $(date +%s) - T0 ))s"
