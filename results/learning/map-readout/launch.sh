#!/bin/bash
# session 10: the readout planners on 90 episodes spread over each test list (benchmarks/learning/map_readout_planner.py);
# stopped after dungeon_test to leave the CPU to the seed runs; procedural_test ran in session 11 (launch-s11.sh)
cd /work/main
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
for list in dungeon_test procedural_test; do
  nice -n 5 /work/venvs/lead/bin/python benchmarks/learning/map_readout_planner.py --data runs/probe/probe-data.npz \
    --encoder checkpoints/encoder-small.pt --episodes benchmarks/episodes/$list.json --spread 90 --out runs/map-readout
done
echo done-map-readout
