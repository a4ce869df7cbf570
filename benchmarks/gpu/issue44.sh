#!/usr/bin/env bash
# Issue 44 on one GPU (docs/benchmarks.md, "Newton on a GPU"), after the staging of
# ../shared/GPU.md (Warp, Newton, MuJoCo-Warp and MuJoCo in /tmp/site), results under $OUT.
#   PART=1: a period of W default crawlers on Featherstone (before: the contact sort and
#           ordered atomics, no tile; each option alone; the experiment's settings; deterministic)
#           beside MuJoCo-Warp on the same card, W = 1, 16, 160, 1600; the per-kernel
#           profile at W = 160; the committed crawler bests and the both-arms-down gaits on
#           the card, with and without the Tile API; the CUDA tests of the Newton engine;
#           the default crawler's champion on the host's CPU (its host spread)
#   PART=2: Experiment 1 of the three default robots side by side (make evolve ROBOT=all, as
#           python -m fgrn_warp evolve: the GPU machine has no package index for make's .venv),
#           resumed where a run folder is there already; its light files come back as
#           $OUT/experiment1.tgz
# Usage: PART=1 bash benchmarks/gpu/issue44.sh   (env: BUDGET seconds for the call, default 560)
set -uo pipefail
export PYTHONPATH=/tmp/site:$PWD
export FGRN_REQUIRE_CUDA=1
OUT=${OUT:-/tmp/out}; mkdir -p "$OUT"; log="$OUT/log-part${PART:-1}.txt"
start=$(date +%s); BUDGET=${BUDGET:-560}
left() { echo $(( BUDGET - ($(date +%s) - start) )); }
run() { local t; t=$(( $(left) - 15 )); [ "$t" -gt 20 ] || { echo "skipped (no time): $*" | tee -a "$log"; return; }
        echo "\$ $*" | tee -a "$log"; timeout "$t" "$@" 2>&1 | grep -v "^Module\|^Warp\|^   \|^Warning" | tee -a "$log"; }
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader | tee -a "$log"
FS="python3 benchmarks/newton_cost.py --device cuda:0 --experiment crawler"
BEST=docs/results/crawler-newton-20261221/crawler_both_arms_down-20261221-114054-s1
if [ "${PART:-1}" = 1 ]; then
  run $FS --worlds 1,16,160,1600
  run $FS --worlds 16,160,1600 --set tile_gemm=false --set deterministic=true
  run $FS --worlds 160 --set tile_gemm=false
  run $FS --worlds 160 --set deterministic=true
  run python3 benchmarks/newton_cost.py --device cuda:0 --backend mujoco_warp --worlds 16,160,1600
  run python3 benchmarks/newton_profile.py --device cuda:0 --worlds 160 --top 20
  run python3 benchmarks/newton_profile.py --device cuda:0 --worlds 160 --top 12 --set tile_gemm=false --set deterministic=true
  run python3 -m pytest -q -p no:cacheprovider tests/test_newton_engine.py -k cuda
  for b in newton_xpbd newton_featherstone; do  # the rolling limit on the card (0.0605 m/s)
    run python3 -m fgrn_warp robot drive two_wheeler --commands wheel1=left,wheel2=right --seconds 10 \
      --device cuda:0 --set simulation.backend=$b
  done
  run python3 benchmarks/fidelity_table.py bests fs_both_down_tile "$BEST" --device cuda:0
  run python3 benchmarks/fidelity_table.py bests fs_both_down_mm5 "$BEST" --device cuda:0
  cp benchmarks/results/fidelity-table/*@cuda0.json "$OUT"/ 2>/dev/null
  # The default crawler's champion on this host's CPU, another CPU model than the one it
  # was made on (docs/champions.md); needs warp-clang.so in /tmp/site/warp/bin.
  [ -f /tmp/site/warp/bin/warp-clang.so ] && run python3 benchmarks/host_spread.py --champions crawler_both_arms_down \
    --targets native --out "$OUT/host-spread-crawler_both_arms_down.json"
else
  mkdir -p runs/gpu44
  if [ -z "$(ls -d runs/gpu44/*/ 2>/dev/null)" ]; then
    run python3 -m fgrn_warp evolve two_wheeler quadruped crawler --device cuda:0 --out runs/gpu44
  else
    run python3 -m fgrn_warp resume --device cuda:0 runs/gpu44/*/
  fi
  tar -czf "$OUT/experiment1.tgz" --exclude='*.gif' runs/gpu44
fi
echo "done after $(( $(date +%s) - start )) s" | tee -a "$log"
