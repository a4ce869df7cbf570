#!/usr/bin/env bash
# Issue 45 on one GPU, after the staging of ../shared/GPU.md (Warp, Newton, MuJoCo-Warp and
# MuJoCo in /tmp/site): Table 3 with power (docs/experiments.md, "Table 3 with power").
#   JOB=exp1: Experiment 1 of the default crawler with 100 runs (done 2026-12-22 on an H100,
#             docs/results/crawler-power-20261222):
#     python3 -m fgrn_warp evolve crawler --seed 2 --runs 100 --device cuda:0 --no-media --out runs/power
#   JOB=exp2: Experiment 2 on it, begun on the CPU and continued here from the committed folder
#             (the same command starts and continues it):
#     python3 -m fgrn_warp failure docs/results/crawler-power-20261222/crawler-20261222-140259-s2 \
#         --device cuda:0 --out docs/results/crawler-power-20261222
# The job starts in its own process session (setsid), so it goes on between calls while the
# machine stays warm; each call waits until BUDGET seconds have passed or the job has ended,
# then packs its folder (checkpoints included, no media) into $OUT/JOB.tgz. On a fresh
# machine a carried .gpu/power/JOB.tgz is unpacked first, and the job continues from it.
# Usage: JOB=exp2 bash benchmarks/gpu/issue45.sh   (env: BUDGET seconds for the call, default 560)
set -uo pipefail
export PYTHONPATH=/tmp/site:$PWD PYTHONUNBUFFERED=1 FGRN_REQUIRE_CUDA=1
OUT=${OUT:-/tmp/out}; mkdir -p "$OUT"
start=$(date +%s); BUDGET=${BUDGET:-560}; JOB=${JOB:-exp1}
POWER=docs/results/crawler-power-20261222
case "$JOB" in
  exp1) DIR=runs/power ;;
  exp2) DIR=$POWER ;;
  *) echo "JOB must be exp1 or exp2, got $JOB"; exit 2 ;;
esac
mkdir -p "$DIR"; log="$DIR/log-$JOB.txt"
running() { pgrep -f "fgrn_warp (evolve|resume|failure)" >/dev/null; }
folder() { ls -d "$DIR"/crawler-*/ 2>/dev/null | head -1; }
[ -f ".gpu/power/$JOB.tgz" ] && [ ! -f "$DIR/.unpacked-$JOB" ] && tar -xzf ".gpu/power/$JOB.tgz" \
  && touch "$DIR/.unpacked-$JOB" && echo "unpacked .gpu/power/$JOB.tgz"
if ! running; then
  if [ "$JOB" = exp2 ]; then
    setsid nohup python3 -m fgrn_warp failure "$POWER"/crawler-20261222-140259-s2 --device cuda:0 --quiet \
      --out "$POWER" >>"$log" 2>&1 < /dev/null &
  elif [ -z "$(folder)" ]; then
    setsid nohup python3 -m fgrn_warp evolve crawler --seed 2 --runs 100 --device cuda:0 --no-media \
      --quiet --out "$DIR" >>"$log" 2>&1 < /dev/null &
  elif python3 -c 'import json,sys; d=json.load(open(sys.argv[1])); sys.exit(d["generation"] >= d["config"]["ga"]["generations"])' "$(folder)/checkpoint.json"; then
    setsid nohup python3 -m fgrn_warp resume --device cuda:0 --quiet "$(folder)" >>"$log" 2>&1 < /dev/null &
  fi
  sleep 5
fi
nvidia-smi --query-gpu=name,memory.total,utilization.gpu --format=csv,noheader
while running && [ $(( $(date +%s) - start )) -lt "$BUDGET" ]; do sleep 10; done
grep -v "^Module\|^Warp\|^   " "$log" | tail -n 15
for f in $(find "$DIR" -name generations.csv -newer "$log" 2>/dev/null); do echo "$f: $(tail -n 1 "$f" | cut -c1-160)"; done
if [ "$JOB" = exp2 ]; then
  tar -czf "$OUT/$JOB.tgz" --exclude='*.gif' --exclude='*.png' "$POWER"/experiment2-* "$log"
else
  tar -czf "$OUT/$JOB.tgz" --exclude='*.gif' --exclude='*.png' "$DIR"
fi
running && echo "still running after $(( $(date +%s) - start )) s" || echo "not running after $(( $(date +%s) - start )) s"
