"""macronav.core rays: simulate_scan, cast_rays, line_of_sight(_many), count_visible.

References are independent of the C++ traversal: exact rational segment/square clipping (fractions), geometry of
beams as float segments, and analytic cases.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from macronav import core

UNKNOWN, FREE, OCC = -1, 0, 100


def is_free(v):
    return (v >= 0) & (v < 25)


# ---------------------------------------------------------------- references
def _clip_interval(a, b, lo, hi):
    """Parameter interval [t0, t1] of segment a->b inside the closed box [lo, hi] (exact if inputs are Fractions)."""
    t0, t1 = 0, 1
    for k in range(2):
        d = b[k] - a[k]
        if d == 0:
            if a[k] < lo[k] or a[k] > hi[k]:
                return None
            continue
        ta, tb = (lo[k] - a[k]) / d, (hi[k] - a[k]) / d
        if ta > tb:
            ta, tb = tb, ta
        t0, t1 = max(t0, ta), min(t1, tb)
        if t0 > t1:
            return None
    return t0, t1


def los_reference(grid, a, b):
    """Exact: every cell whose closed square meets the segment must be free (for points off grid lines)."""
    h, w = grid.shape
    fa, fb = [Fraction(v) for v in a], [Fraction(v) for v in b]
    if not all(0 <= v < lim for v, lim in zip(fa + fb, (w, h, w, h))):
        return False
    for r in range(math.floor(min(fa[1], fb[1])), math.floor(max(fa[1], fb[1])) + 1):
        for c in range(math.floor(min(fa[0], fb[0])), math.floor(max(fa[0], fb[0])) + 1):
            if _clip_interval(fa, fb, (c, r), (c + 1, r + 1)) is not None and not is_free(grid[r, c]):
                return False
    return True


def off_lattice(n):
    """Coordinates k/256 + 1/512: exact on the 1/65536 lattice, never on a grid line."""
    return st.integers(0, n * 256 - 1).map(lambda k: k / 256 + 1 / 512)


@st.composite
def grids(draw, max_side=12):
    h = draw(st.integers(1, max_side))
    w = draw(st.integers(1, max_side))
    values = draw(st.lists(st.sampled_from([FREE, FREE, FREE, OCC, UNKNOWN, 10, 50]), min_size=h * w, max_size=h * w))
    return np.array(values, dtype=np.int8).reshape(h, w)


# ---------------------------------------------------------------- line of sight
def test_los_open_map_walls_and_borders():
    g = np.zeros((10, 12), np.int8)
    assert core.line_of_sight(g, (0.0, 0.0), (11.999, 9.999))
    assert core.line_of_sight(g, (0.5, 9.5), (11.5, 0.5))
    assert not core.line_of_sight(g, (0.5, 0.5), (12.0, 0.5))  # far border is outside
    assert not core.line_of_sight(g, (-0.1, 0.5), (3.5, 0.5))
    g[:, 6] = OCC
    assert not core.line_of_sight(g, (0.5, 4.5), (11.5, 4.5))
    assert core.line_of_sight(g, (0.5, 4.5), (5.99, 0.1))
    g[:, 6] = UNKNOWN  # unknown blocks as well
    assert not core.line_of_sight(g, (0.5, 4.5), (11.5, 4.5))


def test_los_diagonal_gap_is_closed():
    g = np.zeros((4, 4), np.int8)
    g[1, 2] = g[2, 1] = OCC  # touch at the corner (2, 2)
    assert not core.line_of_sight(g, (1.5, 1.5), (2.5, 2.5))
    assert not core.line_of_sight(g, (0.5, 0.5), (3.5, 3.5))
    assert not core.line_of_sight(g, (3.5, 3.5), (0.5, 0.5))
    assert core.line_of_sight(g, (0.5, 3.5), (3.5, 0.5)) is False  # passes through the walls themselves
    g2 = np.zeros((4, 4), np.int8)
    g2[1, 1] = g2[2, 2] = OCC
    assert not core.line_of_sight(g2, (2.5, 1.5), (1.5, 2.5))


def test_los_one_by_one_all_unknown_all_occupied():
    assert core.line_of_sight(np.zeros((1, 1), np.int8), (0.2, 0.3), (0.9, 0.9))
    assert not core.line_of_sight(np.full((1, 1), UNKNOWN, np.int8), (0.2, 0.3), (0.9, 0.9))
    assert not core.line_of_sight(np.full((6, 6), OCC, np.int8), (0.5, 0.5), (5.5, 5.5))
    assert not core.line_of_sight(np.full((6, 6), UNKNOWN, np.int8), (0.5, 0.5), (0.5, 0.5))


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(grid=grids(), data=st.data())
def test_los_matches_exact_reference_and_is_symmetric(grid, data):
    h, w = grid.shape
    a = (data.draw(off_lattice(w)), data.draw(off_lattice(h)))
    b = (data.draw(off_lattice(w)), data.draw(off_lattice(h)))
    if data.draw(st.booleans()):  # exact diagonals through cell corners
        d = data.draw(st.integers(-w, w))
        b = (a[0] + d, a[1] + d * data.draw(st.sampled_from([1, -1])))
        if not (0 <= b[0] < w and 0 <= b[1] < h):
            b = a
    before = grid.copy()
    got = core.line_of_sight(grid, a, b)
    assert got == los_reference(grid, a, b)
    assert got == core.line_of_sight(grid, b, a)
    assert np.array_equal(grid, before)


@settings(max_examples=40, deadline=None)
@given(grid=grids(), seed=st.integers(0, 2**31))
def test_los_many_matches_single(grid, seed):
    rng = np.random.default_rng(seed)
    h, w = grid.shape
    a = rng.uniform(-1, [w + 1, h + 1], size=(30, 2))
    b = rng.uniform(-1, [w + 1, h + 1], size=(30, 2))
    got = core.line_of_sight_many(grid, a, b)
    assert got.dtype == np.bool_ and got.shape == (30,)
    assert list(got) == [core.line_of_sight(grid, p, q) for p, q in zip(a, b)]


# ---------------------------------------------------------------- simulate_scan
def _cell_centre(origin):
    return (math.floor(origin[0]) + 0.5, math.floor(origin[1]) + 0.5)


def _beam_segments(origin, max_range, n_beams, shape):
    """Float beam segments; beams start at the centre of the origin's cell."""
    h, w = shape
    origin = _cell_centre(origin)
    reach = min(max_range, math.hypot(w, h) + 2)
    ang = 2 * np.pi * np.arange(n_beams) / n_beams
    ends = np.stack([origin[0] + reach * np.cos(ang), origin[1] + reach * np.sin(ang)], 1)
    return [(tuple(origin), tuple(e)) for e in ends]


