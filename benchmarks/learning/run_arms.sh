#!/usr/bin/env bash
# The learning runs behind docs/training.md and the README's learning table: one discrete-SAC run per
# (arm, feature set, seed), all at the same budget. Resumable: a run folder that already holds last.pt is continued
# (its stored settings, a larger --total-steps), so calling this again after a stop picks every run up where it was.
#
#   benchmarks/learning/run_arms.sh ARM FEATURES SEED [TOTAL_STEPS]
#     ARM       none | ssl-frozen | ssl-finetuned | vit-scratch
#     FEATURES  paper | extended
#   e.g. benchmarks/learning/run_arms.sh none extended 0
#
# Environment: MACRONAV (the macronav executable, default: the one on PATH; use an installed copy, not an editable
# tree, so that edits never disturb a running job), RUNS (default runs/), SSL_ENCODER (default
# checkpoints/encoder-small.pt). Each run logs to RUNS/rl-ARM-FEATURES-sSEED.log and writes its folder beside it.
set -euo pipefail
arm=${1:?arm: none | ssl-frozen | ssl-finetuned | vit-scratch}
features=${2:?features: paper | extended}
seed=${3:?seed}
steps=${4:-100000}
macronav=${MACRONAV:-macronav}
runs=${RUNS:-runs}
encoder=${SSL_ENCODER:-checkpoints/encoder-small.pt}
case "$arm" in
  none) flags=(--encoder none) ;;
  ssl-frozen) flags=(--encoder "ssl:$encoder" --freeze-encoder) ;;
  ssl-finetuned) flags=(--encoder "ssl:$encoder") ;;
  vit-scratch) flags=(--encoder vit-scratch) ;;
  *) echo "run_arms.sh: unknown arm '$arm'" >&2; exit 2 ;;
esac
case "$features" in paper|extended) ;; *) echo "run_arms.sh: unknown feature set '$features'" >&2; exit 2 ;; esac
out="$runs/rl-$arm-$features-s$seed"
mkdir -p "$runs"
export OMP_NUM_THREADS=1
if [ -f "$out/last.pt" ]; then
  exec nice -n 5 "$macronav" train --out "$out" --resume --total-steps "$steps" --no-progress >> "$out.log" 2>&1
fi
exec nice -n 5 "$macronav" train "${flags[@]}" --node-features "$features" --maps procedural --out "$out" \
  --total-steps "$steps" --seed "$seed" --no-progress >> "$out.log" 2>&1
