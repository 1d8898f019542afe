"""Deterministic evaluation of a policy over an episode list (or seeded procedural episodes), in parallel.

Each episode ``i`` runs on a fresh reset with ``seed = base_seed + i`` (and ``episode_index = i`` for lists), so its
outcome does not depend on the worker that runs it or on the other episodes.
"""

from __future__ import annotations

import contextlib
import csv
import json
import multiprocessing as mp
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from macronav.envs import episode
from macronav.envs.config import EPISODE_FIELDS, NavConfig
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
    episode_timeout_s: a worker silent for this long on one episode is stopped and the run fails naming it.
    blank_map: play every decision with the context map all unknown (:class:`BlankMapPolicy`).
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
    episode_timeout_s: float = 1800.0
    blank_map: bool = False


def _resolve_config(policy, config: NavConfig) -> NavConfig:
    """A checkpoint policy's training NavConfig, with this run's map source (docs/method.md §12: same sensor range and
    normalisation at test time as in training)."""
    trained = getattr(policy, "nav_config", None)
    if trained is None:
        return config
    if isinstance(trained, dict):
        trained = NavConfig.from_dict(trained)
    return trained.replace(**{name: getattr(config, name) for name in EPISODE_FIELDS})


def run_episode(env, policy, index: int, seed: int, record: bool = False) -> tuple[EpisodeResult, list[np.ndarray]]:
    """One episode; ``record`` collects a frame per step (the last shows the whole trajectory)."""
    options = {"episode_index": index} if env.config.map_source == "episodes" else {"episode_seed": index}
    frames: list[np.ndarray] = []
    result, _ = episode.run_episode(env, policy, seed=seed, options=options,
                                    on_step=(lambda e: frames.append(e.render_frame())) if record else None)
    return result, frames


_WORKER: dict[str, Any] = {}


class EvaluationError(ChildProcessError):
    """An evaluation that cannot finish: an episode failed, or its worker died; the message names the episode.
    (A ChildProcessError, so an OSError: the command line reports it as an input error, in one line.)"""


def _init_worker(options: EvalOptions) -> None:
    from macronav.evaluation.policies import BlankMapPolicy, resolve_policy  # noqa: PLC0415
    from macronav.envs import NavEnv  # noqa: PLC0415

    policy = resolve_policy(options.policy)
    if options.blank_map:
        policy = BlankMapPolicy(policy)
    env = NavEnv(_resolve_config(policy, options.nav_config))
    check = getattr(policy, "check_env", None)
    if check is not None:
        check(env)
    _WORKER["policy"] = policy
    _WORKER["env"] = env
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

    indices = list(options.episode_indices)
    results: dict[int, EpisodeResult] = {}
    # The policy and its environment are loaded and checked here first, so a mistyped --policy or a broken file
    # is one error in this process, never a pool of workers failing (and being respawned) forever.
    _init_worker(options)
    if options.out_dir is not None:
        (Path(options.out_dir) / "trajectories").mkdir(parents=True, exist_ok=True)
    bar = tqdm(total=len(indices), desc=f"eval {options.policy}", unit="ep", disable=not options.progress)
    try:
        if options.workers <= 1 or len(indices) <= 1:
            for i in indices:
                try:
                    index, result = _work(i)
                except Exception as exc:
                    raise EvaluationError(f"episode {i}: {type(exc).__name__}: {exc}") from exc
                results[index] = result
                bar.update(1)
        else:
            _WORKER.clear()
            for index, result in _run_workers(options, indices):
                results[index] = result
                bar.update(1)
    finally:
        _WORKER.clear()
        bar.close()
    ordered = [results[i] for i in indices]
    if options.out_dir is not None:
        write_outputs(ordered, indices, Path(options.out_dir), options)
    return ordered


def _worker_main(conn, options: EvalOptions) -> None:
    """A worker process: set up once, then run the episode indices it is sent until it receives None."""
    try:
        _init_worker(options)
        conn.send(("ready", None, None))
        while True:
            index = conn.recv()
            if index is None:
                return
            try:
                conn.send(("result",) + _work(index))
            except Exception as exc:  # reported to the parent, which stops the run naming the episode
                conn.send(("error", index, f"{type(exc).__name__}: {exc}"))
                return
    except (EOFError, BrokenPipeError, KeyboardInterrupt):
        return
    except Exception as exc:
        with contextlib.suppress(OSError):
            conn.send(("error", None, f"{type(exc).__name__}: {exc}"))


