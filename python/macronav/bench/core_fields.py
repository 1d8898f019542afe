"""Distance, sampling, geodesic and context operations of the core against peers, same inputs, same run.

Peers (optional bench dependencies, imported lazily):
- geodesic_field: ``skfmm.distance`` (scikit-fmm, second order) on the same map, obstacles masked, from a
  circle of radius 1 around the goal; our relative error against it is printed in the row's note;
- sample_waypoints (K=20, radius 15 cells = 3 m at 0.2 m/px, clearance 1 cell): numpy rejection sampling
  on a full-map ``scipy.ndimage.distance_transform_edt`` with ``scipy.ndimage.label`` reachability;
- distance_to_obstacle: ``scipy.ndimage.distance_transform_edt``;
- render_context (window 192 cells -> 64 px): numpy window extraction and block mean (an integer factor,
  so that the block mean is the exact area resampling); with ``keep_obstacles`` (the environment's default
  window, 512 cells -> 128 px), the same block mean and a numpy block "any occupied" on top.
Each row reports per-map medians (median over maps); the peer's result is checked against ours.
"""

from __future__ import annotations

import numpy as np

from macronav import core
from macronav.bench.common import Row, median_ms

UNKNOWN, FREE, OCC = -1, 0, 100
SAMPLE_K = 20
SAMPLE_RADIUS = 15.0
SAMPLE_CLEARANCE = 1.0
CONTEXT_WINDOW = 192
CONTEXT_SIZE = 64
KEEP_WINDOW, KEEP_SIZE = 512, 128  # NavConfig's default context: 102.4 m at 0.2 m per cell, 128 px
SKFMM_RADIUS = 1.0


# ------------------------------------------------------------------ inputs
def _robot_cells(grid: np.ndarray, n: int, seed: int) -> np.ndarray:
    """``n`` seeded cell centres (x, y) with at least 2 cells of clearance (free space, not a pocket edge)."""
    rows, cols = np.nonzero(core.distance_to_obstacle(grid) >= 2.0)
    pick = np.random.default_rng(seed).choice(len(rows), size=n, replace=len(rows) < n)
    return np.stack([cols[pick] + 0.5, rows[pick] + 0.5], 1)


def _goal(grid: np.ndarray) -> tuple[float, float]:
    """The free cell with the largest clearance: inside the main free space of a building map."""
    r, c = np.unravel_index(np.argmax(core.distance_to_obstacle(grid)), grid.shape)
    return (c + 0.5, r + 0.5)


def _blocking(grid: np.ndarray) -> np.ndarray:
    return (grid >= 65) | (grid < 0)


# ------------------------------------------------------------------ peers
def _skfmm_phi(grid: np.ndarray, goal) -> np.ma.MaskedArray:
    """scikit-fmm input: zero level set a circle of SKFMM_RADIUS around the goal, non-free cells masked."""
    rows, cols = np.mgrid[0 : grid.shape[0], 0 : grid.shape[1]]
    phi = np.hypot(cols + 0.5 - goal[0], rows + 0.5 - goal[1]) - SKFMM_RADIUS
    masked = np.ma.MaskedArray(phi, mask=~((grid >= 0) & (grid < 25)))
    return masked


def _edt(ndimage, grid: np.ndarray) -> np.ndarray:
    """distance_to_obstacle's definition with scipy: unknown and occupied block, the border ring blocks."""
    return ndimage.distance_transform_edt(np.pad(~_blocking(grid), 1, constant_values=False))[1:-1, 1:-1]


def _numpy_rejection_sampling(ndimage, grid, center, radius, k, clearance, rng) -> np.ndarray:
    """Rejection sampling in the disk on a full-map clearance map, reachability by connected components."""
    ok = (grid >= 0) & (grid < 25) & (_edt(ndimage, grid) >= clearance)
    r0, r1 = max(0, int(center[1] - radius) - 1), min(grid.shape[0], int(center[1] + radius) + 2)
    c0, c1 = max(0, int(center[0] - radius) - 1), min(grid.shape[1], int(center[0] + radius) + 2)
    rows, cols = np.mgrid[r0:r1, c0:c1]
    disk = np.hypot(cols + 0.5 - center[0], rows + 0.5 - center[1]) <= radius
    window = ok[r0:r1, c0:c1] & disk
    cr, cc = int(center[1]) - r0, int(center[0]) - c0
    seeded = window.copy()
    seeded[cr, cc] = True
    labels, _ = ndimage.label(seeded)
    reach = (labels == labels[cr, cc]) & window
    chosen: list[tuple[int, int]] = []
    seen: set[tuple[int, int]] = set()
    total = int(reach.sum())
    while len(chosen) < min(k, total):
        pts = center + rng.uniform(-radius, radius, size=(4 * k, 2))
        for x, y in pts:
            if (x - center[0]) ** 2 + (y - center[1]) ** 2 > radius**2:
                continue
            cell = (int(np.floor(y)) - r0, int(np.floor(x)) - c0)
            if not (0 <= cell[0] < reach.shape[0] and 0 <= cell[1] < reach.shape[1]) or not reach[cell]:
                continue
            if cell not in seen:
                seen.add(cell)
                chosen.append(cell)
                if len(chosen) == min(k, total):
                    break
    return np.array([(c + c0 + 0.5, r + r0 + 0.5) for r, c in chosen]).reshape(-1, 2)


