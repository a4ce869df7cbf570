#!/usr/bin/env bash
# On a machine of several GPUs (with Warp, Newton and MuJoCo-Warp importable from /tmp/site,
# as docs/benchmarks.md says): Experiment 1 for the three robots (10 runs x GENERATIONS each,
# paper: 50) side by side in one `evolve`, its runs dealt to the cards by GPU workers
# (`--workers gpus`), on 1, 2, 4 and 8 cards (CUDA_VISIBLE_DEVICES limits them). For each
# card count it writes to $OUT the wall time, the time of generation 0 (compiling included),
# the cost of a later generation, the scaling ratio T1 / (n * Tn), nvidia-smi's processes
# during the run (a worker on each card, and each worker's memory: the measured figure for
# fgrn_warp.devices.GPU_WORKER_BYTES), and how far each run's generations.csv is from the
# one-card run's. Before that, Warp's memory per world on cuda:0 (benchmarks/world_memory.py,
# for GPU_WORLD_BYTES).
#   bash benchmarks/gpu/multigpu.sh                       # the issue's measurement
#   GENERATIONS=10 CARDS="1 8" bash benchmarks/gpu/multigpu.sh   # a shorter look
# Env: CARDS (default "1 2 4 8", capped at the cards present), GENERATIONS (50), LIMIT
# (seconds per card count, default 3000), ROBOTS, EVOLVE_ARGS (more evolve flags).
set -uo pipefail
export PYTHONPATH=/tmp/site:$PWD
OUT=${OUT:-/tmp/out}; mkdir -p "$OUT"
GENERATIONS=${GENERATIONS:-50}
LIMIT=${LIMIT:-3000}
ROBOTS=${ROBOTS:-two_wheeler quadruped crawler}
present=$(nvidia-smi --query-gpu=index --format=csv,noheader | wc -l)
nvidia-smi --query-gpu=index,name,memory.total,driver_version --format=csv | tee "$OUT/cards.csv"
timeout 600 python3 benchmarks/world_memory.py --device cuda:0 --run --out "$OUT" 2>&1 | tail -5

for n in ${CARDS:-1 2 4 8}; do
  if [ "$n" -gt "$present" ]; then echo "skip $n cards: $present present"; continue; fi
  visible=$(seq -s, 0 $((n - 1)))
  dir=runs/multigpu/cards-$n; rm -rf "$dir"; mkdir -p "$dir"
  nvidia-smi --query-compute-apps=timestamp,pid,gpu_uuid,used_memory --format=csv -l 5 > "$OUT/processes-$n.csv" &
  smi=$!
  start=$(date +%s.%N)
  CUDA_VISIBLE_DEVICES=$visible timeout -s INT "$LIMIT" python3 -m fgrn_warp evolve $ROBOTS --device cuda \
    --workers gpus --generations "$GENERATIONS" --out "$dir" --quiet ${EVOLVE_ARGS:-} > "$OUT/evolve-$n.log" 2>&1 &
  run=$!
  first=""
  while kill -0 $run 2>/dev/null; do  # when every robot's generation 0 is written
    if [ -z "$first" ]; then
      done0=$(for f in "$dir"/*/generations.csv; do [ -f "$f" ] && [ "$(wc -l < "$f")" -gt 1 ] && echo x; done | wc -l)
      [ "$done0" -ge $(echo $ROBOTS | wc -w) ] && first=$(date +%s.%N)
    fi
    sleep 1
  done
  wait $run; status=$?
  end=$(date +%s.%N)
  kill $smi 2>/dev/null
  echo "{\"cards\": $n, \"status\": $status, \"start\": $start, \"generation0_done\": ${first:-null}, \"end\": $end}" > "$OUT/time-$n.json"
  tail -n 4 "$OUT/evolve-$n.log"
done

python3 - "$OUT" "$GENERATIONS" <<'EOF'
import csv, json, sys
from pathlib import Path

out, generations = Path(sys.argv[1]), int(sys.argv[2])
cards = [json.loads(p.read_text()) for p in sorted(out.glob("time-*.json"), key=lambda p: int(p.stem.split("-")[1]))]

def best(n):
    """(robot, generation, run) -> best velocity of the n-card run folders."""
    rows = {}
    for f in Path(f"runs/multigpu/cards-{n}").glob("*/generations.csv"):
        robot = f.parent.name.split("-")[0]
        for r in csv.DictReader(f.open()):
            rows[(robot, int(r["generation"]), int(r["run"]))] = float(r["best"])
    return rows

def processes(n):
    """Per card (gpu_uuid): the worker pids seen and the largest memory of one (MiB)."""
    seen = {}
    path = out / f"processes-{n}.csv"
    for r in csv.reader(path.open()) if path.exists() else []:
        if len(r) < 4 or r[0].startswith("timestamp"):
            continue
        uuid, pid, mem = r[2].strip(), r[1].strip(), int(r[3].strip().split()[0])
        card = seen.setdefault(uuid, {"pids": set(), "max_process_mib": 0})
        card["pids"].add(pid); card["max_process_mib"] = max(card["max_process_mib"], mem)
    return {u: {"pids": sorted(c["pids"]), "max_process_mib": c["max_process_mib"]} for u, c in seen.items()}

one = next((c for c in cards if c["cards"] == 1), None)
reference = best(1) if one else {}
table = []
for c in cards:
    wall = c["end"] - c["start"]
    later = None if c["generation0_done"] is None else (c["end"] - c["generation0_done"]) / max(1, generations - 1)
    rows = best(c["cards"])
    spread = [abs(v - reference[k]) / max(abs(reference[k]), 1e-12) for k, v in rows.items() if k in reference]
    table.append({
        "cards": c["cards"], "exit_status": c["status"], "wall_s": round(wall, 1),
        "generation0_s": None if c["generation0_done"] is None else round(c["generation0_done"] - c["start"], 1),
        "per_later_generation_s": None if later is None else round(later, 2),
        "scaling": None if one is None else round((one["end"] - one["start"]) / (c["cards"] * wall), 3),
        "best_rows_compared": len(spread), "best_max_relative_difference_vs_1_card": max(spread, default=None),
        "processes_per_card": processes(c["cards"]),
    })
(out / "multigpu.json").write_text(json.dumps({"generations": generations, "runs": table}, indent=2) + "\n")
print("cards  wall_s  gen0_s  later_gen_s  scaling  max_rel_diff  cards_with_a_worker")
for t in table:
    print(f"{t['cards']:>5}  {t['wall_s']:>6}  {t['generation0_s']}  {t['per_later_generation_s']}  {t['scaling']}  "
          f"{t['best_max_relative_difference_vs_1_card']}  {len(t['processes_per_card'])}")
EOF
tar czf "$OUT/runs-multigpu.tgz" runs/multigpu
