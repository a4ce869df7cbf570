#!/usr/bin/env bash
# Issue 45 on one GPU, after the staging of ../shared/GPU.md (Warp, Newton, MuJoCo-Warp and
# MuJoCo in /tmp/site): Experiment 1 of the default crawler with enough runs for Table 3 to
# have power (docs/experiments.md, "Table 3 with power"):
#     python3 -m fgrn_warp evolve crawler --seed 2 --runs 100 --device cuda:0 --no-media --out runs/power
# It starts in its own process session (setsid), so it goes on between calls while the machine
# stays warm; each call waits until BUDGET seconds have passed or the run has ended, then packs
# the run folder (checkpoint included, no media) into $OUT/power.tgz. A call on a fresh machine
# unpacks a carried .gpu/power/power.tgz first and resumes from its checkpoint.
# Usage: bash benchmarks/gpu/issue45.sh   (env: BUDGET seconds for the call, default 560)
set -uo pipefail
export PYTHONPATH=/tmp/site:$PWD PYTHONUNBUFFERED=1 FGRN_REQUIRE_CUDA=1
OUT=${OUT:-/tmp/out}; mkdir -p "$OUT"
start=$(date +%s); BUDGET=${BUDGET:-560}
DIR=runs/power; mkdir -p "$DIR"
folder() { ls -d "$DIR"/crawler-*/ 2>/dev/null | head -1; }
running() { pgrep -f "fgrn_warp (evolve|resume)" >/dev/null; }
if [ -z "$(folder)" ] && [ -f .gpu/power/power.tgz ]; then
  tar -xzf .gpu/power/power.tgz && echo "unpacked $(folder) from .gpu/power/power.tgz"
fi
if ! running; then
  if [ -z "$(folder)" ]; then
    setsid nohup python3 -m fgrn_warp evolve crawler --seed 2 --runs 100 --device cuda:0 --no-media \
      --quiet --out "$DIR" >>"$DIR/log.txt" 2>&1 < /dev/null &
  elif python3 -c 'import json,sys; d=json.load(open(sys.argv[1])); sys.exit(d["generation"] >= d["config"]["ga"]["generations"])' "$(folder)/checkpoint.json"; then
    setsid nohup python3 -m fgrn_warp resume --device cuda:0 --quiet "$(folder)" >>"$DIR/log.txt" 2>&1 < /dev/null &
  fi
  sleep 5
fi
nvidia-smi --query-gpu=name,memory.total,utilization.gpu --format=csv,noheader
while running && [ $(( $(date +%s) - start )) -lt "$BUDGET" ]; do sleep 10; done
grep -v "^Module\|^Warp\|^   " "$DIR/log.txt" | tail -n 15
f=$(folder); [ -n "$f" ] && [ -f "$f/generations.csv" ] && tail -n 2 "$f/generations.csv" | cut -c1-200
tar -czf "$OUT/power.tgz" --exclude='*.gif' --exclude='*.png' "$DIR"
running && echo "still running after $(( $(date +%s) - start )) s" || echo "not running after $(( $(date +%s) - start )) s"
