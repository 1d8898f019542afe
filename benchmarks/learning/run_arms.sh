#!/usr/bin/env bash
# The learning runs behind docs/training.md and the README's learning table: one run per (algorithm, arm, feature
# set, seed), all at the same budget. Resumable: a run folder that already holds last.pt is continued (its stored
# settings, a larger --total-steps), so calling this again after a stop picks every run up where it was.
#
#   benchmarks/learning/run_arms.sh ARM FEATURES SEED [TOTAL_STEPS [ALGO]]
#     ARM       none | ssl-frozen | ssl-finetuned | vit-scratch | vit-scratch-frozen | resnet18 | resnet34 |
#               resnet18-frozen | resnet34-frozen
#               (vit-scratch-frozen: the SSL encoder's architecture, random init, frozen: the control of ssl-frozen;
#               resnet18 / resnet34: random init, fine-tuned; resnet18-frozen / resnet34-frozen: random init, frozen,
#               the ResNet counterparts of vit-scratch-frozen, trained through the token cache)
#     FEATURES  paper | extended | extended-prior (extended features and the classical prior in the actor's
#               logits, --prior-weight $PRIOR_WEIGHT, default 10) | extended-planner (as extended-prior, but the
#               prior is the optimistic planner's criterion, --prior-kind optimistic, and the actor is held near
#               it by --prior-kl $PRIOR_KL, default 0.5) | extended-planner-privileged (as extended-planner, with an
#               asymmetric critic that also reads the ground-truth cost-to-go of every node, --privileged-critic,
#               on a trunk of its own, --no-shared-trunk, with --critic-trunks $CRITIC_TRUNKS, default 1: twin Q
#               heads on one critic trunk). With --algo ppo or td3, extended-planner puts the same prior in
#               the actor's logits but has no KL term by default (the first PPO and TD3 runs had none);
#               PRIOR_KL=λ gives either SAC's --prior-kl λ (TD3: KL of its simplex action to the prior).
#               extended-planner-privileged is refused with ppo (it has no Q critic) |
#               extended-planner-oracle (SAC only: the optimistic prior in the logits, and the oracle planner as a
#               privileged teacher of the actor, --oracle-imitation $ORACLE_IMITATION, default 1, on an actor
#               trunk of its own, --no-shared-trunk --critic-trunks $CRITIC_TRUNKS; no KL to the prior unless
#               PRIOR_KL is set)
#     SEED      a non-negative integer
#     TOTAL_STEPS  env steps, a positive integer (default 100000)
#     ALGO      sac | ppo | td3 (default: $ALGO, else sac), passed as `macronav train --algo`
#   e.g. benchmarks/learning/run_arms.sh none extended 0
#        ALGO=td3 benchmarks/learning/run_arms.sh ssl-finetuned paper 1
#
# Environment: MACRONAV (the macronav executable, default: the one on PATH; use an installed copy, not an editable
# tree, so that edits never disturb a running job), RUNS (default runs/), SSL_ENCODER (default
# checkpoints/encoder-small.pt), ALGO (as the fifth argument), PRIOR_WEIGHT (the prior feature sets, default 10),
# PRIOR_KL (extended-planner recipes only, default 0.5; extended-planner-oracle: 0), ORACLE_IMITATION (see above),
# CRITIC_TRUNKS (extended-planner-privileged and -oracle only, default 1),
# ACTOR_STARTS (critic-only updates before the actor's first, --actor-starts, SAC and TD3; default: 2000 with
# extended-planner, the recipe's committed runs, else the CLI's 0; ACTOR_STARTS=0 turns it off).
# A SAC run logs to RUNS/rl-ARM-FEATURES-sSEED.log (the name earlier runs have, so they resume) and writes its
# folder beside it; a PPO or TD3 run uses RUNS/rl-ALGO-ARM-FEATURES-sSEED.
set -euo pipefail
usage="usage: run_arms.sh ARM FEATURES SEED [TOTAL_STEPS [ALGO]]"
fail() { echo "run_arms.sh: $1" >&2; echo "$usage" >&2; exit 2; }
[ $# -ge 3 ] && [ $# -le 5 ] || fail "expected 3 to 5 arguments, got $#"
arm=$1
features=$2
seed=$3
steps=${4:-100000}
algo=${5:-${ALGO:-sac}}
macronav=${MACRONAV:-macronav}
runs=${RUNS:-runs}
encoder=${SSL_ENCODER:-checkpoints/encoder-small.pt}
case "$arm" in
  none) flags=(--encoder none) ;;
  ssl-frozen) flags=(--encoder "ssl:$encoder" --freeze-encoder) ;;
  ssl-finetuned) flags=(--encoder "ssl:$encoder") ;;
  vit-scratch) flags=(--encoder vit-scratch) ;;
  vit-scratch-frozen) flags=(--encoder vit-scratch --freeze-encoder) ;;
  resnet18|resnet34) flags=(--encoder "$arm") ;;
  resnet18-frozen|resnet34-frozen) flags=(--encoder "${arm%-frozen}" --freeze-encoder) ;;
  *) fail "unknown arm '$arm' (none | ssl-frozen | ssl-finetuned | vit-scratch | vit-scratch-frozen | resnet18 | resnet34 | resnet18-frozen | resnet34-frozen)" ;;
