"""Greedy validation of *untrained* policies with the classical prior in the actor (``--prior-weight``): where RL
starts from. Uses a committed run's settings (default: the graph-only seed 0 of the final recipe).

    python benchmarks/learning/prior_start.py --weights 0 10 30 [--kind progress|optimistic]
        [--config results/learning/rl-none-extended-s0/config.json]

Prints SR / SPL on the run's validation episodes (``procedural_val.json``, 20 episodes) per weight.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import torch

from macronav.models.policy import PRIOR_KINDS
from macronav.rl.trainer import TrainConfig, build_policy, greedy_validation, probe_env


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--weights", type=float, nargs="+", default=[0.0, 10.0])
    parser.add_argument("--config", type=Path, default=Path("results/learning/rl-none-extended-s0/config.json"))
    parser.add_argument("--kind", choices=PRIOR_KINDS, default="progress",
                        help="the prior's score (TrainConfig.prior_kind)")
    parser.add_argument("--episodes", type=int, default=20, help="validation episodes, spread over the list")
    parser.add_argument("--val-list", type=Path, default=Path("benchmarks/episodes/procedural_val.json"),
                        help="the validation episode list (replaces the run's stored absolute path)")
    parser.add_argument("--seed", type=int, default=0, help="torch seed of the untrained weights")
    args = parser.parse_args(argv)
    for name, path in (("--config", args.config), ("--val-list", args.val_list)):
        if not path.is_file():
            parser.error(f"{name} {path}: not a file")
    if args.episodes < 1:
        parser.error(f"--episodes must be >= 1, got {args.episodes}")
    torch.set_num_threads(1)
    data = json.loads(args.config.read_text())
    data["env"]["config"]["node_features"] = data["val_env"]["config"]["node_features"] = "extended"
    data["val_env"]["config"]["episodes"] = str(args.val_list.resolve())
    for weight in args.weights:
        try:
            config = TrainConfig.from_dict({**data, "node_features": "extended", "prior_weight": weight,
                                          "prior_kind": args.kind})
        except ValueError as exc:
            parser.error(f"--weights {weight}: {exc}")
        torch.manual_seed(args.seed)
        policy = build_policy(config, probe_env(config.env))
        start = time.perf_counter()
        result = greedy_validation(policy, config.val_env, args.episodes)
        print(f"prior {args.kind} weight {weight:g}: SR {result['sr']:.3f} SPL {result['spl']:.3f} mean steps {result['steps']:.1f} "
              f"({result['episodes']} episodes, {time.perf_counter() - start:.0f} s)", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