def _float_interval(a, b, c, r, grow):
    return _clip_interval(a, b, (c - grow, r - grow), (c + 1 + grow, r + 1 + grow))


LATTICE = 1 << 16  # the documented 1/65536-cell snapping lattice


def _beam_direction(i, n):
    """Unit direction of beam i of n as documented: multiples of 45 degrees exact, else (cos, sin)."""
    if (8 * i) % n == 0:
        s = math.sqrt(0.5)
        return [(1, 0), (s, s), (0, 1), (-s, s), (-1, 0), (-s, -s), (0, -1), (s, -s)][(8 * i // n) % 8]
    angle = 2.0 * math.pi * i / n
    return math.cos(angle), math.sin(angle)


def supercover_reference(a, b):
    """Supercover cells (col, row) of a -> b in order, from exact rational crossing parameters.

    Endpoints are snapped down to the lattice; the x and y grid-line crossings are merged by their parameter t
    (Fractions); equal parameters are a corner crossing, which adds the x side cell, the y side cell, then the
    diagonal cell.
    """
    ax, ay, bx, by = (Fraction(math.floor(v * LATTICE), LATTICE) for v in (*a, *b))
    c, r = math.floor(ax), math.floor(ay)
    c1, r1 = math.floor(bx), math.floor(by)
    sx, sy = (1 if c1 >= c else -1), (1 if r1 >= r else -1)

    def crossings(a0, b0, cell, last, step):
        lines = range(cell + 1, last + 1) if step > 0 else range(cell, last, -1)
        return [(line - a0) / (b0 - a0) for line in lines]

    tx, ty = crossings(ax, bx, c, c1, sx), crossings(ay, by, r, r1, sy)
    cells, i, j = [(c, r)], 0, 0
    while i < len(tx) or j < len(ty):
        if j == len(ty) or (i < len(tx) and tx[i] < ty[j]):
            c, i = c + sx, i + 1
        elif i == len(tx) or ty[j] < tx[i]:
            r, j = r + sy, j + 1
        else:
            cells += [(c + sx, r), (c, r + sy)]
            c, r, i, j = c + sx, r + sy, i + 1, j + 1
        cells.append((c, r))
    return cells


def scan_reference(truth, belief, origin, max_range, n_beams):
    """simulate_scan in plain Python: each beam walks its cells from the origin cell's centre, one by one.

    Only for max_range below the map diagonal + 2 (no range cut, so no hypot rounding is involved).
    """
    h, w = truth.shape
    c0, r0 = math.floor(origin[0]), math.floor(origin[1])
    changed = 0
    for i in range(n_beams):
        dx, dy = _beam_direction(i, n_beams)
        for c, r in supercover_reference((0.5, 0.5), (0.5 + max_range * dx, 0.5 + max_range * dy)):
            c, r = c + c0, r + r0
            if not (0 <= c < w and 0 <= r < h):
                break
            v = int(truth[r, c])
            if 0 <= v < 25:
                changed += int(belief[r, c] != FREE)
                belief[r, c] = FREE
                continue
            if v >= 65:
                changed += int(belief[r, c] != OCC)
                belief[r, c] = OCC
            break
    return changed


def test_scan_open_room_analytic():
    truth = np.zeros((50, 60), np.int8)
    truth[[0, -1], :] = OCC
    truth[:, [0, -1]] = OCC
    belief = np.full_like(truth, UNKNOWN)
    truth_before = truth.copy()
    changed = core.simulate_scan(truth, belief, (30.5, 25.5), 10.0, 720)
    assert np.array_equal(truth, truth_before)
    assert changed == int((belief != UNKNOWN).sum())
    rr, cc = np.mgrid[0:50, 0:60]
    dist = np.hypot(cc + 0.5 - 30.5, rr + 0.5 - 25.5)
    assert (belief[dist <= 9.0] == FREE).all()  # dense beams cover the inner disc
    assert (belief[dist > 10.8] == UNKNOWN).all()
    assert (belief != OCC).all()
    belief2 = np.full_like(truth, UNKNOWN)
    core.simulate_scan(truth, belief2, (30.5, 25.5), 1000.0)
    corners = np.zeros(truth.shape, bool)
    corners[[0, 0, -1, -1], [0, -1, 0, -1]] = True  # hidden behind the walls next to them
    assert (belief2[~corners] == truth[~corners]).all()  # a convex room is fully observed, walls included
    assert (belief2[corners] == UNKNOWN).all()


def test_scan_beams_at_exact_angles():
    truth = np.zeros((21, 21), np.int8)
    belief = np.full_like(truth, UNKNOWN)
    core.simulate_scan(truth, belief, (10.5, 10.5), 5.0, 8)
    seen = {(int(c), int(r)) for r, c in zip(*np.nonzero(belief == FREE))}
    # 0, 90, 180, 270 degrees: straight along the row / column through the origin cell
    for k in range(0, 6):
        assert {(10 + k, 10), (10 - k, 10), (10, 10 + k), (10, 10 - k)} <= seen
    # 45 degrees passes exactly through corners: the diagonal cells and both cells beside each corner
    assert {(11, 11), (12, 12), (11, 10), (10, 11), (12, 11), (11, 12)} <= seen
    assert (13, 11) not in seen and (11, 13) not in seen


def test_scan_never_through_straight_or_diagonal_walls():
    rng = np.random.default_rng(0)
    for _ in range(20):
        truth = np.zeros((40, 40), np.int8)
        truth[rng.random((40, 40)) < 0.03] = OCC
        k = int(rng.integers(0, 15))
        for i in range(40):  # 8-connected anti-diagonal wall x + y = 40 + k: a Bresenham beam can slip through
            j = 40 + k - i
            if 0 <= j < 40:
                truth[i, j] = OCC
        belief = np.full_like(truth, UNKNOWN)
        origin = (rng.uniform(0, 10), rng.uniform(0, 10))
        core.simulate_scan(truth, belief, origin, 200.0, 720)
        rr, cc = np.mgrid[0:40, 0:40]
        assert (belief[rr + cc > 40 + k] == UNKNOWN).all()


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(grid=grids(max_side=16), data=st.data())
def test_scan_properties_random(grid, data):
    """Writes match the truth, stay on beams, and never pass the first blocking cell of a beam."""
    h, w = grid.shape
    truth = grid
    belief = np.array(data.draw(st.lists(st.sampled_from([UNKNOWN, FREE, OCC, 40]), min_size=h * w,
                                         max_size=h * w)), np.int8).reshape(h, w)
    origin = (data.draw(st.floats(0, w, exclude_max=True)), data.draw(st.floats(0, h, exclude_max=True)))
    max_range = data.draw(st.floats(0, 25))
    n_beams = data.draw(st.integers(1, 48))
    before, truth_before = belief.copy(), truth.copy()
    changed = core.simulate_scan(truth, belief, origin, max_range, n_beams)
    assert np.array_equal(truth, truth_before)
    diff = belief != before
    assert changed == int(diff.sum())
    written = np.nonzero((belief == FREE) & (before != FREE) | (belief == OCC) & (before != OCC))
    assert int(diff.sum()) == len(written[0])
    segs = _beam_segments(origin, max_range, n_beams, (h, w))
    eps = 1e-6
    # first blocking parameter along each beam: any non-free truth cell the beam crosses clearly, or the border
    blocks = []
    for a, b in segs:
        t_block = 1.0
        for r in range(h):
            for c in range(w):
                if not is_free(truth[r, c]):
                    iv = _float_interval(a, b, c, r, -eps)
                    if iv is not None:
                        t_block = min(t_block, iv[0])
        iv = _clip_interval(a, b, (-eps, -eps), (w + eps, h + eps))
        t_block = min(t_block, iv[1] if iv is not None else 0.0)
        blocks.append(t_block)
    for r, c in zip(*written):
        assert belief[r, c] == (FREE if is_free(truth[r, c]) else OCC)
        assert is_free(truth[r, c]) or truth[r, c] >= 65
        ok = False
        for (a, b), t_block in zip(segs, blocks):
            iv = _float_interval(a, b, c, r, eps)
            if iv is not None and iv[0] <= t_block + eps:
                ok = True
                break
        assert ok, f"cell {(c, r)} written off every beam or behind a wall ({origin}, {max_range}, {n_beams})"


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(grid=grids(max_side=12), data=st.data())
def test_scan_matches_exact_reference(grid, data):
    h, w = grid.shape
    belief = np.array(data.draw(st.lists(st.sampled_from([UNKNOWN, FREE, OCC, 40]), min_size=h * w,
                                         max_size=h * w)), np.int8).reshape(h, w)
    origin = (data.draw(st.floats(0, w, exclude_max=True)), data.draw(st.floats(0, h, exclude_max=True)))
    max_range = data.draw(st.one_of(st.sampled_from([0.0, 0.3, 1.0]), st.floats(0, math.hypot(w, h) + 1.5)))
    n_beams = data.draw(st.one_of(st.sampled_from([1, 3, 8, 720]), st.integers(1, 64)))
    ours, ref = belief.copy(), belief.copy()
    changed = core.simulate_scan(grid, ours, origin, max_range, n_beams)
    assert changed == scan_reference(grid, ref, origin, max_range, n_beams)
    np.testing.assert_array_equal(ours, ref)
    assert changed == int((ours != belief).sum())


def test_supercover_reference_matches_core_cells():
    """The Python reference walk agrees with line_of_sight on single blocked cells (sanity of the reference)."""
    rng = np.random.default_rng(3)
    for _ in range(40):
        a = tuple(rng.uniform(0.0, 9.0, 2))
        b = tuple(rng.uniform(0.0, 9.0, 2))
        cells = set(supercover_reference(a, b))
        for r in range(9):
            for c in range(9):
                g = np.zeros((9, 9), np.int8)
                g[r, c] = OCC
                assert core.line_of_sight(g, a, b) == ((c, r) not in cells)


def test_scan_uses_origin_cell_centre():
    rng = np.random.default_rng(4)
    truth = np.where(rng.random((25, 30)) < 0.1, OCC, FREE).astype(np.int8)
    a, b = np.full_like(truth, UNKNOWN), np.full_like(truth, UNKNOWN)
    assert core.simulate_scan(truth, a, (12.5, 7.5), 20.0) == core.simulate_scan(truth, b, (12.02, 7.97), 20.0)
    np.testing.assert_array_equal(a, b)


def test_scan_repeated_alternating_parameters():
    rng = np.random.default_rng(6)
    truth = np.where(rng.random((40, 40)) < 0.08, OCC, FREE).astype(np.int8)
    params = [(720, 30.0), (3, 1.0), (720, 30.0), (1441, 50.0), (8, 5.0), (9, 5.0), (10, 5.0), (720, 30.0)]
    first = {}
    for _ in range(2):
        for n, rng_cells in params:
            belief = np.full_like(truth, UNKNOWN)
            changed = core.simulate_scan(truth, belief, (20.3, 19.6), rng_cells, n)
            if (n, rng_cells) in first:
                assert changed == first[(n, rng_cells)][0]
                np.testing.assert_array_equal(belief, first[(n, rng_cells)][1])
            else:
                first[(n, rng_cells)] = (changed, belief)


def test_scan_idempotent_and_aliasing():
    truth = np.zeros((30, 30), np.int8)
    truth[10:20, 15] = OCC
    belief = np.full_like(truth, UNKNOWN)
    assert core.simulate_scan(truth, belief, (5.5, 15.5), 40.0) > 0
    assert core.simulate_scan(truth, belief, (5.5, 15.5), 40.0) == 0
    same = truth.copy()
    assert core.simulate_scan(same, same, (5.5, 15.5), 40.0) == 0  # truth as its own belief: nothing changes
    assert np.array_equal(same, truth)


# ---------------------------------------------------------------- cast_rays
def test_cast_rays_ranges_noise_and_dropout():
    truth = np.zeros((20, 30), np.int8)
    truth[:, 20] = OCC
    r, hit = core.cast_rays(truth, (10.5, 10.5), 50.0, n_beams=4)
    assert r.dtype == np.float64 and hit.dtype == np.bool_ and r.shape == (4,)
    np.testing.assert_allclose(r, [9.5, 9.5, 10.5, 10.5], atol=1e-4)
    assert list(hit) == [True, False, False, False]
    r, hit = core.cast_rays(truth, (10.5, 10.5), 3.0, n_beams=4)
    assert list(r) == [3.0] * 4 and not hit.any()
    r1, h1 = core.cast_rays(truth, (10.5, 10.5), 50.0, n_beams=64, range_noise=0.5, dropout=0.3, seed=7)
    r2, h2 = core.cast_rays(truth, (10.5, 10.5), 50.0, n_beams=64, range_noise=0.5, dropout=0.3, seed=7)
    np.testing.assert_array_equal(r1, r2)
    np.testing.assert_array_equal(h1, h2)
    assert np.isnan(r1).any() and not h1[np.isnan(r1)].any()
    r3, _ = core.cast_rays(truth, (10.5, 10.5), 50.0, n_beams=64, range_noise=0.5, dropout=0.3, seed=8)
    assert not np.array_equal(np.nan_to_num(r1), np.nan_to_num(r3))
    r, hit = core.cast_rays(truth, (10.5, 10.5), 50.0, n_beams=64, dropout=1.0)
    assert np.isnan(r).all() and not hit.any()


def test_cast_rays_agree_with_scan():
    rng = np.random.default_rng(5)
    truth = np.where(rng.random((40, 50)) < 0.05, OCC, FREE).astype(np.int8)
    origin = (25.5, 19.5)  # the scan starts at the cell centre; cast_rays at the origin itself
    truth[19, 25] = FREE
    r, hit = core.cast_rays(truth, origin, 30.0, n_beams=360)
    belief = np.full_like(truth, UNKNOWN)
    core.simulate_scan(truth, belief, origin, 30.0, 360)
    ang = 2 * np.pi * np.arange(360) / 360
    assert hit.sum() > 20
    for i in np.nonzero(hit)[0]:  # the hit point lies on an occupied cell that the scan marked
        x, y = origin[0] + r[i] * np.cos(ang[i]), origin[1] + r[i] * np.sin(ang[i])
        near = [(int(math.floor(y + dy)), int(math.floor(x + dx))) for dx in (-1e-3, 1e-3) for dy in (-1e-3, 1e-3)]
        assert any(belief[cell] == OCC for cell in near if 0 <= cell[0] < 40 and 0 <= cell[1] < 50)
    for i in np.nonzero(~hit)[0]:
        x, y = origin[0] + r[i] * np.cos(ang[i]), origin[1] + r[i] * np.sin(ang[i])
        assert r[i] == 30.0 or min(abs(x), abs(x - 50), abs(y), abs(y - 40)) < 1e-3  # max range or the border


# ---------------------------------------------------------------- count_visible
def test_count_visible_matches_pairwise():
    rng = np.random.default_rng(2)
    grid = np.where(rng.random((50, 60)) < 0.1, OCC, FREE).astype(np.int8)
    grid[rng.random((50, 60)) < 0.05] = UNKNOWN
    points = rng.uniform(-1, [61, 51], size=(22, 2))
    targets = np.stack([rng.integers(-2, 62, 500), rng.integers(-2, 52, 500)], 1).astype(np.int32)
    before = (grid.copy(), points.copy(), targets.copy())
    for max_range in (0.0, 5.0, 20.0, 1e9):
        got = core.count_visible(grid, points, targets, max_range)
        assert got.dtype == np.int32 and got.shape == (22,)
        for i, p in enumerate(points):
            exp = 0
            for t in targets:
                c = (t[0] + 0.5, t[1] + 0.5)
                if math.dist(c, p) <= max_range and core.line_of_sight(grid, p, c):
                    exp += 1
            assert got[i] == exp
    assert all(np.array_equal(x, y) for x, y in zip(before, (grid, points, targets)))
    # float targets stand for the cell containing them
    np.testing.assert_array_equal(core.count_visible(grid, points, targets + 0.7, 20.0),
                                  core.count_visible(grid, points, targets, 20.0))


def test_count_visible_open_map_and_empty():
    g = np.zeros((10, 10), np.int8)
    targets = np.array([[0, 0], [9, 9], [5, 5], [5, 5]])
    assert list(core.count_visible(g, np.array([[5.5, 5.5]]), targets, 100.0)) == [4]
    assert list(core.count_visible(g, np.array([[5.5, 5.5]]), targets, 1.0)) == [2]
    assert core.count_visible(g, np.zeros((0, 2)), targets, 5.0).shape == (0,)
    assert list(core.count_visible(g, np.array([[5.5, 5.5]]), np.zeros((0, 2), np.int32), 5.0)) == [0]


# ---------------------------------------------------------------- bad input
GOOD = np.zeros((8, 8), np.int8)


@pytest.mark.parametrize(
    "call, exc, name",
    [
        (lambda: core.simulate_scan(GOOD.astype(np.int16), GOOD.copy(), (1, 1), 5.0), TypeError, "truth"),
        (lambda: core.simulate_scan(GOOD, GOOD.astype(np.float32), (1, 1), 5.0), TypeError, "belief"),
        (lambda: core.simulate_scan(GOOD, np.zeros((8, 16), np.int8)[:, ::2], (1, 1), 5.0), ValueError, "belief"),
        (lambda: core.simulate_scan(GOOD, np.zeros((7, 8), np.int8), (1, 1), 5.0), ValueError, "belief"),
        (lambda: core.simulate_scan(GOOD, np.zeros(8, np.int8), (1, 1), 5.0), ValueError, "belief"),
        (lambda: core.simulate_scan(np.zeros((2, 8, 8), np.int8), GOOD.copy(), (1, 1), 5.0), ValueError, "truth"),
        (lambda: core.simulate_scan(GOOD, GOOD.copy(), (np.nan, 1), 5.0), ValueError, "origin"),
        (lambda: core.simulate_scan(GOOD, GOOD.copy(), (1, np.inf), 5.0), ValueError, "origin"),
        (lambda: core.simulate_scan(GOOD, GOOD.copy(), (8.0, 1), 5.0), ValueError, "origin"),
        (lambda: core.simulate_scan(GOOD, GOOD.copy(), (1, -0.5), 5.0), ValueError, "origin"),
        (lambda: core.simulate_scan(GOOD, GOOD.copy(), (1, 1), -1.0), ValueError, "max_range"),
        (lambda: core.simulate_scan(GOOD, GOOD.copy(), (1, 1), np.nan), ValueError, "max_range"),
        (lambda: core.simulate_scan(GOOD, GOOD.copy(), (1, 1), "far"), TypeError, "max_range"),
        (lambda: core.simulate_scan(GOOD, GOOD.copy(), (1, 1), 5.0, 0), ValueError, "n_beams"),
        (lambda: core.simulate_scan(GOOD, GOOD.copy(), (1, 1), 5.0, 2.5), TypeError, "n_beams"),
        (lambda: core.simulate_scan(GOOD, GOOD.copy(), "xy", 5.0), TypeError, "origin"),
        (lambda: core.cast_rays(GOOD, (1, 1), -2.0), ValueError, "max_range"),
        (lambda: core.cast_rays(GOOD, (9, 1), 2.0), ValueError, "origin"),
        (lambda: core.cast_rays(GOOD, (1, 1), 2.0, range_noise=-1), ValueError, "range_noise"),
        (lambda: core.cast_rays(GOOD, (1, 1), 2.0, dropout=1.5), ValueError, "dropout"),
        (lambda: core.cast_rays(GOOD, (1, 1), 2.0, seed=-1), ValueError, "seed"),
        (lambda: core.cast_rays(GOOD, (1, 1), 2.0, n_beams=-3), ValueError, "n_beams"),
        (lambda: core.line_of_sight(GOOD.astype(np.uint8), (1, 1), (2, 2)), TypeError, "grid"),
        (lambda: core.line_of_sight(GOOD.T, (1, 1), (2, 2)), ValueError, "grid"),
        (lambda: core.line_of_sight(np.zeros((0, 3), np.int8), (1, 1), (2, 2)), ValueError, "grid"),
        (lambda: core.line_of_sight(GOOD, (1, np.nan), (2, 2)), ValueError, "a"),
        (lambda: core.line_of_sight(GOOD, (1, 1), (np.inf, 2)), ValueError, "b"),
        (lambda: core.line_of_sight(GOOD, (1, 1, 1), (2, 2)), TypeError, "a"),
        (lambda: core.line_of_sight_many(GOOD, np.zeros((3, 2)), np.zeros((4, 2))), ValueError, "b"),
        (lambda: core.line_of_sight_many(GOOD, np.zeros((3, 3)), np.zeros((3, 2))), ValueError, "a"),
        (lambda: core.line_of_sight_many(GOOD, np.full((3, 2), np.nan), np.zeros((3, 2))), ValueError, "a"),
        (lambda: core.count_visible(GOOD, np.zeros((3, 2)), np.zeros((4, 2)), -1.0), ValueError, "max_range"),
        (lambda: core.count_visible(GOOD, np.zeros(3), np.zeros((4, 2)), 1.0), ValueError, "points"),
        (lambda: core.count_visible(GOOD, np.zeros((3, 2)), np.full((4, 2), np.inf), 1.0), ValueError, "targets"),
        (lambda: core.count_visible(GOOD, np.zeros((3, 2)), "cells", 1.0), TypeError, "targets"),
    ],
)
def test_bad_input_names_the_argument(call, exc, name):
    with pytest.raises(exc, match=name):
        call()


def test_read_only_belief_is_rejected_and_truth_untouched():
    truth = np.zeros((8, 8), np.int8)
    belief = np.full((8, 8), UNKNOWN, np.int8)
    belief.setflags(write=False)
    with pytest.raises(ValueError, match="belief"):
        core.simulate_scan(truth, belief, (1, 1), 5.0)
    assert (belief == UNKNOWN).all()
    assert core.simulate_scan.__doc__ and core.count_visible.__doc__ and core.line_of_sight.__doc__
