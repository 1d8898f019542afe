"""Deterministic episode lists by difficulty level.

An episode is a map source, a start and a goal (cell units), its ground-truth geodesic length, Euclidean length and
tortuosity ``tau = geodesic / euclidean``, and a level:

- ``easy``:   geodesic < 70 m and tau < 1.12
- ``hard``:   geodesic >= 95 m or tau >= 1.25
- ``medium``: everything else.

The thresholds were chosen on the marked start/goal pairs of the 200 dungeon-nav test maps (robot clearance 0.2 m):
61 easy, 70 medium, 69 hard (geodesic 31.7..163.2 m, median 79.4 m; tau 1.00..2.93, median 1.09).

Geodesics come from ``macronav.core.geodesic_field`` on the ground truth with the environment's clearance
(``robot_radius / resolution + 0.5`` cells of ``distance_to_obstacle``, centre to centre, i.e. 1.5 cells at
0.2 m/cell), evaluated at the start's cell; every episode is reachable and both ends have that clearance.
Extra seeded pairs (beyond the marked ones on dungeon-nav, and all pairs on procedural maps) are drawn with a
portable SplitMix64 stream, so a list regenerates bit-identically from the command stored in it.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Iterable

import numpy as np

from macronav._atomic import atomic_write_text
from macronav.maps.gridmap import DUNGEON_RESOLUTION, GridMap

LEVELS = ("easy", "medium", "hard")
FORMAT = "macronav-episodes"
VERSION = 1


@dataclass(frozen=True)
class LevelThresholds:
    """Difficulty thresholds (metres, ratio).

    Fields:
        easy_max_geodesic: an easy episode is shorter than this (m).
        easy_max_tortuosity: ... and has tau below this.
        hard_min_geodesic: an episode at least this long (m) is hard.
        hard_min_tortuosity: ... as is one with tau at least this.
    """

    easy_max_geodesic: float = 70.0
    easy_max_tortuosity: float = 1.12
    hard_min_geodesic: float = 95.0
    hard_min_tortuosity: float = 1.25

    def level(self, geodesic: float, tortuosity: float) -> str:
        """The level of one episode."""
        if geodesic >= self.hard_min_geodesic or tortuosity >= self.hard_min_tortuosity:
            return "hard"
        if geodesic < self.easy_max_geodesic and tortuosity < self.easy_max_tortuosity:
            return "easy"
        return "medium"

    def level_codes(self, geodesic: np.ndarray, tortuosity: np.ndarray) -> np.ndarray:
        """Vectorised ``level``: int8 array of indices into LEVELS."""
        hard = (geodesic >= self.hard_min_geodesic) | (tortuosity >= self.hard_min_tortuosity)
        easy = (geodesic < self.easy_max_geodesic) & (tortuosity < self.easy_max_tortuosity) & ~hard
        return np.where(hard, 2, np.where(easy, 0, 1)).astype(np.int8)


DEFAULT_THRESHOLDS = LevelThresholds()


@dataclass
class Episode:
    """One navigation episode.

    Fields:
        id: unique name, e.g. ``"dungeon-test-17"`` or ``"procedural-100004-a"``.
        map: the map source, ``{"kind": "file", "path": "maps/17.png", "sha256": "...", "format": "dungeon"}``
            (``path`` relative to the list file's folder unless absolute; ``format`` ``"dungeon"`` reads the PNG
            with read_dungeon, ``"map"`` with read_map), ``{"kind": "dungeon", "split": "test", "index": 17}``
            (a file of the dungeon-nav data set, found through MACRONAV_DUNGEON_ROOT) or
            ``{"kind": "procedural", "style": "dungeon", "width": W, "height": H, "seed": S, "params": {...}}``.
        start, goal: ``(x, y)`` in cell units.
        resolution: metres per cell.
        geodesic: ground-truth geodesic start-goal length (m), with robot clearance.
        euclidean: straight-line start-goal distance (m).
        tortuosity: geodesic / euclidean.
        level: ``"easy"``, ``"medium"`` or ``"hard"``.
        marked: True for the start/goal marked in a dungeon-nav file, False for a seeded pair.
    """

    id: str
    map: dict
    start: tuple[float, float]
    goal: tuple[float, float]
    resolution: float
    geodesic: float
    euclidean: float
    tortuosity: float
    level: str
    marked: bool = False

    def load_map(self, dungeon_root=None) -> GridMap:
        """The episode's ground-truth map (dungeon-nav file or regenerated procedural map)."""
        return load_map_source(self.map, dungeon_root)

    def to_json(self) -> dict:
        d = asdict(self)
        d["map"] = {k: v for k, v in d["map"].items() if not k.startswith("_")}
        d["start"] = [float(v) for v in self.start]
        d["goal"] = [float(v) for v in self.goal]
        return d


