"""``macronav ssl-data``: simulate exploration on training maps and write context-map shards for pre-training.

Example: ``macronav ssl-data --maps ../shared/datasets/dungeon-nav procedural --n 20000 --out runs/ssl-data``
writes ``train-*.npy`` (from training maps) and ``val-*.npy`` (from held-out maps) plus ``manifest.json``.
By default each map is one NavEnv episode under a mix of baseline behaviours, snapshotting the env's own
128 px / 102.4 m ``context`` observation (``--sim env``); ``--sim paths`` gives the previous ground-truth-path data.

A killed run resumes: call it again with the same arguments and it continues after the last shard it wrote
(``{split}-progress.json``), giving the same shards as an uninterrupted run. Other settings in the same ``--out`` are
refused, and so is an ``--out`` that already holds a finished data set.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from macronav.ssl import data as D


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--maps", nargs="+", required=True, metavar="DIR|procedural",
                        help="map sources, mixed evenly: a dungeon-nav folder (its train maps) and/or 'procedural'")
    parser.add_argument("--n", type=int, required=True, help="number of training samples")
    parser.add_argument("--n-val", type=int, default=None, help="validation samples from held-out maps (default n/20, >= 256)")
    parser.add_argument("--out", type=Path, required=True, help="output folder (shards + manifest.json)")
    parser.add_argument("--size", type=int, default=128, help="context map side S (encoder input size, NavConfig.context_size)")
    parser.add_argument("--window-cells", type=int, default=512, help="robot-centred window side, cells (NavConfig: 102.4 m / 0.2 m)")
    parser.add_argument("--sim", choices=("env", "paths"), default="env",
                        help="env: NavEnv episodes under baseline behaviours (default); paths: ground-truth paths")
    parser.add_argument("--behaviours", default=D.DataConfig.behaviours, help="env: name:weight,... of baselines")
    parser.add_argument("--snapshot-p", type=float, default=D.DataConfig.snapshot_p, help="env: share of steps kept")
    parser.add_argument("--sensor-range-cells", type=float, default=100.0, help="LiDAR range in cells (20 m at 0.2 m/cell)")
    parser.add_argument("--trajectories-per-map", type=int, default=4)
    parser.add_argument("--snapshots-per-trajectory", type=int, default=4)
    parser.add_argument("--shard-size", type=int, default=4096, help="samples per shard file")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workers", type=int, default=1, help="processes (the shared machine has 2 cores)")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    parser.add_argument("--adopt-train", action="store_true",
                        help="keep the train shards an interrupted run left in OUT (same settings) instead of "
                             "simulating train maps again; generate the val split and write the manifest")


def run(args: argparse.Namespace) -> int:
    if args.n <= 0:
        raise SystemExit("--n must be positive")
    n_val = args.n_val if args.n_val is not None else max(256, args.n // 20)
    config = D.DataConfig(
        size=args.size,
        window_cells=args.window_cells,
        sim=args.sim,
        behaviours=args.behaviours,
        snapshot_p=args.snapshot_p,
        sensor_range_cells=args.sensor_range_cells,
        trajectories_per_map=args.trajectories_per_map,
        snapshots_per_trajectory=args.snapshots_per_trajectory,
    )
    sources = [s if s == "procedural" else str(Path(s)) for s in args.maps]
    for s in sources:  # fail before any simulation when a folder is wrong
        if s != "procedural":
            D.dungeon_files(s, "train")
    manifest = {
        "format": D.DATA_FORMAT, "version": 1, "scale": D.SCALE, "size": args.size, "seed": args.seed,
        "sources": sources, "config": D.config_dict(config), "splits": {},
        "split_rule": {"train": f"dungeon train maps except the last {D.VAL_DUNGEON_MAPS}; procedural seeds "
                                f"{D.TRAIN_SEED_BASE}+k", "val": f"last {D.VAL_DUNGEON_MAPS} dungeon train maps; "
                                f"procedural seeds {D.VAL_SEED_BASE}+k"},
    }
    if (Path(args.out) / D.MANIFEST).exists():  # a finished set is never overwritten or mixed with a new one
        raise ValueError(f"--out {args.out} already holds a finished data set ({D.MANIFEST}); choose another "
                         f"--out, or remove it to simulate again")
    t0 = time.perf_counter()
    if args.adopt_train:
        shards = []
        for path in sorted(Path(args.out).glob("train-*.npy")):
            shards.append({"file": path.name, "count": int(len(D.load_shard(path, size=args.size, mmap=True)))})
        if not shards:
            raise SystemExit(f"--adopt-train: no train-*.npy shards in {args.out}")
        manifest["splits"]["train"] = {"shards": shards, "count": sum(s["count"] for s in shards)}
        manifest["adopted_train"] = (f"generation planned for --n {args.n} stopped after "
                                     f"{manifest['splits']['train']['count']} samples; those shards are kept")
        print(f"train: adopted {manifest['splits']['train']['count']} samples in {len(shards)} shards")
    for split, n in (("train", args.n), ("val", n_val)):
        if n <= 0 or (split == "train" and args.adopt_train):
            continue
        manifest["splits"][split] = D.write_split(args.out, split, sources, n, config, args.seed, args.shard_size,
                                                  args.workers, progress=not args.no_progress)
        print(f"{split}: {manifest['splits'][split]['count']} samples in {len(manifest['splits'][split]['shards'])} shards")
    manifest["seconds"] = round(time.perf_counter() - t0, 1)
    D.write_manifest(args.out, manifest)
    print(f"wrote {args.out}/manifest.json in {manifest['seconds']} s")
    return 0
