"""``macronav train``: training of the navigation policy with discrete SAC (default), PPO or TD3 (``--algo``).

Every ``TrainConfig``, ``SACConfig``, ``PPOConfig`` and ``TD3Config`` field is an option (``--field-name``, help from the field's documentation);
what is left unset comes from the preset's schedule (``macronav.rl.trainer.SCHEDULES``) or the dataclass default.

Examples::

    macronav train --encoder none --maps procedural --out runs/rl-none --total-steps 100000
    macronav train --encoder ssl:checkpoints/encoder-small.pt --freeze-encoder --out runs/rl-ssl
    macronav train --algo ppo --encoder none --out runs/rl-none-ppo   # PPO (or --algo td3) on the same policy
    macronav train --out runs/rl-none --resume --total-steps 200000   # continue a run (its stored settings)
    macronav train ... --backend ray --workers 2                       # Ray actors instead of local processes
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from macronav.config_cli import add_dataclass_options, dataclass_values
from macronav.rl.ppo import PPOConfig
from macronav.rl.rollout import EnvSpec
from macronav.rl.sac import SACConfig
from macronav.rl.td3 import TD3Config
from macronav.rl.trainer import SCHEDULES, TrainConfig, Trainer

# Procedural validation maps when no validation episode list exists (never used for training or testing).
VALIDATION_SEED_BASE = 900_000

# Run-time knobs a resumed run may change; everything else comes from the stored run.
RESUMABLE = ("total_steps", "backend", "workers", "learner_threads", "eval_every", "checkpoint_every", "device")
# The SACConfig fields PPO reads (PPOConfig's docstring), the TrainConfig fields it ignores (TrainConfig.algo), and
# SAC's temperature, which TD3 has none of.
PPO_READS_SAC = ("gamma", "reward_scale", "grad_clip", "encoder_lr", "prior_kl")
PPO_IGNORES = ("learning_starts", "updates_per_step", "replay_capacity", "steps_per_round")
SAC_TEMPERATURE = ("alpha_lr", "init_alpha", "target_entropy_frac")


def _option(name: str) -> str:
    return "--" + name.replace("_", "-")


def refuse_unused_options(args: argparse.Namespace) -> None:
    """One ValueError naming the options set on the command line that the run would silently ignore: settings of
    another algorithm than ``--algo``'s, and, with ``--resume``, anything but the run-time knobs of ``RESUMABLE``
    (a resumed run keeps its stored settings)."""
    train, sac = dataclass_values(args, TrainConfig), dataclass_values(args, SACConfig)
    ppo, td3 = dataclass_values(args, PPOConfig), dataclass_values(args, TD3Config)
    lr = ["lr"] if args.lr is not None else []
    algo = train.get("algo", "sac")
    if args.resume:
        unused = [k for k in [*train, *sac, *ppo, *td3, *lr] if k not in RESUMABLE]
        why = "a resumed run keeps its stored settings and takes only " + ", ".join(map(_option, RESUMABLE))
    else:
        if algo == "ppo":
            unused = [k for k in sac if k not in PPO_READS_SAC] + [k for k in train if k in PPO_IGNORES] + lr + [*td3]
        elif algo == "td3":
            unused = [k for k in sac if k in SAC_TEMPERATURE] + [*ppo]
        else:
            unused = [*ppo, *td3]
        why = f"--algo {algo} has no such setting"
    if unused:
        raise ValueError(f"{', '.join(map(_option, unused))}: not used ({why})")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--maps", default="procedural",
                        help="'procedural' (generated maps, seeds >= 1e6), a dungeon-nav folder (its train/ split), "
                             "or 'toy' (the tiny test environment)")
    parser.add_argument("--out", required=True, help="run folder (checkpoints, logs)")
    parser.add_argument("--resume", action="store_true", help="continue the run in --out")
    parser.add_argument("--val-list", dest="val_list", default="auto",
                        help="validation episode list (JSON); 'auto' = benchmarks/episodes/procedural_val*.json; "
                             "'none' disables validation. With --resume, an explicit value replaces the run's "
                             "validation set (and resets its best result)")
    parser.add_argument("--no-progress", action="store_true", help="no tqdm bar")
    run = parser.add_argument_group("run (TrainConfig)")
    add_dataclass_options(run, TrainConfig, aliases={"total_steps": ["--steps"], "learner_threads": ["--threads"],
                                                    "val_episodes": ["--val-count"]})
    sac = parser.add_argument_group("SAC (SACConfig; learning rates and batch shape default per --preset; the discount, "
                                    "reward scale, gradient clip and encoder rate serve every --algo, the targets, "
                                    "rates and window shape TD3 too)")
    add_dataclass_options(sac, SACConfig)
    sac.add_argument("--lr", type=float, help="set actor, critic and temperature learning rates at once")
    add_dataclass_options(parser.add_argument_group("PPO (PPOConfig; --algo ppo)"), PPOConfig)
    add_dataclass_options(parser.add_argument_group("TD3 (TD3Config; --algo td3)"), TD3Config)


def _find_validation_list() -> Path | None:
    for root in (Path.cwd(), Path(__file__).resolve().parents[3]):
        folder = root / "benchmarks" / "episodes"
        if folder.is_dir():
            found = sorted(folder.glob("procedural_val*.json"))
            if found:
                return found[0]
    return None


def env_specs(args: argparse.Namespace, context_size: int, node_features: str) -> tuple[EnvSpec, EnvSpec | None]:
    """Training and validation environments for ``--maps`` / ``--val-list``."""
    if args.maps == "toy":
        from macronav.rl.toy_env import ToyNavConfig

        train = ToyNavConfig()
        count = max(1, args.val_episodes or 20)
        val = ToyNavConfig(episode_seeds=list(range(10_000, 10_000 + count)))
        return EnvSpec("toy", train.to_dict()), (None if args.val_list == "none" else EnvSpec("toy", val.to_dict()))
    from macronav.envs import NavConfig

    common = {"context_size": context_size, "node_features": node_features}
    if args.maps == "procedural":
        train = NavConfig(**common)
    else:
        folder = Path(args.maps)
        if (folder / "train").is_dir():
            train = NavConfig(map_source="dungeon", dungeon_root=str(folder), dungeon_split="train", **common)
        elif folder.is_dir() and folder.name in ("train", "test"):
            train = NavConfig(map_source="dungeon", dungeon_root=str(folder.parent), dungeon_split=folder.name, **common)
        else:
            raise ValueError(f"--maps: {folder} is neither 'procedural', 'toy' nor a dungeon-nav folder with train/")
        if train.dungeon_split == "test":
            raise ValueError("--maps: refusing to train on the dungeon-nav test split")
    if args.val_list == "none":
        return EnvSpec("nav", train.to_dict()), None
    path = _find_validation_list() if args.val_list == "auto" else Path(args.val_list)
    if path is None and args.val_list == "auto":
        # No shipped list: procedural maps with seeds VALIDATION_SEED_BASE + i (map seed = reset seed, offset 0),
        # disjoint from training maps (seeds >= 1_000_000).
        print(f"[train] no benchmarks/episodes/procedural_val*.json: validating on procedural seeds from "
              f"{VALIDATION_SEED_BASE}")
        val = train.replace(map_source="procedural", procedural_seed_offset=0)
        return EnvSpec("nav", train.to_dict()), EnvSpec("nav", val.to_dict())
    if path is None or not path.is_file():
        raise ValueError(f"--val-list: no such episode list {path}")
    val = train.replace(map_source="episodes", episodes=str(path.resolve()))
    return EnvSpec("nav", train.to_dict()), EnvSpec("nav", val.to_dict())


def _new_config(args: argparse.Namespace) -> TrainConfig:
    given = dataclass_values(args, TrainConfig)
    preset = given.get("preset", "small")
    if preset not in SCHEDULES:
        raise ValueError(f"--preset must be one of {sorted(SCHEDULES)}, got {preset!r}")
    sac_values = {**SCHEDULES[preset]["sac"], **dataclass_values(args, SACConfig)}
    if args.lr is not None:
        sac_values.update(actor_lr=args.lr, critic_lr=args.lr, alpha_lr=args.lr)
    sac = SACConfig(**sac_values)
    node_features = given.get("node_features", "paper")
    train_env, val_env = env_specs(args, SCHEDULES[preset]["context_size"], node_features)
    val_seeds = None
    count = given.get("val_episodes", 20)
    if val_env is not None and val_env.kind == "nav" and val_env.config.get("map_source") == "procedural":
        val_seeds = list(range(VALIDATION_SEED_BASE, VALIDATION_SEED_BASE + count))
    return TrainConfig(**given, env=train_env, val_env=val_env, val_seeds=val_seeds, sac=sac,
                       ppo=PPOConfig(**dataclass_values(args, PPOConfig)), td3=TD3Config(**dataclass_values(args, TD3Config)))


def _replacement_validation(args: argparse.Namespace):
    """With ``--resume --val-list X``: the new validation environment and seeds, else None."""
    if not args.resume or args.val_list == "auto":
        return None
    config_path = Path(args.out) / "config.json"
    if not config_path.exists():
        raise ValueError(f"--resume: no {config_path}")
    from macronav.maps.files import read_json_file  # noqa: PLC0415

    try:
        train_env = EnvSpec(**read_json_file(config_path, 16 << 20)["env"])
    except (ValueError, TypeError, KeyError) as err:
        raise ValueError(f"--resume: {config_path} is not a training run's config ({type(err).__name__}: "
                         f"{' '.join(str(err).split())[:200]})") from None
    if train_env.kind != "nav":
        raise ValueError("--val-list with --resume only applies to NavEnv runs")
    from macronav.envs import NavConfig

    if args.val_list == "none":
        return None, None
    path = Path(args.val_list)
    if not path.is_file():
        raise ValueError(f"--val-list: no such episode list {path}")
    val = NavConfig.from_dict(train_env.config).replace(map_source="episodes", episodes=str(path.resolve()))
    return EnvSpec("nav", val.to_dict()), None


def run(args: argparse.Namespace) -> int:
    refuse_unused_options(args)
    overrides = None
    if args.resume:
        # Settings come from the stored run; only the budget and run-time knobs come from the command line.
        given = {k: v for k, v in dataclass_values(args, TrainConfig).items() if k in RESUMABLE}
        config, overrides = TrainConfig(**given), set(given)
    else:
        config = _new_config(args)
    trainer = Trainer(config, args.out, resume=args.resume, progress=not args.no_progress,
                      new_validation=_replacement_validation(args), resume_overrides=overrides)
    summary = trainer.run()
    print(json.dumps({k: summary.get(k) for k in ("env_steps", "updates", "avg_env_steps_per_s", "avg_updates_per_s",
                                                 "train_sr", "best_validation")}, default=float))
    return 0
