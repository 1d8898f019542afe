"""How good must a readout of the hidden cost be before it pays a planner, and does it matter whether its errors are
consistent from one decision to the next? The `optimistic` planner with each candidate's cost corrected by a
synthetic readout of known quality (`map_readout_planner.py`'s ``r · (d + h)``), at a chosen R².

A readout's ``log r`` (``L``: the log of a node's true cost over its belief cost, clipped as there) with R² ``q``
is modelled as the best prediction from features that explain a share ``q`` of ``L``'s variance:

    L̂ = q · L + (1 − q) · μ + sqrt(q (1 − q)) · σ · ε,

which, for Gaussian ``L`` and ``ε``, has the R² ``q``, errors uncorrelated with the prediction, and shrinks toward
the mean as a fitted regression does (``μ``, ``σ``: the mean and spread of ``L`` over the candidates that ``q = 1``,
the ground truth, scores on the same episodes). The error ``ε`` is standard normal and, by ``--noise``:

- ``fresh``: drawn anew for every candidate at every decision, a readout whose errors change from one snapshot to
  the next (what re-reading a changing map with a weak readout is like);
- ``persistent``: a fixed function of the node's position in the world (one draw per ``--cell-m`` square, per
  episode), a readout whose error at a place is the same at every decision.

With ``--tie-band b`` the readout only re-ranks near-ties: candidates whose ``d + h`` is within a share ``b`` of
the best one's are ranked by their corrected cost, and the rest are not chosen (as `optimistic` would not choose
them): the form in which the oracle-teacher actor uses its map (docs/learning.md §7), and its ceiling at ``q = 1``.

Both draw from the episode's id, so every ``q`` of one noise kind sees the same errors (common random numbers). The
realised R² of each run (over the candidates it scored) is reported beside the target, and so is its R² within
decisions (each decision's mean removed), which is what ranks one decision's candidates. Each planner writes an
evaluation folder ``OUT/NAME-LIST/`` (``python -m macronav.evaluation.report`` reads it), and
``OUT/summary-LIST.json`` has each planner's SR / SPL and its paired SPL − `optimistic`'s on the same episodes.

    python benchmarks/learning/calibrated_ratio_planner.py --episodes benchmarks/episodes/dungeon_test.json \\
        --level hard --spread 40 --r2 1,0.85,0.5,0.15 --noise fresh,persistent --out runs/calibrated-ratio
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys
import time
import zlib
from pathlib import Path

import numpy as np

_spec = importlib.util.spec_from_file_location("map_readout_planner",
                                               Path(__file__).with_name("map_readout_planner.py"))
M = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(M)

NOISE_KINDS = ("fresh", "persistent")
LEVELS = ("easy", "medium", "hard", "all")


class CalibratedReadout:
    """``r`` of the candidates from their true ratio, degraded to R² ``q`` (module docstring). Records every
    ``(L, L̂)`` it produces, for the realised R²."""

    needs_truth = True

    def __init__(self, q: float, noise: str = "fresh", mu: float = 0.0, sigma: float = 1.0, seed: int = 0,
                 cell_m: float = 2.0, tie_band: float | None = None) -> None:
        if not 0.0 <= q <= 1.0:
            raise ValueError(f"q must be in [0, 1], got {q}")
        if noise not in NOISE_KINDS:
            raise ValueError(f"noise must be one of {NOISE_KINDS}, got {noise!r}")
        if cell_m <= 0:
            raise ValueError(f"cell_m must be > 0, got {cell_m}")
        if tie_band is not None and tie_band < 0:
            raise ValueError(f"tie_band must be >= 0, got {tie_band}")
        self.q, self.noise, self.mu, self.sigma, self.seed, self.cell_m = q, noise, mu, sigma, seed, cell_m
        self.tie_band = tie_band
        self.truth: list[np.ndarray] = []
        self.estimate: list[np.ndarray] = []
        self._rng = np.random.default_rng(seed)
        self._field: np.ndarray | None = None

    def reset(self, env) -> None:
        key = [self.seed, zlib.crc32(env.unwrapped.episode.episode_id.encode())]
        self._rng = np.random.default_rng(key)
        if self.noise == "persistent":
            height, width = env.unwrapped.belief.shape
            cell = self.cell_m / env.unwrapped.resolution
            self._cell = cell
            self._field = self._rng.standard_normal((int(height // cell) + 2, int(width // cell) + 2))

    def errors(self, points: np.ndarray) -> np.ndarray:
        """``ε`` at ``points`` (cells, (n, 2) as x, y)."""
        if self.noise == "fresh":
            return self._rng.standard_normal(len(points))
        ix = np.clip((points[:, 0] // self._cell).astype(int), 0, self._field.shape[1] - 1)
        iy = np.clip((points[:, 1] // self._cell).astype(int), 0, self._field.shape[0] - 1)
        return self._field[iy, ix]

    def ratios_given_truth(self, true_ratio: np.ndarray, through: np.ndarray, points: np.ndarray, env) -> np.ndarray:
        """``r`` of candidates with true ratio ``true_ratio``, belief cost ``through`` (``d + h``) at ``points``."""
        L = M.log_ratio(true_ratio)
        eps = self.errors(points)
        estimate = self.q * L + (1.0 - self.q) * self.mu + np.sqrt(self.q * (1.0 - self.q)) * self.sigma * eps
        self.truth.append(L)
        self.estimate.append(estimate)
        r = np.exp(estimate)
        if self.tie_band is not None:
            r = np.where(through <= (1.0 + self.tie_band) * through.min(), r, np.inf)
        return r

    def _scored(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Every ``L`` and ``L̂`` produced so far, and the decision each came from."""
        decision = np.repeat(np.arange(len(self.truth)), [len(t) for t in self.truth])
        return np.concatenate(self.truth), np.concatenate(self.estimate), decision

    def realised_r2(self) -> float | None:
        """R² of ``L̂`` over every candidate scored so far."""
        if not self.truth:
            return None
        truth, estimate, _ = self._scored()
        return M.r_squared(truth, estimate)

    def within_share(self) -> float | None:
        """The share of ``L``'s variance (over every candidate scored) that lies within decisions: the part a
        ranking of one decision's candidates can use."""
        if not self.truth:
            return None
        truth, _, decision = self._scored()
        return M.within_share(truth, decision)

    def realised_r2_within(self) -> float | None:
        """R² of ``L̂`` within decisions (each decision's means removed from ``L`` and ``L̂``): how well it ranks the
        candidates of one decision against each other, which is all that the planner's choice depends on."""
        if not self.truth:
            return None
        return M.r_squared_within(*self._scored())


