#!/usr/bin/env bash
# Issue 45 on one GPU machine, after the staging of ../shared/GPU.md (Warp, Newton, MuJoCo-Warp
# and MuJoCo in /tmp/site): Table 3 with power and the robust bests (docs/experiments.md).
# Experiment 1 of the default crawler with 100 runs was made by this script's first version
# (git log) on an H100 on 2026-12-22 (docs/results/crawler-power-20261222):
#     python3 -m fgrn_warp evolve crawler --seed 2 --runs 100 --device cuda:0 --no-media --out runs/power
#   exp2:   Experiment 2 on it, begun on the CPU, continued here from the committed folder (the
#           same command starts and continues it):
#     python3 -m fgrn_warp failure docs/results/crawler-power-20261222/crawler-20261222-140259-s2 \
#         --device cuda:0 --out docs/results/crawler-power-20261222
#   robust: Experiment 1 with robust evaluation (4 perturbed trials a genome): the default crawler
#           on the card, the quadruped (MuJoCo C batch) on the machine's CPU cores beside it:
#     python3 -m fgrn_warp evolve crawler_robust --device cuda:0 --no-media --out runs/robust
#     python3 -m fgrn_warp evolve quadruped_robust --device cpu --no-media --out runs/robust
# JOBS names those to run side by side. Each starts in its own process session (setsid), so it
# goes on between calls while the machine stays warm; each call waits until BUDGET seconds have
# passed or every job has ended, then packs each job's folder (checkpoints included, no media)
# into $OUT/JOB.tgz. On a fresh machine a carried .gpu/power/JOB.tgz is unpacked first, and the
# job continues from it.
# Usage: JOBS="exp2 robust" bash benchmarks/gpu/issue45.sh   (env: BUDGET seconds, default 560)
set -uo pipefail
export PYTHONPATH=/tmp/site:$PWD PYTHONUNBUFFERED=1 FGRN_REQUIRE_CUDA=1
OUT=${OUT:-/tmp/out}; mkdir -p "$OUT"
start=$(date +%s); BUDGET=${BUDGET:-560}; JOBS=${JOBS:-exp2}
POWER=docs/results/crawler-power-20261222
dir_of() { case "$1" in exp2) echo "$POWER" ;; robust) echo runs/robust ;; esac; }
running() { pgrep -f "fgrn_warp .*$(dir_of "$1")" >/dev/null; }
any_running() { for j in $JOBS; do running "$j" && return 0; done; return 1; }
finished() {  # a run folder's state says it is done (checkpoint.json.gz, or a plain one of 0.2.0)
  python3 -c 'import sys; from fgrn_warp.evo.run_folder import RunFolder
_, s = RunFolder(sys.argv[1]).checkpoint(); sys.exit(s["generation"] < s["config"]["ga"]["generations"])' "$1"
}
begin() {  # JOB SUBCOMMAND ARGS…: start it in its own session unless it runs
  local job=$1 log; shift; log="$(dir_of "$job")/log-$job.txt"
  setsid nohup python3 -m fgrn_warp "$@" --quiet >>"$log" 2>&1 < /dev/null &
}
evolve_or_resume() {  # JOB EXPERIMENT DEVICE: a new run folder, or the one there resumed
  local job=$1 name=$2 device=$3 dir f; dir=$(dir_of "$job"); f=$(ls -d "$dir/$name"-*/ 2>/dev/null | head -1)
  if [ -z "$f" ]; then begin "$job" evolve "$name" --device "$device" --no-media --out "$dir"
  elif ! finished "$f"; then begin "$job" resume --device "$device" "$f"; fi
}
for job in $JOBS; do
  dir=$(dir_of "$job"); [ -n "$dir" ] || { echo "a job is exp2 or robust, got $job"; exit 2; }
  mkdir -p "$dir"
  [ -f ".gpu/power/$job.tgz" ] && [ ! -f "$dir/.unpacked-$job" ] && tar -xzf ".gpu/power/$job.tgz" \
    && touch "$dir/.unpacked-$job" && echo "unpacked .gpu/power/$job.tgz"
  running "$job" && continue
  case "$job" in
    exp2) begin exp2 failure "$POWER"/crawler-20261222-140259-s2 --device cuda:0 --out "$POWER" ;;
    robust) evolve_or_resume robust crawler_robust cuda:0; evolve_or_resume robust quadruped_robust cpu ;;
  esac
done
sleep 5; nvidia-smi --query-gpu=name,memory.total,utilization.gpu --format=csv,noheader
while any_running && [ $(( $(date +%s) - start )) -lt "$BUDGET" ]; do sleep 10; done
for job in $JOBS; do
  dir=$(dir_of "$job"); echo "== $job"; grep -v "^Module\|^Warp\|^   " "$dir/log-$job.txt" | tail -n 8
  for f in $(find "$dir" -name generations.csv -mmin -10 | head -4); do echo "$f: $(tail -n 1 "$f" | cut -c1-100)"; done
  case "$job" in
    exp2) tar -czf "$OUT/$job.tgz" --exclude='*.gif' --exclude='*.png' "$POWER"/experiment2-* "$dir/log-$job.txt" ;;
    *) tar -czf "$OUT/$job.tgz" --exclude='*.gif' --exclude='*.png' "$dir" ;;
  esac
  running "$job" && echo "$job still running" || echo "$job not running"
done
echo "after $(( $(date +%s) - start )) s"
