#!/usr/bin/env bash
# Copy the compact record of one finished training run into results/learning/RUN/: its commands, config, validation
# log, every 8th logging round of train.csv (and the last; gzipped, train-every8.csv.gz), and the summaries of the evaluations made by
# benchmarks/learning/eval_run.sh. Checkpoints (0.8-2.2 MiB each; the repository's size budget takes one shipped
# policy per arm, in checkpoints/), replay files, resume states, event files and per-episode results stay out.
#
#   benchmarks/learning/gather_run.sh RUN NAME [RECORD]
#     RUN under $RUNS (default runs/), NAME its evaluations' prefix, RECORD the folder under results/learning/
#     (default RUN; e.g. rl-ppo-ssl-frozen-extended-planner-kl-s1 for a run trained with PRIOR_KL in runs/ppo-kl)
set -euo pipefail
usage="usage: gather_run.sh RUN NAME [RECORD]"
[ $# -eq 2 ] || [ $# -eq 3 ] || { echo "gather_run.sh: expected 2 or 3 arguments, got $#" >&2; echo "$usage" >&2; exit 2; }
run=$1; name=$2; record=${3:-$1}; runs=${RUNS:-runs}
[[ "$record" =~ ^[A-Za-z0-9._-]+$ ]] || { echo "gather_run.sh: RECORD must be a plain folder name, got '$record'" >&2; exit 2; }
src=$runs/$run; dst=results/learning/$record
[ -f "$src/best.pt" ] || { echo "gather_run.sh: $src/best.pt: no such file" >&2; exit 2; }
mkdir -p "$dst/eval"
cp "$src/commands.txt" "$src/config.json" "$src/validation.csv" "$dst/"
awk -F, 'NR == 1 || (NR - 2) % 8 == 0 { print; last = NR } END { if (NR != last) print prev } { prev = $0 }' \
  "$src/train.csv" | gzip -n -9 > "$dst/train-every8.csv.gz"
for list in dungeon_test procedural_test; do
  ev=$runs/evals/$name-$list
  if [ -f "$ev/summary.json" ]; then
    mkdir -p "$dst/eval/best-$list"
    cp "$ev/summary.json" "$ev/summary.md" "$dst/eval/best-$list/"
  fi
  dg=$runs/evals/$name-diagnose-$list
  if [ -f "$dg/diagnose.json" ]; then
    mkdir -p "$dst/diagnose-$list"
    cp "$dg/diagnose.json" "$dg/diagnose.md" "$dst/diagnose-$list/"
  fi
done
echo "gathered $src into $dst"
