"""Combine several ``macronav eval`` output folders into one markdown table (policies x levels, SR / SPL in %).

    python -m macronav.evaluation.report out/eval/*-dungeon_test > table.md
    python -m macronav.evaluation.report out/eval/*-dungeon_split --levels-from benchmarks/episodes/dungeon_test.json

The table is recomputed from each folder's ``episodes.csv``. ``--levels-from LIST`` takes each episode's level from
an episode list, matched by episode id (episodes it does not list keep their own level).

    python -m macronav.evaluation.report out/eval/A out/eval/B --paired

``--paired`` adds, for each folder after the first, the SR and SPL difference to the first folder on the episodes
both ran, with a 95 % paired-bootstrap interval (episodes resampled together, so map difficulty cancels).
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

from macronav.evaluation.metrics import LEVELS, EpisodeResult, summarize


def read_results(folder: Path, levels: dict[str, str] | None = None) -> list[EpisodeResult]:
    """The per-episode results of one ``macronav eval`` folder, optionally relabelled by episode id.

    FileNotFoundError without ``episodes.csv``; ValueError naming it when a row is malformed."""
    path = Path(folder) / "episodes.csv"
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file (not a macronav eval --out folder)")
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    try:
        return [
            EpisodeResult(
                episode_id=r["episode_id"],
                level=(levels or {}).get(r["episode_id"], r["level"] or None),
                success=r["success"] == "1",
                path_length=float(r["path_length_m"]),
                optimal_length=float(r["optimal_length_m"]),
                steps=int(r["steps"]),
            )
            for r in rows
        ]
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"{path}: not an episodes.csv written by macronav eval ({type(exc).__name__}: {exc})") from None


def _cell(row: dict) -> str:
    if not row or row.get("n", 0) == 0:
        return "–"
    return f"{100 * row['sr']:.1f} / {100 * row['spl']:.1f}"


def combined_table(folders: list[Path], labels: list[str] | None = None, levels: dict[str, str] | None = None) -> str:
    """One row per folder: ``SR / SPL`` per level and overall, and the mean number of steps."""
    labels = labels or [f.name for f in folders]
    results = [read_results(f, levels) for f in folders]
    summaries = [summarize(r) for r in results]
    counts = " / ".join(f"{name} {summaries[0][name]['n']}" for name in (*LEVELS, "all")) if summaries else ""
    lines = [f"SR / SPL in % (episodes: {counts})", "",
             "| policy | " + " | ".join((*LEVELS, "all")) + " | mean steps |",
             "|---|" + "---:|" * (len(LEVELS) + 2)]
    for label, result, summary in zip(labels, results, summaries):
        mean_steps = f"{sum(r.steps for r in result) / len(result):.1f}" if result else "–"
        cells = [_cell(summary.get(name, {})) for name in (*LEVELS, "all")]
        lines.append(f"| {label} | " + " | ".join(cells) + f" | {mean_steps} |")
    return "\n".join(lines)


def paired_difference(
    a: list[EpisodeResult], b: list[EpisodeResult], samples: int = 10_000, seed: int = 0
) -> dict[str, dict[str, float]]:
    """SR and SPL of ``a`` minus ``b`` over the episode ids both contain, in %, with a 95 % paired-bootstrap interval.

    Returns ``{"sr": {"diff", "lo", "hi"}, "spl": {...}, "n": n}``. Raises ``ValueError`` without common episodes.
    """
    import numpy as np  # noqa: PLC0415

    by_id = {r.episode_id: r for r in b}
    pairs = [(r, by_id[r.episode_id]) for r in a if r.episode_id in by_id]
    if not pairs:
        raise ValueError("the two result sets share no episode id")
    rng = np.random.default_rng(seed)
    picks = rng.integers(0, len(pairs), size=(samples, len(pairs)))
    out: dict[str, dict[str, float]] = {}
    for key, value in (("sr", lambda r: float(r.success)), ("spl", lambda r: r.spl)):
        delta = np.array([value(x) - value(y) for x, y in pairs]) * 100.0
        boot = delta[picks].mean(axis=1)
        out[key] = {"diff": float(delta.mean()), "lo": float(np.percentile(boot, 2.5)),
                    "hi": float(np.percentile(boot, 97.5))}
    out["n"] = len(pairs)
    return out


def paired_lines(folders: list[Path], labels: list[str], levels: dict[str, str] | None = None) -> str:
    """Markdown lines: each folder after the first against the first (see :func:`paired_difference`)."""
    base = read_results(folders[0], levels)
    lines = ["", f"Paired differences to {labels[0]} (95 % bootstrap interval, percentage points):", ""]
    for folder, label in zip(folders[1:], labels[1:]):
        d = paired_difference(read_results(folder, levels), base)
        lines.append(f"- {label} - {labels[0]} (n = {d['n']}): SR {d['sr']['diff']:+.1f} "
                     f"[{d['sr']['lo']:+.1f}, {d['sr']['hi']:+.1f}], SPL {d['spl']['diff']:+.1f} "
                     f"[{d['spl']['lo']:+.1f}, {d['spl']['hi']:+.1f}]")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Prints the tables; a bad folder or list is one line ``macronav: error: ...`` and exit code 2 (as macronav.cli,
    which sits a layer above and so is not imported here)."""
    try:
        return _main(argv)
    except (ValueError, OSError) as exc:
        print(f"macronav: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2


def _main(argv: list[str] | None) -> int:
    parser = argparse.ArgumentParser(prog="python -m macronav.evaluation.report", description=__doc__)
    parser.add_argument("folders", nargs="+", type=Path, help="macronav eval --out folders")
    parser.add_argument("--labels", nargs="*", default=None, help="row labels (default: folder names)")
    parser.add_argument("--levels-from", type=Path, default=None, help="episode list whose levels (by id) to use")
    parser.add_argument("--paired", action="store_true",
                        help="also print SR / SPL differences to the first folder with paired-bootstrap intervals")
    args = parser.parse_args(argv)
    if args.labels and len(args.labels) != len(args.folders):
        parser.error("--labels needs one label per folder")
    levels = None
    if args.levels_from is not None:
        from macronav.maps.episodes import load_episodes  # noqa: PLC0415

        levels = {ep.id: ep.level for ep in load_episodes(args.levels_from)}
    labels = args.labels or [f.name for f in args.folders]
    print(combined_table(args.folders, labels, levels))
    if args.paired and len(args.folders) > 1:
        print(paired_lines(args.folders, labels, levels))
    return 0


if __name__ == "__main__":
    sys.exit(main())
