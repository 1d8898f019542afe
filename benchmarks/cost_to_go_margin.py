"""A/B of the cost-to-go prior's bounded march: ``OptimisticCostToGo`` with each ``--margins`` value (1e9 = a full
march, the behaviour before ``geodesic_field_to``), alternating rounds, in one process and one build.

Per margin and round: the environment's process CPU ms per step with the extended node features (random valid
actions, ``--episodes-seeds`` x ``--steps`` steps, as ``python -m macronav.bench env`` steps it), how many fields were
marched, and a hash of every observation and reward, which must not depend on the margin; with ``--optimistic N``
also the CPU seconds of the ``optimistic`` baseline on the first N dungeon_test episodes (its episodes must not
depend on the margin either).

    python benchmarks/cost_to_go_margin.py [--margins 1e9,32] [--rounds 2] [--steps 300] [--optimistic 40]
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import io
import tempfile
import time
from pathlib import Path

import numpy as np

import macronav.envs.observation as observation
from macronav import cli
from macronav.envs import NavConfig, NavEnv

REPO = Path(__file__).resolve().parents[1]


def with_margin(margin: float):
    """Makes every new OptimisticCostToGo (the environment's and the baseline's) use ``margin``."""
    observation.OptimisticCostToGo.__init__.__defaults__ = (2, margin)


def env_round(seeds: int, steps: int) -> tuple[float, int, str]:
    marches = {"n": 0}
    compute = observation.OptimisticCostToGo._compute

    def counted(self, *args):
        marches["n"] += 1
        return compute(self, *args)

    observation.OptimisticCostToGo._compute = counted
    digest, cpu, n = hashlib.sha256(), 0.0, 0
    try:
        for seed in range(seeds):
            env = NavEnv(NavConfig(node_features="extended"))
            rng = np.random.default_rng(seed)
            obs, _ = env.reset(seed=100 + seed)
            for i in range(steps):
                start = time.process_time()
                obs, reward, terminated, truncated, _ = env.step(int(rng.choice(np.flatnonzero(obs["action_mask"]))))
                cpu += time.process_time() - start
                n += 1
                for key in sorted(obs):
                    digest.update(key.encode())
                    digest.update(np.ascontiguousarray(obs[key]).tobytes())
                digest.update(np.float64(reward).tobytes())
                if terminated or truncated:
                    obs, _ = env.reset(seed=1000 * (seed + 1) + i)
    finally:
        observation.OptimisticCostToGo._compute = compute
    return 1e3 * cpu / n, marches["n"], digest.hexdigest()[:16]


def optimistic_round(limit: int) -> tuple[float, str]:
    """``macronav eval --policy optimistic --limit N`` on dungeon_test, in this process (one worker)."""
    with tempfile.TemporaryDirectory() as out:
        start = time.process_time()
        with contextlib.redirect_stdout(io.StringIO()):  # its summary table
            cli.main(["eval", "--policy", "optimistic", "--episodes",
                      str(REPO / "benchmarks" / "episodes" / "dungeon_test.json"), "--limit", str(limit),
                      "--workers", "1", "--no-progress", "--gif", "-1", "--pngs", "0", "--out", out])
        cpu = time.process_time() - start
        digest = hashlib.sha256((Path(out) / "episodes.csv").read_bytes())
    return cpu, digest.hexdigest()[:16]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--margins", default="1e9,32", help="comma-separated margins in cells")
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--seeds", type=int, default=3, help="environment episodes seeds per round")
    parser.add_argument("--steps", type=int, default=300, help="steps per seed")
    parser.add_argument("--optimistic", type=int, default=0, help="also time the baseline on this many episodes")
    args = parser.parse_args()
    try:
        margins = [float(m) for m in args.margins.split(",")]
    except ValueError:
        parser.error(f"--margins must be comma-separated numbers, got {args.margins!r}")
    if args.rounds < 1 or args.seeds < 1 or args.steps < 1 or args.optimistic < 0:
        parser.error("--rounds, --seeds and --steps must be >= 1 and --optimistic >= 0")
    print("| round | margin | env CPU ms / step | fields marched | observation hash | optimistic CPU s | episodes hash |")
    print("|---:|---:|---:|---:|---|---:|---|")
    for r in range(args.rounds):
        for margin in margins:
            with_margin(margin)
            ms, marches, obs_hash = env_round(args.seeds, args.steps)
            opt = optimistic_round(args.optimistic) if args.optimistic else (float("nan"), "-")
            print(f"| {r + 1} | {margin:g} | {ms:.2f} | {marches} | {obs_hash} | {opt[0]:.1f} | {opt[1]} |", flush=True)


if __name__ == "__main__":
    main()
