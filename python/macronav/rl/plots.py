"""Learning curves of a training run: ``python -m macronav.rl.plots RUN [RUN ...] [--out FILE.png]``.

Reads each run's ``train.csv`` (or, in the compact copies under ``results/``, its gzipped ``train-every8.csv.gz``) and
``validation.csv`` and draws: training SR and return (stochastic policy, last 100
episodes), greedy validation SR / SPL, critic loss, temperature and entropy, and env steps/s and updates/s.
"""

from __future__ import annotations

import argparse
import csv
import gzip
from pathlib import Path

# every 8th logging round of train.csv and its last, gzipped (benchmarks/learning/gather_run.sh writes it)
COMPACT_TRAIN_LOG = "train-every8.csv.gz"


def read_rows(path: Path) -> list[dict[str, float]]:
    """CSV rows as floats (empty cells become NaN), gunzipped when the name ends in ``.gz``; [] when the file is
    missing."""
    if not path.is_file():
        return []
    with (gzip.open(path, "rt") if path.suffix == ".gz" else open(path)) as fh:
        return [{k: float(v) if v not in ("", None) else float("nan") for k, v in row.items()} for row in csv.DictReader(fh)]


def train_log(run: Path) -> Path:
    """A run's training log: ``train.csv``, else the compact ``train-every8.csv.gz`` kept under ``results/``."""
    full = run / "train.csv"
    return full if full.is_file() else run / COMPACT_TRAIN_LOG


def plot_runs(runs: list[Path], out: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [
        ("train_sr", "training SR (last 100 episodes)", "train"),
        ("train_return", "training return", "train"),
        ("sr", "validation SR (greedy)", "val"),
        ("spl", "validation SPL (greedy)", "val"),
        ("critic_loss", "critic loss", "train"),
        ("alpha", "temperature alpha", "train"),
        ("entropy", "policy entropy (nats)", "train"),
        ("avg_env_steps_per_s", "env steps/s (run average)", "train"),
        ("avg_updates_per_s", "updates/s (run average)", "train"),
    ]
    fig, axes = plt.subplots(3, 3, figsize=(14, 10))
    for run in runs:
        data = {"train": read_rows(train_log(run)), "val": read_rows(run / "validation.csv")}
        for ax, (key, title, source) in zip(axes.flat, panels):
            rows = [r for r in data[source] if key in r and r[key] == r[key]]
            if rows:
                ax.plot([r["env_steps"] for r in rows], [r[key] for r in rows], label=run.name,
                        marker="o" if source == "val" else None, markersize=3)
            ax.set_title(title, fontsize=10)
            ax.set_xlabel("env steps", fontsize=8)
            ax.grid(alpha=0.3)
    axes.flat[0].legend(fontsize=8)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=90)
    plt.close(fig)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path, help="run folders (macronav train --out)")
    parser.add_argument("--out", type=Path, help="PNG path (default: RUN/curves.png of the first run)")
    args = parser.parse_args(argv)
    for run in args.runs:
        if not (run / "validation.csv").is_file() and not train_log(run).is_file():
            parser.error(f"{run}: not a run folder (no validation.csv, train.csv or {COMPACT_TRAIN_LOG})")
    out = args.out or args.runs[0] / "curves.png"
    print(plot_runs(args.runs, out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
