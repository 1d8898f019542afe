#!/bin/bash
# Session 22: the R² within snapshots (one decision's candidates, each snapshot's mean removed) of the readouts of
# session 12, beside their pooled R². The probe data is session 12's runs/probe2/probe-data.npz, remade with the same
# plan and seed (it was not kept), then every readout fitted once on all fitting maps (readout_scaling.py at 1).
# Run from the repository root; installed copy of the package, copies of the two scripts in $S.
set -euo pipefail
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
PY=${PY:-python}; S=${S:-benchmarks/learning}; D=runs/probe2
mkdir -p $D
[ -f $D/probe-data.npz ] || $PY - <<'PY'
import os
import numpy as np
from macronav.maps import dungeon_root
from macronav.ssl import data as D
from macronav.ssl.probe import make_probe_data
root = dungeon_root()
sources = ([str(root)] if root is not None else []) + ["procedural"]  # as `macronav probe --make-data 4000`
data = make_probe_data(sources, 4000, D.DataConfig(), 0, progress=False)
np.savez_compressed("runs/probe2/tmp-probe-data.npz", **data)
os.replace("runs/probe2/tmp-probe-data.npz", "runs/probe2/probe-data.npz")
print(f"wrote runs/probe2/probe-data.npz: {len(data['context'])} snapshots, {len(np.unique(data['group']))} maps")
PY
[ -f $D/within-s22.json ] || $PY $S/readout_scaling.py --data $D/probe-data.npz --encoder checkpoints/encoder-small.pt \
  --fractions 1 --repeats 1 --cnn --out $D/within-s22.json
echo done-s22
