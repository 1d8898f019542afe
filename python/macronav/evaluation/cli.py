"""``macronav eval``: SR and SPL per level of a policy on an episode list.

    macronav eval --policy optimistic --episodes benchmarks/episodes/procedural_test.json --workers 2 --out out/eval
    macronav eval --policy checkpoint:checkpoints/small-ssl.pt --episodes benchmarks/episodes/dungeon_test.json
    macronav eval --policy checkpoint:checkpoints/small-ssl.pt --episodes ... --blank-map   # the map all unknown

Writes ``summary.json`` ({"easy": {"sr", "spl", "n"}, ..., "all": ...}), ``summary.md``, ``episodes.csv``,
``trajectories/*.png`` for a subset and one GIF into ``--out``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from macronav import seeds
from macronav.envs.config import TRAINING_SEED_OFFSET, NavConfig
from macronav.evaluation.metrics import markdown_table, spread_indices, summarize
from macronav.evaluation.runner import EvalOptions, default_workers, evaluate


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--policy", required=True, help="greedy|optimistic|frontier|random|oracle or checkpoint:PATH")
    parser.add_argument("--episodes", required=True, help="episode list JSON (macronav episodes make); or "
                        "dungeon:SPLIT for every map of a dungeon-nav split with its marked start and goal; or "
                        "procedural:N[:OFFSET] for N seeded procedural episodes (map seeds OFFSET + i, default "
                        "500000; training uses >= 1000000)")
    parser.add_argument("--workers", type=int, default=default_workers(), help="parallel processes")
    parser.add_argument("--out", type=Path, default=None, help="output folder (default out/eval/<policy>-<list>)")
    parser.add_argument("--limit", type=int, default=None, help="only the first N episodes")
    parser.add_argument("--spread", type=int, default=None, metavar="N",
                        help="only N episodes spread evenly over the list, the ones `macronav diagnose --limit N` runs")
    parser.add_argument("--pngs", type=int, default=6, help="save trajectory PNGs of this many episodes (spread out)")
    parser.add_argument("--gif", type=int, default=0, help="episode index recorded as a GIF (-1: none)")
    parser.add_argument("--seed", type=int, default=0, help="base reset seed (episode i uses seed + i)")
    parser.add_argument("--dungeon-root", default=None, help="dungeon-nav folder (default: macronav.maps.dungeon_root())")
    parser.add_argument("--config", type=Path, default=None, help="JSON of NavConfig fields to override")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    parser.add_argument("--blank-map", action="store_true",
                        help="checkpoint policies: the context map all unknown at every decision (what the map is "
                             "worth, paired with a normal run by `python -m macronav.evaluation.report --paired`)")


def _episode_source(args: argparse.Namespace, overrides: dict) -> tuple[NavConfig, int, str]:
    """(NavConfig, number of episodes, list name) for ``--episodes``; ValueError for a bad one."""
    if args.episodes.startswith("procedural:"):
        # procedural:N[:OFFSET] -> N seeded procedural episodes, map seeds OFFSET + i (default seeds.EVALUATION)
        parts = args.episodes.split(":")
        try:
            if len(parts) not in (2, 3):
                raise ValueError
            count = int(parts[1])
            offset = int(parts[2]) if len(parts) > 2 else seeds.EVALUATION.start
        except ValueError:
            raise ValueError(f"--episodes: expected procedural:N or procedural:N:OFFSET with integers, got "
                             f"{args.episodes!r}") from None
        if count < 1:
            raise ValueError(f"--episodes: the episode count must be at least 1, got {count}")
        if offset < 0:
            raise ValueError(f"--episodes: the seed offset must be >= 0, got {offset}")
        if offset < 0 or offset + count > TRAINING_SEED_OFFSET:
            raise ValueError(f"--episodes: procedural seeds {offset}..{offset + count - 1} reach the training range "
                             f"(>= {TRAINING_SEED_OFFSET})")
        overrides.update(map_source="procedural", procedural_seed_offset=offset)
        return NavConfig(**overrides), count, f"procedural_{count}_from_{offset}"
    if args.episodes.startswith("dungeon:"):
        split = args.episodes.split(":", 1)[1]
        overrides.update(map_source="dungeon", dungeon_split=split)
        nav = NavConfig(**overrides)
        from macronav.envs.sources import DungeonSource  # noqa: PLC0415

        return nav, len(DungeonSource(nav).files), f"dungeon_{split}"
    path = Path(args.episodes)
    overrides.update(map_source="episodes", episodes=str(path))
    nav = NavConfig(**overrides)
    from macronav.maps.episodes import load_episodes  # noqa: PLC0415

    episodes = load_episodes(path)
    overlapping = [ep.id for ep in episodes if ep.map.get("kind") == "procedural"
                   and int(ep.map.get("seed", 0)) >= TRAINING_SEED_OFFSET]
    if overlapping:
        raise ValueError(f"{path}: {len(overlapping)} episodes (e.g. {overlapping[0]}) use procedural seeds >= "
                         f"{TRAINING_SEED_OFFSET}, the training range; evaluation maps must not overlap training maps")
    return nav, len(episodes), path.stem


def _read_config(path: Path | None) -> dict:
    """``--config``: a JSON object of NavConfig fields; ValueError naming the file otherwise."""
    if path is None:
        return {}
    if not path.is_file():
        raise FileNotFoundError(f"--config: {path}: no such file" if not path.exists() else
                                f"--config: {path}: not a regular file")
    try:
        overrides = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise ValueError(f"--config: {path}: not valid JSON ({type(exc).__name__}: {exc})") from None
    if not isinstance(overrides, dict):
        raise ValueError(f"--config: {path}: expected a JSON object of NavConfig fields, got {type(overrides).__name__}")
    from dataclasses import fields  # noqa: PLC0415

    unknown = sorted(set(overrides) - {f.name for f in fields(NavConfig)})
    if unknown:
        raise ValueError(f"--config: {path}: unknown NavConfig fields {unknown}")
    return overrides


def run(args: argparse.Namespace) -> int:
    overrides = _read_config(args.config)
    if args.dungeon_root:
        overrides["dungeon_root"] = args.dungeon_root
    nav, n, list_name = _episode_source(args, overrides)
    if args.limit is not None and args.spread is not None:
        raise ValueError("--limit and --spread: give one of them")
    for name in ("limit", "spread"):
        if getattr(args, name) is not None and getattr(args, name) < 0:
            raise ValueError(f"--{name} must be >= 0, got {getattr(args, name)}")
    if args.spread is not None:
        indices = spread_indices(n, args.spread)
    else:
        indices = list(range(n if args.limit is None else min(n, args.limit)))
    if not indices:
        raise ValueError("no episodes to evaluate (empty list, --limit 0 or --spread 0)")
    n = len(indices)
    step = max(1, n // max(args.pngs, 1))
    pngs = set(indices[::step][: args.pngs]) if args.pngs > 0 else set()
    policy_tag = args.policy.replace("checkpoint:", "ckpt-").replace("/", "_") + ("-blank" if args.blank_map else "")
    out = args.out or Path("out") / "eval" / f"{policy_tag}-{list_name}"
    options = EvalOptions(
        policy=args.policy,
        nav_config=nav,
        episode_indices=indices,
        workers=max(1, args.workers),
        out_dir=out,
        png_indices=pngs,
        gif_index=args.gif if args.gif in set(indices) else None,
        base_seed=args.seed,
        progress=not args.no_progress,
        title=f"{args.policy}{' (map blanked)' if args.blank_map else ''} on {list_name}",
        blank_map=args.blank_map,
    )
    results = evaluate(options)
    print(markdown_table(summarize(results), options.title))
    print(f"wrote {out}/summary.json, summary.md, episodes.csv, trajectories/")
    return 0
