#!/bin/bash
# A short call right after a run's call, on the same warm machine: bring back the run's pieces that did not fit
# what that call returns (8 files, 64 MiB in all; a 2-seed FQL checkpoint packs to 82 MB). Then, on the
# local machine: `bash benchmarks/device/keep_run.sh <files_at of the run's call> <files_at of this one>`.
# Usage, from the repo root on the device (no carry needed): bash benchmarks/device/ship_rest.sh
set -u
source benchmarks/device/run_carry.sh
OUT=${OUT:-/tmp/out}
mkdir -p "$OUT"
ls "$RPENDING"/run.tar.* >/dev/null 2>&1 || { echo "no pieces wait in $RPENDING"; exit 1; }
ship_pending "$OUT"
ls -la "$OUT"
