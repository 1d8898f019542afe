"""``python -m macronav.bench core``: each core operation against a peer, same maps, same run."""

from __future__ import annotations

import argparse
import importlib

from macronav.bench.common import bench_maps, format_table

# Each module defines run(maps: list[np.ndarray], repeats: int) -> list[Row].
PARTS = ("macronav.bench.core_rays", "macronav.bench.core_fields")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m macronav.bench core", description=__doc__)
    parser.add_argument("--maps", type=int, default=3, help="number of 640 x 480 maps")
    parser.add_argument("--repeats", type=int, default=20, help="timed calls per operation (median reported)")
    args = parser.parse_args(argv)
    maps, source = bench_maps(args.maps)
    print(f"maps: {source}")
    rows = []
    for name in PARTS:
        rows += importlib.import_module(name).run(maps, args.repeats)
    print(format_table(rows))
    return 0
