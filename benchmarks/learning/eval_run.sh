#!/usr/bin/env bash
# Evaluate one training run's best checkpoint as the README's learning tables do: the full dungeon_test and
# procedural_test lists (600 episodes each), then `macronav diagnose` on 60 episodes of each. Each step is skipped
# when its output exists, so calling it again after a stop finishes the rest.
#
#   benchmarks/learning/eval_run.sh RUN NAME     # RUN under $RUNS (default runs/); outputs in $RUNS/evals/NAME-*
#
# Environment: MACRONAV (the macronav executable, default: the one on PATH; an installed copy, not an editable
# tree), RUNS (default runs/), JOBS (1, the default: one evaluation at a time; 2: the two lists side by side, for a
# machine with a core to spare). Then benchmarks/learning/gather_run.sh RUN NAME copies the summaries to results/.
set -uo pipefail
usage="usage: eval_run.sh RUN NAME"
[ $# -eq 2 ] || { echo "eval_run.sh: expected 2 arguments, got $#" >&2; echo "$usage" >&2; exit 2; }
run=$1; name=$2; macronav=${MACRONAV:-macronav}; runs=${RUNS:-runs}
[ -f "$runs/$run/best.pt" ] || { echo "eval_run.sh: $runs/$run/best.pt: no such file" >&2; exit 2; }
jobs=${JOBS:-1}
[[ "$jobs" =~ ^[12]$ ]] || { echo "eval_run.sh: JOBS must be 1 or 2, got '$jobs'" >&2; echo "$usage" >&2; exit 2; }
mkdir -p "$runs/evals"
export OMP_NUM_THREADS=1
status=0
one() {  # one KIND LIST: `macronav eval` (KIND eval) or `macronav diagnose` of best.pt on LIST, unless done
  local kind=$1 list=$2 out done_file
  if [ "$kind" = eval ]; then out=$runs/evals/$name-$list; done_file=summary.json
  else out=$runs/evals/$name-diagnose-$list; done_file=diagnose.json; fi
  [ -f "$out/$done_file" ] && return 0
  if [ "$kind" = eval ]; then
    nice -n 8 "$macronav" eval --policy "checkpoint:$runs/$run/best.pt" --episodes "benchmarks/episodes/$list.json" \
      --workers 1 --no-progress --gif -1 --out "$out" > "$out.log" 2>&1
  else
    nice -n 8 "$macronav" diagnose --policy "checkpoint:$runs/$run/best.pt" \
      --episodes "benchmarks/episodes/$list.json" --limit 60 --out "$out" > "$out.log" 2>&1
  fi
}
for kind in eval diagnose; do
  if [ "$jobs" = 2 ]; then
    one $kind dungeon_test & first=$!
    one $kind procedural_test || status=1
    wait $first || status=1
  else
    for list in dungeon_test procedural_test; do one $kind $list || status=1; done
  fi
done
exit $status
