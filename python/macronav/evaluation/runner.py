"""Deterministic evaluation of a policy over an episode list (or seeded procedural episodes), in parallel.

Each episode ``i`` runs on a fresh reset with ``seed = base_seed + i`` (and ``episode_index = i`` for lists), so its
outcome does not depend on the worker that runs it or on the other episodes.
"""

from __future__ import annotations

import csv
import json
import multiprocessing as mp
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from macronav.envs.config import NavConfig
from macronav.evaluation.metrics import EpisodeResult, markdown_table, summarize


@dataclass
class EvalOptions:
    """What to run and what to write.

    policy: baseline name or ``checkpoint:PATH``.
    nav_config: environment configuration (its map source decides the episodes).
    episode_indices: which episodes (list positions, or procedural episode seeds) to run.
    workers: processes (1 runs in this process).
    out_dir: where the CSV, tables, PNGs and GIF go (None: write nothing).
    png_indices: episodes whose final trajectory is saved as PNG.
    gif_index: the episode recorded frame by frame as a GIF (None: no GIF).
    base_seed: reset seed of episode i is base_seed + i (candidate sampling draws from it).
    progress: show a tqdm progress bar.
    """

    policy: str
    nav_config: NavConfig
    episode_indices: list[int]
    workers: int = 1
    out_dir: Path | None = None
    png_indices: set[int] = field(default_factory=set)
    gif_index: int | None = None
    base_seed: int = 0
    progress: bool = True
    title: str = ""


def _resolve_config(policy, config: NavConfig) -> NavConfig:
    """A checkpoint policy's training NavConfig, with this run's map source (SPEC §8 [avoid]: same sensor range and
    normalisation at test time as in training)."""
    trained = getattr(policy, "nav_config", None)
    if trained is None:
        return config
    if isinstance(trained, dict):
        trained = NavConfig.from_dict(trained)
    keep = ("map_source", "episodes", "dungeon_root", "dungeon_split", "map_width", "map_height", "map_style",
            "map_params", "procedural_seed_offset", "min_goal_distance_m", "max_goal_distance_m", "max_steps")
    return trained.replace(**{name: getattr(config, name) for name in keep})


def run_episode(env, policy, index: int, seed: int, record: bool = False) -> tuple[EpisodeResult, list[np.ndarray]]:
    """One episode; ``record`` collects a frame per step (the last shows the whole trajectory)."""
    options = {"episode_index": index} if env.config.map_source == "episodes" else {"episode_seed": index}
    obs, info = env.reset(seed=seed, options=options)
    policy.reset(env)
    frames = [env.render_frame()] if record else []
    terminated = truncated = False
    steps = 0
    while not (terminated or truncated):
        obs, _, terminated, truncated, info = env.step(policy.act(obs, env))
        steps += 1
        if record:
            frames.append(env.render_frame())
    result = EpisodeResult(
        episode_id=info["episode_id"],
        level=info.get("level"),
        success=bool(info["is_success"]),
        path_length=float(info["path_length"]),
        optimal_length=float(info["optimal_length"]),
        steps=steps,
    )
    return result, frames


_WORKER: dict[str, Any] = {}


def _init_worker(options: EvalOptions) -> None:
    from macronav.baselines import make_policy  # noqa: PLC0415
    from macronav.envs import NavEnv  # noqa: PLC0415

    policy = make_policy(options.policy)
    _WORKER["policy"] = policy
    _WORKER["env"] = NavEnv(_resolve_config(policy, options.nav_config))
    _WORKER["options"] = options


def _work(index: int) -> tuple[int, EpisodeResult]:
    from macronav.envs.render import save_gif, save_png  # noqa: PLC0415

    options: EvalOptions = _WORKER["options"]
    env, policy = _WORKER["env"], _WORKER["policy"]
    want_gif = options.out_dir is not None and index == options.gif_index
    want_png = options.out_dir is not None and index in options.png_indices
    result, frames = run_episode(env, policy, index, options.base_seed + index, record=want_gif)
    if want_png:
        frame = frames[-1] if frames else env.render_frame()
        save_png(frame, Path(options.out_dir) / "trajectories" / f"{index:04d}_{_safe(result.episode_id)}.png")
    if want_gif:
        save_gif(frames, Path(options.out_dir) / f"episode_{index:04d}.gif")
    return index, result


def _safe(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in name)


def evaluate(options: EvalOptions) -> list[EpisodeResult]:
    """Runs every episode of ``options``; returns results in episode order and writes the outputs."""
    from tqdm import tqdm  # noqa: PLC0415

    if options.out_dir is not None:
        (Path(options.out_dir) / "trajectories").mkdir(parents=True, exist_ok=True)
    indices = list(options.episode_indices)
    results: dict[int, EpisodeResult] = {}
    bar = tqdm(total=len(indices), desc=f"eval {options.policy}", unit="ep", disable=not options.progress)
    if options.workers <= 1:
        _init_worker(options)
        try:
            for i in indices:
                index, result = _work(i)
                results[index] = result
                bar.update(1)
        finally:
            _WORKER.clear()
    else:
        ctx = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")
        with ctx.Pool(options.workers, initializer=_init_worker, initargs=(options,)) as pool:
            for index, result in pool.imap_unordered(_work, indices, chunksize=1):
                results[index] = result
                bar.update(1)
    bar.close()
    ordered = [results[i] for i in indices]
    if options.out_dir is not None:
        write_outputs(ordered, indices, Path(options.out_dir), options)
    return ordered


def write_outputs(results: list[EpisodeResult], indices: list[int], out_dir: Path, options: EvalOptions) -> None:
    """``episodes.csv`` (one row per episode), ``summary.json`` and ``summary.md`` (per level)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    with open(out_dir / "episodes.csv", "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["index", "episode_id", "level", "success", "steps", "path_length_m", "optimal_length_m", "spl"])
        for i, r in zip(indices, results):
            writer.writerow([i, r.episode_id, r.level or "", int(r.success), r.steps, f"{r.path_length:.4f}",
                             f"{r.optimal_length:.4f}", f"{r.spl:.6f}"])
    summary = summarize(results)
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    title = options.title or f"policy {options.policy}"
    (out_dir / "summary.md").write_text(markdown_table(summary, title) + "\n")


def default_workers() -> int:
    return max(1, min(len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1, 8))
