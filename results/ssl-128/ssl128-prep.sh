#!/bin/bash
# issue 15: install the committed state into /work/venvs/ssl-run, finish the data (val split; the interrupted
# train shards are adopted), then start pre-training. One job at a time, one core.
set -e
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 CMAKE_CXX_COMPILER_LAUNCHER=ccache
cd /tmp/ssl-src && nice -n 5 /work/venvs/ssl-run/bin/pip install -q --no-deps --no-build-isolation -C build-dir=/work/main/build/ssl-run .
cd /work/main
nice -n 5 /work/venvs/ssl-run/bin/macronav ssl-data --maps /work/shared/datasets/dungeon-nav procedural \
  --n 320000 --n-val 2048 --out runs/ssl128-data --workers 1 --seed 15 --no-progress --adopt-train
exec runs/ssl128-small/launch.sh
