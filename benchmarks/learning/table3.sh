#!/usr/bin/env bash
# One row of the README's Table III, start to end and resumable: pre-train the small encoder on an SSL task subset,
# train the policy with it frozen (SAC, the oracle-teacher recipe of Table I's ssl-frozen row), evaluate its best
# checkpoint and copy the compact record to results/learning/. Every step is skipped when its output exists, and
# each one resumes where it stopped, so calling this again after a stop finishes the rest.
#
#   benchmarks/learning/table3.sh TASKS SEED [TOTAL_STEPS]
#   benchmarks/learning/table3.sh --encoder-only TASKS    # steps 1 and 2 only: the subset's encoder and its record
#     TASKS        a subset of fov,spm,mae other than all three (that row is Table I's ssl-frozen, on the shipped
#                  checkpoints/encoder-small.pt): fov | spm | mae | fov,spm | fov,mae | spm,mae, in any order
#     SEED         the policy's seed, a non-negative integer (the encoder is pre-trained once per subset, seed 17)
#     TOTAL_STEPS  the policy's env steps (default 100000, Table I's budget)
#   e.g. benchmarks/learning/table3.sh fov,spm 0
#
# Steps:
#   1. the pre-training data set, shared by every subset: $DATA (default runs/ssl-data), the recipe of the shipped
#      encoder's (results/ssl-keep/ssl-data.sh, 86,016 training and 4,096 validation samples from dungeon-nav train
#      maps, $DUNGEON, and procedural maps; procedural maps only when $DUNGEON is not a folder), written once:
#      table3.sh calls for other subsets started meanwhile wait for it (flock on $DATA.lock);
#   2. pre-training: the shipped encoder's schedule (results/ssl-dec128/pretrain-dec128.sh: 10,000 steps, batch 32,
#      lr 1e-3, 500 warm-up steps, the 2 x 128 MAE decoder) on TASKS only, into runs/ssl-sub-LABEL, and its
#      record (summary.json with the training time and validation MSEs, config.json, val.csv, metrics.json, and
#      the weights, encoder.pt, 0.6 MB) in results/learning/ssl-sub-LABEL/, shared by the subset's seeds; steps 1
#      and 2 are skipped once that record holds a finished encoder;
#   3. the policy: run_arms.sh ssl-frozen extended-planner-oracle SEED with the record's encoder, into
#      runs/table3-LABEL/;
#   4. eval_run.sh and gather_run.sh: results/learning/rl-ssl-LABEL-frozen-extended-planner-oracle-sSEED/,
#      which benchmarks/learning/seed_tables.py reads as the arm "sac ssl-LABEL-frozen extended-planner-oracle".
#   LABEL is TASKS in the order fov, spm, mae, joined by "-" (fov,spm -> fov-spm).
#
# Environment: MACRONAV (the macronav executable; an installed copy, not an editable tree), DATA, DUNGEON (default
# ../shared/datasets/dungeon-nav), WORKERS (ssl-data processes, default 2), and what run_arms.sh and eval_run.sh
# read (RUNS is set here per subset).
set -euo pipefail
usage="usage: table3.sh TASKS SEED [TOTAL_STEPS] | table3.sh --encoder-only TASKS"
fail() { echo "table3.sh: $1" >&2; echo "$usage" >&2; exit 2; }
encoder_only=0
if [ "${1:-}" = --encoder-only ]; then
  [ $# -eq 2 ] || fail "--encoder-only takes TASKS alone, got $(($# - 1)) arguments"
  encoder_only=1; set -- "$2" 0
fi
[ $# -ge 2 ] && [ $# -le 3 ] || fail "expected 2 or 3 arguments, got $#"
tasks_in=$1; seed=$2; steps=${3:-100000}
[[ "$seed" =~ ^[0-9]+$ ]] || fail "SEED must be a non-negative integer, got '$seed'"
[[ "$steps" =~ ^[1-9][0-9]*$ ]] || fail "TOTAL_STEPS must be a positive integer, got '$steps'"
tasks=()
for task in fov spm mae; do
  if [[ ",$tasks_in," == *",$task,"* ]]; then tasks+=("$task"); fi
done
leftover=$tasks_in
for task in fov spm mae; do leftover=${leftover//$task/}; done
[ -z "${leftover//,/}" ] && [ ${#tasks[@]} -gt 0 ] || fail "TASKS must be a subset of fov,spm,mae, got '$tasks_in'"
[ ${#tasks[@]} -lt 3 ] || fail "fov,spm,mae is Table I's ssl-frozen row (checkpoints/encoder-small.pt); run_arms.sh trains it"
task_list=$(IFS=,; echo "${tasks[*]}")
label=$(IFS=-; echo "${tasks[*]}")
macronav=${MACRONAV:-macronav}
data=${DATA:-runs/ssl-data}
dungeon=${DUNGEON:-../shared/datasets/dungeon-nav}
workers=${WORKERS:-2}
[[ "$workers" =~ ^[1-9][0-9]*$ ]] || fail "WORKERS must be a positive integer, got '$workers'"
here=$(cd "$(dirname "$0")" && pwd)
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
mkdir -p runs

encoder_run=runs/ssl-sub-$label
encoder_record=results/learning/ssl-sub-$label
encoder=$encoder_record/encoder.pt
# The record keeps the weights (0.6 MB), so a lost runs/ folder costs no second pre-training.
if [ ! -f "$encoder" ] || ! grep -q '"finished": true' "$encoder_record/summary.json" 2>/dev/null; then
  if ! grep -q '"finished": true' "$encoder_run/summary.json" 2>/dev/null; then
    if [ ! -f "$data/manifest.json" ]; then
      # one writer: a second table3.sh (another subset) waits here, then finds the manifest
      mkdir -p "$(dirname "$data")"
      exec 9> "$data.lock"
      flock 9
      if [ ! -f "$data/manifest.json" ]; then
        maps=(procedural)
        if [ -d "$dungeon" ]; then maps=("$dungeon" procedural); fi
        echo "table3.sh: pre-training data into $data (maps: ${maps[*]})"
        nice -n 5 "$macronav" ssl-data --maps "${maps[@]}" --n 86016 --n-val 4096 --out "$data" \
          --workers "$workers" --seed 16 --no-progress >> "$data.log" 2>&1
      fi
      flock -u 9
    fi
    echo "table3.sh: pre-training $task_list into $encoder_run"
    nice -n 5 "$macronav" pretrain --preset small --tasks "$task_list" --mode sample --data "$data" \
      --out "$encoder_run" --steps 10000 --batch-size 32 --lr 1e-3 --warmup-steps 500 --threads 1 --device cpu \
      --val-every 1000 --val-samples 2048 --ckpt-every 250 --seed 17 \
      --task-config decoder_dim=128,decoder_heads=4 --no-figures >> "$encoder_run.log" 2>&1
  fi
  mkdir -p "$encoder_record"
  for f in summary.json config.json val.csv metrics.json encoder.pt; do
    [ ! -f "$encoder_run/$f" ] || cp "$encoder_run/$f" "$encoder_record/$f"
  done
fi
if [ "$encoder_only" = 1 ]; then
  echo "table3.sh: done: $encoder"
  exit 0
fi

runs=runs/table3-$label
run=rl-ssl-frozen-extended-planner-oracle-s$seed
if [ ! -f "$runs/$run/final.pt" ]; then
  echo "table3.sh: policy seed $seed on $encoder into $runs/$run"
  MACRONAV=$macronav RUNS=$runs SSL_ENCODER=$encoder \
    bash "$here/run_arms.sh" ssl-frozen extended-planner-oracle "$seed" "$steps"
fi

name=table3-$label-s$seed-best
MACRONAV=$macronav RUNS=$runs bash "$here/eval_run.sh" "$run" "$name"
record=rl-ssl-$label-frozen-extended-planner-oracle-s$seed
RUNS=$runs bash "$here/gather_run.sh" "$run" "$name" "$record"
echo "table3.sh: done: results/learning/$record/ (encoder: $encoder_record/)"
