"""Combine several ``macronav eval`` output folders into one markdown table (policies x levels, SR / SPL in %).

    python -m macronav.evaluation.report out/eval/*-dungeon_test > table.md
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

from macronav.evaluation.metrics import LEVELS


def _cell(row: dict) -> str:
    if not row or row.get("n", 0) == 0:
        return "–"
    return f"{100 * row['sr']:.1f} / {100 * row['spl']:.1f}"


def combined_table(folders: list[Path], labels: list[str] | None = None) -> str:
    """One row per folder (its ``summary.json``): ``SR / SPL`` per level and overall, with episode counts."""
    labels = labels or [f.name for f in folders]
    summaries = [json.loads((f / "summary.json").read_text()) for f in folders]
    counts = " / ".join(f"{name} {summaries[0][name]['n']}" for name in (*LEVELS, "all")) if summaries else ""
    lines = [f"SR / SPL in % (episodes: {counts})", "",
             "| policy | " + " | ".join((*LEVELS, "all")) + " | mean steps |",
             "|---|" + "---:|" * (len(LEVELS) + 2)]
    for label, folder, summary in zip(labels, folders, summaries):
        with open(folder / "episodes.csv") as f:
            steps = [int(r["steps"]) for r in csv.DictReader(f)]
        mean_steps = f"{sum(steps) / len(steps):.1f}" if steps else "–"
        cells = [_cell(summary.get(name, {})) for name in (*LEVELS, "all")]
        lines.append(f"| {label} | " + " | ".join(cells) + f" | {mean_steps} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m macronav.evaluation.report", description=__doc__)
    parser.add_argument("folders", nargs="+", type=Path, help="macronav eval --out folders")
    parser.add_argument("--labels", nargs="*", default=None, help="row labels (default: folder names)")
    args = parser.parse_args(argv)
    if args.labels and len(args.labels) != len(args.folders):
        parser.error("--labels needs one label per folder")
    print(combined_table(args.folders, args.labels))
    return 0


if __name__ == "__main__":
    sys.exit(main())
