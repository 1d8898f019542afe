"""``macronav demo``: the main job on built-in defaults.

Runs the installed package's own trained policy (``macronav/checkpoints/small-ssl.pt``, shipped inside the package;
never a file from the current directory) or the policy named by ``--policy``, on seeded procedural maps, which need no data files; prints SR and SPL and
writes trajectory PNGs and a GIF into ``--out`` (default ``out/demo``). The classical ``optimistic`` planner runs on
the same maps as a reference line (``--compare none`` skips it), so the learned policy's figure is never read alone.
When the package's checkpoint is missing or does not load, the demo says so loudly (stderr) and runs ``optimistic``.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

from macronav import seeds
from macronav.envs.config import NavConfig
from macronav.evaluation.metrics import markdown_table, summarize
from macronav.evaluation.runner import EvalOptions, evaluate

# Demo maps use seeds DEMO_SEED_OFFSET + i, a range of their own (macronav/seeds.py): not training, validation or
# test maps.
DEMO_SEED_OFFSET = seeds.DEMO.start
DEFAULT_CHECKPOINT = Path("checkpoints") / "small-ssl.pt"  # inside the installed package


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--episodes", type=int, default=12, help="number of procedural episodes")
    parser.add_argument("--workers", type=int, default=2, help="parallel processes")
    parser.add_argument("--out", type=Path, default=Path("out") / "demo", help="output folder")
    parser.add_argument("--policy", default="auto", help="auto (the package's own macronav/checkpoints/small-ssl.pt; "
                        "optimistic, with a warning, if it does not load), a baseline name, or checkpoint:PATH")
    parser.add_argument("--map-size", default="640x480", help="procedural map size WxH in cells (0.2 m each)")
    parser.add_argument("--seed", type=int, default=0, help=f"first demo episode (map seed {DEMO_SEED_OFFSET} + seed + i)")
    parser.add_argument("--compare", default="optimistic",
                        help="policy run on the same maps as a reference (no images); 'none' to skip")


def find_checkpoint() -> Path | None:
    """The package's own checkpoint: ``<package>/checkpoints/small-ssl.pt`` (installed), else, when running from a
    source checkout (``python/macronav`` beside ``pyproject.toml``), that checkout's ``checkpoints/small-ssl.pt``.
    Never a file found through the current directory."""
    package = Path(__file__).resolve().parents[1]
    installed = package / DEFAULT_CHECKPOINT
    if installed.is_file():
        return installed
    checkout = package.parents[1]
    if package.parent.name == "python" and (checkout / "pyproject.toml").is_file():
        path = checkout / DEFAULT_CHECKPOINT
        if path.is_file():
            return path
    return None


def best_policy() -> tuple[str, str]:
    """(policy spec, why) for ``--policy auto``: the package's checkpoint, or ``optimistic`` with a warning on
    stderr when it is missing or does not load."""
    ckpt = find_checkpoint()
    if ckpt is None:
        _warn(f"the package's trained checkpoint ({DEFAULT_CHECKPOINT}) is not installed")
        return "optimistic", "FALLBACK: no trained checkpoint in the package"
    try:
        from macronav.rl.agent import load_policy  # noqa: PLC0415

        load_policy(str(ckpt))
    except Exception as exc:  # a broken or incompatible checkpoint must not break the demo, but must be seen
        _warn(f"the package's checkpoint {ckpt} did not load ({type(exc).__name__}: {exc})")
        return "optimistic", f"FALLBACK: checkpoint {ckpt} did not load"
    return f"checkpoint:{ckpt}", f"the package's trained checkpoint {ckpt}"


def _warn(problem: str) -> None:
    print(f"macronav demo: WARNING: {problem}; running the classical 'optimistic' planner instead. "
          "Pass --policy checkpoint:PATH to choose a trained policy.", file=sys.stderr)


def run(args: argparse.Namespace) -> int:
    try:
        width, height = (int(v) for v in args.map_size.lower().split("x"))
    except ValueError:
        raise ValueError(f"--map-size must look like 320x240, got {args.map_size!r}") from None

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
