"""Pre-training data: context maps of partial beliefs from simulated exploration, stored as int8 shards.

Each sample is what the policy's encoder really sees: the 1-channel belief context (free +1, unknown 0,
occupied -1), rendered by ``core.render_context`` in a robot-centred window (``window_cells``, 512 cells =
102.4 m by default, as ``NavConfig.context_window_m``) at ``size`` pixels (128 = ``NavConfig.context_size``).
The goal is not part of it (the policy adds a goal token of its own), so there is no goal channel.

Two simulators (``DataConfig.sim``):

- ``"env"`` (default): the environment itself. One :class:`macronav.envs.NavEnv` episode per map (the
  dungeon-nav map's marked start and goal, or a drawn pair on a procedural map), driven by a behaviour drawn
  per episode from ``behaviours`` (the classical baselines: frontier, optimistic, random, greedy), with
  ``epsilon`` random actions mixed in. The env scans at every vertex of the driven path and at most
  ``NavConfig.scan_spacing_m`` apart, exactly as during RL, and each sample is the env's own ``context``
  observation, snapshotted at a decision step with probability ``snapshot_p`` once the robot has moved at least
  ``min_move_cells`` since the last snapshot (so consecutive snapshots are not near-copies).
- ``"paths"`` (the previous data): trajectories down a ground-truth geodesic field from random starts, scans every
  ``scan_spacing_cells``, snapshots at random scan indices.

Shards: ``DIR/{split}-{k:05d}.npy``, int8 ``(n, S, S)`` holding ``round(127 * v)`` for ``v`` in [-1, 1];
``DIR/manifest.json`` lists shards, counts, sources and every generation setting.

Map splits (never the dungeon-nav ``test`` folder, never procedural seeds below 1_000_000):

- ``train``: dungeon-nav ``train`` maps except the held-out tail; procedural seeds ``1_000_000 + k``.
- ``val``: the last ``VAL_DUNGEON_MAPS`` dungeon-nav train maps (by number); procedural seeds ``VAL_SEED_BASE + k``.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Iterator

import numpy as np

from macronav import seeds
from macronav._atomic import atomic_write
from macronav.maps.files import is_plain_file_name, read_json_file, read_npy_header, require_regular_file

SCALE = 127
MANIFEST = "manifest.json"
DATA_FORMAT = "macronav-ssl-data"
TRAIN_SEED_BASE = seeds.SSL_TRAIN.start  # the seed table: macronav/seeds.py (both inside the training range)
VAL_SEED_BASE = seeds.SSL_VAL.start
VAL_DUNGEON_MAPS = 100


def quantize(context: np.ndarray) -> np.ndarray:
    """int8 storage of a context in [-1, 1] (clipped): ``round(x * SCALE)``; divide by ``SCALE`` to read it back."""
    return np.rint(np.clip(context, -1.0, 1.0) * SCALE).astype(np.int8)


@dataclass(frozen=True)
class DataConfig:
    """How context maps are simulated.

    Attributes:
        size: context map side ``S`` in pixels (encoder input size; 128 = ``NavConfig.context_size``).
        window_cells: side of the robot-centred belief window, cells (512 = 102.4 m at 0.2 m/cell).
        sim: ``"env"`` (NavEnv episodes driven by baseline behaviours) or ``"paths"`` (ground-truth paths).
        behaviours: ``"name:weight,..."`` mix of ``macronav.baselines`` policies, one drawn per episode (env).
        epsilon: per-episode probabilities of a random action instead of the behaviour's, one drawn per episode.
        snapshot_p: probability of keeping a decision step's context (env).
        min_move_cells: distance the robot must have moved since the last snapshot (env; 7.5 = 1.5 m).
        max_steps: decision steps per episode (env; ``NavConfig.max_steps``).
        sensor_range_cells: LiDAR range, cells (100 = 20 m).
        n_beams: LiDAR beams per scan.
        scan_spacing_cells: distance between scans along a trajectory, cells (paths; 7.5 = 1.5 m; the env
            scans at ``NavConfig.scan_spacing_m``).
        clearance_cells: robot clearance used for start/goal cells and paths (1 = 0.2 m).
        trajectories_per_map: trajectories simulated on each map (paths; one shared geodesic field).
        snapshots_per_trajectory: context maps taken from each trajectory, at distinct random scan indices (paths).
        map_width, map_height: size of procedural maps, cells.
        map_style: ``core.generate_map`` style of procedural maps.
    """

    size: int = 128
    window_cells: int = 512
    sim: str = "env"
    behaviours: str = "frontier:0.25,optimistic:0.3,random:0.3,greedy:0.15"
    epsilon: tuple[float, ...] = (0.0, 0.1, 0.25)
    snapshot_p: float = 0.5
    min_move_cells: float = 7.5
    max_steps: int = 128
    sensor_range_cells: float = 100.0
    n_beams: int = 720
    scan_spacing_cells: float = 7.5
    clearance_cells: float = 1.0
    trajectories_per_map: int = 4
    snapshots_per_trajectory: int = 4
    map_width: int = 640
    map_height: int = 480
    map_style: str = "dungeon"

    def __post_init__(self) -> None:
        for name in ("size", "window_cells", "n_beams", "trajectories_per_map", "snapshots_per_trajectory", "map_width", "map_height"):
            v = getattr(self, name)
            if not isinstance(v, (int, np.integer)) or v <= 0:
                raise ValueError(f"DataConfig.{name} must be a positive integer, got {v!r}")
        for name in ("sensor_range_cells", "scan_spacing_cells"):
            if not getattr(self, name) > 0:
                raise ValueError(f"DataConfig.{name} must be positive, got {getattr(self, name)!r}")
        if not self.clearance_cells >= 0:
            raise ValueError(f"DataConfig.clearance_cells must be >= 0, got {self.clearance_cells!r}")
        if self.sim not in ("env", "paths"):
            raise ValueError(f"DataConfig.sim must be 'env' or 'paths', got {self.sim!r}")
        object.__setattr__(self, "epsilon", tuple(float(e) for e in self.epsilon))
        if not self.epsilon or any(not 0 <= e <= 1 for e in self.epsilon):
            raise ValueError(f"DataConfig.epsilon must be probabilities, got {self.epsilon!r}")
        if not 0 < self.snapshot_p <= 1 or self.min_move_cells < 0 or self.max_steps <= 0:
            raise ValueError("DataConfig needs 0 < snapshot_p <= 1, min_move_cells >= 0 and max_steps > 0")
        self.behaviour_mix()  # validates the names and weights

    def behaviour_mix(self) -> tuple[list[str], np.ndarray]:
        """``(names, probabilities)`` of :attr:`behaviours`."""
        names, weights = [], []
        for item in filter(None, (t.strip() for t in self.behaviours.split(","))):
            name, _, w = item.partition(":")
            if name not in ("frontier", "optimistic", "random", "greedy", "oracle"):
                raise ValueError(f"DataConfig.behaviours: unknown behaviour {name!r}")
            names.append(name)
            weights.append(float(w) if w else 1.0)
        weights = np.asarray(weights, dtype=np.float64)
        if not names or (weights < 0).any() or weights.sum() <= 0:
            raise ValueError(f"DataConfig.behaviours needs positive weights, got {self.behaviours!r}")
        return names, weights / weights.sum()

    @property
    def samples_per_map(self) -> int:
        """Expected samples per map, used to plan how many maps to simulate."""
        if self.sim == "env":
            return 30
        return self.trajectories_per_map * self.snapshots_per_trajectory


# ---------------------------------------------------------------- map sources


def _numbered_pngs(folder: Path) -> list[Path]:
    files = [p for p in folder.glob("*.png")]

    def key(p: Path) -> tuple[int, str]:
        m = re.fullmatch(r"(\d+)", p.stem)
        return (int(m.group(1)) if m else 1 << 60, p.name)

    return sorted(files, key=key)


def dungeon_files(root: str | Path, split: str) -> list[Path]:
    """The dungeon-nav train maps of ``split`` (``"train"`` or ``"val"``) under ``root`` (dataset root or its ``train``).

    Refuses a ``test`` folder: test maps must never reach pre-training.
    """
    root = Path(root)
    folder = root / "train" if (root / "train").is_dir() else root
    if folder.name == "test" or (folder / "test").is_dir() and not (root / "train").is_dir():
        raise ValueError(f"--maps {root}: refusing the dungeon-nav test folder (test maps never enter pre-training)")
    if not folder.is_dir():
        raise ValueError(f"--maps {root}: not a folder")
    files = _numbered_pngs(folder)
    if len(files) < 2:
        raise ValueError(f"--maps {root}: needs at least two PNG maps, found {len(files)}")
    n_val = min(VAL_DUNGEON_MAPS, max(1, len(files) // 20))
    return files[:-n_val] if split == "train" else files[-n_val:]


def read_dungeon_grid(path: Path) -> np.ndarray:
    """Ground truth int8 (H, W) of a dungeon-nav PNG via ``macronav.maps.read_dungeon``.

    Falls back to the README's colour rule when ``macronav.maps`` is absent: grey (127, 127, 127) is occupied,
    every other colour (floor, start and goal markers) is free.
    """
    try:
        from macronav.maps import read_dungeon  # noqa: PLC0415
    except ImportError:
        from PIL import Image  # noqa: PLC0415

        rgb = np.asarray(Image.open(path).convert("RGB"), dtype=np.int16)
        wall = np.all(np.abs(rgb - 127) <= 8, axis=-1)
        return np.where(wall, np.int8(100), np.int8(0)).astype(np.int8)
    gridmap = read_dungeon(path)[0]
    return np.ascontiguousarray(gridmap.grid, dtype=np.int8)


@dataclass(frozen=True)
class MapJob:
    """One map to simulate: ``kind`` ``"dungeon"`` (``ref`` = PNG path) or ``"procedural"`` (``ref`` = seed)."""

    kind: str
    ref: str
    seed: int  # trajectory seed
    variant: int = 0  # k-th use of the same dungeon map: 0 = its marked start and goal, > 0 = a drawn pair

    def load(self, config: DataConfig) -> np.ndarray:
        if self.kind == "dungeon":
            return read_dungeon_grid(Path(self.ref))
        from macronav import core  # noqa: PLC0415

        return core.generate_map(config.map_width, config.map_height, int(self.ref), config.map_style)


def plan_jobs(sources: list[str], n_samples: int, split: str, config: DataConfig, seed: int) -> list[MapJob]:
    """Map jobs giving at least ``n_samples`` samples, spread evenly over ``sources`` (folders or ``"procedural"``)."""
    if not sources:
        raise ValueError("--maps needs at least one source")
    # 50% spare maps: short trajectories give fewer snapshots; generation stops at n_samples.
    n_maps = math.ceil(1.5 * n_samples / config.samples_per_map) + 1
    rng = np.random.default_rng([seed, 0 if split == "train" else 1])
    per_source = [n_maps // len(sources) + (i < n_maps % len(sources)) for i in range(len(sources))]
    jobs: list[MapJob] = []
    for src, count in zip(sources, per_source):
        if src == "procedural":
            base = TRAIN_SEED_BASE if split == "train" else VAL_SEED_BASE
            offsets = rng.choice(VAL_SEED_BASE - TRAIN_SEED_BASE, size=count, replace=False)
            refs = [str(base + int(o)) for o in offsets]
        else:
            files = dungeon_files(src, split)
            picks = rng.permutation(len(files))
            picks = np.concatenate([picks] * math.ceil(count / len(files)))[:count] if count else picks[:0]
            refs = [str(files[int(i)]) for i in picks]
        kind = "procedural" if src == "procedural" else "dungeon"
        uses: dict[str, int] = {}
        for r in refs:
            jobs.append(MapJob(kind, r, 0, uses.get(r, 0) if kind == "dungeon" else 0))
            uses[r] = uses.get(r, 0) + 1
    order = rng.permutation(len(jobs))
    seeds = rng.integers(0, 2**31 - 1, size=len(jobs))
    return [MapJob(jobs[i].kind, jobs[i].ref, int(s), jobs[i].variant) for i, s in zip(order, seeds)]


# ---------------------------------------------------------------- simulation


def _free_cells(mask: np.ndarray) -> np.ndarray:
    rows, cols = np.nonzero(mask)
    return np.stack([cols + 0.5, rows + 0.5], axis=1)


def resample_polyline(path: np.ndarray, spacing: float) -> np.ndarray:
    """Points every ``spacing`` along the polyline ``path (m, 2)``, first and last vertex included: ``(k, 2)``."""
    path = np.asarray(path, dtype=np.float64)
    if len(path) < 2:
        return path.copy()
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    if arc[-1] <= 0:
        return path[:1].copy()
    stations = np.append(np.arange(0.0, arc[-1], spacing), arc[-1])
    x = np.interp(stations, arc, path[:, 0])
    y = np.interp(stations, arc, path[:, 1])
    return np.stack([x, y], axis=1)


def simulate_map(truth: np.ndarray, config: DataConfig, seed: int) -> np.ndarray:
    """Context maps ``int8 (k, S, S)`` (``round(127 v)``) from exploring ``truth`` along seeded trajectories.

    ``k <= samples_per_map``; fewer when the map has too little free space or trajectories are short.
    """
    from macronav import core  # noqa: PLC0415

    rng = np.random.default_rng(seed)
    clear = core.distance_to_obstacle(truth, True) >= max(config.clearance_cells, 1e-6)
    cells = _free_cells(clear)
    out: list[np.ndarray] = []
    if len(cells) < 2:
        return np.zeros((0, config.size, config.size), dtype=np.int8)
    goal = cells[rng.integers(len(cells))]
    field = core.geodesic_field(truth, goal, False, config.clearance_cells)
    reachable = _free_cells(np.isfinite(field) & clear)
    if len(reachable) < 2:
        return np.zeros((0, config.size, config.size), dtype=np.int8)
    for _ in range(config.trajectories_per_map):
        start = reachable[rng.integers(len(reachable))]
        poses = resample_polyline(core.shortest_path(field, start), config.scan_spacing_cells)
        # Stop at a random point so that late snapshots are not always near the same goal.
        poses = poses[: max(1, int(rng.integers(1, len(poses) + 1)))]
        k = min(config.snapshots_per_trajectory, len(poses))
        shots = set(int(i) for i in rng.choice(len(poses), size=k, replace=False))
        belief = np.full(truth.shape, -1, dtype=np.int8)
        for i, pose in enumerate(poses):
            core.simulate_scan(truth, belief, pose, config.sensor_range_cells, config.n_beams)
            if i in shots:
                ctx = core.render_context(belief, pose, config.window_cells, config.size)
                out.append(quantize(ctx))
    return np.stack(out) if out else np.zeros((0, config.size, config.size), dtype=np.int8)


_ENVS: dict = {}


def _nav_env(config: DataConfig):
    """One NavEnv per process and data config: context window and size from ``config``, the rest NavConfig defaults."""
    # Every field the env is built from: a key without the map size reused the first config's maps for the next.
    key = (config.size, config.window_cells, config.max_steps, config.sensor_range_cells, config.n_beams,
           config.map_width, config.map_height, config.map_style)
    if key not in _ENVS:
        from macronav.envs import NavConfig, NavEnv  # noqa: PLC0415

        _ENVS[key] = NavEnv(NavConfig(
            context_size=config.size, context_window_m=config.window_cells * 0.2, max_steps=config.max_steps,
            sensor_range_m=config.sensor_range_cells * 0.2, n_beams=config.n_beams, procedural_seed_offset=0,
            map_width=config.map_width, map_height=config.map_height, map_style=config.map_style,
            record_timings=False))
    return _ENVS[key]


def start_episode(job: MapJob, config: DataConfig, seed: int):
    """Reset the process's NavEnv on ``job``'s map: ``(env, obs)``. Dungeon maps use their marked start and goal;
    procedural maps (seed ``job.ref``) a start-goal pair drawn by the env. A dungeon map simulated again
    (``job.variant > 0``) gets a drawn start-goal pair too, so that repeated maps do not repeat episodes."""
    env = _nav_env(config)
    if job.kind == "dungeon":
        from macronav.envs.sources import clearance_cells, draw_start_goal  # noqa: PLC0415
        from macronav.maps import read_dungeon  # noqa: PLC0415

        gridmap, start, goal = read_dungeon(Path(job.ref))
        if job.variant:
            grid = np.ascontiguousarray(gridmap.grid, dtype=np.int8)
            res = float(gridmap.resolution)
            start, goal, _ = draw_start_goal(grid, clearance_cells(env.config.robot_radius_m, res),
                                             env.config.min_goal_distance_m / res, None,
                                             np.random.default_rng([seed, job.variant]))
        obs, _ = env.reset(seed=seed, options={
            "grid": np.ascontiguousarray(gridmap.grid, dtype=np.int8), "start": start, "goal": goal,
            "resolution": float(gridmap.resolution), "episode_id": f"dungeon-{Path(job.ref).stem}"})
    else:
        obs, _ = env.reset(seed=seed, options={"episode_seed": int(job.ref)})
    return env, obs


def behaviour_policy(name: str, seed: int):
    """A :mod:`macronav.baselines` policy for data generation (random ones seeded by ``seed``)."""
    from macronav.baselines import make_policy  # noqa: PLC0415

    if name == "random":
        return make_policy("random", seed=seed)
    if name == "optimistic":
        return make_policy("optimistic", coarsen=4)  # a coarser field: same behaviour class, 4x cheaper
    return make_policy(name)


def explore_episode(job: MapJob, config: DataConfig, seed: int, visit=None) -> dict:
    """Run one NavEnv episode on ``job`` under a drawn behaviour. ``visit(env, obs, step)`` (if given) is called
    at every decision step, the reset included. Returns ``{"behaviour", "epsilon", "steps", "success"}``."""
    rng = np.random.default_rng(seed)
    names, probs = config.behaviour_mix()
    name = names[int(rng.choice(len(names), p=probs))]
    epsilon = config.epsilon[int(rng.integers(len(config.epsilon)))]
    env, obs = start_episode(job, config, int(rng.integers(2**31 - 1)))
    policy = behaviour_policy(name, int(rng.integers(2**31 - 1)))
    policy.reset(env)
    step, done, success = 0, False, False
    while True:
        if visit is not None:
            visit(env, obs, step)
        if done:
            break
        valid = np.flatnonzero(obs["action_mask"])
        if epsilon and rng.random() < epsilon:
            action = int(valid[rng.integers(len(valid))])
        else:
            action = int(policy.act(obs, env))
        obs, _, terminated, truncated, _ = env.step(action)
        step += 1
        done = terminated or truncated
        success = success or terminated
    return {"behaviour": name, "epsilon": epsilon, "steps": step, "success": success}


def simulate_env_map(job: MapJob, config: DataConfig) -> np.ndarray:
    """Context maps ``int8 (k, S, S)`` (``round(127 v)``): NavEnv ``context`` snapshots of one episode on ``job``."""
    rng = np.random.default_rng([job.seed, 1])
    out: list[np.ndarray] = []
    last = [None]

    def visit(env, obs, step):
        pose = env.robot_xy
        if last[0] is not None and np.hypot(*(pose - last[0])) < config.min_move_cells:
            return
        if rng.random() < config.snapshot_p:
            out.append(quantize(obs["context"][0]))
            last[0] = pose

    try:
        explore_episode(job, config, job.seed, visit)
    except RuntimeError:  # a procedural map without an admissible start-goal pair
        pass
    return np.stack(out) if out else np.zeros((0, config.size, config.size), dtype=np.int8)


def _run_job(args: tuple[MapJob, DataConfig]) -> np.ndarray:
    job, config = args
    if config.sim == "env":
        return simulate_env_map(job, config)
    return simulate_map(job.load(config), config, job.seed)


def generate(
    sources: list[str],
    n_samples: int,
    split: str,
    config: DataConfig,
    seed: int,
    workers: int = 1,
    progress: bool = True,
    start: tuple[int, int] = (0, 0),
    already: int = 0,
) -> Iterator[tuple[int, np.ndarray]]:
    """Yield ``(job index, int8 samples (k, S, S))`` per map job until ``n_samples`` samples exist in all.

    The map order is fixed by ``seed`` and each job is seeded, so the stream is independent of ``workers``. A resumed
    run passes ``start = (job, offset)``, the stream position of its first missing sample (the first ``offset``
    samples of that job are dropped), and ``already``, the samples written before it."""
    from tqdm import tqdm  # noqa: PLC0415

    first_job, offset = start
    jobs = plan_jobs(sources, n_samples, split, config, seed)  # the plan depends on the whole n, not what is left
    bar = tqdm(total=n_samples, initial=already, desc=f"ssl-data {split}", unit="sample", disable=not progress)
    todo = [(j, config) for j in jobs[first_job:]]

    def blocks() -> Iterator[np.ndarray]:
        if workers > 1:
            import multiprocessing as mp  # noqa: PLC0415

            with mp.get_context("spawn").Pool(workers) as pool:  # leaving the block terminates the workers
                yield from pool.imap(_run_job, todo, chunksize=2)
        else:
            for item in todo:
                yield _run_job(item)

    produced = already
    stream = blocks()
    try:
        for index, block in enumerate(stream, start=first_job):
            if index == first_job and offset:
                block = block[offset:]
            produced += len(block)
            bar.update(len(block))
            yield index, block
            if produced >= n_samples:
                break
    finally:
        stream.close()
        bar.close()


# ---------------------------------------------------------------- shards


class ShardWriter:
    """Collects int8 samples and writes ``{split}-{k:05d}.npy`` shards of ``shard_size`` samples.

    Blocks added with their stream position (``add(block, job=j)``, the job's samples from ``offset``) let the
    writer record, after each shard, where the stream stands: ``{split}-progress.json`` (atomic, beside the
    shards) holds the run's settings, the shards written and the position of the next sample, so a killed run
    resumes there (:func:`write_split`) and gives the same shards as an uninterrupted one."""

    def __init__(self, out: Path, split: str, shard_size: int, settings: dict | None = None,
                 shards: list[dict] | None = None, position: tuple[int, int] = (0, 0)) -> None:
        self.out, self.split, self.shard_size = Path(out), split, shard_size
        self.out.mkdir(parents=True, exist_ok=True)
        self.settings = settings
        self.buffer: list[tuple[int, int, np.ndarray]] = []  # (job, offset of block[0] in that job, block)
        self.buffered = 0
        self.shards: list[dict] = list(shards or [])
        self.count = sum(sh["count"] for sh in self.shards)
        self.position = tuple(position)  # stream position of the first sample not yet in a shard

    def add(self, block: np.ndarray, limit: int | None = None, job: int | None = None, offset: int = 0) -> None:
        if limit is not None:
            block = block[: max(0, limit - self.count - self.buffered)]
        if job is not None and not self.buffer:  # the first sample not in a shard is this block's, or a later job's
            self.position = (job, offset) if len(block) else (job + 1, 0)
        if len(block):
            self.buffer.append((job if job is not None else -1, offset, block))
            self.buffered += len(block)
        while self.buffered >= self.shard_size:
            self._flush(self.shard_size)

    def _take(self, n: int) -> np.ndarray:
        parts, left = [], n
        while left:
            job, offset, block = self.buffer[0]
            part, rest = block[:left], block[left:]
            parts.append(part)
            left -= len(part)
            if len(rest):
                self.buffer[0] = (job, offset + len(part), rest)
                self.position = (job, offset + len(part))
            else:
                self.buffer.pop(0)
                self.position = (job + 1, 0) if not self.buffer else self.buffer[0][:2]
        self.buffered -= n
        return np.concatenate(parts) if len(parts) > 1 else parts[0]

    def _flush(self, n: int) -> None:
        chunk = self._take(n)
        name = f"{self.split}-{len(self.shards):05d}.npy"
        with atomic_write(self.out / name) as f:
            np.save(f, np.ascontiguousarray(chunk, dtype=np.int8))
        self.shards.append({"file": name, "count": int(len(chunk))})
        self.count += len(chunk)
        if self.settings is not None:
            with atomic_write(progress_path(self.out, self.split), "w") as f:
                json.dump({"settings": self.settings, "shards": self.shards, "next": list(self.position)}, f)

    def close(self) -> dict:
        if self.buffered:
            self._flush(self.buffered)
        return {"shards": self.shards, "count": self.count}


def progress_path(out: str | Path, split: str) -> Path:
    return Path(out) / f"{split}-progress.json"


def write_split(out: str | Path, split: str, sources: list[str], n: int, config: DataConfig, seed: int,
                shard_size: int, workers: int = 1, progress: bool = True) -> dict:
    """Simulate ``n`` samples of ``split`` into shards under ``out``; returns the split's manifest entry.

    Resumable: a ``{split}-progress.json`` left by a killed run with the same settings is continued from its last
    shard (the shards are then identical to an uninterrupted run's); one with other settings is refused, so data
    of two recipes never mix. The progress file is removed once the split is complete."""
    settings = {"split": split, "sources": list(sources), "n": int(n), "config": config_dict(config),
                "seed": int(seed), "shard_size": int(shard_size)}
    shards, position = [], (0, 0)
    path = progress_path(out, split)
    if path.exists():
        try:
            state = read_json_file(path, MAX_MANIFEST_BYTES)
            stored, shards, position = state["settings"], state["shards"], tuple(int(v) for v in state["next"])
        except (ValueError, KeyError, TypeError) as err:
            raise ValueError(f"{path}: not a progress file of macronav ssl-data ({err}); remove it to start "
                             f"{split} again") from None
        as_stored = json.loads(json.dumps(settings))  # tuples become lists, as in the file
        if stored != as_stored:
            changed = sorted(k for k in as_stored if stored.get(k) != as_stored[k])
            raise ValueError(f"{path}: an unfinished run with other settings ({', '.join(changed)}) is in "
                             f"{out}; rerun it with its settings, or choose another --out")
        for shard in shards:
            if not (Path(out) / shard["file"]).is_file():
                raise ValueError(f"{path}: lists {shard['file']}, which is missing; remove {path.name} to start "
                                 f"{split} again")
        print(f"{split}: resuming after {sum(sh['count'] for sh in shards)} samples in {len(shards)} shards")
    writer = ShardWriter(Path(out), split, shard_size, settings=settings, shards=shards, position=position)
    if writer.count < n:
        for job, block in generate(sources, n, split, config, seed, workers, progress=progress, start=position,
                                   already=writer.count):
            writer.add(block, limit=n, job=job, offset=position[1] if job == position[0] else 0)
    entry = writer.close()
    path.unlink(missing_ok=True)
    return entry


def write_manifest(out: Path, manifest: dict) -> None:
    with atomic_write(Path(out) / MANIFEST, "w") as f:
        f.write(json.dumps(manifest, indent=2))


def write_arrays(out: str | Path, splits: dict[str, np.ndarray], meta: dict | None = None, shard_size: int = 4096) -> dict:
    """Write float context maps ``(n, S, S)`` in [-1, 1] per split as shards + manifest (tests, imports)."""
    out = Path(out)
    manifest = {"format": DATA_FORMAT, "version": 1, "scale": SCALE, "splits": {}, **(meta or {})}
    size = None
    for split, arr in splits.items():
        arr = np.asarray(arr, dtype=np.float32)
        if arr.ndim != 3 or arr.shape[1] != arr.shape[2]:
            raise ValueError(f"split {split!r}: expected (n, S, S) maps, got {arr.shape}")
        size = arr.shape[1]
        writer = ShardWriter(out, split, shard_size)
        writer.add(quantize(arr))
        manifest["splits"][split] = writer.close()
    manifest.setdefault("size", size)
    write_manifest(out, manifest)
    return manifest


MAX_MANIFEST_BYTES = 16 << 20  # a manifest lists ~100 bytes per shard; 86 k samples make a few hundred shards


def read_manifest(data_dir: str | Path) -> dict:
    """The checked manifest of a data folder: a regular JSON file of at most MAX_MANIFEST_BYTES whose splits list
    shards by plain file names inside the folder, with non-negative counts. ValueError naming the folder or the file
    when missing or malformed."""
    path = Path(data_dir) / MANIFEST
    if not path.exists():
        raise ValueError(f"--data {data_dir}: no {MANIFEST} (write one with `macronav ssl-data`)")
    manifest = read_json_file(path, MAX_MANIFEST_BYTES)
    if not isinstance(manifest, dict) or manifest.get("format") != DATA_FORMAT or not isinstance(
            manifest.get("splits"), dict):
        raise ValueError(f"{path}: not a {DATA_FORMAT} manifest")
    for split, entry in manifest["splits"].items():
        shards = entry.get("shards") if isinstance(entry, dict) else None
        if not isinstance(shards, list):
            raise ValueError(f"{path}: split {split!r} has no list of shards")
        for shard in shards:
            name = shard.get("file") if isinstance(shard, dict) else None
            count = shard.get("count") if isinstance(shard, dict) else None
            if not is_plain_file_name(name):
                raise ValueError(f"{path}: split {split!r}: a shard's 'file' must name a file in this folder, "
                                 f"got {name!r}")
            if not isinstance(count, int) or isinstance(count, bool) or count < 0:
                raise ValueError(f"{path}: split {split!r}: shard {name}: 'count' must be an integer >= 0, "
                                 f"got {count!r}")
    return manifest


class ShardedMaps:
    """Read-only int8 ``(n, S, S)`` samples spread over memory-mapped shards; ``maps[idx]`` gathers an index array
    (or a slice) into one array, so a large data set stays in the page cache instead of the process's memory."""

    def __init__(self, parts: list[np.ndarray]) -> None:
        if not parts:
            raise ValueError("ShardedMaps needs at least one shard")
        self.parts = parts
        self.starts = np.cumsum([0] + [len(p) for p in parts])
        self.shape = (int(self.starts[-1]), *parts[0].shape[1:])
        self.dtype = parts[0].dtype
        self.ndim = len(self.shape)

    def __len__(self) -> int:
        return self.shape[0]

    def __getitem__(self, idx) -> np.ndarray:
        if isinstance(idx, slice):
            idx = np.arange(*idx.indices(len(self)))
        idx = np.asarray(idx, dtype=np.int64)
        if idx.ndim == 0:
            return self[idx[None]][0]
        if idx.size and (idx.min() < 0 or idx.max() >= len(self)):
            raise IndexError(f"index out of range for {len(self)} samples")
        out = np.empty((len(idx), *self.shape[1:]), dtype=self.dtype)
        shard = np.searchsorted(self.starts, idx, side="right") - 1
        for k in np.unique(shard):
            sel = np.flatnonzero(shard == k)
            out[sel] = self.parts[int(k)][idx[sel] - self.starts[int(k)]]
        return out


def load_shard(path: str | Path, count: int | None = None, size: int | None = None,
               mmap: bool = False) -> np.ndarray:
    """One shard: an int8 ``(n, S, S)`` .npy file (``n == count`` and ``S == size`` where given), memory-mapped when
    ``mmap``. Its header is checked against the file's size before numpy maps or allocates anything; ValueError
    naming the file for anything else (a FIFO or device, another dtype or shape, a truncated or corrupt file)."""
    path = Path(path)
    require_regular_file(path)  # a FIFO would block np.load
    with open(path, "rb") as f:
        shape, dtype, nbytes = read_npy_header(f, path)
        available = path.stat().st_size - f.tell()
    expected = f"int8 ({'n' if count is None else f'n={count}'}, {size or 'S'}, {size or 'S'})"
    if (dtype != np.int8 or len(shape) != 3 or shape[1] != shape[2] or (count is not None and shape[0] != count)
            or (size is not None and shape[1] != size)):
        raise ValueError(f"{path}: expected {expected}, got {dtype} {shape}")
    if nbytes > available:
        raise ValueError(f"{path}: header declares {shape} ({nbytes} bytes) but the file holds {available}: "
                         f"truncated or corrupt")
    try:
        return np.load(path, mmap_mode="r" if mmap else None, allow_pickle=False)
    except (ValueError, OSError, EOFError) as e:
        raise ValueError(f"{path}: corrupt .npy file ({e})") from None


def load_split(data_dir: str | Path, split: str, mmap: bool = False) -> "np.ndarray | ShardedMaps":
    """All samples of ``split`` as int8 ``(n, S, S)`` (divide by :data:`SCALE` for [-1, 1]); ``mmap=True`` returns
    a :class:`ShardedMaps` over memory-mapped shards instead of one array in memory."""
    manifest = read_manifest(data_dir)
    if split not in manifest["splits"]:
        raise ValueError(f"--data {data_dir}: manifest has no {split!r} split (has {sorted(manifest['splits'])})")
    parts = []
    for shard in manifest["splits"][split]["shards"]:
        parts.append(load_shard(Path(data_dir) / shard["file"], shard["count"], mmap=mmap))
    if not parts:
        raise ValueError(f"--data {data_dir}: split {split!r} is empty")
    if mmap:
        return ShardedMaps(parts)
    return np.concatenate(parts)


def config_dict(config: DataConfig) -> dict:
    return asdict(config)
