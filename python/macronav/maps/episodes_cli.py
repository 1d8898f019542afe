"""``macronav episodes make``: deterministic episode lists by difficulty level (see macronav.maps.episodes)."""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

from macronav.maps.episodes import EpisodeConfig, level_counts, make_dungeon_episodes, make_procedural_episodes, write_episodes


def parse_params(items: list[str] | None) -> dict:
    """``["rooms=6", "loopiness=0.5"]`` -> ``{"rooms": 6, "loopiness": 0.5}``."""
    out = {}
    for item in items or []:
        name, sep, value = item.partition("=")
        if not sep or not name:
            raise ValueError(f"--param: expected NAME=VALUE, got {item!r}")
        try:
            out[name] = int(value)
        except ValueError:
            try:
                out[name] = float(value)
            except ValueError:
                raise ValueError(f"--param {name}: expected a number, got {value!r}") from None
    return out


def resolve_dungeon_dir(spec: str) -> tuple[Path, str]:
    """``dungeon:SPLIT`` or a folder of N.png maps -> (dataset root, split name)."""
    if spec.startswith("dungeon:"):
        from macronav.maps import dungeon_root  # noqa: PLC0415

        root = dungeon_root()
        if root is None:
            raise FileNotFoundError("dungeon-nav not found (set MACRONAV_DUNGEON_ROOT)")
        return root, spec.split(":", 1)[1]
    folder = Path(spec)
    if not folder.is_dir():
        raise FileNotFoundError(f"--maps: {spec} is not a folder")
    return folder.resolve().parent, folder.resolve().name


def _is_dataset_split(root: Path, split: str) -> bool:
    """True when ``root/split`` is the dungeon-nav data set's own train/ or test/ folder."""
    from macronav.maps import dungeon_root  # noqa: PLC0415

    dataset = dungeon_root()
    if dataset is None or split not in ("train", "test") or not (dataset / split).is_dir():
        return False
    try:
        return (Path(root) / split).samefile(dataset / split)
    except OSError:
        return False


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="action", required=True)
    mk = sub.add_parser("make", help="write a deterministic episode list")
    mk.add_argument("--maps", required=True,
                    help="'procedural', 'dungeon:SPLIT' (dungeon-nav via MACRONAV_DUNGEON_ROOT) or a folder of N.png maps")
    mk.add_argument("--n", type=int, default=200, help="episodes per level (default 200)")
    mk.add_argument("--seed", type=int, default=0, help="seed of the seeded pairs (procedural: first map seed)")
    mk.add_argument("--out", required=True, help="output JSON file")
    mk.add_argument("--width", type=int, default=640, help="procedural map width (cells)")
    mk.add_argument("--height", type=int, default=480, help="procedural map height (cells)")
    mk.add_argument("--style", default="dungeon", help="procedural map style")
    mk.add_argument("--param", action="append", help="procedural generate_map parameter NAME=VALUE (repeatable)")
    mk.add_argument("--pairs-per-map", type=int, default=1, help="seeded pairs per procedural map")
    mk.add_argument("--min-geodesic", type=float, default=20.0, help="shortest seeded episode (m)")


def run(args: argparse.Namespace) -> int:
    if args.n <= 0:
        raise ValueError(f"--n: must be positive, got {args.n}")
    if not 0 <= args.min_geodesic < float("inf"):  # also NaN
        raise ValueError(f"--min-geodesic: must be a finite number >= 0, got {args.min_geodesic}")
    command = "macronav episodes " + " ".join(shlex.quote(a) for a in _argv_of(args))
    cfg = EpisodeConfig(per_level=args.n, seed=args.seed, width=args.width, height=args.height, style=args.style,
                        params=parse_params(args.param), pairs_per_map=args.pairs_per_map,
                        min_geodesic_m=args.min_geodesic)
    if args.maps == "procedural":
        if args.seed >= 1_000_000:
            raise ValueError("--seed: procedural seeds >= 1,000,000 are reserved for training")
        episodes = make_procedural_episodes(cfg)
        if episodes and episodes[-1].map["seed"] >= 1_000_000:
            print("warning: the list reached map seeds of the training range", file=sys.stderr)
        source = "procedural"
    else:
        root, split = resolve_dungeon_dir(args.maps)
        # Any folder of maps: episodes name each map file by path (relative to the list) and sha256, so the list
        # evaluates from anywhere and notices a changed or missing file. The dungeon-nav data set itself
        # (dungeon:SPLIT, or its split folder by path, as the shipped list was made) keeps split/index references,
        # found through MACRONAV_DUNGEON_ROOT, so the shipped list still regenerates byte for byte.
        list_dir = None if _is_dataset_split(root, split) else Path(args.out).resolve().parent
        episodes = make_dungeon_episodes(root, split, cfg, list_dir=list_dir)
        source = "dungeon"
    write_episodes(args.out, episodes, command, cfg, source)
    counts = level_counts(episodes)
    print(f"wrote {len(episodes)} episodes to {args.out}: " + ", ".join(f"{k} {v}" for k, v in counts.items()))
    return 0


def _argv_of(args: argparse.Namespace) -> list[str]:
    """The make arguments that determine the list, in a canonical order (the stored command)."""
    out = ["--maps", args.maps, "--n", str(args.n), "--seed", str(args.seed)]
    if args.maps == "procedural":
        out += ["--width", str(args.width), "--height", str(args.height), "--style", args.style,
                "--pairs-per-map", str(args.pairs_per_map)]
        for p in args.param or []:
            out += ["--param", p]
    if args.min_geodesic != 20.0:
        out += ["--min-geodesic", repr(args.min_geodesic)]
    out += ["--out", args.out]
    return ["make", *out]