esac
prior_flags=(--node-features extended --prior-weight "${PRIOR_WEIGHT:-10}")
planner_flags=("${prior_flags[@]}" --prior-kind optimistic)
kl_flags=()  # SAC's KL to the prior; added below for SAC only
case "$features" in
  paper|extended) recipe_flags=(--node-features "$features") ;;
  extended-prior) recipe_flags=("${prior_flags[@]}") ;;
  extended-planner) recipe_flags=("${planner_flags[@]}"); kl_flags=(--prior-kl "${PRIOR_KL:-0.5}") ;;
  extended-planner-privileged) recipe_flags=("${planner_flags[@]}" --privileged-critic --no-shared-trunk
                                             --critic-trunks "${CRITIC_TRUNKS:-1}")
                               kl_flags=(--prior-kl "${PRIOR_KL:-0.5}") ;;
  extended-planner-oracle) recipe_flags=("${planner_flags[@]}" --oracle-imitation "${ORACLE_IMITATION:-1}"
                                         --no-shared-trunk --critic-trunks "${CRITIC_TRUNKS:-1}")
                           [ -z "${PRIOR_KL:-}" ] || kl_flags=(--prior-kl "$PRIOR_KL") ;;
  *) fail "unknown feature set '$features' (paper | extended | extended-prior | extended-planner | extended-planner-privileged | extended-planner-oracle)" ;;
esac
[[ "$seed" =~ ^[0-9]+$ ]] || fail "SEED must be a non-negative integer, got '$seed'"
[[ "$steps" =~ ^[1-9][0-9]*$ ]] || fail "TOTAL_STEPS must be a positive integer, got '$steps'"
case "$algo" in sac|ppo|td3) ;; *) fail "unknown algorithm '$algo' (sac | ppo | td3)" ;; esac
if [ -n "${ACTOR_STARTS:-}" ]; then
  [[ "$ACTOR_STARTS" =~ ^[0-9]+$ ]] || fail "ACTOR_STARTS must be a non-negative integer, got '$ACTOR_STARTS'"
  [ "$algo" != ppo ] || fail "ACTOR_STARTS is a replay-learner setting (sac | td3); PPO has none"
  recipe_flags+=(--actor-starts "$ACTOR_STARTS")
elif [ "$features" = extended-planner ] && [ "$algo" != ppo ]; then
  recipe_flags+=(--actor-starts 2000)  # every SAC and TD3 run of this recipe in results/learning/ had it
fi
if [ -n "${CRITIC_TRUNKS:-}" ]; then
  [[ "$CRITIC_TRUNKS" =~ ^[12]$ ]] || fail "CRITIC_TRUNKS must be 1 or 2, got '$CRITIC_TRUNKS'"
fi
if [ -n "${ORACLE_IMITATION:-}" ]; then
  [[ "$ORACLE_IMITATION" =~ ^[0-9]+([.][0-9]+)?$ ]] || fail "ORACLE_IMITATION must be a non-negative number, got '$ORACLE_IMITATION'"
fi
[ "$features" != extended-planner-oracle ] || [ "$algo" = sac ] || \
  fail "extended-planner-oracle's teacher is a SAC actor term; algorithm '$algo' has none"
if [ -n "${PRIOR_KL:-}" ]; then
  [[ "$PRIOR_KL" =~ ^[0-9]+([.][0-9]+)?$ ]] || fail "PRIOR_KL must be a non-negative number, got '$PRIOR_KL'"
fi
[ "$features" != extended-planner-privileged ] || [ "$algo" != ppo ] || \
  fail "extended-planner-privileged needs a Q critic (sac | td3), not '$algo'"
# SAC's planner recipes carry the KL by default; PPO's and TD3's only when PRIOR_KL is set (their first runs had none)
if [ "$algo" = sac ]; then
  recipe_flags+=("${kl_flags[@]}")
elif [ -n "${PRIOR_KL:-}" ]; then
  recipe_flags+=(--prior-kl "$PRIOR_KL")
fi
if [ "$algo" = sac ]; then
  out="$runs/rl-$arm-$features-s$seed"
else
  out="$runs/rl-$algo-$arm-$features-s$seed"
fi
mkdir -p "$runs"
export OMP_NUM_THREADS=1
if [ -f "$out/last.pt" ]; then
  exec nice -n 5 "$macronav" train --out "$out" --resume --total-steps "$steps" --no-progress >> "$out.log" 2>&1
fi
exec nice -n 5 "$macronav" train --algo "$algo" "${flags[@]}" "${recipe_flags[@]}" --maps procedural \
  --out "$out" --total-steps "$steps" --seed "$seed" --no-progress >> "$out.log" 2>&1
