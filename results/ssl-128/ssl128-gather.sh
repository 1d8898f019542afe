#!/bin/bash
# issue 15: snapshot the running pre-training into results/ssl-128 (figures, metrics, curves) and probe its encoder.
set -e
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
cd /work/main
R=results/ssl-128; RUN=runs/ssl128-small
mkdir -p $R/figures
PY=/work/venvs/h15/bin/python
STEP=$($PY - <<'PY'
from macronav.models.checkpoint import read_checkpoint
from macronav.models import load_encoder, save_encoder
d = read_checkpoint("runs/ssl128-small/last.pt")
save_encoder(load_encoder("runs/ssl128-small/last.pt"), f"runs/ssl128-small/encoder-step{d['step']}.pt")
print(d["step"])
PY
)
echo "snapshot at step $STEP"
if [ "${PROBE:-1}" = 1 ]; then
  nice -n 5 /work/venvs/h15/bin/macronav probe --data runs/probe128/probe-data.npz --epochs ${EPOCHS:-15} \
    --encoder none vit-scratch ssl:$RUN/encoder-step$STEP.pt --out $R/probe.json | tee $R/probe.md
fi
if [ "${FIGS:-1}" = 1 ]; then
  cp $RUN/last.pt /tmp/ssl128-eval/last.pt 2>/dev/null || { mkdir -p /tmp/ssl128-eval && cp $RUN/last.pt /tmp/ssl128-eval/last.pt; }
  cp $RUN/train.csv $RUN/val.csv $RUN/config.json /tmp/ssl128-eval/
  nice -n 5 /work/venvs/h15/bin/macronav pretrain --out /tmp/ssl128-eval --eval-only --figures-dir $R/figures
  cp /tmp/ssl128-eval/metrics.json $R/metrics-eval.json
fi
cp $RUN/val.csv $RUN/config.json $RUN/launch.sh $R/
cp $RUN/metrics.json $R/metrics.json
cp runs/ssl128-data/manifest.json $R/data-manifest.json
ls -la $R $R/figures
