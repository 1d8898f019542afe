#!/usr/bin/env bash
# H4 deliverable runs (small preset): joint (uniform task sampling) and the three single-task runs, 1 thread each.
cd /work/main
export PYTHONPATH=runs/h4-py
nice -n 5 python -m macronav.cli pretrain --preset small --tasks spm,fov,mae --mode sample --data runs/ssl-data \
  --out runs/ssl-small --steps 1800 --batch-size 32 --threads 1 --val-every 450 --max-minutes 65 > runs/ssl-small.log 2>&1 &
echo "joint pid $!"
( for t in fov spm mae; do
    nice -n 5 python -m macronav.cli pretrain --preset small --tasks $t --mode sample --data runs/ssl-data \
      --out runs/ssl-small-$t --steps 600 --batch-size 32 --threads 1 --val-every 300 --max-minutes 22 > runs/ssl-small-$t.log 2>&1
  done ) &
echo "single-task chain pid $!"
