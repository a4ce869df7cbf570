#!/usr/bin/env bash
# On the GPU machine (after ../shared/GPU.md's unstage): CUDA tests, then both
# benchmarks on the GPU; results under $OUT. Usage: bash benchmarks/gpu/check_and_bench.sh
# Env: TESTS=0 / KERNELS=0 skip those parts; EPISODE_ARGS (e.g. "--robots quadruped"),
# EPISODE_TIMEOUT (s), EPISODE=0 skips the episode benchmark.
set -uo pipefail
export PYTHONPATH=/tmp/site:$PWD
OUT=${OUT:-/tmp/out}; mkdir -p "$OUT"
nvidia-smi --query-gpu=name,memory.total,clocks.max.memory,driver_version --format=csv > "$OUT/gpu.txt" 2>&1
cat "$OUT/gpu.txt"
if [ "${TESTS:-1}" = 1 ]; then
  timeout ${TESTS_TIMEOUT:-300} python3 -m pytest -q -p no:cacheprovider tests/test_fgrn_kernels.py tests/test_episode.py -k "cuda" 2>&1 | tail -25 | tee "$OUT/cuda-tests.txt"
fi
if [ "${KERNELS:-1}" = 1 ]; then
  timeout 150 python3 benchmarks/bench_kernels.py --device cuda:0 --reference-cells 1000 --out "$OUT/kernels-cuda.json" 2>&1 | tail -25 | tee "$OUT/kernels-cuda.txt"
fi
if [ "${EPISODE:-1}" = 1 ]; then
  timeout ${EPISODE_TIMEOUT:-300} python3 benchmarks/bench_episode.py --device cuda:0 --out "$OUT" ${EPISODE_ARGS:-} 2>&1 | tail -40 | tee "$OUT/episode-cuda-${EPISODE_TAG:-all}.txt"
fi
