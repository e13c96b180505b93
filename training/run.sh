#!/usr/bin/env bash
# The whole policy training in one command (CPU, 2 cores): data from the office simulator, teacher forcing,
# relabelled rollouts, the ablation variants, and a held-out evaluation. Usage: training/run.sh [seed]
set -euo pipefail
cd "$(dirname "$0")/.."
SEED="${1:-0}"
PY=training/.venv/bin/python
OUT=training/out/seed$SEED
EPISODES="${EPISODES:-40}"
EPOCHS="${EPOCHS:-30}"
mkdir -p "$OUT"
cargo build --release -p sim --bin policy-data
DATA=target/release/policy-data
export PYTHONPATH=training

# 1. the office YE-KG from expert tours + teacher-forcing data
$DATA --out "$OUT/data_tf" --episodes "$EPISODES" --seed "$SEED"
KG="$OUT/data_tf/office_tours.kg"
# 2. round 1: imitation on the expert's own path
$PY -m ste_policy.train --data "$OUT/data_tf" --variant full --seed "$SEED" --epochs "$EPOCHS" \
    --out "$OUT/round1" --stem policy_full
# 3. relabelled rollouts: follow the round-1 policy, label with the expert, train on both
$DATA --out "$OUT/data_r1" --episodes "$EPISODES" --seed "$((SEED + 1))" --kg "$KG" \
    --policy "$OUT/round1/policy_full.manifest.json"
for V in full knowledge_off text_only visual_only; do
  $PY -m ste_policy.train --data "$OUT/data_tf" --data "$OUT/data_r1" --variant "$V" --seed "$SEED" \
      --epochs "$EPOCHS" --out "$OUT/final"
done
# 4. held-out wordings (val_unseen): success and agreement with the expert, per variant
for V in full knowledge_off text_only visual_only; do
  $DATA --out "$OUT/val_$V" --episodes 24 --seed 100 --split val_unseen --kg "$KG" \
      --policy "$OUT/final/policy_$V.manifest.json" | tail -1
done
