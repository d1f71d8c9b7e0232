# Sourced: XLA's concurrent CUDA-graph regions (independent kernels of one update side by side) against the
# default flags, in the same call, while more than MIN_S (default 50) of END seconds after T0 are left:
#     levers_ab <fql_speed_levers.py --cases>      (appends to $OUT/fql-levers.jsonl)
# The first process (default flags) dumps XLA's GEMM autotuning choices and the later ones load them: each process
# autotunes afresh and may pick other kernels, so without the pin their parameter hashes could differ even
# under equal flags. `default-again` repeats the first case pinned: its hash equal to the
# first one's shows the pin holds, and then concurrent-region's hash says whether the flag changes the numbers.
levers_ab() {
  local label flags rem pin=/tmp/levers-autotune.pb
  rm -f $pin
  for label in default concurrent-region default-again; do
    rem=$(( END - ($(date +%s) - T0) ))
    [ $rem -lt ${MIN_S:-50} ] && break
    flags="--xla_gpu_triton_gemm_any=true"
    [ $label = concurrent-region ] && flags="$flags --xla_gpu_graph_enable_concurrent_region=true"
    if [ -f $pin ]; then flags="$flags --xla_gpu_load_autotune_results_from=$pin"
    else flags="$flags --xla_gpu_dump_autotune_results_to=$pin"; fi
    XLA_FLAGS="$flags" timeout $rem python3 benchmarks/fql_speed_levers.py --label $label --cases "$1" \
      --out $OUT/fql-levers.jsonl > $OUT/levers-$label.log 2>&1
    echo "levers $label rc=$? $(( $(date +%s) - T0 ))s"; tail -c 300 $OUT/levers-$label.log
  done
}
