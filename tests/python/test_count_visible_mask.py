"""macronav.core.count_visible_mask: node utilities from a target mask, against a brute-force line_of_sight
reference and against count_visible with the equivalent target list."""

from __future__ import annotations

import math

import numpy as np
import pytest

from macronav import core

UNKNOWN, FREE, OCC = -1, 0, 100


def brute_force(grid, points, mask, max_range):
    rows, cols = np.nonzero(mask)
    out = []
    for p in points:
        n = 0
        for r, c in zip(rows, cols):
            centre = (c + 0.5, r + 0.5)
            if math.dist(centre, p) <= max_range and core.line_of_sight(grid, p, centre):
                n += 1
        out.append(n)
    return np.array(out, dtype=np.int32)


def random_case(seed, shape=(30, 41)):
    rng = np.random.default_rng(seed)
    grid = np.where(rng.random(shape) < 0.1, OCC, FREE).astype(np.int8)
    grid[rng.random(shape) < 0.05] = UNKNOWN
    mask = rng.random(shape) < 0.25
    points = rng.uniform(-2, [shape[1] + 2, shape[0] + 2], size=(15, 2))
    return grid, points, mask


@pytest.mark.parametrize("seed", [0, 1])
def test_matches_brute_force_and_count_visible(seed):
    grid, points, mask = random_case(seed)
    before = (grid.copy(), points.copy(), mask.copy())
    cells = np.argwhere(mask)[:, ::-1]  # (col, row)
    for max_range in (0.0, 4.0, 12.5, 1e9):
        got = core.count_visible_mask(grid, points, mask, max_range)
        assert got.dtype == np.int32 and got.shape == (len(points),)
        np.testing.assert_array_equal(got, brute_force(grid, points, mask, max_range))
        np.testing.assert_array_equal(got, core.count_visible(grid, points, cells, max_range))
        # uint8 masks: any nonzero value is a target
        np.testing.assert_array_equal(core.count_visible_mask(grid, points, mask.astype(np.uint8) * 7, max_range), got)
    assert all(np.array_equal(x, y) for x, y in zip(before, (grid, points, mask)))


def test_lattice_points_and_borders():
    rng = np.random.default_rng(5)
    grid = np.where(rng.random((16, 18)) < 0.15, OCC, FREE).astype(np.int8)
    mask = np.ones_like(grid, dtype=bool)
    xs = np.arange(0.0, 18.0, 1.5)
    ys = np.arange(0.0, 16.0, 2.0)
    points = np.array([(x, y) for x in xs for y in ys] + [(np.nextafter(18.0, 0), 3.0), (4.0, np.nextafter(16.0, 0))])
    for max_range in (2.0, 7.0, 50.0):
        np.testing.assert_array_equal(core.count_visible_mask(grid, points, mask, max_range),
                                      brute_force(grid, points, mask, max_range))


def test_empty_full_and_open_maps():
    open_map = np.zeros((10, 12), np.int8)
    border = np.zeros((10, 12), bool)
    border[[0, -1], :] = True
    border[:, [0, -1]] = True
    p = np.array([[6.0, 5.0]])
    assert list(core.count_visible_mask(open_map, p, border, 100.0)) == [int(border.sum())]
    assert list(core.count_visible_mask(open_map, p, np.zeros_like(border), 100.0)) == [0]
    assert list(core.count_visible_mask(np.full((10, 12), OCC, np.int8), p, border, 100.0)) == [0]
    assert list(core.count_visible_mask(np.full((10, 12), UNKNOWN, np.int8), p, border, 100.0)) == [0]
    assert core.count_visible_mask(open_map, np.zeros((0, 2)), border, 5.0).shape == (0,)
    assert list(core.count_visible_mask(open_map, np.array([[-1.0, 2.0], [12.0, 3.0]]), border, 50.0)) == [0, 0]


GOOD = np.zeros((8, 8), np.int8)
MASK = np.ones((8, 8), bool)


@pytest.mark.parametrize(
    "call, exc, name",
    [
        (lambda: core.count_visible_mask(GOOD.astype(np.int16), np.zeros((1, 2)), MASK, 1.0), TypeError, "grid"),
        (lambda: core.count_visible_mask(GOOD, np.zeros(3), MASK, 1.0), ValueError, "points"),
        (lambda: core.count_visible_mask(GOOD, np.full((1, 2), np.nan), MASK, 1.0), ValueError, "points"),
        (lambda: core.count_visible_mask(GOOD, np.zeros((1, 2)), MASK.astype(np.int32), 1.0), TypeError, "mask"),
        (lambda: core.count_visible_mask(GOOD, np.zeros((1, 2)), "mask", 1.0), TypeError, "mask"),
        (lambda: core.count_visible_mask(GOOD, np.zeros((1, 2)), np.ones((8, 9), bool), 1.0), ValueError, "mask"),
        (lambda: core.count_visible_mask(GOOD, np.zeros((1, 2)), np.ones((8, 16), bool)[:, ::2], 1.0), ValueError,
         "mask"),
        (lambda: core.count_visible_mask(GOOD, np.zeros((1, 2)), np.ones(8, bool), 1.0), ValueError, "mask"),
        (lambda: core.count_visible_mask(GOOD, np.zeros((1, 2)), MASK, -1.0), ValueError, "max_range"),
        (lambda: core.count_visible_mask(GOOD, np.zeros((1, 2)), MASK, "far"), TypeError, "max_range"),
    ],
)
def test_bad_input_names_the_argument(call, exc, name):
    with pytest.raises(exc, match=name):
        call()


def test_documented():
    assert core.count_visible_mask.__doc__ and "mask" in core.count_visible_mask.__doc__
