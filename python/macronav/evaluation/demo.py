"""``macronav demo``: the main job on built-in defaults.

Runs the best available policy (the shipped checkpoint ``checkpoints/small-ssl.pt`` when it exists and loads,
otherwise the ``optimistic`` planner) on seeded procedural maps, which need no data files; prints SR and SPL and
writes trajectory PNGs and a GIF into ``--out`` (default ``out/demo``). The classical ``optimistic`` planner runs on
the same maps as a reference line (``--compare none`` skips it), so the learned policy's figure is never read alone.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace
from pathlib import Path

from macronav.envs.config import NavConfig
from macronav.evaluation.metrics import markdown_table, summarize
from macronav.evaluation.runner import EvalOptions, evaluate

# Demo maps use seeds 900_000 + i: below the training range (>= 1_000_000) and apart from the shipped test lists.
DEMO_SEED_OFFSET = 900_000
DEFAULT_CHECKPOINT = Path("checkpoints") / "small-ssl.pt"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--episodes", type=int, default=12, help="number of procedural episodes")
    parser.add_argument("--workers", type=int, default=2, help="parallel processes")
    parser.add_argument("--out", type=Path, default=Path("out") / "demo", help="output folder")
    parser.add_argument("--policy", default="auto", help="auto (checkpoint if it loads, else optimistic), a baseline "
                        "name, or checkpoint:PATH")
    parser.add_argument("--map-size", default="640x480", help="procedural map size WxH in cells (0.2 m each)")
    parser.add_argument("--seed", type=int, default=0, help="first demo episode (map seed 900000 + seed + i)")
    parser.add_argument("--compare", default="optimistic",
                        help="policy run on the same maps as a reference (no images); 'none' to skip")


def find_checkpoint() -> Path | None:
    """``checkpoints/small-ssl.pt`` next to the working directory or the source checkout, if present."""
    here = Path(__file__).resolve()
    for base in (Path.cwd(), *here.parents):
        path = base / DEFAULT_CHECKPOINT
        if path.is_file():
            return path
    return None


def best_policy() -> tuple[str, str]:
    """(policy spec, why) for the best policy that actually loads here."""
    ckpt = find_checkpoint()
    if ckpt is None:
        return "optimistic", "no trained checkpoint found (checkpoints/small-ssl.pt)"
    try:
        from macronav.rl.agent import load_policy  # noqa: PLC0415

        load_policy(str(ckpt))
    except Exception as exc:  # a broken or incompatible checkpoint must not break the demo
        return "optimistic", f"checkpoint {ckpt} did not load ({type(exc).__name__}: {exc})"
    return f"checkpoint:{ckpt}", f"trained checkpoint {ckpt}"


def run(args: argparse.Namespace) -> int:
    try:
        width, height = (int(v) for v in args.map_size.lower().split("x"))
    except ValueError:
        raise SystemExit(f"--map-size must look like 320x240, got {args.map_size!r}") from None
    if args.policy == "auto":
        policy, why = best_policy()
    else:
        policy, why = args.policy, "chosen with --policy"
    print(f"policy: {policy} ({why})")
    nav = NavConfig(map_width=width, map_height=height, procedural_seed_offset=DEMO_SEED_OFFSET)
    indices = [args.seed + i for i in range(args.episodes)]
    options = EvalOptions(
        policy=policy,
        nav_config=nav,
        episode_indices=indices,
        workers=max(1, args.workers),
        out_dir=args.out,
        png_indices=set(indices),
        gif_index=indices[0] if indices else None,
        base_seed=0,
        title=f"demo: {policy} on {len(indices)} procedural {width}x{height} maps",
    )
    start = time.perf_counter()
    results = evaluate(options)
    summary = summarize(results)
    print(markdown_table(summary, options.title, skip_empty=True))
    print(f"SR {100 * summary['all']['sr']:.1f}%  SPL {100 * summary['all']['spl']:.1f}%  "
          f"({len(results)} episodes, {time.perf_counter() - start:.1f} s)")
    print(f"wrote {args.out}/trajectories/*.png, {args.out}/episode_{indices[0]:04d}.gif, summary.json, episodes.csv")
    if args.compare not in ("none", "", policy):
        start = time.perf_counter()
        reference = summarize(evaluate(replace(options, policy=args.compare, out_dir=None, png_indices=set(),
                                               gif_index=None, progress=False,
                                               title=f"reference: {args.compare}")))
        print(f"reference on the same maps, {args.compare}: SR {100 * reference['all']['sr']:.1f}%  "
              f"SPL {100 * reference['all']['spl']:.1f}%  ({time.perf_counter() - start:.1f} s)")
    return 0
