#!/usr/bin/env bash
# GPU calls that do what matters most first, each part under its own time limit,
# results under $OUT as they come (with Warp, Newton and MuJoCo-Warp importable from /tmp/site, as docs/benchmarks.md says).
#   PART=1: CUDA tests, layouts of the FGRN tick, kernel benchmark, champions' spread
#   PART=2: the episode benchmark (W from 1 to 16384)
#   PART=3: robots side by side: the ratio (bench_side_by_side.py), where the time goes
#           (diag_streams.py) and the CUDA side-by-side test
# Usage: PART=1 bash benchmarks/gpu/session.sh   (env: BUDGET seconds for the call, default 540)
set -uo pipefail
export PYTHONPATH=/tmp/site:$PWD
export FGRN_REQUIRE_CUDA=1  # the CUDA tests fail, not skip, where Warp finds no card (tests/conftest.py)
OUT=${OUT:-/tmp/out}; mkdir -p "$OUT"; log="$OUT/log.txt"
start=$(date +%s); BUDGET=${BUDGET:-540}
left() { echo $(( BUDGET - ($(date +%s) - start) )); }
nvidia-smi --query-gpu=name,memory.total,clocks.max.memory,driver_version --format=csv | tee -a "$log"
if [ "${PART:-1}" = 1 ]; then
  timeout ${TESTS_TIMEOUT:-200} python3 -m pytest -q -p no:cacheprovider tests/test_fgrn_kernels.py tests/test_episode.py tests/test_side_by_side.py -k cuda 2>&1 | tail -30 | tee -a "$log"
  timeout 120 python3 benchmarks/gpu/layouts.py cuda:0 100000 --out "$OUT/layouts-cuda.json" 2>&1 | grep -v "^Module" | tee -a "$log"
  timeout 150 python3 benchmarks/bench_kernels.py --device cuda:0 --reference-cells 1000 --out "$OUT/kernels-cuda.json" 2>&1 | tail -22 | tee -a "$log"
  t=$(( $(left) - 10 )); [ $t -gt 30 ] && timeout $t python3 benchmarks/gpu/champion_spread.py --device cuda:0 --out "$OUT/champion-spread-cuda.json" 2>&1 | tail -5 | tee -a "$log"
elif [ "${PART}" = 3 ]; then
  # The ratio first (what the issue asks for), then where the time goes, with what is left.
  t=$(( $(left) - 60 )); [ $t -gt 330 ] && t=330
  timeout $t python3 benchmarks/bench_side_by_side.py --device cuda:0 --repeats 2 --out "$OUT" 2>&1 | tail -10 | tee -a "$log"
  t=$(( $(left) - 50 )); [ $t -gt 30 ] && timeout $t python3 benchmarks/gpu/diag_streams.py --device cuda:0 --out "$OUT" 2>&1 | grep -v "^Module" | tail -40 | tee -a "$log"
  t=$(( $(left) - 5 )); [ $t -gt 20 ] && timeout $t python3 -m pytest -q -p no:cacheprovider tests/test_side_by_side.py -k cuda 2>&1 | tail -8 | tee -a "$log"
else
  t=$(( $(left) - 10 )); [ $t -gt 30 ] && timeout $t python3 benchmarks/bench_episode.py --device cuda:0 --out "$OUT" --robots two_wheeler,crawler,quadruped --worlds ${WORLDS:-16,4096,16384} 2>&1 | tail -14 | tee -a "$log"
fi
echo "done after $(( $(date +%s) - start )) s" | tee -a "$log"