def _numpy_context(grid, center, window, size, keep_obstacles=False) -> np.ndarray:
    """Window extraction (outside = unknown) and value mapping in numpy, block mean for window % size == 0;
    with ``keep_obstacles``, -1 on every block holding an occupied cell."""
    col0 = int(np.floor(center[0] - window / 2 + 0.5))
    row0 = int(np.floor(center[1] - window / 2 + 0.5))
    r_lo, r_hi = max(row0, 0), min(row0 + window, grid.shape[0])
    c_lo, c_hi = max(col0, 0), min(col0 + window, grid.shape[1])
    sub = grid[r_lo:r_hi, c_lo:c_hi]
    patch = np.zeros((window, window), np.float32)
    patch[r_lo - row0 : r_hi - row0, c_lo - col0 : c_hi - col0] = np.where(
        (sub >= 0) & (sub < 25), 1.0, np.where(sub >= 65, -1.0, 0.0)
    )
    f = window // size
    blocks = patch.reshape(size, f, size, f)
    mean = blocks.mean(axis=(1, 3))
    if keep_obstacles:
        mean[(blocks == -1.0).any(axis=(1, 3))] = -1.0
    return mean


def numpy_coarsen(grid, factor) -> np.ndarray:
    """Obstacle max-pool in numpy: OCCUPIED (100) where any cell of the block is occupied, else UNKNOWN (-1)."""
    h, w = grid.shape
    hp, wp = -(-h // factor) * factor, -(-w // factor) * factor
    occupied = np.zeros((hp, wp), dtype=bool)
    occupied[:h, :w] = grid >= core.OCCUPIED_THRESHOLD
    blocked = occupied.reshape(hp // factor, factor, wp // factor, factor).any(axis=(1, 3))
    return np.where(blocked, np.int8(100), np.int8(-1))


# ------------------------------------------------------------------ rows
def _geodesic_rows(maps, repeats) -> list[Row]:
    ours, peer, errs_max, errs_mean, errs_p99 = [], [], [], [], []
    path_ms = []
    try:
        import skfmm  # noqa: PLC0415
    except ImportError:
        skfmm = None
    for grid in maps:
        goal = _goal(grid)
        ours.append(median_ms(lambda: core.geodesic_field(grid, goal), repeats))
        field = core.geodesic_field(grid, goal)
        start = _robot_cells(grid, 1, 5)[0]
        if np.isfinite(field[int(start[1]), int(start[0])]):
            path_ms.append(median_ms(lambda: core.shortest_path(field, start, goal), repeats))
        if skfmm is None:
            continue
        phi = _skfmm_phi(grid, goal)
        peer.append(median_ms(lambda: skfmm.distance(phi, order=2), repeats))
        theirs = np.ma.filled(skfmm.distance(phi, order=2), np.inf) + SKFMM_RADIUS
        rows, cols = np.mgrid[0 : grid.shape[0], 0 : grid.shape[1]]
        far = np.hypot(cols + 0.5 - goal[0], rows + 0.5 - goal[1]) >= 10
        both = np.isfinite(field) & np.isfinite(theirs) & (theirs < 1e9) & far
        rel = np.abs(field[both] - theirs[both]) / theirs[both]
        errs_max.append(float(rel.max()))
        errs_mean.append(float(rel.mean()))
        errs_p99.append(float(np.percentile(rel, 99)))
    note = "scikit-fmm not installed" if skfmm is None else (
        f"rel. diff. vs skfmm, reachable cells >=10 from goal: max {max(errs_max):.2%}, "
        f"p99 {max(errs_p99):.2%}, mean {np.mean(errs_mean):.3%}"
    )
    rows_out = [
        Row("geodesic_field (640x480, FMM)", float(np.median(ours)), "scikit-fmm distance (order 2)",
            float(np.median(peer)) if peer else None, 2.0, note)
    ]
    if path_ms:
        rows_out.append(Row("shortest_path (descent + string pulling)", float(np.median(path_ms)), "–", None))
    return rows_out


def _sampling_row(maps, repeats) -> Row:
    from scipy import ndimage  # noqa: PLC0415

    ours, peer = [], []
    agree = True
    for grid in maps:
        centers = _robot_cells(grid, 8, 1)
        state = {"i": 0}

        def ours_call():
            state["i"] += 1
            c = centers[state["i"] % len(centers)]
            return core.sample_waypoints(grid, c, SAMPLE_RADIUS, SAMPLE_K, clearance=SAMPLE_CLEARANCE, seed=state["i"])

        rng = np.random.default_rng(0)

        def peer_call():
            state["i"] += 1
            c = centers[state["i"] % len(centers)]
            return _numpy_rejection_sampling(ndimage, grid, c, SAMPLE_RADIUS, SAMPLE_K, SAMPLE_CLEARANCE, rng)

        ours.append(median_ms(ours_call, max(repeats, 50)))
        peer.append(median_ms(peer_call, repeats))
        for c in centers:  # same candidate set: the peer's points are all among ours (k large)
            mine = {tuple(p) for p in core.sample_waypoints(grid, c, SAMPLE_RADIUS, 10**6, clearance=SAMPLE_CLEARANCE)}
            theirs = _numpy_rejection_sampling(ndimage, grid, c, SAMPLE_RADIUS, SAMPLE_K, SAMPLE_CLEARANCE, rng)
            agree &= len(theirs) == min(SAMPLE_K, len(mine)) and all(tuple(p) in mine for p in theirs)
    return Row(f"sample_waypoints (K={SAMPLE_K}, r={SAMPLE_RADIUS:g}, clearance={SAMPLE_CLEARANCE:g})",
               float(np.median(ours)), "numpy rejection + scipy edt/label", float(np.median(peer)), 10.0,
               "peer points within our candidate set" if agree else "PEER DISAGREES")


def _distance_row(maps, repeats) -> Row:
    from scipy import ndimage  # noqa: PLC0415

    ours = [median_ms(lambda: core.distance_to_obstacle(g), repeats) for g in maps]
    peer = [median_ms(lambda: _edt(ndimage, g), repeats) for g in maps]
    err = max(float(np.abs(core.distance_to_obstacle(g) - _edt(ndimage, g)).max()) for g in maps)
    return Row("distance_to_obstacle", float(np.median(ours)), "scipy distance_transform_edt",
               float(np.median(peer)), None, f"max abs diff {err:.1e}")


def _context_row(maps, repeats, window, size, keep_obstacles) -> Row:
    ours, peer, err = [], [], 0.0
    for grid in maps:
        centers = _robot_cells(grid, 8, 2)
        state = {"i": 0}

        def ours_call():
            state["i"] += 1
            return core.render_context(grid, centers[state["i"] % 8], window, size, keep_obstacles)

        def peer_call():
            state["i"] += 1
            return _numpy_context(grid, centers[state["i"] % 8], window, size, keep_obstacles)

        ours.append(median_ms(ours_call, max(repeats, 50)))
        peer.append(median_ms(peer_call, max(repeats, 50)))
        for c in centers:
            got = core.render_context(grid, c, window, size, keep_obstacles)
            err = max(err, float(np.abs(got - _numpy_context(grid, c, window, size, keep_obstacles)).max()))
    name = f"render_context ({window} -> {size}{', keep_obstacles' if keep_obstacles else ''})"
    return Row(name, float(np.median(ours)), "numpy block mean" + (" + any" if keep_obstacles else ""),
               float(np.median(peer)), None, f"max abs diff {err:.1e}")


def _coarsen_row(maps, repeats, factor) -> Row:
    ours = [median_ms(lambda: core.coarsen_obstacles(g, factor), repeats) for g in maps]
    peer = [median_ms(lambda: numpy_coarsen(g, factor), repeats) for g in maps]
    same = all(np.array_equal(core.coarsen_obstacles(g, factor), numpy_coarsen(g, factor)) for g in maps)
    return Row(f"coarsen_obstacles (factor {factor})", float(np.median(ours)), "numpy reshape + any",
               float(np.median(peer)), None, "identical" if same else "PEER DISAGREES")


def run(maps: list[np.ndarray], repeats: int) -> list[Row]:
    """Times each field operation against its peer on ``maps`` (int8 640x480 ground-truth grids)."""
    return [*_geodesic_rows(maps, repeats), _sampling_row(maps, repeats), _distance_row(maps, repeats),
            _context_row(maps, repeats, CONTEXT_WINDOW, CONTEXT_SIZE, False),
            _context_row(maps, repeats, KEEP_WINDOW, KEEP_SIZE, True), _coarsen_row(maps, repeats, 2)]
