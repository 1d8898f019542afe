"""Timing and input helpers shared by the benchmark suites.

Every suite times MacroNav against a peer in the same run and reports the ratio of medians
(peer time / ours), since these machines are noisy.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

import numpy as np


@dataclass
class Row:
    """One benchmark line: our median time, the peer's, and the ratio peer/ours."""

    op: str
    ours_ms: float
    peer: str
    peer_ms: float | None
    target: float | None = None  # required ratio, from the issue
    note: str = ""

    @property
    def ratio(self) -> float | None:
        return None if self.peer_ms is None else self.peer_ms / self.ours_ms


def median_ms(fn: Callable[[], object], repeats: int = 20, warmup: int = 2, min_total_s: float = 0.0) -> float:
    """Median wall time of ``fn()`` in milliseconds over ``repeats`` calls (after ``warmup`` calls)."""
    for _ in range(warmup):
        fn()
    times = []
    start = time.perf_counter()
    while len(times) < repeats or time.perf_counter() - start < min_total_s:
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times) * 1e3)


def bench_maps(n: int = 3, seed: int = 0) -> tuple[list[np.ndarray], str]:
    """``n`` 640 x 480 ground-truth grids: dungeon-nav test maps when present, else procedural ones."""
    from macronav.core import generate_map  # noqa: PLC0415
    from macronav.maps import dungeon_root, read_dungeon  # noqa: PLC0415

    root = dungeon_root()
    if root is not None:
        maps = [read_dungeon(root / "test" / f"{i + 1}.png")[0].grid for i in range(n)]
        return maps, f"dungeon-nav test maps 1..{n}"
    return [generate_map(640, 480, seed + i) for i in range(n)], "procedural (generate_map)"


def format_table(rows: list[Row]) -> str:
    """A markdown table of rows, with the ratio and whether it meets its target."""
    lines = [
        "| operation | ours (ms) | peer | peer (ms) | ratio peer/ours | target | note |",
        "|---|---:|---|---:|---:|---:|---|",
    ]
    for r in rows:
        ratio = "–" if r.ratio is None else f"{r.ratio:.1f}×"
        target = "–" if r.target is None else f"≥{r.target:g}×" + ("" if r.ratio is None or r.ratio >= r.target else " (missed)")
        peer_ms = "–" if r.peer_ms is None else f"{r.peer_ms:.3f}"
        lines.append(f"| {r.op} | {r.ours_ms:.3f} | {r.peer} | {peer_ms} | {ratio} | {target} | {r.note} |")
    return "\n".join(lines)