def _run_workers(options: EvalOptions, indices: list[int]):
    """Yields (index, result) from ``options.workers`` processes, one episode at a time each.

    Raises EvaluationError naming the episode when a worker reports an error, dies (killed, crashed) or stays
    silent for ``options.episode_timeout_s`` (start-up included); the other workers are then stopped. Every wait
    has a bound.
    """
    from multiprocessing.connection import wait  # noqa: PLC0415

    ctx = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")
    pending = list(reversed(indices))
    procs = []
    active = {}  # connection -> [process, current episode or None (starting), deadline]
    try:
        for _ in range(min(options.workers, len(indices))):
            parent, child = ctx.Pipe()
            proc = ctx.Process(target=_worker_main, args=(child, options), daemon=True)
            proc.start()
            child.close()
            procs.append((proc, parent))
            active[parent] = [proc, None, time.monotonic() + options.episode_timeout_s]
        done = 0
        while done < len(indices):
            if not active:
                raise EvaluationError(f"{len(indices) - done} episodes left but no worker running")
            wait(list(active) + [state[0].sentinel for state in active.values()], timeout=5.0)
            now = time.monotonic()
            for conn in list(active):
                proc, current, deadline = active[conn]
                if conn.poll():
                    try:
                        kind, index, payload = conn.recv()
                    except (EOFError, OSError):  # the worker died before (or while) writing its answer
                        proc.join(timeout=2.0)
                        raise EvaluationError(_died(proc, current)) from None
                    if kind == "error":
                        raise EvaluationError(f"{_what(index)}: {payload}")
                    if kind == "result":
                        done += 1
                        yield index, payload
                    nxt = pending.pop() if pending else None
                    conn.send(nxt)
                    if nxt is None:
                        del active[conn]  # told to stop; joined below
                    else:
                        active[conn] = [proc, nxt, now + options.episode_timeout_s]
                elif not proc.is_alive():
                    raise EvaluationError(_died(proc, current))
                elif now > deadline:
                    raise EvaluationError(f"{_what(current)}: no answer from its worker after "
                                          f"{options.episode_timeout_s:.0f} s (worker stopped)")
    finally:
        for proc, conn in procs:
            with contextlib.suppress(OSError, ValueError):
                if proc.is_alive() and conn in active:
                    conn.send(None)
        for proc, conn in procs:
            proc.join(timeout=2.0)
            if proc.is_alive():
                proc.kill()
                proc.join(timeout=2.0)
            conn.close()


def _what(index: int | None) -> str:
    return f"episode {index}" if index is not None else "worker start-up"


def _died(proc, current: int | None) -> str:
    code = proc.exitcode
    how = f"killed by signal {-code}" if code is not None and code < 0 else f"exit code {code}"
    return f"{_what(current)}: the worker process died ({how})"


def write_outputs(results: list[EpisodeResult], indices: list[int], out_dir: Path, options: EvalOptions) -> None:
    """``episodes.csv`` (one row per episode), ``summary.json`` and ``summary.md`` (per level)."""
    from macronav._atomic import atomic_write  # noqa: PLC0415 - a killed run never leaves half a summary

    out_dir.mkdir(parents=True, exist_ok=True)
    with atomic_write(out_dir / "episodes.csv", "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["index", "episode_id", "level", "success", "steps", "path_length_m", "optimal_length_m", "spl"])
        for i, r in zip(indices, results):
            writer.writerow([i, r.episode_id, r.level or "", int(r.success), r.steps, f"{r.path_length:.4f}",
                             f"{r.optimal_length:.4f}", f"{r.spl:.6f}"])
    summary = summarize(results)
    title = options.title or f"policy {options.policy}"
    for name, text in (("summary.json", json.dumps(summary, indent=2)), ("summary.md", markdown_table(summary, title))):
        with atomic_write(out_dir / name, "w") as f:
            f.write(text + "\n")


def default_workers() -> int:
    return max(1, min(len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1, 8))
