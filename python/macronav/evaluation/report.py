"""Combine several ``macronav eval`` output folders into one markdown table (policies x levels, SR / SPL in %).

    python -m macronav.evaluation.report out/eval/*-dungeon_test > table.md
    python -m macronav.evaluation.report out/eval/*-dungeon_split --levels-from benchmarks/episodes/dungeon_test.json

The table is recomputed from each folder's ``episodes.csv``. ``--levels-from LIST`` takes each episode's level from
an episode list, matched by episode id (episodes it does not list keep their own level).

    python -m macronav.evaluation.report out/eval/A out/eval/B --paired

``--paired`` adds, for each folder after the first, the SR and SPL difference to the first folder on the episodes
both ran, per level and overall, with a 95 % paired-bootstrap interval (episodes resampled together, so map
difficulty cancels).

    python -m macronav.evaluation.report runs/rl-{none,ssl-frozen}-extended-s{0,1,2}/eval-best-dungeon_test \
        --labels none none none ssl ssl ssl --seeds

``--seeds`` treats folders that share a label as seeds of one arm (one training run each): per level, the mean SR /
SPL over the seeds with a 95 % Student-t interval over them (the seed is the unit, not the episode), and with
``--paired`` each arm's difference to the first arm with a Welch interval over the seeds. It needs only each
folder's per-level figures, so a folder that keeps ``summary.json`` without ``episodes.csv`` (the compact copies
under ``results/``) counts as a seed too; ``--levels-from`` then needs the episodes and refuses it.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

from macronav.evaluation.metrics import LEVELS, EpisodeResult, paired_bootstrap, summarize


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


SUMMARY_MAX_BYTES = 64 * 1024  # a summary.json is a few hundred bytes; bound what a stranger's file may make us read


def read_summary(folder: Path, levels: dict[str, str] | None = None) -> dict[str, dict[str, float | int | None]]:
    """The per-level SR / SPL of one ``macronav eval`` folder, as :func:`summarize` gives them.

    From ``episodes.csv`` when the folder has it; otherwise from its ``summary.json`` (a regular file of at most
    ``SUMMARY_MAX_BYTES``, every level with ``sr`` and ``spl`` in [0, 1], or null with ``n = 0``). Relabelling by
    ``levels`` needs the episodes. FileNotFoundError with neither file; ValueError naming the file otherwise."""
    folder = Path(folder)
    if (folder / "episodes.csv").exists():
        return summarize(read_results(folder, levels))
    path = folder / "summary.json"
    if not path.exists():
        raise FileNotFoundError(f"{folder}: holds neither episodes.csv nor summary.json (not a macronav eval --out folder)")
    if levels is not None:
        raise ValueError(f"{folder}: --levels-from relabels episodes, and this folder keeps only summary.json")
    if path.is_symlink() or not path.is_file():  # a FIFO would block the read, a device never end it
        raise ValueError(f"{path}: not a regular file")
    size = path.stat().st_size
    if size > SUMMARY_MAX_BYTES:
        raise ValueError(f"{path}: {size} bytes, more than a summary.json's {SUMMARY_MAX_BYTES}")
    try:
        data = json.loads(path.read_bytes())
    except (OSError, UnicodeDecodeError, ValueError, RecursionError) as exc:  # RecursionError: nested absurdly deep
        raise ValueError(f"{path}: not JSON ({type(exc).__name__}: {exc})") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path}: not a summary.json written by macronav eval (expected an object of levels)")
    out: dict[str, dict[str, float | int | None]] = {}
    for level in (*LEVELS, "all"):
        row = data.get(level)
        if not isinstance(row, dict):
            raise ValueError(f"{path}: level '{level}' is missing or not an object")
        n = row.get("n")
        if not isinstance(n, int) or isinstance(n, bool) or n < 0:
            raise ValueError(f"{path}: level '{level}': n must be a non-negative integer, got {n!r}")
        cell: dict[str, float | int | None] = {"n": n}
        for key in ("sr", "spl"):
            value = row.get(key)
            if n == 0 and value is None:
                cell[key] = None
                continue
            # the range test also refuses NaN and infinities (their comparisons fail), and huge integers
            if not isinstance(value, (int, float)) or isinstance(value, bool) or not 0.0 <= value <= 1.0:
                raise ValueError(f"{path}: level '{level}': {key} must be a fraction in [0, 1], got {value!r}")
            cell[key] = float(value)
        out[level] = cell
    return out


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
    a: list[EpisodeResult], b: list[EpisodeResult], samples: int = 10_000, seed: int = 0,
    both_succeed: bool = False,
) -> dict[str, dict[str, float]]:
    """SR and SPL of ``a`` minus ``b`` over the episode ids both contain, in %, with a 95 % paired-bootstrap interval.
    ``both_succeed``: only the episodes that both finish (SPL then compares path lengths alone, and SR is 0).

    Returns ``{"sr": {"diff", "lo", "hi"}, "spl": {...}, "n": n}``. Raises ``ValueError`` without common episodes.
    """
    by_id = {r.episode_id: r for r in b}
    pairs = [(r, by_id[r.episode_id]) for r in a if r.episode_id in by_id]
    if both_succeed:
        pairs = [(x, y) for x, y in pairs if x.success and y.success]
    if not pairs:
        raise ValueError("the two result sets share no episode id" + (" that both finish" if both_succeed else ""))
    out: dict[str, dict[str, float]] = {}
    for key, value in (("sr", lambda r: float(r.success)), ("spl", lambda r: r.spl)):
        out[key] = paired_bootstrap([100.0 * (value(x) - value(y)) for x, y in pairs], samples, seed)
    out["n"] = len(pairs)
    return out


def paired_lines(folders: list[Path], labels: list[str], levels: dict[str, str] | None = None,
                 both_succeed: bool = False) -> str:
    """Markdown table: each folder after the first against the first (see :func:`paired_difference`), per level
    (each level bootstrapped on its own episodes) and over all common episodes; ``both_succeed`` keeps only the
    episodes both policies finish."""
    def counts(r: EpisodeResult) -> bool:
        return r.success or not both_succeed

    base = read_results(folders[0], levels)
    which = " on the episodes both finish" if both_succeed else ""
    lines = ["", f"Paired differences to {labels[0]}{which} (95 % bootstrap interval, percentage points):", "",
             "| policy | level | n | SR | SPL |", "|---|---|---:|---|---|"]
    base_ids = {r.episode_id for r in base if counts(r)}
    for folder, label in zip(folders[1:], labels[1:]):
        results = read_results(folder, levels)
        for level in (*LEVELS, "all"):
            subset = [r for r in results if level == "all" or r.level == level]
            if level != "all" and not any(r.episode_id in base_ids and counts(r) for r in subset):
                continue  # no common episode at this level (a list without levels, or none that both finish)
            d = paired_difference(subset, base, both_succeed=both_succeed)
            sr, spl = (_with_interval(d[k]["diff"], d[k]["lo"], d[k]["hi"], "+") for k in ("sr", "spl"))
            lines.append(f"| {label} − {labels[0]} | {level} | {d['n']} | {sr} | {spl} |")
    return "\n".join(lines)


# Two-sided 95 % quantiles of Student's t, t_{0.975}(df) for df = 1..30 (beyond: the normal 1.960).
_T975 = (12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160, 2.145, 2.131,
         2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042)


def t975(df: float) -> float:
    """The 0.975 quantile of Student's t with ``df`` degrees of freedom; a fractional df is rounded down
    (conservative). ValueError for df < 1."""
    if not df >= 1:
        raise ValueError(f"degrees of freedom must be >= 1, got {df}")
    k = int(df)
    return _T975[k - 1] if k <= len(_T975) else 1.960


def seed_interval(values: list[float]) -> dict[str, float | int | None]:
    """Mean of per-seed values with a 95 % Student-t interval over the seeds: ``{"mean", "lo", "hi", "n"}``;
    ``lo = hi = None`` with a single seed (no spread to estimate)."""
    import numpy as np  # noqa: PLC0415

    x = np.asarray(values, dtype=float)
    if x.size == 0:
        raise ValueError("no seeds")
    mean = float(x.mean())
    if x.size == 1:
        return {"mean": mean, "lo": None, "hi": None, "n": 1}
    half = t975(x.size - 1) * float(x.std(ddof=1)) / np.sqrt(x.size)
    return {"mean": mean, "lo": mean - half, "hi": mean + half, "n": int(x.size)}


def welch_difference(a: list[float], b: list[float]) -> dict[str, float | None]:
    """mean(a) − mean(b) with a 95 % Welch interval over the seeds (Welch–Satterthwaite df, rounded down);
    ``lo = hi = None`` unless both sides have at least two seeds."""
    import numpy as np  # noqa: PLC0415

    x, y = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if x.size == 0 or y.size == 0:
        raise ValueError("no seeds")
    diff = float(x.mean() - y.mean())
    if x.size < 2 or y.size < 2:
        return {"diff": diff, "lo": None, "hi": None}
    vx, vy = x.var(ddof=1) / x.size, y.var(ddof=1) / y.size
    se = float(np.sqrt(vx + vy))
    if se == 0.0:
        return {"diff": diff, "lo": diff, "hi": diff}
    df = (vx + vy) ** 2 / (vx**2 / (x.size - 1) + vy**2 / (y.size - 1))
    half = t975(df) * se
    return {"diff": diff, "lo": diff - half, "hi": diff + half}


def _with_interval(value: float, lo: float | None, hi: float | None, sign: str = "") -> str:
    """``value [lo, hi]`` to one decimal (``sign="+"`` for differences); the bare value without an interval."""
    text = f"{value:{sign}.1f}"
    return text if lo is None else f"{text} [{lo:{sign}.1f}, {hi:{sign}.1f}]"


def seed_table(folders: list[Path], labels: list[str], levels: dict[str, str] | None = None,
               paired: bool = False) -> str:
    """One row per arm (folders sharing a label are its seeds): per level, mean SR / SPL in % over the seeds with a
    95 % t-interval over them; with ``paired``, each later arm minus the first with a Welch interval."""
    arms: dict[str, list[dict]] = {}
    for folder, label in zip(folders, labels):
        arms.setdefault(label, []).append(read_summary(folder, levels))
    names = (*LEVELS, "all")
    lines = ["Mean over seeds, SR / SPL in %, with a 95 % t-interval over the seeds (none with one seed)", "",
             "| arm | seeds | " + " | ".join(names) + " |", "|---|---:|" + "---|" * len(names)]

    def per_seed(summaries: list[dict], level: str, key: str) -> list[float]:
        return [100 * s[level][key] for s in summaries if s.get(level, {}).get("n", 0)]

    for label, summaries in arms.items():
        cells = []
        for level in names:
            sr, spl = per_seed(summaries, level, "sr"), per_seed(summaries, level, "spl")
            cells.append(" / ".join(_with_interval(d["mean"], d["lo"], d["hi"]) for d in map(seed_interval, (sr, spl)))
                         if sr else "–")
        lines.append(f"| {label} | {len(summaries)} | " + " | ".join(cells) + " |")
    if paired and len(arms) > 1:
        base_label, base = next(iter(arms.items()))
        lines += ["", f"Differences to {base_label}, percentage points, 95 % Welch interval over the seeds:", "",
                  "| arm | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
        for label, summaries in list(arms.items())[1:]:
            cells = []
            for level in names:
                parts = []
                for key in ("sr", "spl"):
                    a, b = per_seed(summaries, level, key), per_seed(base, level, key)
                    if not a or not b:
                        parts.append("–")
                        continue
                    d = welch_difference(a, b)
                    parts.append(_with_interval(d["diff"], d["lo"], d["hi"], "+"))
                cells.append("–" if parts == ["–", "–"] else " / ".join(parts))
            lines.append(f"| {label} − {base_label} | " + " | ".join(cells) + " |")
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
                        help="also print SR / SPL differences to the first folder (or, with --seeds, the first arm)")
    parser.add_argument("--both-succeed", action="store_true",
                        help="with --paired: compare only the episodes both policies finish (path length alone)")
    parser.add_argument("--seeds", action="store_true",
                        help="folders sharing a label are seeds of one arm: mean and 95 %% t-interval over seeds")
    args = parser.parse_args(argv)
    if args.labels and len(args.labels) != len(args.folders):
        parser.error("--labels needs one label per folder")
    if args.both_succeed and (not args.paired or args.seeds):
        parser.error("--both-succeed needs --paired, without --seeds")
    levels = None
    if args.levels_from is not None:
        from macronav.maps.episodes import load_episodes  # noqa: PLC0415

        levels = {ep.id: ep.level for ep in load_episodes(args.levels_from)}
    labels = args.labels or [f.name for f in args.folders]
    if args.seeds:
        if not args.labels:
            parser.error("--seeds needs --labels (folders sharing a label are one arm's seeds)")
        print(seed_table(args.folders, labels, levels, paired=args.paired))
        return 0
    print(combined_table(args.folders, labels, levels))
    if args.paired and len(args.folders) > 1:
        print(paired_lines(args.folders, labels, levels, both_succeed=args.both_succeed))
    return 0


if __name__ == "__main__":
    sys.exit(main())
