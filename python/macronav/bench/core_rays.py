"""Ray, frontier and graph operations of the core against peers, same inputs, same run.

Peers (optional bench dependencies, imported lazily):
- scan: a numba-compiled 720-beam Bresenham scan (written here), range 100 cells (20 m at 0.2 m/px);
- frontiers: a vectorised numpy mask + ``scipy.ndimage.label`` clustering;
- graph: ``scipy.spatial.cKDTree`` kNN of 200 points + a pure-Python supercover line-of-sight check per edge.
Each peer's result is compared with ours and the agreement printed in the row's note.
"""

from __future__ import annotations

import math

import numpy as np

from macronav import core
from macronav.bench.common import Row, median_ms

UNKNOWN, FREE, OCC = -1, 0, 100
SCAN_RANGE = 100.0
N_BEAMS = 720
GRAPH_POINTS = 200
GRAPH_K = 10


# ------------------------------------------------------------------ inputs
def _free_points(truth: np.ndarray, n: int, seed: int) -> np.ndarray:
    """``n`` seeded cell centres of free truth cells, (n, 2) float64 (x, y)."""
    rows, cols = np.nonzero((truth >= 0) & (truth < 25))
    pick = np.random.default_rng(seed).choice(len(rows), size=n, replace=len(rows) < n)
    return np.stack([cols[pick] + 0.5, rows[pick] + 0.5], 1).astype(np.float64)


def _explored_belief(truth: np.ndarray, seed: int, poses: int = 8) -> np.ndarray:
    """A belief after scans from a few seeded free poses: realistic frontiers and unknown regions."""
    belief = np.full_like(truth, UNKNOWN)
    for p in _free_points(truth, poses, seed):
        core.simulate_scan(truth, belief, p, SCAN_RANGE, N_BEAMS)
    return belief


# ------------------------------------------------------------------ peers
_numba_scan = None


def _get_numba_scan():
    """Compiles the numba peer on first use (numba is an optional bench dependency)."""
    global _numba_scan
    if _numba_scan is None:
        from numba import njit  # noqa: PLC0415

        @njit(cache=False, nogil=True)
        def scan(truth, belief, ox, oy, max_range, n_beams):
            h, w = truth.shape
            x0, y0 = int(math.floor(ox)), int(math.floor(oy))
            changed = 0
            for i in range(n_beams):
                a = 2.0 * math.pi * i / n_beams
                x1 = int(math.floor(ox + max_range * math.cos(a)))
                y1 = int(math.floor(oy + max_range * math.sin(a)))
                dx, dy = abs(x1 - x0), -abs(y1 - y0)
                sx = 1 if x0 < x1 else -1
                sy = 1 if y0 < y1 else -1
                err = dx + dy
                x, y = x0, y0
                while True:
                    if x < 0 or y < 0 or x >= w or y >= h:
                        break
                    v = truth[y, x]
                    if 0 <= v < 25:
                        if belief[y, x] != 0:
                            belief[y, x] = 0
                            changed += 1
                    else:
                        if v >= 65 and belief[y, x] != 100:
                            belief[y, x] = 100
                            changed += 1
                        break
                    if x == x1 and y == y1:
                        break
                    e2 = 2 * err
                    if e2 >= dy:
                        err += dy
                        x += sx
                    if e2 <= dx:
                        err += dx
                        y += sy
            return changed

        _numba_scan = scan
    return _numba_scan


_numba_supercover = None


