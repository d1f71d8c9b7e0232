#!/bin/bash
# On the local machine, after a run's call (full_run.sh, navigate_run.sh): file the run's pieces that came back
# into carry folders of at most 4 pieces (60 MiB, under a call's 64 MiB carry), replacing the pieces of an
# earlier call, but only once every piece of the pack is here (run.tar.NN-of-MM: pieces that did not fit the
# call's return come with a `device/ship_rest.sh` call; name both calls' folders). A fresh machine then takes one
# staging call per folder (benchmarks/device/README.md):
#   bash benchmarks/device/keep_run.sh /work/.device/<n> [/work/.device/<n+1>]  ->  .gpu_carry/run/a, b, ...
set -eu
[ $# -ge 1 ] || { echo "usage: keep_run.sh <files_at folder> [<files_at folder> ...]"; exit 2; }
pieces=$(for from in "$@"; do ls "$from"/run.tar.* 2>/dev/null || true; done)
[ -n "$pieces" ] || { echo "no run.tar.* pieces in $*: nothing kept"; exit 1; }
count=$(basename "$(echo "$pieces" | head -1)" | sed -n 's/^run\.tar\.[0-9]*-of-\([0-9]*\)$/\1/p')
[ -n "$count" ] || { echo "pieces without -of-MM in their names (an older pack_run): nothing kept"; exit 1; }
names=$(for piece in $pieces; do basename "$piece"; done | sort -u)
if [ "$(echo "$names" | wc -l)" != "$((10#$count))" ]; then
  echo "only $(echo "$names" | wc -l) of $count pieces came back: the earlier carry folders are kept." \
    "Bring the rest with \`bash benchmarks/device/ship_rest.sh\` on the same machine, then name both folders."
  exit 1
fi
rm -rf .gpu_carry/run
i=0
for name in $names; do
  folder=.gpu_carry/run/$(printf "\\x$(printf %x $((97 + i / 4)))")
  mkdir -p "$folder" && cp "$(echo "$pieces" | grep "/$name\$" | head -1)" "$folder"/
  i=$((i + 1))
done
du -sh .gpu_carry/run/*
