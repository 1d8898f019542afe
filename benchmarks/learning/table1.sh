#!/usr/bin/env bash
# One row of the README's Table I, start to end and resumable: train the policy (run_arms.sh), evaluate its best
# checkpoint (eval_run.sh) and copy the compact record to results/learning/ (gather_run.sh). Training is skipped
# once the run has its final.pt, the evaluations once their outputs exist, and each resumes where it stopped, so
# calling this again after a stop finishes the rest.
#
#   benchmarks/learning/table1.sh ROW SEED [TOTAL_STEPS]
#   benchmarks/learning/table1.sh --list          # the rows, one per line: ROW, then what it runs
#     ROW          a row of Table I (below)
#     SEED         the policy's seed, a non-negative integer
#     TOTAL_STEPS  env steps (default 100000, every row's budget)
#   e.g. benchmarks/learning/table1.sh td3-ssl 1
#
# Rows. SAC has the oracle-teacher recipe (extended-planner-oracle, the shipped policy's); TD3 and PPO have no SAC
# actor term, so theirs is the planner recipe with the KL to the prior (PRIOR_KL=0.5), and the sac-planner rows put
# SAC on that recipe beside them (SAC's planner recipe carries the same KL by default). Encoders are frozen except
# in sac-ssl-finetuned; the ResNets and vit-scratch are random-init.
#
# Runs go to $RUNS (default runs/), the TD3 and PPO rows to $RUNS/td3-kl and $RUNS/ppo-kl (their runs without the
# KL, the first recipe, keep $RUNS); records to results/learning/rl-[ALGO-]ARM-RECIPE[-kl]-sSEED/.
# Environment: MACRONAV (the macronav executable; an installed copy, not an editable tree), RUNS, and what
# run_arms.sh (SSL_ENCODER, ...) and eval_run.sh (JOBS) read.
set -euo pipefail
usage="usage: table1.sh ROW SEED [TOTAL_STEPS] | table1.sh --list"
fail() { echo "table1.sh: $1" >&2; echo "$usage" >&2; exit 2; }

# ROW -> "ALGO ARM RECIPE KL" (KL: the PRIOR_KL given to run_arms.sh, or - for its default)
declare -A ROWS=(
  [sac-none]="sac none extended-planner-oracle -"
  [sac-ssl]="sac ssl-frozen extended-planner-oracle -"
  [sac-ssl-finetuned]="sac ssl-finetuned extended-planner-oracle -"
  [sac-vit-scratch]="sac vit-scratch-frozen extended-planner-oracle -"
  [sac-resnet18]="sac resnet18-frozen extended-planner-oracle -"
  [sac-resnet34]="sac resnet34-frozen extended-planner-oracle -"
  [sac-planner-none]="sac none extended-planner -"
  [sac-planner-ssl]="sac ssl-frozen extended-planner -"
  [td3-none]="td3 none extended-planner 0.5"
  [td3-ssl]="td3 ssl-frozen extended-planner 0.5"
  [ppo-none]="ppo none extended-planner 0.5"
  [ppo-ssl]="ppo ssl-frozen extended-planner 0.5"
)
ORDER=(sac-none sac-ssl sac-ssl-finetuned sac-vit-scratch sac-resnet18 sac-resnet34 sac-planner-none sac-planner-ssl
       td3-none td3-ssl ppo-none ppo-ssl)

if [ $# -eq 1 ] && [ "$1" = --list ]; then
  for row in "${ORDER[@]}"; do
    read -r algo arm recipe kl <<< "${ROWS[$row]}"
    line="$row: --algo $algo, arm $arm, recipe $recipe"
    [ "$kl" = - ] || line+=", PRIOR_KL=$kl"
    echo "$line"
  done
  exit 0
fi
[ $# -ge 2 ] && [ $# -le 3 ] || fail "expected 2 or 3 arguments, got $#"
row=$1; seed=$2; steps=${3:-100000}
[ -n "${ROWS[$row]+set}" ] || fail "unknown row '$row' (table1.sh --list shows them)"
[[ "$seed" =~ ^[0-9]+$ ]] || fail "SEED must be a non-negative integer, got '$seed'"
[[ "$steps" =~ ^[1-9][0-9]*$ ]] || fail "TOTAL_STEPS must be a positive integer, got '$steps'"
read -r algo arm recipe kl <<< "${ROWS[$row]}"
here=$(cd "$(dirname "$0")" && pwd)
runs=${RUNS:-runs}
kl_env=()
suffix=
if [ "$kl" != - ]; then
  runs=$runs/$algo-kl; kl_env=("PRIOR_KL=$kl"); suffix=-kl
fi
if [ "$algo" = sac ]; then run=rl-$arm-$recipe-s$seed; else run=rl-$algo-$arm-$recipe-s$seed; fi
record=${run%-s"$seed"}$suffix-s$seed
name=table1-$row-s$seed-best

if [ ! -f "$runs/$run/final.pt" ]; then
  echo "table1.sh: training $row seed $seed into $runs/$run"
  env RUNS="$runs" "${kl_env[@]}" bash "$here/run_arms.sh" "$arm" "$recipe" "$seed" "$steps" "$algo"
fi
RUNS=$runs bash "$here/eval_run.sh" "$run" "$name"
RUNS=$runs bash "$here/gather_run.sh" "$run" "$name" "$record"
echo "table1.sh: done: results/learning/$record/"