_SHA256_CACHE: dict[tuple[str, int, int], str] = {}
MAX_PROCEDURAL_SIDE = 1 << 14  # as NavConfig's map_width / map_height
MAX_LIST_BYTES = 256 << 20  # an episode list of 600 episodes is ~0.3 MB


def file_sha256(path: Path) -> str:
    """Hex sha256 of a file (cached by path, size and mtime: one map serves many episodes)."""
    import hashlib  # noqa: PLC0415

    st = path.stat()
    key = (str(path), st.st_size, st.st_mtime_ns)
    if key not in _SHA256_CACHE:
        digest = hashlib.sha256()
        with open(path, "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                digest.update(block)
        _SHA256_CACHE[key] = digest.hexdigest()
    return _SHA256_CACHE[key]


def file_map_source(map_path, list_dir, fmt: str = "dungeon") -> dict:
    """A ``{"kind": "file"}`` map source for ``map_path``: its path relative to ``list_dir`` (the folder of the
    episode list that will name it) when one exists, else absolute, and its sha256."""
    import os  # noqa: PLC0415

    map_path = Path(map_path).resolve()
    try:
        stored = Path(os.path.relpath(map_path, Path(list_dir).resolve())).as_posix()
    except ValueError:  # another drive (Windows)
        stored = map_path.as_posix()
    return {"kind": "file", "path": stored, "sha256": file_sha256(map_path), "format": fmt}


def _load_file_source(source: dict) -> GridMap:
    from macronav.maps.files import read_dungeon, read_map  # noqa: PLC0415

    if not isinstance(source.get("path"), str) or not source["path"]:
        raise ValueError(f"map: a 'file' map source needs a 'path', got {source!r}")
    path = Path(source["path"])
    base = source.get("_list_dir")
    if not path.is_absolute() and base is not None:
        path = Path(base) / path
    if not path.is_file():
        where = f" (relative to the episode list's folder {base})" if base is not None else ""
        raise FileNotFoundError(f"{path}: map file named by the episode list not found{where}")
    want = source.get("sha256")
    if want is not None and file_sha256(path) != want:
        raise ValueError(f"{path}: map file differs from the one the episode list was made with (sha256 "
                         f"{file_sha256(path)[:12]}..., list has {str(want)[:12]}...)")
    fmt = source.get("format", "dungeon")
    if fmt == "dungeon":
        return read_dungeon(path)[0]
    if fmt == "map":
        return read_map(path)
    raise ValueError(f"map: unknown file map format {fmt!r} (expected 'dungeon' or 'map')")


def load_map_source(source: dict, dungeon_root=None) -> GridMap:
    """Loads the map a ``map`` dict describes (see Episode.map)."""
    if not isinstance(source, dict):
        raise ValueError(f"map: expected a map source dict, got {type(source).__name__}")
    kind = source.get("kind")
    if kind == "file":
        return _load_file_source(source)
    if kind == "dungeon":
        from macronav.maps.files import dungeon_root as find_root, read_dungeon  # noqa: PLC0415

        split, index = source.get("split"), source.get("index")
        if split not in ("train", "test") or isinstance(index, bool) or not isinstance(index, int) or index < 0:
            raise ValueError(f"map: a dungeon map source needs split 'train' or 'test' and an index >= 0, got "
                             f"{str(source)[:120]}")
        root = Path(dungeon_root) if dungeon_root is not None else find_root()
        if root is None:
            raise FileNotFoundError("dungeon-nav maps not found: set MACRONAV_DUNGEON_ROOT or pass dungeon_root")
        return read_dungeon(root / split / f"{index}.png")[0]
    if kind == "procedural":
        from macronav.core import generate_map  # noqa: PLC0415

        try:
            width, height, seed = (source[k] for k in ("width", "height", "seed"))
            params = source.get("params", {})
            if not all(isinstance(v, int) and not isinstance(v, bool) for v in (width, height, seed)) \
                    or not isinstance(params, dict):
                raise TypeError
        except (KeyError, TypeError):
            raise ValueError(f"map: a procedural map source needs integer width, height and seed (and a params "
                             f"dict), got {str(source)[:120]}") from None
        if not (0 < width <= MAX_PROCEDURAL_SIDE and 0 < height <= MAX_PROCEDURAL_SIDE):
            raise ValueError(f"map: procedural map size {width} x {height} beyond 1..{MAX_PROCEDURAL_SIDE} cells")
        grid = generate_map(width, height, seed, source.get("style", "dungeon"), **params)
        return GridMap(grid, float(source.get("resolution", DUNGEON_RESOLUTION)))
    raise ValueError(f"map: unknown map source kind {kind!r} (expected 'file', 'dungeon' or 'procedural')")


def _is_finite_number(v) -> bool:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return False
    try:
        return math.isfinite(float(v))
    except OverflowError:  # a 400-digit integer
        return False


def load_episodes(path) -> list[Episode]:
    """Reads an episode list JSON (the dict written by ``macronav episodes make``, or a bare list of episodes)."""
    path = Path(path)
    if path.exists() and not path.is_file():  # a FIFO would block the read, a device never end it
        raise ValueError(f"{path}: not a regular file, so not an episode list")
    if path.is_file() and path.stat().st_size > MAX_LIST_BYTES:
        raise ValueError(f"{path}: {path.stat().st_size} bytes, over the episode-list limit of {MAX_LIST_BYTES}")
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise FileNotFoundError(f"{path}: no such file") from None
    except (OSError, ValueError, RecursionError) as e:  # RecursionError: JSON nested absurdly deep
        raise ValueError(f"{path}: not a valid episode list ({type(e).__name__}: {e})") from None
    items = data.get("episodes") if isinstance(data, dict) else data
    if not isinstance(items, list):
        raise ValueError(f"{path}: expected a list of episodes under 'episodes'")
    episodes = []
    list_dir = str(path.resolve().parent)
    for i, item in enumerate(items):
        try:
            ep = Episode(**{**item, "start": tuple(item["start"]), "goal": tuple(item["goal"])})
        except (TypeError, KeyError) as e:
            raise ValueError(f"{path}: episode {i} is malformed ({e})") from None
        if not isinstance(ep.map, dict):
            raise ValueError(f"{path}: episode {i} has no map source dict")
        for name in ("start", "goal"):
            point = getattr(ep, name)
            if len(point) != 2 or not all(_is_finite_number(v) for v in point):
                raise ValueError(f"{path}: episode {i}: '{name}' must be two finite numbers, got {str(point)[:60]}")
        for name in ("resolution", "geodesic", "euclidean", "tortuosity"):
            if not _is_finite_number(getattr(ep, name)):
                raise ValueError(f"{path}: episode {i}: '{name}' must be a finite number, got "
                                 f"{str(getattr(ep, name))[:60]}")
        if ep.map.get("kind") == "file":  # relative paths are relative to the list file, wherever it is run from
            ep.map = {**ep.map, "_list_dir": list_dir}
        if ep.level not in LEVELS:
            raise ValueError(f"{path}: episode {i} has unknown level {ep.level!r}")
        episodes.append(ep)
    return episodes


# --------------------------------------------------------------------------------------------- generation


class _SplitMix64:
    """Portable random stream (same algorithm as the C++ core's SplitMix64)."""

    _MASK = (1 << 64) - 1

    def __init__(self, seed: int):
        self.state = seed & self._MASK

    def next(self) -> int:
        self.state = (self.state + 0x9E3779B97F4A7C15) & self._MASK
        z = self.state
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & self._MASK
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & self._MASK
        return z ^ (z >> 31)

    def below(self, n: int) -> int:
        limit = self._MASK - (self._MASK + 1) % n  # largest multiple of n, minus one
        while True:
            x = self.next()
            if x <= limit:
                return x % n


@dataclass(frozen=True)
class EpisodeConfig:
    """How ``make_episodes`` measures and draws episodes.

    Fields:
        thresholds: level thresholds.
        robot_radius_m: robot radius (m); clearance = radius / resolution + 0.5 cells of distance_to_obstacle.
        min_geodesic_m: seeded pairs shorter than this are rejected (the marked ones are all kept).
        per_level: target episode count per level; marked episodes come first, seeded pairs fill the rest.
        seed: seed of the seeded pairs (and the procedural map seeds: map seed = seed + index).
        width, height, style, params: procedural map size (cells), style and generate_map parameters.
        resolution: m/cell of procedural maps.
        pairs_per_map: seeded pairs drawn from one map before moving to the next.
    """

    thresholds: LevelThresholds = field(default_factory=LevelThresholds)
    robot_radius_m: float = 0.2
    min_geodesic_m: float = 20.0
    per_level: int = 200
    seed: int = 0
    width: int = 640
    height: int = 480
    style: str = "dungeon"
    params: dict = field(default_factory=dict)
    resolution: float = DUNGEON_RESOLUTION
    pairs_per_map: int = 1


def clearance_cells(robot_radius_m: float, resolution: float) -> float:
    """distance_to_obstacle (cells, centre to centre) a robot pose needs: radius plus half a cell."""
    return robot_radius_m / resolution + 0.5


def measure(grid: np.ndarray, start, goal, resolution: float, clearance: float, thresholds: LevelThresholds,
            goal_field: np.ndarray | None = None, dist: np.ndarray | None = None) -> dict | None:
    """Geodesic (m), Euclidean (m), tortuosity and level of one pair, or None when unreachable / too tight.
    ``goal_field`` (geodesic_field to goal with ``clearance``) and ``dist`` (distance_to_obstacle) may be passed in."""
    from macronav import core  # noqa: PLC0415

    start = np.asarray(start, dtype=np.float64)
    goal = np.asarray(goal, dtype=np.float64)
    dist = core.distance_to_obstacle(grid) if dist is None else dist
    for p in (start, goal):
        if dist[int(p[1]), int(p[0])] < clearance:
            return None
    f = core.geodesic_field(grid, goal, False, clearance) if goal_field is None else goal_field
    geo_cells = float(f[int(start[1]), int(start[0])])
    euc_cells = float(np.hypot(*(start - goal)))
    if not math.isfinite(geo_cells) or euc_cells <= 0:
        return None
    geo, euc = geo_cells * resolution, euc_cells * resolution
    tau = max(geo / euc, 1.0)
    return {"geodesic": geo, "euclidean": euc, "tortuosity": tau, "level": thresholds.level(geo, tau)}


def _round(v: float) -> float:
    return float(round(v, 4))


def _episode(eid: str, source: dict, start, goal, resolution: float, m: dict, marked: bool) -> Episode:
    return Episode(
        id=eid,
        map=source,
        start=(float(start[0]), float(start[1])),
        goal=(float(goal[0]), float(goal[1])),
        resolution=float(resolution),
        geodesic=_round(m["geodesic"]),
        euclidean=_round(m["euclidean"]),
        tortuosity=_round(m["tortuosity"]),
        level=m["level"],
        marked=marked,
    )


def draw_pair(grid: np.ndarray, rng: _SplitMix64, resolution: float, clearance: float, cfg: EpisodeConfig,
              wanted: Iterable[str]) -> tuple[np.ndarray, np.ndarray, dict] | None:
    """One seeded (start, goal) pair of cell centres whose level is in ``wanted`` (the first wanted level that the
    map offers, in the given order), or None. The goal is uniform among cells with clearance, the start uniform
    among reachable cells of the chosen level."""
    from macronav import core  # noqa: PLC0415

    dist = core.distance_to_obstacle(grid)
    ok = np.flatnonzero(dist.ravel() >= clearance)
    if ok.size == 0:
        return None
    gi = int(ok[rng.below(ok.size)])
    h, w = grid.shape
    goal = np.array([gi % w + 0.5, gi // w + 0.5])
    f = core.geodesic_field(grid, goal, False, clearance)
    rows, cols = np.nonzero(np.isfinite(f) & (dist >= clearance))
    if rows.size == 0:
        return None
    geo = f[rows, cols].astype(np.float64) * resolution
    euc = np.hypot(cols + 0.5 - goal[0], rows + 0.5 - goal[1]) * resolution
    valid = (geo >= cfg.min_geodesic_m) & (euc > 0)
    tau = np.maximum(geo / np.where(euc > 0, euc, 1.0), 1.0)
    codes = cfg.thresholds.level_codes(geo, tau)
    for level in wanted:
        idx = np.flatnonzero(valid & (codes == LEVELS.index(level)))
        if idx.size:
            k = int(idx[rng.below(idx.size)])
            start = np.array([cols[k] + 0.5, rows[k] + 0.5])
            m = measure(grid, start, goal, resolution, clearance, cfg.thresholds, goal_field=f, dist=dist)
            if m is not None and m["level"] == level:
                return start, goal, m
    return None


def _wanted(counts: dict[str, int], per_level: int) -> list[str]:
    """Levels still short of per_level, most lacking first (ties in LEVELS order)."""
    short = [lv for lv in LEVELS if counts[lv] < per_level]
    return sorted(short, key=lambda lv: (counts[lv] - per_level, LEVELS.index(lv)))


def make_dungeon_episodes(root, split: str, cfg: EpisodeConfig, indices: list[int] | None = None,
                          max_rounds: int = 50, list_dir=None) -> list[Episode]:
    """Episodes on dungeon-nav ``root/split``: every map's marked pair (kept while its level has room), then seeded
    pairs cycling over the maps until each level holds ``cfg.per_level`` (or ``max_rounds`` passes).

    ``list_dir``: the folder of the list file to be written; when given, each episode names its map file by path
    (relative to it) and sha256 instead of by data-set split and index."""
    from macronav.maps.files import read_dungeon  # noqa: PLC0415

    root = Path(root)
    if indices is None:
        indices = sorted(int(p.stem) for p in (root / split).glob("*.png") if p.stem.isdigit())
    if not indices:
        raise FileNotFoundError(f"{root / split}: no dungeon-nav maps (N.png) found")
    maps = {}
    episodes: list[Episode] = []
    counts = {lv: 0 for lv in LEVELS}
    clearance = clearance_cells(cfg.robot_radius_m, DUNGEON_RESOLUTION)
    sources = {}
    for i in indices:
        gm, start, goal = read_dungeon(root / split / f"{i}.png")
        maps[i] = gm.grid
        sources[i] = ({"kind": "dungeon", "split": split, "index": i} if list_dir is None
                      else file_map_source(root / split / f"{i}.png", list_dir))
        m = measure(gm.grid, start, goal, gm.resolution, clearance, cfg.thresholds)
        if m is None or counts[m["level"]] >= cfg.per_level:
            continue
        counts[m["level"]] += 1
        episodes.append(_episode(f"dungeon-{split}-{i}", sources[i], start, goal, gm.resolution, m, True))
    rng = _SplitMix64(cfg.seed)
    for rnd in range(max_rounds):
        for i in indices:
            wanted = _wanted(counts, cfg.per_level)
            if not wanted:
                return episodes
            pair = draw_pair(maps[i], rng, DUNGEON_RESOLUTION, clearance, cfg, wanted)
            if pair is None:
                continue
            start, goal, m = pair
            counts[m["level"]] += 1
            episodes.append(_episode(f"dungeon-{split}-{i}-s{rnd}", sources[i], start, goal, DUNGEON_RESOLUTION, m,
                                     False))
    return episodes


def make_procedural_episodes(cfg: EpisodeConfig, max_maps: int | None = None) -> list[Episode]:
    """Seeded pairs on procedural maps with seeds ``cfg.seed, cfg.seed + 1, ...`` until each level holds
    ``cfg.per_level`` episodes (at most ``max_maps`` maps, default 20 x the total)."""
    from macronav.core import generate_map  # noqa: PLC0415

    clearance = clearance_cells(cfg.robot_radius_m, cfg.resolution)
    counts = {lv: 0 for lv in LEVELS}
    episodes: list[Episode] = []
    limit = max_maps if max_maps is not None else 20 * 3 * cfg.per_level
    rng = _SplitMix64(cfg.seed)
    for k in range(limit):
        seed = cfg.seed + k
        grid = generate_map(cfg.width, cfg.height, seed, cfg.style, **cfg.params)
        source = {"kind": "procedural", "style": cfg.style, "width": cfg.width, "height": cfg.height, "seed": seed,
                  "params": dict(cfg.params)}
        if cfg.resolution != DUNGEON_RESOLUTION:
            source["resolution"] = cfg.resolution
        for j in range(cfg.pairs_per_map):
            wanted = _wanted(counts, cfg.per_level)
            if not wanted:
                return episodes
            pair = draw_pair(grid, rng, cfg.resolution, clearance, cfg, wanted)
            if pair is None:
                continue
            start, goal, m = pair
            counts[m["level"]] += 1
            episodes.append(_episode(f"procedural-{seed}-{j}", source, start, goal, cfg.resolution, m, False))
    return episodes


def level_counts(episodes: Iterable[Episode]) -> dict[str, int]:
    counts = {lv: 0 for lv in LEVELS}
    for ep in episodes:
        counts[ep.level] += 1
    return counts


def write_episodes(path, episodes: list[Episode], command: str, cfg: EpisodeConfig, source: str) -> None:
    """Writes the list with its command, configuration and per-level counts (deterministic JSON)."""
    doc = {
        "format": FORMAT,
        "version": VERSION,
        "command": command,
        "source": source,
        "config": {
            "thresholds": asdict(cfg.thresholds),
            "robot_radius_m": cfg.robot_radius_m,
            "min_geodesic_m": cfg.min_geodesic_m,
            "per_level": cfg.per_level,
            "seed": cfg.seed,
        },
        "counts": level_counts(episodes),
        "episodes": [ep.to_json() for ep in episodes],
    }
    if source == "procedural":
        doc["config"].update({"width": cfg.width, "height": cfg.height, "style": cfg.style, "params": cfg.params,
                              "resolution": cfg.resolution, "pairs_per_map": cfg.pairs_per_map})
    atomic_write_text(path, json.dumps(doc, indent=1) + "\n")
