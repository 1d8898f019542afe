"""Learning curves of a training run: ``python -m macronav.rl.plots RUN [RUN ...] [--out FILE.png]``.

Reads each run's ``train.csv`` (or, in the compact copies under ``results/``, its ``train-every8.csv``) and
``validation.csv`` and draws: training SR and return (stochastic policy, last 100
episodes), greedy validation SR / SPL, critic loss, temperature and entropy, and env steps/s and updates/s.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path


def read_rows(path: Path) -> list[dict[str, float]]:
    """CSV rows as floats (empty cells become NaN); [] when the file is missing."""
    if not path.is_file():
        return []
    with open(path) as fh:
        return [{k: float(v) if v not in ("", None) else float("nan") for k, v in row.items()} for row in csv.DictReader(fh)]


def train_log(run: Path) -> Path:
    """A run's training log: ``train.csv``, else the compact ``train-every8.csv`` kept under ``results/``."""
    full = run / "train.csv"
    return full if full.is_file() else run / "train-every8.csv"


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
    out = args.out or args.runs[0] / "curves.png"
    print(plot_runs(args.runs, out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
