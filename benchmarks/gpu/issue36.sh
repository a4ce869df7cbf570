#!/usr/bin/env bash
# On the GPU machine (Warp, Newton and MuJoCo-Warp importable from /tmp/site, as
# ../shared/GPU.md and docs/benchmarks.md say), but on its CPU cores: the sensing
# experiments of issue 36 (docs/experiments.md, "Sensing, talking and failing"), each
# 10 runs x 50 generations on the CPU's default backend (the MuJoCo C batch, so the
# physics is deterministic as in CI), one process per experiment, side by side, each on
# cores / experiments threads. Stopped cleanly (SIGINT: the last finished generation
# stays checkpointed) after LIMIT seconds; a later call with the folders in place
# (the same warm machine, or carrying runs/i36) resumes every unfinished one.
# Run folders come back as $OUT/runs-i36.tgz.
# The CPU backend compiles Warp kernels for the CPU: stage Warp's warp-clang.so too (xz
# makes ~19 MiB of it) into /tmp/site/warp/bin/, or every experiment stops at its first
# kernel ('NoneType' object has no attribute 'wp_compile_cpp'). Run on 2026-12-21 on an
# H200 host's 16 cores (docs/results/sensing-20261221/xeon-replicate/).
set -uo pipefail
export PYTHONPATH=/tmp/site:$PWD
OUT=${OUT:-/tmp/out}; mkdir -p "$OUT" runs/i36
LIMIT=${LIMIT:-540}
EXPS=${EXPS:-snake7 snake7_tilt snake7_tilt_z quadruped_tilt crawler_fl2_up crawler_fl2_up_neighbours}
n=$(echo $EXPS | wc -w)
THREADS=${THREADS:-$(( $(nproc) / n ))}; [ "$THREADS" -ge 1 ] || THREADS=1
echo "cores: $(nproc), $n experiments, $THREADS threads each"; grep -m1 "model name" /proc/cpuinfo
pids=()
for e in $EXPS; do
  open=""
  for d in runs/i36/$e-*/; do
    { [ -f "$d/checkpoint.json.gz" ] || [ -f "$d/checkpoint.json" ]; } && [ ! -f "$d/summary.md" ] && open="$d"
    [ -f "$d/summary.md" ] && open="done"
  done
  if [ "$open" = done ]; then continue; fi
  if [ -n "$open" ]; then
    timeout -s INT "$LIMIT" python3 -m fgrn_warp resume "$open" --quiet >> "$OUT/$e.log" 2>&1 &
  else
    timeout -s INT "$LIMIT" python3 -m fgrn_warp evolve "$e" --device cpu --out runs/i36 --quiet \
      --set evaluation.threads="$THREADS" > "$OUT/$e.log" 2>&1 &
  fi
  pids+=($!)
done
for p in "${pids[@]}"; do wait "$p"; done
for e in $EXPS; do
  d=$(ls -d runs/i36/$e-*/ 2>/dev/null | head -1)
  [ -n "$d" ] && echo "$e: $(tail -n +2 "$d/generations.csv" | cut -d, -f1 | sort -n | tail -1) generations done" \
    "$( [ -f "$d/summary.md" ] && echo '(finished)')"
  tail -n 2 "$OUT/$e.log"
done
tar czf "$OUT/runs-i36.tgz" runs/i36
