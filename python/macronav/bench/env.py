"""``python -m macronav.bench env``: environment steps per second with no network, and where the time goes.

Random valid actions (no policy network) on the default NavConfig (procedural 640 x 480 maps, 720-beam 20 m LiDAR,
K = 20, kNN k = 10, 128 x 128 context of a 102.4 m window with obstacles kept); ``--features extended`` adds the
belief cost-to-go prior of the training recipes (a coarse optimistic geodesic field, recomputed as the map grows). Steps/s counts step() calls only; reset time is reported separately.
Both wall-clock and process CPU time are reported: on a shared machine the CPU time is the fairer measure of what
one core costs per step (it leaves out the time the process waited for a core).
"""

from __future__ import annotations

import argparse
import os
import time
from collections import defaultdict

import numpy as np

# docs/method.md §10: one ARiADNE environment step, one HD Planner planning step without the network
PEER_STEP_MS = (100.0, 162.0)


def main(argv: list[str] | None = None) -> int:
    from macronav.envs import NavConfig, NavEnv  # noqa: PLC0415

    parser = argparse.ArgumentParser(prog="python -m macronav.bench env", description=__doc__)
    parser.add_argument("--steps", type=int, default=2000, help="timed environment steps")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--map-size", default="640x480", help="procedural map size WxH")
    parser.add_argument("--features", default="paper", choices=("paper", "extended"), help="node feature set")
    args = parser.parse_args(argv)
    if args.steps < 1:
        parser.error(f"--steps must be >= 1, got {args.steps}")
    try:
        width, height = (int(v) for v in args.map_size.split("x"))
    except ValueError:
        parser.error(f"--map-size must be WxH, got {args.map_size!r}")
    try:
        config = NavConfig(map_width=width, map_height=height, node_features=args.features, record_timings=True)
    except ValueError as exc:
        parser.error(f"--map-size: {exc}")
    env = NavEnv(config)  # it reports its stage timings
    rng = np.random.default_rng(args.seed)
    stage = defaultdict(float)
    reset_times = []
    reset_stage = defaultdict(float)
    step_times = []
    step_cpu = []
    episode = 0
    t_reset = time.perf_counter()
    obs, info = env.reset(seed=args.seed + episode)
    reset_times.append(time.perf_counter() - t_reset)
    for name, seconds in info["timings"].items():
        reset_stage[name] += seconds
    while len(step_times) < args.steps:
        action = int(rng.choice(np.flatnonzero(obs["action_mask"])))
        t0, c0 = time.perf_counter(), time.process_time()
        obs, _, terminated, truncated, info = env.step(action)
        step_times.append(time.perf_counter() - t0)
        step_cpu.append(time.process_time() - c0)
        for name, seconds in info["timings"].items():
            stage[name] += seconds
        if terminated or truncated:
            episode += 1
            t_reset = time.perf_counter()
            obs, info = env.reset(seed=args.seed + episode)
            reset_times.append(time.perf_counter() - t_reset)
            for name, seconds in info["timings"].items():
                reset_stage[name] += seconds
    total = float(np.sum(step_times))
    n = len(step_times)
    print(f"maps: procedural {width}x{height}, {args.features} features, {n} steps over {episode + 1} episodes, "
          "random valid actions, no network")
    if hasattr(os, "getloadavg"):  # other processes on the machine inflate even the CPU time (shared cores, caches)
        print("load average (1, 5, 15 min): " + ", ".join(f"{v:.2f}" for v in os.getloadavg()))
    cpu = float(np.sum(step_cpu))
    print(f"env step, wall clock: {n / total:.0f} steps/s (mean {1e3 * total / n:.3f} ms, median "
          f"{1e3 * np.median(step_times):.3f} ms)")
    print(f"env step, process CPU time (one core): {n / cpu:.0f} steps/s (mean {1e3 * cpu / n:.3f} ms)")
    print(f"reset: mean {1e3 * np.mean(reset_times):.2f} ms ({len(reset_times)} resets: map, start/goal, truth field)")
    lo, hi = PEER_STEP_MS
    print(f"peers (docs/method.md §10, ARiADNE / HD Planner step): {lo:.0f}-{hi:.0f} ms -> "
          f"{lo * n / (1e3 * total):.0f}-{hi * n / (1e3 * total):.0f}x faster")
    print("| stage | ms / step | share |")
    print("|---|---:|---:|")
    accounted = sum(stage.values())
    for name, seconds in sorted(stage.items(), key=lambda kv: -kv[1]):
        print(f"| {name} | {1e3 * seconds / n:.4f} | {100 * seconds / total:.1f}% |")
    print(f"| python glue (rest) | {1e3 * (total - accounted) / n:.4f} | {100 * (total - accounted) / total:.1f}% |")
    print()
    print("reset stages (setup = map generation, start/goal draw and the ground-truth geodesic field):")
    print("| stage | ms / reset |")
    print("|---|---:|")
    for name, seconds in sorted(reset_stage.items(), key=lambda kv: -kv[1]):
        print(f"| {name} | {1e3 * seconds / len(reset_times):.3f} |")
    return 0
