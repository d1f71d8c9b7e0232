#!/bin/bash
# On the workstation, after a full_run.sh call: file the run's pieces that came back (in the call's files_at
# folder) into carry folders of at most 4 pieces (60 MiB, under a call's 64 MiB carry), replacing the pieces of
# an earlier call. A fresh machine then takes one staging call per folder (benchmarks/device.md):
#   bash benchmarks/device/keep_run.sh /work/.device/<n>     ->  .gpu_carry/run/a, .gpu_carry/run/b, ...
set -eu
FROM=${1:?the call\'s files_at folder}
ls "$FROM"/run.tar.* >/dev/null 2>&1 || { echo "no run.tar.* pieces in $FROM: nothing kept"; exit 1; }
rm -rf .gpu_carry/run
i=0
for piece in $(ls "$FROM"/run.tar.* | sort); do
  folder=.gpu_carry/run/$(printf "\\x$(printf %x $((97 + i / 4)))")
  mkdir -p "$folder" && cp "$piece" "$folder"/
  i=$((i + 1))
done
du -sh .gpu_carry/run/*
