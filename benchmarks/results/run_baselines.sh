#!/usr/bin/env bash
# Measures every classical baseline on the shipped test episode lists and writes the tables in this folder.
#   benchmarks/results/run_baselines.sh [WORKERS] [LIMIT]
# LIMIT > 0 evaluates only the first LIMIT episodes of each list (dungeon_test.json starts with the 200 marked
# start/goal pairs; the first 150 of procedural_test.json are 50 per level). Per-run outputs (summary.json,
# episodes.csv, trajectory PNGs, a GIF) go to out/eval/<policy>-<list>-full/ (or -first<LIMIT>/).
set -euo pipefail
workers=${1:-2}
limit=${2:-0}
policies=(oracle optimistic frontier greedy random)
for list in dungeon_test procedural_test; do
  episodes=benchmarks/episodes/$list.json
  [ -f "$episodes" ] || { echo "missing $episodes" >&2; continue; }
  extra=()
  [ "$limit" -gt 0 ] && extra=(--limit "$limit")
  dirs=()
  for policy in "${policies[@]}"; do
    out=out/eval/$policy-$list-$([ "$limit" -gt 0 ] && echo "first$limit" || echo full)
    macronav eval --policy "$policy" --episodes "$episodes" --workers "$workers" --out "$out" --no-progress "${extra[@]}"
    dirs+=("$out")
  done
  python -m macronav.evaluation.report "${dirs[@]}" --labels "${policies[@]}" > "benchmarks/results/baselines_$list$([ "$limit" -gt 0 ] && echo "_first$limit").md"
done
