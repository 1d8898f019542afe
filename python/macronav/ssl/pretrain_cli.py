"""``macronav pretrain``: multi-task self-supervised pre-training of the context encoder (SPM, FOV, MAE).

Example: ``macronav pretrain --preset small --tasks spm,fov,mae --data runs/ssl-data --out runs/ssl-small``.
Re-running the same command resumes from ``RUN/last.pt`` and continues the same schedule.
"""

from __future__ import annotations

import argparse
import json

from macronav.ssl.tasks import TASKS


def _kv(text: str) -> dict:
    """``"a=1,b=x"`` -> ``{"a": 1, "b": "x"}`` (values parsed as JSON when possible)."""
    out = {}
    for item in filter(None, (s.strip() for s in text.split(","))):
        if "=" not in item:
            raise argparse.ArgumentTypeError(f"expected key=value, got {item!r}")
        key, value = item.split("=", 1)
        try:
            out[key.strip()] = json.loads(value)
        except json.JSONDecodeError:
            out[key.strip()] = value
    return out


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--preset", choices=("small", "paper"), default="small", help="encoder preset")
    parser.add_argument("--tasks", default=",".join(TASKS), help="comma list of spm,fov,mae")
    parser.add_argument("--mode", choices=("sample", "joint"), default="sample",
                        help="sample: one uniformly drawn task per step (paper); joint: sum all task losses")
    parser.add_argument("--data", default=None, help="folder written by `macronav ssl-data` (required for training)")
    parser.add_argument("--out", default=None, help="run folder (checkpoints, logs, metrics.json, figures)")
    parser.add_argument("--eval-only", action="store_true",
                        help="validate OUT/last.pt again (metrics.json, figures) without training; --data optional")
    parser.add_argument("--table", nargs="+", metavar="RUN", default=None,
                        help="print the Table III-style validation MSE of finished run folders and exit")
    parser.add_argument("--steps", type=int, default=3000, help="total optimiser steps (schedule length; small for a smoke run)")
    parser.add_argument("--batch-size", type=int, default=64)
    parser.add_argument("--lr", type=float, default=1e-4)
    parser.add_argument("--warmup-steps", type=int, default=100)
    parser.add_argument("--weight-decay", type=float, default=0.05)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=0, help="torch threads (0 = default)")
    parser.add_argument("--device", choices=("auto", "cpu", "cuda"), default="auto")
    parser.add_argument("--amp", choices=("auto", "on", "off"), default="auto", help="bf16 autocast (auto: on CUDA)")
    parser.add_argument("--val-every", type=int, default=500)
    parser.add_argument("--ckpt-every", type=int, default=100)
    parser.add_argument("--val-samples", type=int, default=512)
    parser.add_argument("--max-minutes", type=float, default=None, help="stop with a checkpoint after this long; rerun to resume")
    parser.add_argument("--no-resume", action="store_true", help="start over even if RUN/last.pt exists")
    parser.add_argument("--no-augment", action="store_true", help="no flips / 90-degree rotations")
    parser.add_argument("--no-noise", action="store_true", help="no sensor-like input noise")
    parser.add_argument("--no-figures", action="store_true")
    parser.add_argument("--figures-dir", default=None, help="--eval-only: write the figures here (default OUT/figures)")
    parser.add_argument("--no-prefetch", action="store_true", help="assemble each batch in the training thread")
    parser.add_argument("--encoder", type=_kv, default={}, metavar="K=V,...", help="EncoderConfig overrides, e.g. pos_embed=sincos")
    parser.add_argument("--task-config", type=_kv, default={}, metavar="K=V,...", help="TaskConfig overrides, e.g. mae_ratio=0.75")


def run(args: argparse.Namespace) -> int:
    from macronav.ssl.train import PretrainConfig, Pretrainer, evaluate_run, table  # noqa: PLC0415

    if args.table:
        print(table(args.table))
        return 0
    if not args.out:
        raise SystemExit("macronav pretrain: --out is required")
    if args.eval_only:
        metrics = evaluate_run(args.out, args.data, figures=not args.no_figures, figures_dir=args.figures_dir)
        print("validation MSE over masked patches: " + "  ".join(f"{t.upper()} {metrics[t]:.4f}" for t in ("fov", "spm", "mae")))
        return 0
    if not args.data:
        raise SystemExit("macronav pretrain: --data is required for training")
    config = PretrainConfig(
        preset=args.preset, tasks=tuple(t.strip() for t in args.tasks.split(",") if t.strip()), mode=args.mode,
        data=args.data, out=args.out, steps=args.steps, batch_size=args.batch_size, lr=args.lr,
        warmup_steps=min(args.warmup_steps, max(args.steps // 10, 1)), weight_decay=args.weight_decay, seed=args.seed,
        threads=args.threads, device=args.device, amp=args.amp, val_every=args.val_every, ckpt_every=args.ckpt_every,
        val_samples=args.val_samples, max_minutes=args.max_minutes, resume=not args.no_resume,
        augment=not args.no_augment, noise=not args.no_noise, figures=not args.no_figures, prefetch=not args.no_prefetch,
        encoder_overrides=args.encoder, task_overrides=args.task_config,
    )
    Pretrainer(config).run()
    return 0
