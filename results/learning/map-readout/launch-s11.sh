#!/bin/bash
# session 11: the CNN readouts (fitted once, both lists), then the session-10 planners on procedural_test
# S is a copy of benchmarks/learning/map_readout_planner.py as of the commit that adds this file (run from a copy so
# that edits do not disturb it); run from the repository root.
cd /work/main
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
S=runs/map-readout-cnn/map_readout_planner.py
nice -n 10 /work/venvs/lead/bin/python $S --data runs/probe/probe-data.npz --encoder checkpoints/encoder-small.pt \
  --episodes benchmarks/episodes/dungeon_test.json benchmarks/episodes/procedural_test.json --spread 90 \
  --planners ratio-cnn,ratio-cnn-nomap --out runs/map-readout
nice -n 10 /work/venvs/lead/bin/python $S --data runs/probe/probe-data.npz --encoder checkpoints/encoder-small.pt \
  --episodes benchmarks/episodes/procedural_test.json --spread 90 \
  --planners ratio-known,ratio-ssl,ratio-scratch,ratio-pixels,ratio-nomap,dead-end-known --out runs/map-readout
echo done-map-readout-cnn
