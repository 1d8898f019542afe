#!/bin/bash
# issue 15: the small encoder (128 px, P = 8, d = 64, L = 4) pre-trained on the policy's 102.4 m / 128 px context.
# RESUME: rerun this script the same way (it continues from runs/ssl128-small/last.pt on the same schedule):
#   cd /work/main && nohup runs/ssl128-small/launch.sh >> runs/ssl128-small.log 2>&1 &
# One core: one torch thread (the batch of the next step is assembled in one helper thread meanwhile).
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
cd /work/main
exec nice -n 5 /work/venvs/ssl-run/bin/macronav pretrain --preset small --tasks fov,spm,mae --mode sample \
  --data runs/ssl128-data --out runs/ssl128-small --steps 24000 --batch-size 32 --lr 2e-4 --warmup-steps 1000 \
  --threads 1 --device cpu --val-every 1000 --val-samples 2048 --ckpt-every 200 --seed 15
