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
# the ridge readouts fitted within snapshots (snapshot-centred features and log r): trained to rank the candidates
[ -f $D/within-fit-s22.json ] || $PY $S/readout_scaling.py --data $D/probe-data.npz \
  --encoder checkpoints/encoder-small.pt --fractions 1 --repeats 1 --within --out $D/within-fit-s22.json
# the share of log r's variance that lies within snapshots (all nodes, and the probe's test maps)
[ -f $D/within-share-s22.json ] || $PY - <<'PY'
import importlib.util, json
import numpy as np
from macronav.ssl.probe import load_probe_data
spec = importlib.util.spec_from_file_location("m", "benchmarks/learning/map_readout_planner.py")
M = importlib.util.module_from_spec(spec); spec.loader.exec_module(M)
data = load_probe_data("runs/probe2/probe-data.npz")
y, snapshot = M.log_ratio(data["node_ratio"]), data["node_sample"]
test, _ = M.probe_split(data)
out = {}
for name, mask in (("all", np.ones(len(y), bool)), ("test", test)):
    out[name] = {"nodes": int(mask.sum()), "within_share": M.within_share(y[mask], snapshot[mask])}
json.dump(out, open("runs/probe2/within-share-s22.json", "w"), indent=2)
print(out)
PY
echo done-s22
