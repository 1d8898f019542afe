"""``macronav maps generate|show|stats``: write procedural maps, render a map or an episode, summarise a folder."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from macronav import core
from macronav.maps.episodes_cli import parse_params

_FORMATS = ("png", "npy", "npz", "yaml")
MAX_IMAGE_PIXELS = 1 << 28  # as the core's image reader (kMaxImagePixels)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="action", required=True)
    gen = sub.add_parser("generate", help="write procedural maps to files")
    gen.add_argument("--out", required=True, help="output folder")
    gen.add_argument("--count", type=int, default=1, help="number of maps (seeds SEED, SEED+1, ...)")
    gen.add_argument("--seed", type=int, default=0)
    gen.add_argument("--width", type=int, default=640)
    gen.add_argument("--height", type=int, default=480)
    gen.add_argument("--style", default="dungeon")
    gen.add_argument("--param", action="append", help="generate_map parameter NAME=VALUE (repeatable)")
    gen.add_argument("--format", choices=_FORMATS, default="png", help="png (dungeon-nav colours), npy, npz, yaml")
    gen.add_argument("--resolution", type=float, default=0.2, help="m/cell stored with npz/yaml maps")

    show = sub.add_parser("show", help="render a map file or an episode (start, goal, geodesic path) to PNG")
    show.add_argument("source", help="a map file (.png/.yaml/.npy/.npz) or an episode list (.json)")
    show.add_argument("--episode", type=int, default=0, help="episode index when SOURCE is a list")
    show.add_argument("--out", required=True, help="output PNG")
    show.add_argument("--scale", type=int, default=1, help="pixels per cell")
    show.add_argument("--no-path", action="store_true", help="do not draw the geodesic path")

    lid = sub.add_parser("lidar", help="demo: simulated 3-D LiDAR -> OctoMap -> projected 2-D grid, written as PNG")
    lid.add_argument("source", nargs="?", default=None, help="a map file (default: procedural dungeon, seed 0)")
    lid.add_argument("--out", required=True, help="output PNG: truth | projection side by side")
    lid.add_argument("--bt", default=None, help="also save the octree as this .bt file")
    lid.add_argument("--voxel", type=float, default=0.2, help="octree resolution (m)")
    lid.add_argument("--range", type=float, default=20.0, help="LiDAR range (m)")
    lid.add_argument("--height", type=float, default=0.5, help="sensor height (m)")
    lid.add_argument("--band", type=float, nargs=2, default=(0.3, 1.2), help="projected height band z_min z_max (m); keep z_min above the floor voxels")
    lid.add_argument("--scans", type=int, default=6, help="scans along the geodesic path (start to goal)")

    st = sub.add_parser("stats", help="free area, tortuosity distribution and level counts")
    st.add_argument("source", help="a folder of maps (dungeon-nav N.png or other map files) or an episode list (.json)")
    st.add_argument("--limit", type=int, default=None, help="at most this many maps")


def run(args: argparse.Namespace) -> int:
    # bad input raises; macronav.cli prints it as one line "macronav: error: ..." and exits 2
    return {"generate": _generate, "show": _show, "stats": _stats, "lidar": _lidar}[args.action](args)


def _generate(args) -> int:
    from macronav.core import generate_map  # noqa: PLC0415
    from macronav.maps import GridMap, write_map  # noqa: PLC0415

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    params = parse_params(args.param)
    for k in range(args.count):
        seed = args.seed + k
        grid = generate_map(args.width, args.height, seed, args.style, **params)
        path = out / f"{args.style}_{seed}.{args.format}"
        write_map(GridMap(grid, args.resolution), path)
        print(path)
    return 0


_FREE_RGB = (195, 195, 195)
_WALL_RGB = (127, 127, 127)
_UNKNOWN_RGB = (60, 60, 60)


def render(grid: np.ndarray, scale: int = 1, start=None, goal=None, path: np.ndarray | None = None) -> np.ndarray:
    """RGB uint8 (H * scale, W * scale, 3): free light grey, occupied grey, unknown dark; path blue, start yellow,
    goal red (points in cell units)."""
    img = np.empty(grid.shape + (3,), np.uint8)
    img[core.free_mask(grid)] = _FREE_RGB
    img[grid >= core.FREE_THRESHOLD] = _WALL_RGB
    img[grid < 0] = _UNKNOWN_RGB
    img = np.repeat(np.repeat(img, scale, axis=0), scale, axis=1)
    h, w = img.shape[:2]
    if path is not None and len(path) > 1:
        for a, b in zip(path[:-1], path[1:]):
            n = int(np.ceil(np.hypot(*(b - a)) * scale * 2)) + 1
            t = np.linspace(0.0, 1.0, n)[:, None]
            pts = (a + (b - a) * t) * scale
            xs = np.clip(pts[:, 0].astype(int), 0, w - 1)
            ys = np.clip(pts[:, 1].astype(int), 0, h - 1)
            img[ys, xs] = (30, 90, 230)
    half = max(2, 3 * scale)
    for p, colour in ((start, (255, 217, 0)), (goal, (238, 22, 31))):
        if p is None:
            continue
        x, y = int(p[0] * scale), int(p[1] * scale)
        img[max(0, y - half) : y + half + 1, max(0, x - half) : x + half + 1] = colour
    return img


def _show(args) -> int:
    from macronav import _core, core  # noqa: PLC0415
    from macronav.maps import read_dungeon, read_map  # noqa: PLC0415

    src = Path(args.source)
    start = goal = path = None
    if src.suffix.lower() == ".json":
        from macronav.maps.episodes import clearance_cells, load_episodes  # noqa: PLC0415

        episodes = load_episodes(src)
        if not 0 <= args.episode < len(episodes):
            raise ValueError(f"--episode: {src} holds {len(episodes)} episodes")
        ep = episodes[args.episode]
        gm = ep.load_map()
        start, goal = np.array(ep.start), np.array(ep.goal)
        print(f"{ep.id}: level {ep.level}, geodesic {ep.geodesic:.1f} m, euclidean {ep.euclidean:.1f} m, "
              f"tau {ep.tortuosity:.3f}")
    elif src.suffix.lower() == ".png":
        gm, start, goal = read_dungeon(src, require_markers=False)  # generated maps have no markers
    else:
        gm = read_map(src)
    if start is not None and goal is not None and not args.no_path:
        from macronav.maps.episodes import clearance_cells  # noqa: PLC0415

        field = core.geodesic_field(gm.grid, goal, False, clearance_cells(0.2, gm.resolution))
        if np.isfinite(field[int(start[1]), int(start[0])]):
            path = np.asarray(core.shortest_path(field, start, goal))
    pixels = gm.grid.size * args.scale * args.scale
    if pixels > MAX_IMAGE_PIXELS:
        raise ValueError(f"--scale {args.scale}: a {gm.grid.shape[1]} x {gm.grid.shape[0]} map would render "
                         f"{pixels} pixels, more than {MAX_IMAGE_PIXELS}")
    img = render(gm.grid, args.scale, start, goal, path)
    _core.write_image(args.out, img)
    print(f"wrote {args.out}")
    return 0


def _stats(args) -> int:
    from macronav.maps.episodes import LEVELS, DEFAULT_THRESHOLDS, clearance_cells, load_episodes, measure  # noqa: PLC0415

    src = Path(args.source)
    taus, geos, levels, free_m2 = [], [], [], []
    if src.suffix.lower() == ".json":
        for ep in load_episodes(src)[: args.limit]:
            taus.append(ep.tortuosity)
            geos.append(ep.geodesic)
            levels.append(ep.level)
    else:
        from macronav.maps import read_dungeon, read_map  # noqa: PLC0415

        files = sorted((p for p in src.iterdir() if p.suffix.lower() in (".png", ".yaml", ".yml", ".npy", ".npz")),
                       key=lambda p: (int(p.stem) if p.stem.isdigit() else 1 << 60, p.name))[: args.limit]
        if not files:
            raise FileNotFoundError(f"{src}: no map files")
        for p in files:
            if p.suffix.lower() == ".png":
                gm, start, goal = read_dungeon(p, require_markers=False)  # generated maps have no markers
                m = None if start is None or goal is None else measure(
                    gm.grid, start, goal, gm.resolution, clearance_cells(0.2, gm.resolution), DEFAULT_THRESHOLDS)
                if m is not None:
                    taus.append(m["tortuosity"])
                    geos.append(m["geodesic"])
                    levels.append(m["level"])
            else:
                gm = read_map(p)
            free_m2.append(float(core.free_mask(gm.grid).sum()) * gm.resolution**2)
        print(f"maps: {len(files)}, free area (m^2): mean {np.mean(free_m2):.0f}, min {np.min(free_m2):.0f}, "
              f"max {np.max(free_m2):.0f}")
    if taus:
        q = np.percentile(taus, [0, 25, 50, 75, 90, 100])
        g = np.percentile(geos, [0, 25, 50, 75, 90, 100])
        print("episodes: %d" % len(taus))
        print("tortuosity  min %.3f  p25 %.3f  median %.3f  p75 %.3f  p90 %.3f  max %.3f" % tuple(q))
        print("geodesic m  min %.1f  p25 %.1f  median %.1f  p75 %.1f  p90 %.1f  max %.1f" % tuple(g))
        hist, edges = np.histogram(taus, bins=[1.0, 1.05, 1.1, 1.2, 1.3, 1.5, 2.0, np.inf])
        print("tau histogram: " + ", ".join(f"[{a:g},{b:g}): {n}" for a, b, n in zip(edges[:-1], edges[1:], hist)))
        print("levels: " + ", ".join(f"{lv} {levels.count(lv)}" for lv in LEVELS))
    return 0


def _lidar(args) -> int:
    from macronav import _core, core  # noqa: PLC0415
    from macronav.maps import GridMap, read_dungeon, read_map  # noqa: PLC0415
    from macronav.maps.episodes import clearance_cells  # noqa: PLC0415

    start = goal = None
    if args.source is None:
        gm = GridMap(core.generate_map(640, 480, 0))
    elif Path(args.source).suffix.lower() == ".png":
        gm, start, goal = read_dungeon(args.source, require_markers=False)
        if start is None or goal is None:
            start = goal = None
    else:
        gm = read_map(args.source)
    grid, res = gm.grid, gm.resolution
    clearance = clearance_cells(0.2, res)
    if start is None:  # two far-apart free cells with clearance
        ok = np.argwhere(core.distance_to_obstacle(grid) >= clearance)
        if len(ok) == 0:
            raise ValueError("the map has no free cell with robot clearance")
        start, goal = ok[0][::-1] + 0.5, ok[-1][::-1] + 0.5
    field = core.geodesic_field(grid, goal, False, clearance)
    path = np.asarray(core.shortest_path(field, start, goal)) if np.isfinite(field[int(start[1]), int(start[0])]) else np.array([start])
    poses = path[np.linspace(0, len(path) - 1, max(1, args.scans)).round().astype(int)]
    octo = core.OccupancyMap3D(args.voxel)
    n_points = 0
    for p in poses:
        xy = gm.cell_to_world(p)
        sensor = (float(xy[0]), float(xy[1]), args.height)
        pts = core.simulate_lidar_3d(grid, res, gm.origin, sensor, max_range=args.range)
        octo.insert_point_cloud(pts, sensor, args.range)
        n_points += len(pts)
    proj = octo.project(args.band[0], args.band[1], gm)
    if args.bt:
        octo.save(args.bt)
    img = np.concatenate([render(grid, 1, start, goal, path), np.full((grid.shape[0], 8, 3), 255, np.uint8),
                          render(proj, 1)], axis=1)
    _core.write_image(args.out, img)
    known = proj >= 0
    agree = (core.occupied_mask(proj[known]) == core.occupied_mask(grid[known])).mean() if known.any() else float("nan")
    print(f"{len(poses)} scans, {n_points} points, {octo.num_leaves} leaves; projection: {known.mean():.1%} known, "
          f"{agree:.1%} of known cells agree with the truth; wrote {args.out}")
    return 0
