# Sourced: XLA's concurrent CUDA-graph regions (independent kernels of one update side by side) against the
# default flags, in the same call, while more than MIN_S (default 50) of END seconds after T0 are left:
#     levers_ab <fql_speed_levers.py --cases>      (appends to $OUT/fql-levers.jsonl)
levers_ab() {
  local label flags rem
  for label in concurrent-region default; do
    rem=$(( END - ($(date +%s) - T0) ))
    [ $rem -lt ${MIN_S:-50} ] && break
    flags="--xla_gpu_triton_gemm_any=true"
    [ $label = concurrent-region ] && flags="$flags --xla_gpu_graph_enable_concurrent_region=true"
    XLA_FLAGS="$flags" timeout $rem python3 benchmarks/fql_speed_levers.py --label $label --cases "$1" \
      --out $OUT/fql-levers.jsonl > $OUT/levers-$label.log 2>&1
    echo "levers $label rc=$? $(( $(date +%s) - T0 ))s"; tail -c 300 $OUT/levers-$label.log
  done
}
