#!/bin/bash
# issue 15: snapshot the pre-training run into results/ssl-keep (encoder at its step, metrics, curves, figures) and
# probe that encoder beside raw pixels and a random-init ViT. PROBE=0 / FIGS=0 skip those parts.
set -e
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
cd /work/main
R=results/ssl-keep; RUN=runs/ssl-small-keep-lr1e3; PY=/work/venvs/runs/bin/python; MN=/work/venvs/runs/bin/macronav
mkdir -p $R/figures
STEP=$($PY - <<'PY'
from macronav.models.checkpoint import read_checkpoint
from macronav.models import load_encoder, save_encoder
d = read_checkpoint("runs/ssl-small-keep-lr1e3/last.pt")
save_encoder(load_encoder("runs/ssl-small-keep-lr1e3/last.pt"), f"runs/ssl-small-keep-lr1e3/encoder-step{d['step']}.pt")
print(d["step"])
PY
)
echo "snapshot at step $STEP"
if [ "${PROBE:-1}" = 1 ]; then
  nice -n ${NICE:-5} /work/venvs/probe/bin/macronav probe --reuse runs/probe/probe-baselines.json --data runs/probe/probe-data.npz --epochs ${EPOCHS:-15} --threads ${THREADS:-1} \
    --encoder none vit-scratch ssl:$RUN/encoder-step$STEP.pt --out $R/probe.json | tee $R/probe.md
fi
if [ "${FIGS:-1}" = 1 ]; then
  rm -rf /tmp/ssl-keep-eval; mkdir -p /tmp/ssl-keep-eval
  cp $RUN/last.pt $RUN/train.csv $RUN/val.csv $RUN/config.json /tmp/ssl-keep-eval/
  nice -n ${NICE:-5} $MN pretrain --out /tmp/ssl-keep-eval --eval-only --figures-dir $R/figures
  cp /tmp/ssl-keep-eval/metrics.json $R/metrics-eval.json
fi
cp $RUN/val.csv $RUN/config.json $R/
cp $RUN/metrics.json $R/metrics.json 2>/dev/null || true
cp runs/ssl-data/manifest.json $R/data-manifest.json
cp runs/ssl-data.sh runs/pretrain.sh runs/pretrain-lr1e3.sh runs/gather.sh $R/; cp runs/ssl-small-keep/val.csv $R/val-lr2e-4-stopped.csv
ls -la $R $R/figures
