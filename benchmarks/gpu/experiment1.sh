#!/usr/bin/env bash
# On the GPU machine (with Warp, Newton and MuJoCo-Warp importable from /tmp/site, as
# docs/benchmarks.md says): Experiment 1, the robots' paper-settings runs side by side in
# one process (`evolve all`: each robot's batches on its own CUDA stream), stopped
# cleanly (SIGINT: the last finished generation stays checkpointed) after LIMIT
# seconds. Run folders go to runs/gpu/ and come back as $OUT/runs-gpu.tgz; a later call
# (the same warm machine, or one carrying runs/gpu) resumes every unfinished folder
# side by side with RESUME=1. BENCH=1 first times the side-by-side batches
# (benchmarks/bench_side_by_side.py).
set -uo pipefail
export PYTHONPATH=/tmp/site:$PWD
OUT=${OUT:-/tmp/out}; mkdir -p "$OUT" runs/gpu
LIMIT=${LIMIT:-540}
ROBOTS=${ROBOTS:-two_wheeler quadruped crawler}
if [ "${BENCH:-0}" = 1 ]; then
  timeout 200 python3 benchmarks/bench_side_by_side.py --device cuda:0 --out "$OUT" 2>&1 | tail -8
fi
if [ "${RESUME:-0}" = 1 ]; then
  open=()
  for robot in $ROBOTS; do
    for d in runs/gpu/$robot-*/; do [ -f "$d/summary.md" ] || open+=("$d"); done
  done
  [ ${#open[@]} -gt 0 ] && timeout -s INT "$LIMIT" python3 -m fgrn_warp resume "${open[@]}" --device cuda:0 > "$OUT/experiment1.log" 2>&1
else
  timeout -s INT "$LIMIT" python3 -m fgrn_warp evolve $ROBOTS --device cuda:0 --out runs/gpu ${EVOLVE_ARGS:-} > "$OUT/experiment1.log" 2>&1
fi
tail -n 12 "$OUT/experiment1.log"
tar czf "$OUT/runs-gpu.tgz" runs/gpu
