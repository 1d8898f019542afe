"""``python -m macronav.bench decide``: decision latency of ``macronav.deploy.Planner.plan`` on one core.

For each preset (``small``: the small policy trunk and small ViT at the default 128 px context; ``paper``: the
paper's trunk, 6 layers x 128, and its ViT, 224 px, P = 8, d = 512, L = 6), a policy with random weights (timing
does not depend on the weights) is exported to ONNX and run by onnxruntime, and the same torch model runs beside it
(one thread each). Inputs are recorded beliefs of NavEnv episodes on 640 x 480 procedural maps (random valid
actions, so the maps are partly explored and the robot is anywhere), replayed through ``Planner.plan`` in episode
order (visited marks and LSTM state carried). The process pins itself to one core (``--core``, as
``taskset -c 0``). Reported: median and p99 of the whole decision, and the median of each stage: candidates
(sampling), graph (kNN line of sight), utilities (frontier mask + visible frontier counts), context (context map +
goal token), features (node features; with the ``extended`` set, the belief cost-to-go prior's geodesic field),
network (onnxruntime or torch), glue (validation, conversions: the rest). The process
CPU time of each decision is reported beside the wall clock: on a shared machine it leaves out the time the process
waited for its core.

``--checkpoint PATH`` adds the shipped checkpoint (its own observation config) as a third preset.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from macronav._atomic import atomic_write_text
from macronav.deploy.planner import BREAKDOWN

# The paper's real-robot table: 0.036 ± 0.020 s planning time per decision on a Jetson Orin (Unitree Go2, FAST-LIO2).
PAPER_ORIN_MS = 36.0


def record_states(nav, decisions: int, seed: int) -> list[list[dict]]:
    """Episodes of planner inputs (belief copy, robot, goal, driven path in cells) from NavEnv with random valid
    actions, ``decisions`` inputs in all."""
    from macronav.envs import NavEnv  # noqa: PLC0415

    env = NavEnv(nav)
    rng = np.random.default_rng(seed)
    episodes, total, episode = [], 0, 0
    while total < decisions:
        obs, _ = env.reset(seed=seed + episode)
        run, seen, done = [], 1, False
        while not done and total + len(run) < decisions:
            traj = env.trajectory
            run.append({"grid": env.belief.copy(), "robot": env.robot_xy, "goal": env.goal_xy,
                        "path": traj[seen - 1:-1] if len(traj) > seen else None, "resolution": env.resolution})
            seen = len(traj)
            obs, _, terminated, truncated, _ = env.step(int(rng.choice(np.flatnonzero(obs["action_mask"]))))
            done = terminated or truncated
        episodes.append(run)
        total += len(run)
        episode += 1
    return episodes


def time_planner(planner, episodes: list[list[dict]], passes: int) -> dict:
    """Per-decision seconds: total and per stage, over ``passes`` replays of the recorded episodes."""
    totals, cpu, stages = [], [], {k: [] for k in BREAKDOWN}
    for _ in range(passes):
        for run in episodes:
            planner.reset()
            for state in run:
                res = state["resolution"]
                path = None if state["path"] is None else state["path"] * res
                t0, c0 = time.perf_counter(), time.process_time()
                _, info = planner.plan(state["grid"], res, (0.0, 0.0), state["robot"] * res, state["goal"] * res,
                                       path=path)
                totals.append(time.perf_counter() - t0)
                cpu.append(time.process_time() - c0)
                for k in BREAKDOWN:
                    stages[k].append(info["timings"][k])
    ms = lambda v: float(np.median(v) * 1e3)  # noqa: E731
    return {"n": len(totals), "median_ms": ms(totals), "p99_ms": float(np.percentile(totals, 99) * 1e3),
            "cpu_median_ms": ms(cpu), "cpu_p99_ms": float(np.percentile(cpu, 99) * 1e3),
            **{f"{k}_ms": ms(v) for k, v in stages.items()}}


def preset_model(preset: str):
    """(random-weight PolicyModel, NavConfig) of a preset at the default observation config."""
    import torch  # noqa: PLC0415

    from macronav.envs import NavConfig  # noqa: PLC0415
    from macronav.envs.config import NODE_FEATURE_SETS  # noqa: PLC0415
    from macronav.models.policy import policy_config  # noqa: PLC0415
    from macronav.models.registry import build_context_branch  # noqa: PLC0415
    from macronav.rl.sac import PolicyModel  # noqa: PLC0415

    nav = NavConfig(context_size=224) if preset == "paper" else NavConfig()
    torch.manual_seed(0)
    branch = build_context_branch("vit-scratch", preset=preset, context_size=nav.context_size, freeze=False)
    model = PolicyModel(policy_config(preset), len(NODE_FEATURE_SETS[nav.node_features]), nav.max_nodes,
                        nav.context_size, branch)
    return model.eval(), nav


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m macronav.bench decide", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--presets", default="small,paper", help="comma-separated: small, paper")
    parser.add_argument("--checkpoint", default=None, help="also time this checkpoint (e.g. checkpoints/small-ssl.pt)")
    parser.add_argument("--decisions", type=int, default=60, help="recorded decisions per preset (small)")
    parser.add_argument("--paper-decisions", type=int, default=12, help="recorded decisions for the paper preset")
    parser.add_argument("--passes", type=int, default=2, help="replays of the recorded decisions")
    parser.add_argument("--backends", default="onnxruntime,torch", help="comma-separated: onnxruntime, torch")
    parser.add_argument("--core", type=int, default=None, help="pin to this CPU (default: the first allowed one)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", type=Path, default=None, help="also write the rows as JSON")
    args = parser.parse_args(argv)

    if hasattr(os, "sched_setaffinity"):
        core = args.core if args.core is not None else min(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {core})
    import torch  # noqa: PLC0415

    from macronav.deploy.export import export_checkpoint, export_model  # noqa: PLC0415
    from macronav.deploy.planner import Planner  # noqa: PLC0415
    from macronav.deploy.runtime import TorchDecider  # noqa: PLC0415
    from macronav.rl.agent import CheckpointPolicy  # noqa: PLC0415

    torch.set_num_threads(1)
    backends = [b for b in args.backends.split(",") if b]
    jobs = [(p, None) for p in args.presets.split(",") if p]
    if args.checkpoint:
        jobs.append((f"checkpoint {Path(args.checkpoint).name}", args.checkpoint))
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, checkpoint in jobs:
            if checkpoint:
                policy = CheckpointPolicy(checkpoint)
                model, nav = policy.model, policy.nav_config
                export_checkpoint(checkpoint, Path(tmp) / "ckpt")
                folder = Path(tmp) / "ckpt"
            else:
                model, nav = preset_model(name)
                folder = Path(tmp) / name
                export_model(model, nav, folder)
            nav = nav.replace(map_source="procedural", episodes=None, map_width=640, map_height=480)
            n = args.paper_decisions if name == "paper" else args.decisions
            episodes = record_states(nav, n, args.seed)
            params = sum(p.numel() for p in model.parameters())
            for backend in backends:
                if backend == "onnxruntime":
                    planner = Planner(folder, seed=args.seed)
                else:
                    planner = Planner.from_decider(TorchDecider(model=model, nav_config=nav), nav, seed=args.seed)
                time_planner(planner, episodes[:1], 1)  # warm-up (allocations, onnxruntime's first run)
                row = {"preset": name, "backend": backend, "params": params, "context": nav.context_size,
                       **time_planner(planner, episodes, args.passes)}
                rows.append(row)
                print(f"{name:>24} {backend:>11}: median {row['median_ms']:.2f} ms, p99 {row['p99_ms']:.2f} ms "
                      f"({row['n']} decisions)", flush=True)

    print()
    print(f"one core (affinity {sorted(os.sched_getaffinity(0)) if hasattr(os, 'sched_getaffinity') else '?'}), "
          "640 x 480 procedural maps, torch threads 1, onnxruntime intra-op threads 1")
    if hasattr(os, "getloadavg"):
        print("load average (1, 5, 15 min): " + ", ".join(f"{v:.2f}" for v in os.getloadavg()))
    print()
    print("wall-clock median and p99 per decision, CPU time (what the decision costs one core, without the time it "
          "waited for the core on a busy machine), wall-clock median per stage, all in ms")
    print()
    print("| preset | backend | params | median | p99 | CPU median | CPU p99 | " + " | ".join(BREAKDOWN) + " |")
    print("|---|---|---:|---:|---:|---:|---:|" + "---:|" * len(BREAKDOWN))
    for r in rows:
        print(f"| {r['preset']} | {r['backend']} | {r['params'] / 1e6:.2f} M | {r['median_ms']:.2f} | "
              f"{r['p99_ms']:.2f} | {r['cpu_median_ms']:.2f} | {r['cpu_p99_ms']:.2f} | "
              + " | ".join(f"{r[k + '_ms']:.2f}" for k in BREAKDOWN) + " |")
    print(f"| paper, real robot (Jetson Orin; 0.036 ± 0.020 s) | – | – | {PAPER_ORIN_MS:.0f} | – | – | – |"
          + " – |" * len(BREAKDOWN))
    if args.json:
        atomic_write_text(args.json, json.dumps(rows, indent=2) + "\n")
    return 0
