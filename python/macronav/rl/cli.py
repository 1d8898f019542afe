"""``macronav train``: discrete SAC training of the navigation policy.

Examples::

    macronav train --preset small --encoder none --maps procedural --out runs/rl-none --steps 20000
    macronav train --preset small --encoder ssl:runs/ssl-small/encoder.pt --maps procedural --out runs/rl-ssl
    macronav train --out runs/rl-none --resume --steps 50000          # continue a run (its stored settings)
    macronav train ... --backend ray --workers 2                       # Ray actors instead of local processes
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from macronav import seeds
from macronav.rl.sac import SACConfig
from macronav.rl.rollout import EnvSpec
from macronav.rl.trainer import TrainConfig, Trainer

# Per-preset defaults of the training schedule; command-line flags override them.
# Procedural validation maps when no validation episode list exists (never used for training or testing).
VALIDATION_SEED_BASE = seeds.VALIDATION.start  # the seed table: macronav/seeds.py

PRESET_DEFAULTS = {
    # Sized for 2 shared CPU cores: one update (5 trunk passes over 8 x 11 observations) takes ~0.3-1 s there.
    "small": dict(batch_size=8, seq_len=8, burn_in=2, lr=3e-4, encoder_lr=1e-4, replay_capacity=10_000,
                  learning_starts=1_000, updates_per_step=0.125, context_size=64),
    "paper": dict(batch_size=48, seq_len=8, burn_in=8, lr=1e-5, encoder_lr=1e-5, replay_capacity=10_000,
                  learning_starts=2_000, updates_per_step=0.5, context_size=224),
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--preset", choices=sorted(PRESET_DEFAULTS), default="small", help="network and schedule sizes")
    parser.add_argument("--encoder", default="none",
                        help="none | ssl:PATH | vit-scratch | resnet18[:IMAGENET.pth] | resnet34[:PATH] | file:PATH")
    parser.add_argument("--freeze-encoder", action="store_true", help="keep the context encoder's weights fixed")
    parser.add_argument("--no-cache-tokens", action="store_true",
                        help="with --freeze-encoder, store context maps (not encoder tokens) in the replay buffer")
    parser.add_argument("--maps", default="procedural",
                        help="'procedural' (generated maps, seeds >= 1e6), a dungeon-nav folder (its train/ split), "
                             "or 'toy' (the tiny test environment)")
    parser.add_argument("--out", required=True, help="run folder (checkpoints, logs)")
    parser.add_argument("--steps", type=int, default=20_000, help="total environment steps")
    parser.add_argument("--resume", action="store_true", help="continue the run in --out")
    parser.add_argument("--backend", choices=("local", "inline", "ray"), default="local")
    parser.add_argument("--workers", type=int, default=1, help="rollout workers (0 = collect in the learner process)")
    parser.add_argument("--steps-per-round", type=int, default=32, help="env steps per worker between weight syncs")
    parser.add_argument("--val-episodes", default="auto",
                        help="validation episode list (JSON); 'auto' = benchmarks/episodes/procedural_val*.json; "
                             "'none' disables validation. With --resume, an explicit value replaces the run's "
                             "validation set (and resets its best result)")
    parser.add_argument("--val-count", type=int, default=20, help="validation episodes per evaluation")
    parser.add_argument("--eval-every", type=int, default=2_000, help="env steps between greedy validations")
    parser.add_argument("--checkpoint-every", type=int, default=1_000, help="env steps between checkpoints")
    parser.add_argument("--no-save-replay", action="store_true", help="do not store replay.npz with checkpoints")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=1, help="torch threads of the learner")
    sac = parser.add_argument_group("SAC (defaults depend on --preset)")
    sac.add_argument("--batch-size", type=int)
    sac.add_argument("--seq-len", type=int)
    sac.add_argument("--burn-in", type=int)
    sac.add_argument("--lr", type=float, help="actor, critic and temperature learning rate")
    sac.add_argument("--encoder-lr", type=float)
    sac.add_argument("--gamma", type=float, default=0.99)
    sac.add_argument("--tau", type=float, default=0.005)
    sac.add_argument("--init-alpha", type=float, default=0.2)
    sac.add_argument("--target-entropy-frac", type=float, default=0.3,
                     help="target entropy as a fraction of log |valid actions|")
    sac.add_argument("--grad-clip", type=float, default=5.0)
    sac.add_argument("--replay-capacity", type=int)
    sac.add_argument("--learning-starts", type=int)
    sac.add_argument("--updates-per-step", type=float)
    parser.add_argument("--no-progress", action="store_true", help="no tqdm bar")


def _pick(args: argparse.Namespace, name: str, defaults: dict) -> object:
    value = getattr(args, name)
    return defaults[name] if value is None else value


def _find_validation_list() -> Path | None:
    for root in (Path.cwd(), Path(__file__).resolve().parents[3]):
        folder = root / "benchmarks" / "episodes"
        if folder.is_dir():
            found = sorted(folder.glob("procedural_val*.json"))
            if found:
                return found[0]
    return None


def env_specs(args: argparse.Namespace, context_size: int) -> tuple[EnvSpec, EnvSpec | None]:
    """Training and validation environments for ``--maps`` / ``--val-episodes``."""
    if args.maps == "toy":
        from macronav.rl.toy_env import ToyNavConfig

        train = ToyNavConfig()
        val = ToyNavConfig(episode_seeds=list(range(10_000, 10_000 + max(1, args.val_count))))
        return EnvSpec("toy", train.to_dict()), (None if args.val_episodes == "none" else EnvSpec("toy", val.to_dict()))
    from macronav.envs import NavConfig

    if args.maps == "procedural":
        train = NavConfig(context_size=context_size)
    else:
        folder = Path(args.maps)
        if (folder / "train").is_dir():
            train = NavConfig(map_source="dungeon", dungeon_root=str(folder), dungeon_split="train",
                              context_size=context_size)
        elif folder.is_dir() and folder.name in ("train", "test"):
            train = NavConfig(map_source="dungeon", dungeon_root=str(folder.parent), dungeon_split=folder.name,
                              context_size=context_size)
        else:
            raise SystemExit(f"--maps: {folder} is neither 'procedural', 'toy' nor a dungeon-nav folder with train/")
        if train.dungeon_split == "test":
            raise SystemExit("--maps: refusing to train on the dungeon-nav test split")
    if args.val_episodes == "none":
        return EnvSpec("nav", train.to_dict()), None
    path = _find_validation_list() if args.val_episodes == "auto" else Path(args.val_episodes)
    if path is None and args.val_episodes == "auto":
        # No shipped list yet: procedural maps with seeds VALIDATION_SEED_BASE + i (map seed = reset seed, offset 0),
        # disjoint from training maps (seeds >= 1_000_000).
        print(f"[train] no benchmarks/episodes/procedural_val*.json: validating on procedural seeds "
              f"{VALIDATION_SEED_BASE}..{VALIDATION_SEED_BASE + args.val_count - 1}")
        val = train.replace(map_source="procedural", procedural_seed_offset=0)
        return EnvSpec("nav", train.to_dict()), EnvSpec("nav", val.to_dict())
    if path is None or not path.is_file():
        raise SystemExit(f"--val-episodes: no such episode list {path}")
    val = train.replace(map_source="episodes", episodes=str(path.resolve()))
    return EnvSpec("nav", train.to_dict()), EnvSpec("nav", val.to_dict())


def run(args: argparse.Namespace) -> int:
    defaults = PRESET_DEFAULTS[args.preset]
    if args.resume:
        # Settings come from the stored run; only budget and run-time knobs are taken from the command line.
        config = TrainConfig(total_steps=args.steps, backend=args.backend, workers=args.workers,
                             learner_threads=args.threads, eval_every=args.eval_every,
                             checkpoint_every=args.checkpoint_every)
    else:
        lr = _pick(args, "lr", defaults)
        sac = SACConfig(
            gamma=args.gamma, tau=args.tau, actor_lr=lr, critic_lr=lr, alpha_lr=lr,
            encoder_lr=_pick(args, "encoder_lr", defaults), init_alpha=args.init_alpha,
            target_entropy_frac=args.target_entropy_frac, grad_clip=args.grad_clip,
            batch_size=_pick(args, "batch_size", defaults), seq_len=_pick(args, "seq_len", defaults),
            burn_in=_pick(args, "burn_in", defaults),
        )
        train_env, val_env = env_specs(args, defaults["context_size"])
        val_seeds = None
        if val_env is not None and val_env.kind == "nav" and val_env.config.get("map_source") == "procedural":
            val_seeds = list(range(VALIDATION_SEED_BASE, VALIDATION_SEED_BASE + args.val_count))
        config = TrainConfig(
            preset=args.preset, encoder=args.encoder, freeze_encoder=args.freeze_encoder, env=train_env,
            val_env=val_env, val_episodes=args.val_count, val_seeds=val_seeds, total_steps=args.steps, backend=args.backend,
            workers=args.workers, steps_per_round=args.steps_per_round,
            learning_starts=_pick(args, "learning_starts", defaults),
            updates_per_step=_pick(args, "updates_per_step", defaults),
            replay_capacity=_pick(args, "replay_capacity", defaults), eval_every=args.eval_every,
            checkpoint_every=args.checkpoint_every, save_replay=not args.no_save_replay,
            learner_threads=args.threads, seed=args.seed, sac=sac,
            cache_tokens=bool(args.freeze_encoder and args.encoder != "none" and not args.no_cache_tokens),
        )
    new_validation = None
    if args.resume and args.val_episodes != "auto":
        stored = json.loads((Path(args.out) / "config.json").read_text())
        train_env = EnvSpec(**stored["env"])
        if train_env.kind != "nav":
            raise SystemExit("--val-episodes with --resume only applies to NavEnv runs")
        from macronav.envs import NavConfig

        train = NavConfig.from_dict(train_env.config)
        if args.val_episodes == "none":
            new_validation = (None, None)
        else:
            path = Path(args.val_episodes)
            if not path.is_file():
                raise SystemExit(f"--val-episodes: no such episode list {path}")
            val = train.replace(map_source="episodes", episodes=str(path.resolve()))
            new_validation = (EnvSpec("nav", val.to_dict()), None)
    trainer = Trainer(config, args.out, resume=args.resume, progress=not args.no_progress,
                      new_validation=new_validation)
    summary = trainer.run()
    print(json.dumps({k: summary.get(k) for k in ("env_steps", "updates", "avg_env_steps_per_s", "avg_updates_per_s",
                                                 "train_sr", "best_validation")}, default=float))
    return 0
