#!/usr/bin/env bash
# Session 22: the optimistic planner with a synthetic readout of the hidden cost at a chosen R²
# (benchmarks/learning/calibrated_ratio_planner.py), 100 hard episodes spread over each test list.
# Run from the repository root; ~1-2 s per episode on one core (more where a planner times out).
# The committed summaries (summary-LIST.json, cell10/, band5/) are what these wrote; the evaluation folders stay in runs/.
set -euo pipefail
export OMP_NUM_THREADS=1
for list in dungeon_test procedural_test; do
  # errors fresh at each decision, and fixed per 2 m square of the world
  python benchmarks/learning/calibrated_ratio_planner.py --episodes benchmarks/episodes/$list.json --level hard \
    --spread 100 --r2 1,0.95,0.85,0.7,0.5,0.3,0.15 --noise fresh,persistent --out runs/calibrated-ratio
  # spatially smooth errors (fixed per 10 m square), and R² 0.99
  python benchmarks/learning/calibrated_ratio_planner.py --episodes benchmarks/episodes/$list.json --level hard \
    --spread 100 --r2 1,0.99,0.95,0.85,0.5,0.15 --noise fresh,persistent --cell-m 10 --out runs/calibrated-ratio/cell10
  # re-ranking only the near-ties (within 5 % of the best belief cost), the oracle-teacher actor's form
  python benchmarks/learning/calibrated_ratio_planner.py --episodes benchmarks/episodes/$list.json --level hard \
    --spread 100 --r2 1,0.95,0.85,0.5,0.15 --noise fresh --tie-band 0.05 --out runs/calibrated-ratio/band5
  # the exact readout alone: the share of log r's variance within decisions (summary-LIST.json in share/)
  python benchmarks/learning/calibrated_ratio_planner.py --episodes benchmarks/episodes/$list.json --level hard \
    --spread 100 --r2 1 --out runs/calibrated-ratio/share
done
