#!/usr/bin/env bash
# One GPU call that does what matters most first, each part under its own time limit,
# results under $OUT as they come (after ../shared/GPU.md's unstage):
#   kernel benchmark, CUDA tests, then the episode benchmark (quadruped curve first).
# Usage: bash benchmarks/gpu/session.sh   (env: BUDGET seconds for the whole call, default 540)
set -uo pipefail
export PYTHONPATH=/tmp/site:$PWD
OUT=${OUT:-/tmp/out}; mkdir -p "$OUT"
start=$(date +%s); BUDGET=${BUDGET:-540}
left() { echo $(( BUDGET - ($(date +%s) - start) )); }
nvidia-smi --query-gpu=name,memory.total,clocks.max.memory,driver_version --format=csv | tee "$OUT/gpu.txt"
timeout 120 python3 benchmarks/bench_kernels.py --device cuda:0 --reference-cells 1000 --out "$OUT/kernels-cuda.json" 2>&1 | tail -22 | tee "$OUT/kernels-cuda.txt"
timeout ${TESTS_TIMEOUT:-200} python3 -m pytest -q -p no:cacheprovider tests/test_fgrn_kernels.py tests/test_episode.py -k cuda 2>&1 | tail -15 | tee "$OUT/cuda-tests.txt"
t=$(( $(left) - 15 )); [ $t -gt 30 ] && timeout $t python3 benchmarks/bench_episode.py --device cuda:0 --out "$OUT" --robots quadruped --worlds 1,16,256,4096,16384 2>&1 | tail -12 | tee "$OUT/episode-quadruped.txt"
t=$(( $(left) - 10 )); [ $t -gt 30 ] && timeout $t python3 benchmarks/bench_episode.py --device cuda:0 --out "$OUT" --robots two_wheeler,crawler --worlds 16,4096,16384 2>&1 | tail -12 | tee "$OUT/episode-others.txt"
echo "done after $(( $(date +%s) - start )) s"
