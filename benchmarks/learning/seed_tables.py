"""The seed tables of the README's learning results, recomputed from the committed compact records alone.

Every run folder ``results/learning/rl-[ALGO-]ARM-RECIPE-sSEED/`` whose ``eval/`` holds a full-list evaluation of its
best checkpoint (``best-LIST`` or ``best-TAG-LIST``, a ``summary.json``) is one seed of the arm ``ALGO ARM RECIPE``
(``sac`` when the name carries no algorithm); ``best[-TAG]-blank-LIST`` is the same seed with its map blanked, an arm
of its own. For each test list this prints the mean SR / SPL per level over the seeds with a 95 % t-interval over
them, and each arm's difference to the first (the SSL arm of the oracle-teacher recipe) with a Welch interval
(``macronav.evaluation.report.seed_table``). Reference folders (``--reference NAME=FOLDER_PATTERN``, ``LIST`` in the
pattern replaced by each list; default ``optimistic=RESULTS/reference/optimistic-LIST``, the classical planner) are
added as arms of one seed.

    python benchmarks/learning/seed_tables.py [--results results/learning] [--out results/learning/seed-tables.md]
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

from macronav.evaluation.report import seed_table

LISTS = ("dungeon_test", "procedural_test")
# extended-planner-kl: PPO or TD3 on the planner recipe with PRIOR_KL set (run_arms.sh), kept apart from the runs without
RUN_NAME = re.compile(r"^rl-(?:(?P<algo>ppo|td3)-)?(?P<arm>.+?)-(?P<recipe>paper|extended(?:-prior|-planner"
                      r"(?:-oracle|-privileged|-kl)?)?)-s(?P<seed>\d+)$")
FIRST_ARM = "sac ssl-frozen extended-planner-oracle"


def find_seeds(results: Path, list_name: str) -> dict[str, list[Path]]:
    """Arm label -> its seeds' evaluation folders on ``list_name``, arms sorted with ``FIRST_ARM`` first.

    ValueError naming the run when one seed holds two evaluations of the same kind (which one counts is unclear)."""
    arms: dict[str, list[tuple[int, Path]]] = {}
    for run in sorted(p for p in results.iterdir() if p.is_dir() and not p.is_symlink()):
        match = RUN_NAME.match(run.name)
        if not match or not (run / "eval").is_dir():
            continue
        label = f"{match['algo'] or 'sac'} {match['arm']} {match['recipe']}"
        found: dict[str, list[Path]] = {}
        for folder in sorted((run / "eval").iterdir()):
            name = folder.name
            if not (folder / "summary.json").is_file() or not name.startswith("best") or not name.endswith(
                    f"-{list_name}"):
                continue
            kind = label + (", map blanked" if "-blank-" in name else "")
            found.setdefault(kind, []).append(folder)
        for kind, folders in found.items():
            if len(folders) > 1:
                raise ValueError(f"{run}: {len(folders)} evaluations count as '{kind}' on {list_name}: "
                                 f"{', '.join(f.name for f in folders)}")
            arms.setdefault(kind, []).append((int(match["seed"]), folders[0]))
    order = sorted(arms, key=lambda k: (not k.startswith(FIRST_ARM), k))
    return {k: [f for _, f in sorted(arms[k])] for k in order}


def tables(results: Path, references: dict[str, str]) -> str:
    lines = ["# Seed tables of the learning runs", "",
             "Recomputed from the compact records under `results/learning/` by `python "
             "benchmarks/learning/seed_tables.py`; an arm's seeds are its run folders. SR / SPL in %.", ""]
    for list_name in LISTS:
        arms = find_seeds(results, list_name)
        for name, pattern in references.items():
            folder = Path(pattern.replace("LIST", list_name))
            if (folder / "summary.json").is_file() or (folder / "episodes.csv").is_file():
                arms[f"reference: {name}"] = [folder]
        if not arms:
            continue
        folders = [f for seeds in arms.values() for f in seeds]
        labels = [label for label, seeds in arms.items() for _ in seeds]
        lines += [f"## {list_name}", "", "Seeds: " + "; ".join(
            f"{label}: {', '.join(str(f.parent.parent.name if f.parent.name == 'eval' else f) for f in seeds)}"
            for label, seeds in arms.items()), "", seed_table(folders, labels, paired=True), ""]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--results", type=Path, default=Path("results/learning"))
    parser.add_argument("--reference", action="append", default=[], metavar="NAME=FOLDER_PATTERN",
                        help="a reference evaluation per list, LIST standing for the list's name")
    parser.add_argument("--out", type=Path, default=None, help="write the tables here (default: print them)")
    args = parser.parse_args(argv)
    if not args.results.is_dir():
        parser.error(f"--results: {args.results}: not a folder")
    # default: the classical planner's full-list evaluations kept beside the runs
    references = {} if args.reference else {"optimistic": str(args.results / "reference" / "optimistic-LIST")}
    for item in args.reference:
        name, sep, pattern = item.partition("=")
        if not sep or not name or "LIST" not in pattern:
            parser.error(f"--reference must be NAME=FOLDER_PATTERN with LIST in the pattern, got {item!r}")
        references[name] = pattern
    try:
        text = tables(args.results, references)
    except (ValueError, OSError) as exc:
        print(f"seed_tables.py: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    if args.out is None:
        print(text)
    else:
        args.out.write_text(text + "\n")
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
