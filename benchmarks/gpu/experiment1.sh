#!/usr/bin/env bash
# On the GPU machine (with Warp, Newton and MuJoCo-Warp importable from /tmp/site, as docs/benchmarks.md says): Experiment 1, the three robots'
# paper-settings runs side by side on the one GPU, each stopped cleanly (SIGINT: the
# last finished generation stays checkpointed) after LIMIT seconds. Run folders go to
# runs/gpu/ and come back as $OUT/runs-gpu.tgz; a later call carrying runs/gpu resumes
# unfinished folders with RESUME=1.
set -uo pipefail
export PYTHONPATH=/tmp/site:$PWD
OUT=${OUT:-/tmp/out}; mkdir -p "$OUT" runs/gpu
LIMIT=${LIMIT:-540}
ROBOTS=${ROBOTS:-two_wheeler quadruped crawler}
for robot in $ROBOTS; do
  if [ "${RESUME:-0}" = 1 ]; then
    for d in runs/gpu/$robot-*/; do
      [ -f "$d/summary.md" ] || timeout -s INT "$LIMIT" python3 -m fgrn_warp resume "$d" --device cuda:0 > "$OUT/$robot.log" 2>&1 &
    done
  else
    timeout -s INT "$LIMIT" python3 -m fgrn_warp evolve "$robot" --device cuda:0 --out runs/gpu ${EVOLVE_ARGS:-} > "$OUT/$robot.log" 2>&1 &
  fi
done
wait
tail -n 4 "$OUT"/*.log
tar czf "$OUT/runs-gpu.tgz" runs/gpu
