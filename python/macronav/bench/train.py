"""``python -m macronav.bench train``: training throughput with learning on, per encoder arm.

Each arm runs the real trainer (``macronav.rl.trainer.Trainer``) on procedural maps at the preset's default update
ratio: ``--warmup`` random-action steps fill the replay buffer, then ``--steps`` steps with gradient updates are
timed. Reported: env steps/s and updates/s of the learning phase only (wall clock), the learner's share of the
round time, and the paper's ~23 env steps/s (RTX 4090) beside them. ``--learner-threads`` sets the learner's torch
threads (the rollout workers keep one each); ``--learner-threads 1,2`` measures each arm at each count in turn.

Arms: ``none`` (graph only), ``frozen`` (a small ViT, frozen, its tokens cached in the replay buffer) and
``finetuned`` (the same ViT trained through the critic); ``frozen-resnet18`` and ``frozen-resnet34`` (Table I's
frozen ResNets, tokens cached). The encoders are randomly initialised here: throughput does not depend on the
weights.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import tempfile
from pathlib import Path

from macronav._atomic import atomic_write_text
from macronav.cli import MAX_PROCESSES as MAX_THREADS  # the CLI's bound on processes and threads
PAPER_ENV_STEPS_PER_S = 23.0  # the paper's SAC training speed on an RTX 4090 (its §IV-A: 500k steps in ~6 h)

ARMS = {
    "none": {"encoder": "none"},
    "frozen": {"encoder": "vit-scratch", "freeze_encoder": True},
    "finetuned": {"encoder": "vit-scratch"},
    "frozen-resnet18": {"encoder": "resnet18", "freeze_encoder": True},
    "frozen-resnet34": {"encoder": "resnet34", "freeze_encoder": True},
}


def measure(arm: str, threads: int, args: argparse.Namespace) -> dict:
    from macronav.envs import NavConfig  # noqa: PLC0415
    from macronav.rl.rollout import EnvSpec  # noqa: PLC0415
    from macronav.rl.trainer import SCHEDULES, TrainConfig, Trainer  # noqa: PLC0415
    from macronav.rl.sac import SACConfig  # noqa: PLC0415

    schedule = SCHEDULES[args.preset]
    env = NavConfig(context_size=schedule["context_size"], node_features=args.features)
    config = TrainConfig(
        algo=args.algo, preset=args.preset, **ARMS[arm], arch=args.arch, node_features=args.features,
        total_steps=args.warmup + args.steps, learning_starts=args.warmup, workers=args.workers,
        envs_per_worker=args.envs_per_worker, learner_threads=threads, eval_every=0, checkpoint_every=10**9, save_replay=False,
        env=EnvSpec("nav", env.to_dict()), val_env=None, device=args.device, seed=args.seed,
        sac=SACConfig(**schedule["sac"]),
    )
    with tempfile.TemporaryDirectory() as out:
        Trainer(config, out, progress=False).run()
        with open(Path(out) / "train.csv", newline="") as fh:
            rows = [r for r in csv.DictReader(fh) if float(r["env_steps"]) > args.warmup + 0.1 * args.steps]
    if not rows:
        raise RuntimeError("no learning rounds were measured; raise --steps")
    wall = sum(float(r["round_s"]) for r in rows)
    steps = sum(float(r["env_steps_per_s"]) * float(r["round_s"]) for r in rows)
    updates = sum(float(r["updates_per_s"]) * float(r["round_s"]) for r in rows)
    update_s = sum(float(r["update_s"]) for r in rows)
    return {
        "arm": arm, "learner_threads": threads, "env_steps_per_s": steps / wall, "updates_per_s": updates / wall,
        "learner_share": update_s / wall, "rounds": len(rows),
        "updates_per_step": updates / steps if config.algo == "ppo" else config.updates_per_step,  # PPO: measured
        "load_avg_1m": float(rows[-1]["load_avg_1m"]),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m macronav.bench train", description=__doc__)
    parser.add_argument("--arms", default="none,frozen,finetuned", help=f"comma-separated, from {sorted(ARMS)}")
    parser.add_argument("--algo", default="sac", choices=("sac", "ppo", "td3"),
                        help="learner (PPO has no warm-up: its first --warmup steps are simply not timed)")
    parser.add_argument("--preset", default="small", choices=("small", "paper"))
    parser.add_argument("--arch", default="nodemap", choices=("nodemap", "paper"))
    parser.add_argument("--features", default="paper", choices=("paper", "extended"))
    parser.add_argument("--warmup", type=int, default=600, help="random-action steps before learning starts")
    parser.add_argument("--steps", type=int, default=1200, help="timed steps with learning on")
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--envs-per-worker", type=int, default=4)
    parser.add_argument("--learner-threads", default="1", help="comma-separated torch thread counts of the learner")
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", help="also write the results here")
    args = parser.parse_args(argv)
    arms = [a.strip() for a in args.arms.split(",") if a.strip()]
    bad = [a for a in arms if a not in ARMS]
    if bad:
        parser.error(f"--arms: unknown {bad}; choose from {sorted(ARMS)}")
    if args.warmup < 1 or args.steps < 1:
        parser.error("--warmup and --steps must be >= 1")
    for name in ("workers", "envs_per_worker"):
        if not 1 <= getattr(args, name) <= MAX_THREADS:
            parser.error(f"--{name.replace('_', '-')} must be in [1, {MAX_THREADS}], got {getattr(args, name)}")
    try:
        thread_counts = [int(t) for t in args.learner_threads.split(",") if t.strip()]
    except ValueError:
        thread_counts = []
    if not thread_counts or not all(1 <= t <= MAX_THREADS for t in thread_counts):
        parser.error(f"--learner-threads must be integers in [1, {MAX_THREADS}], got {args.learner_threads!r}")
    results = []
    print(f"algo {args.algo}, preset {args.preset}, arch {args.arch}, features {args.features}, {args.workers} worker(s) x "
          f"{args.envs_per_worker} envs, device {args.device}, load {os.getloadavg()[0]:.1f}")
    print("| arm | learner threads | env steps/s | updates/s | learner share of round | updates per env step | "
          "paper (RTX 4090) |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for arm in arms:
        for threads in thread_counts:
            r = measure(arm, threads, args)
            results.append(r)
            print(f"| {arm} | {threads} | {r['env_steps_per_s']:.1f} | {r['updates_per_s']:.2f} | "
                  f"{r['learner_share']:.0%} | {r['updates_per_step']:g} | ~{PAPER_ENV_STEPS_PER_S:g} env steps/s |",
                  flush=True)
    if args.json:
        atomic_write_text(args.json, json.dumps(results, indent=2))
    return 0