def _get_numba_supercover_scan():
    """Compiles a numba port of the core's own beam model (exact integer supercover, corners block both ways).
    It verifies the C++ scan cell for cell; it is a straightforward port, not tuned for speed."""
    global _numba_supercover
    if _numba_supercover is None:
        from numba import njit  # noqa: PLC0415

        @njit(cache=False, nogil=True, inline="always")
        def visit(truth, belief, c, r, h, w, changed):
            # returns (continue?, changed)
            if c < 0 or r < 0 or c >= w or r >= h:
                return False, changed
            v = truth[r, c]
            if 0 <= v < 25:
                if belief[r, c] != 0:
                    belief[r, c] = 0
                    changed += 1
                return True, changed
            if v >= 65 and belief[r, c] != 100:
                belief[r, c] = 100
                changed += 1
            return False, changed

        @njit(cache=False, nogil=True)
        def scan(truth, belief, ox, oy, max_range, n_beams):
            h, w = truth.shape
            one = 65536
            reach = min(max_range, math.hypot(w, h) + 2.0)
            ax, ay = int(math.floor(ox * one)), int(math.floor(oy * one))
            changed = 0
            for i in range(n_beams):
                if (8 * i) % n_beams == 0:
                    o = (8 * i // n_beams) % 8
                    s = math.sqrt(0.5)
                    dxs = (1.0, s, 0.0, -s, -1.0, -s, 0.0, s)
                    dys = (0.0, s, 1.0, s, 0.0, -s, -1.0, -s)
                    ux, uy = dxs[o], dys[o]
                else:
                    a = 2.0 * math.pi * i / n_beams
                    ux, uy = math.cos(a), math.sin(a)
                bx, by = int(math.floor((ox + reach * ux) * one)), int(math.floor((oy + reach * uy) * one))
                c, r = ax >> 16, ay >> 16
                ec, er = bx >> 16, by >> 16
                sx = 1 if ec >= c else -1
                sy = 1 if er >= r else -1
                nx, ny = abs(ec - c), abs(er - r)
                adx, ady = abs(bx - ax), abs(by - ay)
                dx0 = (c + 1) * one - ax if sx > 0 else ax - c * one
                dy0 = (r + 1) * one - ay if sy > 0 else ay - r * one
                err = dx0 * ady - dy0 * adx
                go, changed = visit(truth, belief, c, r, h, w, changed)
                while go and (nx > 0 or ny > 0):
                    if nx > 0 and ny > 0 and err == 0:
                        go, changed = visit(truth, belief, c + sx, r, h, w, changed)
                        if not go:
                            break
                        go, changed = visit(truth, belief, c, r + sy, h, w, changed)
                        if not go:
                            break
                        c += sx
                        r += sy
                        nx -= 1
                        ny -= 1
                        err += one * (ady - adx)
                    elif ny == 0 or (nx > 0 and err < 0):
                        c += sx
                        nx -= 1
                        err += one * ady
                    else:
                        r += sy
                        ny -= 1
                        err -= one * adx
                    go, changed = visit(truth, belief, c, r, h, w, changed)
            return changed

        _numba_supercover = scan
    return _numba_supercover


def numpy_frontiers(belief: np.ndarray):
    """Vectorised peer: (cells (M, 2) (x, y) raster order, sizes per cluster in first-appearance order)."""
    from scipy import ndimage  # noqa: PLC0415

    unknown = np.pad(belief < 0, 1)
    near = np.zeros(belief.shape, bool)
    h, w = belief.shape
    for dr in (0, 1, 2):
        for dc in (0, 1, 2):
            if dr != 1 or dc != 1:
                near |= unknown[dr : dr + h, dc : dc + w]
    mask = near & (belief >= 0) & (belief < 25)
    labels, n = ndimage.label(mask, structure=np.ones((3, 3), bool))
    flat = labels.ravel()
    idx = np.flatnonzero(flat)
    lab = flat[idx]
    rows, cols = np.divmod(idx, w)
    sizes = np.bincount(lab, minlength=n + 1)[1:]
    cx = np.bincount(lab, weights=cols, minlength=n + 1)[1:] / np.maximum(sizes, 1) + 0.5
    cy = np.bincount(lab, weights=rows, minlength=n + 1)[1:] / np.maximum(sizes, 1) + 0.5
    return np.stack([cols, rows], 1), sizes, np.stack([cx, cy], 1)


def _python_los(grid: np.ndarray, a, b) -> bool:
    """Pure-Python supercover line of sight: exact integer crossing order on a 1/65536-cell lattice, all four cells
    around an exactly crossed corner (the rule the core documents)."""
    h, w = grid.shape
    if not (0 <= a[0] < w and 0 <= a[1] < h and 0 <= b[0] < w and 0 <= b[1] < h):
        return False
    if (b[0], b[1]) < (a[0], a[1]):
        a, b = b, a
    one = 1 << 16
    ax, ay = math.floor(a[0] * one), math.floor(a[1] * one)
    bx, by = math.floor(b[0] * one), math.floor(b[1] * one)
    x, y, ex, ey = ax >> 16, ay >> 16, bx >> 16, by >> 16
    sx, sy = (1 if ex >= x else -1), (1 if ey >= y else -1)
    nx, ny = abs(ex - x), abs(ey - y)
    adx, ady = abs(bx - ax), abs(by - ay)
    dx0 = (x + 1) * one - ax if sx > 0 else ax - x * one
    dy0 = (y + 1) * one - ay if sy > 0 else ay - y * one
    err = dx0 * ady - dy0 * adx  # < 0: the next x boundary comes first

    def free(c, r):
        v = grid[r, c]
        return 0 <= v < 25

    if not free(x, y):
        return False
    while nx > 0 or ny > 0:
        if nx > 0 and ny > 0 and err == 0:
            if not free(x + sx, y) or not free(x, y + sy):
                return False
            x, y, nx, ny, err = x + sx, y + sy, nx - 1, ny - 1, err + one * (ady - adx)
        elif ny == 0 or (nx > 0 and err < 0):
            x, nx, err = x + sx, nx - 1, err + one * ady
        else:
            y, ny, err = y + sy, ny - 1, err - one * adx
        if not free(x, y):
            return False
    return True


def scipy_graph(points: np.ndarray, k: int, grid: np.ndarray) -> np.ndarray:
    """Peer: cKDTree kNN (ties by index via a stable sort of k+margin candidates) + Python LOS per edge."""
    from scipy.spatial import cKDTree  # noqa: PLC0415

    n = len(points)
    kk = min(k, n - 1)
    tree = cKDTree(points)
    dist, idx = tree.query(points, k=min(n, kk + 4))
    pairs = set()
    for i in range(n):
        cand = [(d * d, j) for d, j in zip(dist[i], idx[i]) if j != i]
        for _, j in sorted(cand)[:kk]:
            pairs.add((min(i, j), max(i, j)))
    edges = [e for e in sorted(pairs) if _python_los(grid, points[e[0]], points[e[1]])]
    return np.array(edges, np.int32).reshape(-1, 2)


# ------------------------------------------------------------------ suite
def run(maps: list[np.ndarray], repeats: int) -> list[Row]:
    """Times scan, frontiers and graph on ``maps``; returns one Row per operation (medians over all maps)."""
    rows: list[Row] = []
    scans_ours, scans_peer, agree_obs, agree_val = [], [], [], []
    scans_same, same_agree = [], []
    fr_ours, fr_peer, fr_agree = [], [], True
    gr_ours, gr_peer, gr_agree = [], [], True
    for m, truth in enumerate(maps):
        truth = np.ascontiguousarray(truth, dtype=np.int8)
        origin = _free_points(truth, 1, seed=100 + m)[0]
        # scan
        ours_b = np.full_like(truth, UNKNOWN)
        peer_b = np.full_like(truth, UNKNOWN)

        def ours_scan():
            ours_b.fill(UNKNOWN)
            core.simulate_scan(truth, ours_b, origin, SCAN_RANGE, N_BEAMS)

        scans_ours.append(median_ms(ours_scan, repeats))
        try:
            numba_scan = _get_numba_scan()

            def peer_scan():
                peer_b.fill(UNKNOWN)
                numba_scan(truth, peer_b, origin[0], origin[1], SCAN_RANGE, N_BEAMS)

            scans_peer.append(median_ms(peer_scan, repeats))
            seen_o, seen_p = ours_b != UNKNOWN, peer_b != UNKNOWN
            agree_obs.append((seen_o & seen_p).sum() / max((seen_o | seen_p).sum(), 1))
            both = seen_o & seen_p
            agree_val.append(bool((ours_b[both] == peer_b[both]).all()))
        except ImportError:
            pass
        try:
            sc_scan = _get_numba_supercover_scan()
            sc_b = np.full_like(truth, UNKNOWN)

            def same_model_scan():
                sc_b.fill(UNKNOWN)
                sc_scan(truth, sc_b, origin[0], origin[1], SCAN_RANGE, N_BEAMS)

            scans_same.append(median_ms(same_model_scan, repeats))
            same_agree.append(float((sc_b == ours_b).mean()))
        except ImportError:
            pass
        # frontiers
        belief = _explored_belief(truth, seed=200 + m)
        fr_ours.append(median_ms(lambda: core.frontiers(belief), repeats))
        try:
            cells, sizes, cents = numpy_frontiers(belief)
            fr_peer.append(median_ms(lambda: numpy_frontiers(belief), repeats))
            ours = core.frontiers(belief)
            fr_agree &= np.array_equal(ours.cells, cells) and np.array_equal(np.sort(ours.sizes), np.sort(sizes))
            fr_agree &= np.allclose(np.sort(ours.centroids, 0), np.sort(cents, 0))
        except ImportError:
            pass
        # graph: 200 points spread over the free space of the explored belief
        free_rows, free_cols = np.nonzero(belief == FREE)
        pick = np.random.default_rng(300 + m).choice(len(free_rows), GRAPH_POINTS, replace=False)
        points = np.stack([free_cols[pick] + 0.5, free_rows[pick] + 0.5], 1)
        gr_ours.append(median_ms(lambda: core.knn_graph(points, GRAPH_K, belief), repeats))
        try:
            peer_edges = scipy_graph(points, GRAPH_K, belief)
            gr_peer.append(median_ms(lambda: scipy_graph(points, GRAPH_K, belief), max(3, repeats // 4)))
            gr_agree &= np.array_equal(peer_edges, core.knn_graph(points, GRAPH_K, belief))
        except ImportError:
            pass

    def med(v):
        return float(np.median(v)) if v else None

    scan_note = (
        f"{N_BEAMS} beams, range {SCAN_RANGE:g} cells; agreement: observed-cell IoU {np.mean(agree_obs):.3f} "
        f"(supercover vs Bresenham), values equal where both observed: {all(agree_val)}"
        if agree_obs else "numba missing"
    )
    rows.append(Row("simulate_scan", med(scans_ours), "numba Bresenham scan", med(scans_peer), 3.0, scan_note))
    rows.append(Row("simulate_scan", med(scans_ours), "numba supercover scan (same beam model)", med(scans_same),
                    None, f"independent port of our beam model, checks it cell for cell (not tuned for speed): cells equal "
                    f"to ours {min(same_agree):.5f}" if same_agree else "numba missing"))
    rows.append(Row("frontiers", med(fr_ours), "numpy mask + scipy.ndimage.label", med(fr_peer), 5.0,
                    f"agreement (cells, sizes, centroids): {fr_agree}" if fr_peer else "scipy missing"))
    rows.append(Row(f"knn_graph ({GRAPH_POINTS} pts, k={GRAPH_K})", med(gr_ours), "cKDTree + Python LOS",
                    med(gr_peer), 20.0, f"agreement (edges identical): {gr_agree}" if gr_peer else "scipy missing"))
    return rows


if __name__ == "__main__":  # quick look without the shared harness
    from macronav.bench.common import bench_maps, format_table

    maps, source = bench_maps(2)
    print(f"maps: {source}")
    print(format_table(run(maps, 10)))
