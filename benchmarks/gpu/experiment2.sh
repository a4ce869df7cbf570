#!/usr/bin/env bash
# On the GPU machine (Warp, Newton and MuJoCo-Warp importable from /tmp/site, as
# docs/benchmarks.md says): Experiment 2 (`failure`) from the finished crawler folder
# of Experiment 1 in runs/gpu/, stopped cleanly (SIGINT) after LIMIT seconds; the same
# call again continues it (the experiment folder is found by its settings' digest).
# The experiment folder comes back as $OUT/experiment2.tgz.
set -uo pipefail
export PYTHONPATH=/tmp/site:$PWD
OUT=${OUT:-/tmp/out}; mkdir -p "$OUT" runs/gpu
LIMIT=${LIMIT:-540}
crawler=(runs/gpu/crawler-*/)
[ -f "${crawler[0]}summary.md" ] || { echo "no finished crawler folder in runs/gpu" >&2; exit 1; }
timeout -s INT "$LIMIT" python3 -m fgrn_warp failure "${crawler[@]}" --device cuda:0 --out runs/gpu --quiet \
  > "$OUT/experiment2.log" 2>&1
tail -n 15 "$OUT/experiment2.log"
tar czf "$OUT/experiment2.tgz" runs/gpu/experiment2-*
