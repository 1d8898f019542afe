#!/bin/bash
# issue 15: the small encoder pre-trained on the obstacle-keeping 102.4 m / 128 px context (runs/ssl-data).
# Resume: rerun this script (continues runs/ssl-small-keep/last.pt on the same schedule).
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
cd /work/main
exec /work/venvs/runs/bin/macronav pretrain --preset small --tasks fov,spm,mae --mode sample \
  --data runs/ssl-data --out runs/ssl-small-keep --steps 20000 --batch-size 32 --lr 2e-4 --warmup-steps 1000 \
  --threads 1 --device cpu --val-every 1000 --val-samples 2048 --ckpt-every 250 --seed 17 --max-minutes 115
