#!/bin/bash
# issue 15: pre-training data for the 128 px / 102.4 m context (one core). Rerunning regenerates from scratch.
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
cd /work/main
exec /work/venvs/ssl-run/bin/macronav ssl-data --maps /work/shared/datasets/dungeon-nav procedural \
  --n 320000 --n-val 8000 --out runs/ssl128-data --workers 1 --seed 15 --no-progress
