#!/bin/bash
# Session 22: the planners with ridge readouts fitted within snapshots (--within: trained to rank one decision's
# candidates), on the same 90 episodes per list as sessions 10-12, and `optimistic` on those episodes to pair with.
# Run from the repository root after launch-s22.sh (its probe data); installed copy, script copies in $S.
set -euo pipefail
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
PY=${PY:-python}; MN=${MN:-macronav}; S=${S:-benchmarks/learning}; D=runs/probe2; O=runs/map-readout-s22
LISTS=${LISTS:-dungeon_test procedural_test}
for list in $LISTS; do
  [ -f $O/optimistic-$list/summary.json ] || $MN eval --policy optimistic --episodes benchmarks/episodes/$list.json \
    --spread 90 --workers 1 --out $O/optimistic-$list
  for k in ratio-scratch ratio-ssl; do  # one process per readout (they run side by side)
    [ -f $O/$k/$k-within-$list/summary.json ] || $PY $S/map_readout_planner.py --data $D/probe-data.npz \
      --encoder checkpoints/encoder-small.pt --episodes benchmarks/episodes/$list.json --spread 90 --planners $k \
      --within --out $O/$k &
  done
  wait
  for k in ratio-scratch ratio-ssl; do
    $PY -m macronav.evaluation.report $O/optimistic-$list $O/$k/$k-within-$list --labels optimistic $k-within \
      --paired > $O/paired-$k-within-$list.md
  done
done
echo done-s22b
