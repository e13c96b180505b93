#!/usr/bin/env bash
# The whole policy training in one command (CPU, 2 cores): data from the office simulator, teacher forcing,
# relabelled rollouts, the ablation variants, and a held-out evaluation. Usage: training/run.sh [seed]
# Data and evaluation run as JOBS parallel processes (policy-data is single-threaded; the view encoder is
# most of its time), the four final trainings JOBS at a time with one torch thread each.
set -euo pipefail
cd "$(dirname "$0")/.."
SEED="${1:-0}"
PY=training/.venv/bin/python
OUT=training/out/seed$SEED
EPISODES="${EPISODES:-24}"      # training episodes per data round (split over the JOBS processes)
VAL_EPISODES="${VAL_EPISODES:-8}"
MAX_DECISIONS="${MAX_DECISIONS:-20}" # per episode when a policy drives (rollouts, evaluation)
EPOCHS="${EPOCHS:-30}"
JOBS="${JOBS:-2}"
VARIANTS=(full knowledge_off text_only visual_only)
mkdir -p "$OUT"
cargo build --release -p sim --bin policy-data
DATA=target/release/policy-data
export PYTHONPATH=training

# The office world's own YE-KG: the one the navigator ships with (`kg build --from-bag` over the
# simulated Leo's tour, data/office_kg/README.md), so the policy learns on the knowledge it will
# retrieve on the robot.
KG="${KG:-data/office_kg/office.kg}"

# Runs `policy-data` as JOBS parallel shards: shard j drives episodes of seed BASE + j into DIR_j.
# A shard whose output is complete (meta.json) is kept: an interrupted run resumes where it stopped.
shards() {
  local dir=$1 base=$2 pids=() j rc=0
  shift 2
  for ((j = 0; j < JOBS; j++)); do
    [ -f "${dir}_$j/meta.json" ] && continue
    $DATA --out "${dir}_$j" --episodes "$per" --seed "$((base + j))" --kg "$KG" "$@" \
      > "${dir}_$j.log" 2>&1 &
    pids+=($!)
  done
  for p in "${pids[@]}"; do wait "$p" || rc=1; done
  for ((j = 0; j < JOBS; j++)); do tail -1 "${dir}_$j.log"; done
  return $rc
}
per=$(( (EPISODES + JOBS - 1) / JOBS ))
tf_dirs=() r1_dirs=()
for ((j = 0; j < JOBS; j++)); do
  tf_dirs+=(--data "$OUT/data_tf_$j"); r1_dirs+=(--data "$OUT/data_r1_$j")
done

START=$(date +%s)
# 1. teacher-forcing data: the expert's own path
shards "$OUT/data_tf" "$((SEED * 100))"
# 2. round 1: imitation on the expert's own path
[ -f "$OUT/round1/policy_full.manifest.json" ] ||
$PY -m ste_policy.train "${tf_dirs[@]}" --variant full --seed "$SEED" --epochs "$EPOCHS" \
    --out "$OUT/round1" --stem policy_full
# 3. relabelled rollouts: follow the round-1 policy, label with the expert (other episodes)
shards "$OUT/data_r1" "$((SEED * 100 + 50))" --policy "$OUT/round1/policy_full.manifest.json" \
    --max-decisions "$MAX_DECISIONS"
# 4. the final policies, one per knowledge variant, on both rounds' data, JOBS at a time
pids=()
for V in "${VARIANTS[@]}"; do
  [ -f "$OUT/final/policy_$V.manifest.json" ] && continue
  $PY -m ste_policy.train "${tf_dirs[@]}" "${r1_dirs[@]}" --variant "$V" --seed "$SEED" \
      --epochs "$EPOCHS" --threads 1 --out "$OUT/final" > "$OUT/final_$V.log" 2>&1 &
  pids+=($!)
  if [ ${#pids[@]} -ge "$JOBS" ]; then wait "${pids[0]}"; pids=("${pids[@]:1}"); fi
done
for p in "${pids[@]}"; do wait "$p"; done
for V in "${VARIANTS[@]}"; do tail -2 "$OUT/final_$V.log" 2>/dev/null || true; done
# 5. held-out wordings (val_unseen): success and agreement with the expert, per variant
pids=()
for V in "${VARIANTS[@]}"; do
  [ -f "$OUT/val_$V/meta.json" ] && continue
  $DATA --out "$OUT/val_$V" --episodes "$VAL_EPISODES" --seed 100 --split val_unseen --kg "$KG" \
      --policy "$OUT/final/policy_$V.manifest.json" --max-decisions "$MAX_DECISIONS" > "$OUT/val_$V.log" 2>&1 &
  pids+=($!)
  if [ ${#pids[@]} -ge "$JOBS" ]; then wait "${pids[0]}"; pids=("${pids[@]:1}"); fi
done
for p in "${pids[@]}"; do wait "$p"; done
for V in "${VARIANTS[@]}"; do echo "$V: $(tail -1 "$OUT/val_$V.log")"; done
echo "training/run.sh: done in $(( $(date +%s) - START )) s; the policies are in $OUT/final"
