#!/bin/bash
# optimistic and oracle on the 60 episodes diagnose --limit 60 picks (eval --spread 60), per list
export OMP_NUM_THREADS=1
cd "$(dirname "$0")/../.."  # the repository root
for list in dungeon_test procedural_test; do for p in optimistic oracle; do
  nice -n 5 macronav eval --policy $p --episodes benchmarks/episodes/$list.json --spread 60 --workers 1 --pngs 0 --gif -1 --out runs/spread60/$p-$list --no-progress
done; done
