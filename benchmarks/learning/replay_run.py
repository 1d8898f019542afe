"""Shared by the replay diagnostics of this folder (``q_gaps.py``, ``teacher_agreement.py``): a training run's
learner and replay, resumed from a temporary copy so that a run still training is never touched."""

from __future__ import annotations

import argparse
import json
import shutil
import tempfile
from pathlib import Path

RUN_FILES = ("last.pt", "replay.npz", "config.json")


def parser_with_run(description: str) -> argparse.ArgumentParser:
    """A parser with the ``RUN`` folder and ``--batches`` (replay batches of the run's batch size)."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("run", type=Path)
    parser.add_argument("--batches", type=int, default=30, help="replay batches of the run's batch size")
    return parser


def open_run(parser: argparse.ArgumentParser, args: argparse.Namespace, *extra: str):
    """``(config, trainer)`` of ``args.run`` resumed from a copy; one parser error (exit 2) if the folder lacks a
    file of ``RUN_FILES`` or ``extra``, or ``--batches`` is below 1."""
    missing = [name for name in (*RUN_FILES, *extra) if not (args.run / name).is_file()]
    if missing:
        parser.error(f"{args.run}: no {', '.join(missing)} (not a training folder)")
    if args.batches < 1:
        parser.error("--batches must be >= 1")
    import torch

    from macronav.rl.trainer import TrainConfig, Trainer

    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory() as tmp:
        for name in RUN_FILES:
            shutil.copy(args.run / name, Path(tmp) / name)
        config = TrainConfig.from_dict(json.loads((Path(tmp) / "config.json").read_text()))
        trainer = Trainer(config, Path(tmp), resume=True, progress=False)
    return config, trainer
