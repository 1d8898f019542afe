#!/bin/bash
# session 12: probe data of the second format (groups = maps), the same 4,000 snapshots as runs/probe/probe-data.npz
# (same plan and seeds: checked), then the readout scaling (ridge), the linear probes, the CNN scaling. Installed copy
# of e26d096 (/work/venvs/probe12); the scripts are copies as of that commit. Each step skips when its output exists.
cd /work/main
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
PY=/work/venvs/probe12/bin/python; MN=/work/venvs/probe12/bin/macronav; D=runs/probe2
[ -f $D/probe-data.npz ] || nice -n 5 $PY - <<'PY'
import numpy as np
from macronav.maps import dungeon_root
from macronav.ssl import data as D
from macronav.ssl.probe import make_probe_data
from macronav._atomic import atomic_write
root = dungeon_root()
sources = ([str(root)] if root is not None else []) + ["procedural"]  # as `macronav probe --make-data 4000`
data = make_probe_data(sources, 4000, D.DataConfig(), 0, progress=True)
np.savez_compressed("runs/probe2/tmp-probe-data.npz", **data)
import os; os.replace("runs/probe2/tmp-probe-data.npz", "runs/probe2/probe-data.npz")
old = np.load("runs/probe/probe-data.npz")
same = all(np.array_equal(old[k], data[k]) for k in old.files if k not in ("group", "format"))
print(f"wrote runs/probe2/probe-data.npz: {len(data['context'])} snapshots, {len(np.unique(data['group']))} maps "
      f"(the first format: {len(np.unique(old['group']))} groups); every other array equal to the first file's: {same}")
PY
S=$D/readout_scaling.py
[ -f $D/scaling-ridge.json ] || nice -n 5 $PY $S --data $D/probe-data.npz --encoder checkpoints/encoder-small.pt \
  --fractions 0.125,0.25,0.5,1 --repeats 3 --out $D/scaling-ridge.json
[ -f $D/probe.json ] || nice -n 5 $MN probe --data $D/probe-data.npz --epochs 15 --threads 1 \
  --encoder none vit-scratch ssl:checkpoints/encoder-small.pt --out $D/probe.json
[ -f $D/scaling-cnn.json ] || nice -n 5 $PY $S --data $D/probe-data.npz --encoder checkpoints/encoder-small.pt \
  --kinds nomap --cnn --fractions 0.25,0.5,1 --repeats 2 --out $D/scaling-cnn.json
echo done-probe2
# then the planners with readouts fitted on the corrected split (the CNN first: its fit is the cost, its planner cheap)
P=$D/map_readout_planner.py
for k in ratio-cnn ratio-ssl; do
  [ -f runs/map-readout-v2/summary-procedural_test-$k.json ] && continue
  nice -n 5 $PY $P --data $D/probe-data.npz --encoder checkpoints/encoder-small.pt \
    --episodes benchmarks/episodes/dungeon_test.json benchmarks/episodes/procedural_test.json --spread 90 \
    --planners $k --out runs/map-readout-v2
  for l in dungeon_test procedural_test; do cp runs/map-readout-v2/summary-$l.json runs/map-readout-v2/summary-$l-$k.json; done
done
echo done-probe2-planners
