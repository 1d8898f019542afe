#!/bin/bash
# issue 15: snapshot the 2 x 128-decoder pre-training run into results/ssl-dec128 (encoder at its step, metrics,
# curves, figures) and probe that encoder beside raw pixels and a random-init ViT (baselines reused).
# PROBE=0 / FIGS=0 skip those parts.
set -e
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
cd /work/main
R=results/ssl-dec128; RUN=runs/ssl-small-dec128; PY=/work/venvs/runs/bin/python; MN=/work/venvs/runs/bin/macronav
mkdir -p $R/figures
STEP=$(RUN=$RUN $PY - <<'PY'
import os
from macronav.models.checkpoint import read_checkpoint
from macronav.models import load_encoder, save_encoder
run = os.environ["RUN"]
d = read_checkpoint(f"{run}/last.pt")
save_encoder(load_encoder(f"{run}/last.pt"), f"{run}/encoder-step{d['step']}.pt")
print(d["step"])
PY
)
echo "snapshot at step $STEP"
if [ "${PROBE:-1}" = 1 ]; then
  nice -n ${NICE:-5} /work/venvs/probe/bin/macronav probe --reuse runs/probe/probe-baselines.json --data runs/probe/probe-data.npz \
    --epochs ${EPOCHS:-15} --threads ${THREADS:-1} --encoder none vit-scratch ssl:$RUN/encoder-step$STEP.pt --out $R/probe.json | tee $R/probe.md
fi
if [ "${FIGS:-1}" = 1 ]; then
  rm -rf /tmp/ssl-dec128-eval; mkdir -p /tmp/ssl-dec128-eval
  cp $RUN/last.pt $RUN/train.csv $RUN/val.csv $RUN/config.json /tmp/ssl-dec128-eval/
  nice -n ${NICE:-5} $MN pretrain --out /tmp/ssl-dec128-eval --eval-only --figures-dir $R/figures
  cp /tmp/ssl-dec128-eval/metrics.json $R/metrics-eval.json
fi
cp $RUN/val.csv $RUN/config.json $RUN/metrics.json $R/
cp runs/pretrain-dec128.sh $R/
ls -la $R $R/figures
