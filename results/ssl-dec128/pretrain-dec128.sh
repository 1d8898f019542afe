#!/bin/bash
# issue 15: as pretrain-lr1e3.sh (same seed, data; cosine over 10k steps, what fits a session beside an RL run) but a 2 x 128 MAE decoder (4 heads) instead of 2 x 32.
# Resume: rerun this script.
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
cd /work/main
exec /work/venvs/runs/bin/macronav pretrain --preset small --tasks fov,spm,mae --mode sample \
  --data runs/ssl-data --out runs/ssl-small-dec128 --steps 10000 --batch-size 32 --lr 1e-3 --warmup-steps 500 \
  --threads 1 --device cpu --val-every 1000 --val-samples 2048 --ckpt-every 250 --seed 17 --max-minutes 130 \
  --task-config decoder_dim=128,decoder_heads=4 --no-figures
