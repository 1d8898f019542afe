#!/bin/bash
# issue 15: pre-training data on the obstacle-keeping 128 px / 102.4 m context. Two processes.
# First call simulates train maps (stop it when enough shards are written); `runs/ssl-data.sh --adopt-train`
# then keeps those shards, simulates the val split and writes the manifest.
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
cd /work/main
exec /work/venvs/runs/bin/macronav ssl-data --maps /work/shared/datasets/dungeon-nav procedural \
  --n 320000 --n-val 4096 --out runs/ssl-data --workers 2 --seed 16 --no-progress "$@"
