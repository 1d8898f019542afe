"""Success rate and SPL exactly as docs/method.md §9 defines them.

- SR: the fraction of episodes that reach the goal within the step limit.
- SPL: ``(1/N) Σ S_i · L_i / max(P_i, L_i)``, ``L_i`` the ground-truth geodesic start-goal length and ``P_i`` the
  length actually driven. A failed episode contributes 0; so does an episode whose ``L_i`` is missing, which is an
  error rather than a silent 0 (docs/method.md §12).
"""

from __future__ import annotations

from typing import Iterable, Sequence

from macronav.envs.episode import EpisodeResult, spl_term  # noqa: F401  (the per-episode record, re-exported)

LEVELS = ("easy", "medium", "hard")


def success_rate(successes: Sequence[bool]) -> float:
    """Fraction of successes; ValueError on an empty sequence."""
    if len(successes) == 0:
        raise ValueError("success_rate of zero episodes is undefined")
    return sum(bool(s) for s in successes) / len(successes)


def spl(successes: Sequence[bool], optimal_lengths: Sequence[float], path_lengths: Sequence[float]) -> float:
    """``(1/N) Σ S_i L_i / max(P_i, L_i)``; the three sequences must have the same non-zero length."""
    n = len(successes)
    if n == 0:
        raise ValueError("spl of zero episodes is undefined")
    if len(optimal_lengths) != n or len(path_lengths) != n:
        raise ValueError("successes, optimal_lengths and path_lengths must have the same length")
    return sum(spl_term(s, l, p) for s, l, p in zip(successes, optimal_lengths, path_lengths)) / n


def summarize(results: Iterable[EpisodeResult]) -> dict[str, dict[str, float | int]]:
    """``{"easy": {"sr", "spl", "n"}, "medium": ..., "hard": ..., "all": ...}``.

    Levels with no episode are reported with ``n = 0`` and ``sr = spl = None``; any other level names found in the
    results (e.g. ``None`` for unlabelled episodes) count toward ``"all"`` only.
    """
    results = list(results)
    out: dict[str, dict[str, float | int]] = {}
    groups = {level: [r for r in results if r.level == level] for level in LEVELS}
    groups["all"] = results
    for name, group in groups.items():
        if group:
            out[name] = {
                "sr": success_rate([r.success for r in group]),
                "spl": sum(r.spl for r in group) / len(group),
                "n": len(group),
            }
        else:
            out[name] = {"sr": None, "spl": None, "n": 0}
    return out


def spread_indices(total: int, count: int) -> list[int]:
    """``count`` episode indices spread evenly over a list of ``total`` (lists are ordered by level, so every level
    is represented): the episodes ``macronav diagnose --limit`` and ``macronav eval --spread`` run. ``count`` is
    capped at ``total``; ValueError when either is negative."""
    import numpy as np  # noqa: PLC0415

    if total < 0 or count < 0:
        raise ValueError(f"total and count must be >= 0, got {total} and {count}")
    count = min(count, total)
    if count == 0:
        return []
    return sorted({int(round(x)) for x in np.linspace(0, total - 1, count)})


def paired_bootstrap(delta: Sequence[float], samples: int = 10_000, seed: int = 0) -> dict[str, float]:
    """Mean of per-episode paired differences with a 95 % bootstrap interval (the pairs resampled together):
    ``{"diff", "lo", "hi"}``. ValueError when ``delta`` is empty."""
    import numpy as np  # noqa: PLC0415

    d = np.asarray(delta, dtype=float)
    if d.size == 0:
        raise ValueError("no paired differences")
    picks = np.random.default_rng(seed).integers(0, d.size, size=(samples, d.size))
    boot = d[picks].mean(axis=1)
    return {"diff": float(d.mean()), "lo": float(np.percentile(boot, 2.5)), "hi": float(np.percentile(boot, 97.5))}


def markdown_table(summary: dict[str, dict[str, float | int]], title: str | None = None, skip_empty: bool = False) -> str:
    """One row per level (and "all"): SR and SPL in percent, and the episode count; ``skip_empty`` leaves out
    levels without episodes."""
    lines = []
    if title:
        lines += [f"**{title}**", ""]
    lines += ["| level | n | SR (%) | SPL (%) |", "|---|---:|---:|---:|"]
    for name in (*LEVELS, "all"):
        row = summary.get(name)
        if row is None:
            continue
        if row["n"] == 0:
            if skip_empty:
                continue
            lines.append(f"| {name} | 0 | – | – |")
        else:
            lines.append(f"| {name} | {row['n']} | {100 * row['sr']:.1f} | {100 * row['spl']:.1f} |")
    return "\n".join(lines)
