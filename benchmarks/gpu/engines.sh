#!/usr/bin/env bash
# One GPU call for docs/fidelity.md and docs/benchmarks.md (with Warp, Newton and MuJoCo-Warp
# importable from /tmp/site, as ../shared/GPU.md stages them):
#   1. the MuJoCo C batch's thread scaling on the GPU host's cores (one generation of 160
#      quadrupeds, 10 s trials, 1 to 16 threads): the CPU backend on a bigger machine;
#   2. the Newton engine's cost on the card: a period of W crawlers (both arms down) on
#      newton_featherstone, captured as a CUDA graph, W = 1, 16, 160.
# Usage: bash benchmarks/gpu/engines.sh   (env: BUDGET seconds for the call, default 540)
set -uo pipefail
export PYTHONPATH=/tmp/site:$PWD
OUT=${OUT:-/tmp/out}; mkdir -p "$OUT"; log="$OUT/log.txt"
start=$(date +%s); BUDGET=${BUDGET:-540}
left() { echo $(( BUDGET - ($(date +%s) - start) )); }
nvidia-smi --query-gpu=name,memory.total --format=csv | tee -a "$log"
nproc | tee -a "$log"; lscpu | grep "Model name" | tee -a "$log"
t=$(( $(left) / 2 )); timeout $t python3 benchmarks/newton_cost.py --device cuda:0 --worlds 1,16,160 2>&1 | grep -v "^Module" | tail -6 | tee -a "$log"
t=$(( $(left) - 10 )); [ $t -gt 30 ] && timeout $t python3 benchmarks/bench_episode.py --device cpu --robots "" \
  --backends batch-1thread,batch-2threads,batch-4threads,batch-8threads,batch-16threads \
  --backend-robots quadruped --backend-trial-s 10 --out "$OUT" 2>&1 | grep -v "^Module" | tail -12 | tee -a "$log"
echo "done after $(( $(date +%s) - start )) s" | tee -a "$log"
