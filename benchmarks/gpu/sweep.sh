#!/usr/bin/env bash
# On the GPU machine (with Warp, Newton and MuJoCo-Warp importable from /tmp/site, as docs/benchmarks.md says): the FGRN options
# sweep (benchmarks/fgrn_options_sweep.py), one process per robot side by side on the
# one GPU (under MPS where it starts, so their kernels overlap), each stopped cleanly
# (SIGINT: the last finished generation stays checkpointed) after LIMIT seconds. The
# run folders live in runs/sweep/ (ignored by git, kept while the machine is warm) and
# come back as $OUT/sweep.tgz; the same command continues them on a warm machine, or
# on a fresh one after `tar xzf sweep.tgz` from a carried copy.
#   SWEEP_OUT: where the run folders live (default runs/sweep; a committed sweep under
#   docs/results/ travels with the tree and continues there).
#   THETAS_<robot>: the θ values of that robot (default: THETAS); GENERATIONS, RUNS.
#   DEVICE_<robot> (default cuda:0) and WORKERS_<robot>: e.g. a folder begun with
#   simulation.backend=mujoco_cpu continues on the machine's cores (DEVICE_x=cpu WORKERS_x=12).
set -uo pipefail
export PYTHONPATH=/tmp/site:$PWD PYTHONUNBUFFERED=1
OUT=${OUT:-/tmp/out}; SWEEP_OUT=${SWEEP_OUT:-runs/sweep}; mkdir -p "$OUT" "$SWEEP_OUT"
LIMIT=${LIMIT:-540}
ROBOTS=${ROBOTS:-two_wheeler quadruped crawler}
THETAS=${THETAS:-0,0.05,0.1,0.2,0.3333333333333333}
if [ -n "${SWEEP_TGZ:-}" ] && [ -f "$SWEEP_TGZ" ] && [ ! -d "$SWEEP_OUT/two_wheeler" ]; then tar xzf "$SWEEP_TGZ"; fi
if [ "${MPS:-1}" = 1 ] && command -v nvidia-cuda-mps-control >/dev/null; then
  nvidia-cuda-mps-control -d 2>/dev/null && echo "MPS started" || echo "MPS not started"
fi
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader
for robot in $ROBOTS; do
  var="THETAS_$robot"; thetas=${!var:-$THETAS}
  var="DEVICE_$robot"; device=${!var:-cuda:0}
  var="WORKERS_$robot"; workers=${!var:+--workers ${!var}}
  timeout -s INT "$LIMIT" python3 benchmarks/fgrn_options_sweep.py --robots "$robot" --thetas "$thetas" \
    --runs "${RUNS:-10}" --generations "${GENERATIONS:-20}" --device "$device" $workers --out "$SWEEP_OUT" \
    > "$OUT/sweep-$robot.log" 2>&1 &
done
wait
for robot in $ROBOTS; do echo "== $robot"; grep -v "^Module\|^Warp\|^  " "$OUT/sweep-$robot.log" | tail -n 12; grep "^  " "$OUT/sweep-$robot.log" | tail -n 6; done
tar czf "$OUT/sweep.tgz" "$SWEEP_OUT"
echo quit | nvidia-cuda-mps-control 2>/dev/null || true