def parse_list(text: str, name: str, convert):
    try:
        values = [convert(v.strip()) for v in text.split(",") if v.strip()]
    except ValueError:
        raise ValueError(f"{name}: expected a comma-separated list, got {text!r}") from None
    if not values:
        raise ValueError(f"{name}: empty")
    return values


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", required=True, nargs="+",
                        help="one or more episode lists, as for `macronav eval`")
    parser.add_argument("--level", default="hard", choices=LEVELS, help="the episodes' level (all: every level)")
    parser.add_argument("--spread", type=int, default=40, help="episodes spread over the chosen level of each list")
    parser.add_argument("--r2", default="1,0.85,0.5,0.15",
                        help="target R² values in [0, 1]; 1 (the true ratio, which sets μ and σ) always runs first")
    parser.add_argument("--noise", default="fresh,persistent", help=f"comma-separated, from {NOISE_KINDS}")
    parser.add_argument("--cell-m", type=float, default=2.0, help="the persistent error's square, metres")
    parser.add_argument("--tie-band", type=float, default=None,
                        help="re-rank only the candidates within this share of the best d + h (default: all)")
    parser.add_argument("--out", required=True, help="one evaluation folder per planner: OUT/NAME-LIST/")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    try:
        targets = parse_list(args.r2, "--r2", float)
        noises = parse_list(args.noise, "--noise", str)
    except ValueError as exc:
        parser.error(str(exc))
    if any(not 0.0 <= q <= 1.0 for q in targets):
        parser.error(f"--r2: every value must be in [0, 1], got {targets}")
    if set(noises) - set(NOISE_KINDS):
        parser.error(f"--noise: unknown {sorted(set(noises) - set(NOISE_KINDS))}; choose from {NOISE_KINDS}")
    if args.spread < 1:
        parser.error(f"--spread must be >= 1, got {args.spread}")
    if not args.cell_m > 0:
        parser.error(f"--cell-m must be > 0, got {args.cell_m}")
    if args.tie_band is not None and not args.tie_band >= 0:
        parser.error(f"--tie-band must be >= 0, got {args.tie_band}")

    from macronav.baselines.policies import OptimisticPolicy  # noqa: PLC0415
    from macronav.envs import NavEnv  # noqa: PLC0415
    from macronav.evaluation.cli import _episode_source  # noqa: PLC0415
    from macronav.evaluation.metrics import markdown_table, summarize  # noqa: PLC0415
    from macronav.evaluation.report import paired_difference  # noqa: PLC0415
    from macronav.evaluation.runner import EvalOptions, run_episode, write_outputs  # noqa: PLC0415
    from macronav.maps.episodes import load_episodes  # noqa: PLC0415

    try:
        sources = [_episode_source(argparse.Namespace(episodes=path), {}) for path in args.episodes]
    except (OSError, ValueError) as exc:
        parser.error(str(exc))
    graded = [q for q in dict.fromkeys(targets) if q < 1.0]
    out_root = Path(args.out)
    for path, (nav, n, list_name) in zip(args.episodes, sources):
        env = NavEnv(nav)
        level_of = [ep.level for ep in load_episodes(path)] if nav.map_source == "episodes" else [None] * n
        pool = [i for i in range(n) if args.level == "all" or level_of[i] == args.level]
        if not pool:
            parser.error(f"--level: {path} has no {args.level} episodes")
        indices = [pool[int(round(x))] for x in np.linspace(0, len(pool) - 1, min(args.spread, len(pool)))]
        indices = sorted(set(indices))
        summary = {"episodes": path, "level": args.level, "indices": indices, "noise_cell_m": args.cell_m,
                   "tie_band": args.tie_band, "seed": args.seed, "planners": {}}

        def run(name: str, policy, readout: CalibratedReadout | None = None):
            t0 = time.perf_counter()
            results = [run_episode(env, policy, i, args.seed + i)[0] for i in indices]
            folder = out_root / f"{name}-{list_name}"
            options = EvalOptions(policy=name, nav_config=nav, episode_indices=indices, out_dir=folder,
                                  title=f"{name} on {list_name} ({args.level})")
            write_outputs(results, indices, folder, options)
            table = summarize(results)["all"]
            entry = {"sr": table["sr"], "spl": table["spl"], "seconds": round(time.perf_counter() - t0, 1)}
            if readout is not None:
                entry["r2_target"] = readout.q
                entry["r2_realised"] = readout.realised_r2()
                entry["r2_realised_within_decisions"] = readout.realised_r2_within()
            print(markdown_table(summarize(results), options.title), flush=True)
            summary["planners"][name] = entry
            return results

        base = run("optimistic", OptimisticPolicy())
        exact = CalibratedReadout(1.0, "fresh", seed=args.seed, tie_band=args.tie_band)
        runs = {"r2-1": run("r2-1", M.make_planner("calibrated", exact), exact)}
        if not exact.truth:  # no decision had a candidate to score: nothing to degrade
            parser.error(f"--episodes: no decision of {path}'s chosen episodes had two candidates to rank")
        every = np.concatenate(exact.truth)
        mu, sigma = float(every.mean()), float(every.std())
        share = exact.within_share()
        summary.update(mu=mu, sigma=sigma, within_decision_share=share)
        within = "–" if share is None else format(100 * share, ".2f")
        print(f"{list_name}: log r over the true ratio's candidates: mean {mu:.3f}, sd {sigma:.3f}, "
              f"{within} % of its variance within decisions", flush=True)
        for noise in noises:
            for q in graded:
                name = f"r2-{q:g}-{noise}"
                readout = CalibratedReadout(q, noise, mu, sigma, seed=args.seed, cell_m=args.cell_m,
                                            tie_band=args.tie_band)
                runs[name] = run(name, M.make_planner("calibrated", readout), readout)
        for name, results in runs.items():
            d = paired_difference(results, base)
            summary["planners"][name]["paired_spl_vs_optimistic"] = d["spl"]
            summary["planners"][name]["paired_sr_vs_optimistic"] = d["sr"]
            print(f"{name} − optimistic ({list_name}, n {d['n']}): SPL {d['spl']['diff']:+.1f} "
                  f"[{d['spl']['lo']:+.1f}, {d['spl']['hi']:+.1f}], SR {d['sr']['diff']:+.1f}", flush=True)
        (out_root / f"summary-{list_name}.json").write_text(json.dumps(summary, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
