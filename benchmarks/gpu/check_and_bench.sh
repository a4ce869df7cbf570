#!/usr/bin/env bash
# On the GPU machine (after ../shared/GPU.md's unstage): CUDA tests, then both
# benchmarks on the GPU; results under $OUT. Usage: bash benchmarks/gpu/check_and_bench.sh
set -uo pipefail
export PYTHONPATH=/tmp/site:$PWD
OUT=${OUT:-/tmp/out}; mkdir -p "$OUT"
nvidia-smi --query-gpu=name,memory.total,clocks.max.memory,driver_version --format=csv > "$OUT/gpu.txt" 2>&1
cat "$OUT/gpu.txt"
python3 -m pytest -q -p no:cacheprovider tests/test_fgrn_kernels.py tests/test_episode.py -k "cuda" 2>&1 | tail -25 | tee "$OUT/cuda-tests.txt"
timeout 150 python3 benchmarks/bench_kernels.py --device cuda:0 --out "$OUT/kernels-cuda.json" 2>&1 | tail -25 | tee "$OUT/kernels-cuda.txt"
timeout ${EPISODE_TIMEOUT:-300} python3 benchmarks/bench_episode.py --device cuda:0 --out "$OUT" ${EPISODE_ARGS:-} 2>&1 | tail -40 | tee "$OUT/episode-cuda.txt"
