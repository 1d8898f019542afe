"""macronav.core knn_graph / knn_neighbours against a brute-force numpy reference."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from macronav import core

UNKNOWN, FREE, OCC = -1, 0, 100


def reference_neighbours(points, k):
    n = len(points)
    d = ((points[:, None, :] - points[None, :, :]) ** 2).sum(-1)
    kk = min(k, n - 1) if n else 0
    out = np.zeros((n, kk), np.int64)
    for i in range(n):
        order = sorted((d[i, j], j) for j in range(n) if j != i)  # ties by index
        out[i] = [j for _, j in order[:kk]]
    return out


def reference_edges(points, k, grid):
    nbrs = reference_neighbours(points, k)
    pairs = sorted({(min(i, j), max(i, j)) for i in range(len(points)) for j in nbrs[i]})
    return [(i, j) for i, j in pairs if core.line_of_sight(grid, points[i], points[j])], pairs


@settings(max_examples=80, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(0, 60), k=st.integers(1, 12), lattice=st.booleans())
def test_knn_graph_matches_brute_force(seed, n, k, lattice):
    rng = np.random.default_rng(seed)
    grid = rng.choice(np.array([FREE, OCC, UNKNOWN], np.int8), size=(30, 40), p=[0.85, 0.1, 0.05])
    points = rng.integers(0, 12, size=(n, 2)).astype(float) + 0.5 if lattice else rng.uniform(0, [40, 30], (n, 2))
    before = (grid.copy(), points.copy())
    edges = core.knn_graph(points, k, grid)
    assert edges.dtype == np.int32 and edges.shape[1] == 2
    expected, candidates = reference_edges(points, k, grid)
    assert [tuple(e) for e in edges] == expected
    assert set(map(tuple, edges)) <= set(candidates)
    for method in ("brute", "kdtree"):
        np.testing.assert_array_equal(core.knn_graph(points, k, grid, method=method), edges)
    np.testing.assert_array_equal(core.knn_neighbours(points, k), reference_neighbours(points, k))
    assert np.array_equal(before[0], grid) and np.array_equal(before[1], points)


def test_kdtree_path_large_n_with_ties():
    rng = np.random.default_rng(1)
    points = rng.integers(0, 25, size=(700, 2)).astype(float)  # many duplicates and equal distances
    ref = reference_neighbours(points, 6)
    np.testing.assert_array_equal(core.knn_neighbours(points, 6, method="kdtree"), ref)
    np.testing.assert_array_equal(core.knn_neighbours(points, 6), ref)  # auto picks the k-d tree here
    grid = np.zeros((30, 30), np.int8)
    grid[:, 12] = OCC
    np.testing.assert_array_equal(core.knn_graph(points + 0.5, 6, grid), core.knn_graph(points + 0.5, 6, grid, "brute"))


def test_knn_graph_edge_cases():
    grid = np.zeros((10, 10), np.int8)
    assert core.knn_graph(np.zeros((0, 2)), 3, grid).shape == (0, 2)
    assert core.knn_graph(np.array([[1.0, 1.0]]), 3, grid).shape == (0, 2)
    pts = np.array([[1.5, 1.5], [8.5, 1.5], [1.5, 8.5]])
    assert core.knn_graph(pts, 5, grid).tolist() == [[0, 1], [0, 2], [1, 2]]
    assert core.knn_graph(pts, 5, np.full((10, 10), UNKNOWN, np.int8)).shape == (0, 2)
    assert core.knn_graph(pts, 5, np.full((10, 10), OCC, np.int8)).shape == (0, 2)
    outside = np.array([[1.5, 1.5], [11.0, 1.5]])
    assert core.knn_graph(outside, 1, grid).shape == (0, 2)
    wall = grid.copy()
    wall[:, 5] = OCC
    assert core.knn_graph(pts, 5, wall).tolist() == [[0, 2]]


@pytest.mark.parametrize(
    "call, exc, name",
    [
        (lambda: core.knn_graph(np.zeros((3, 2)), 0, np.zeros((4, 4), np.int8)), ValueError, "k"),
        (lambda: core.knn_graph(np.zeros((3, 2)), -2, np.zeros((4, 4), np.int8)), ValueError, "k"),
        (lambda: core.knn_graph(np.zeros((3, 2)), 2.0, np.zeros((4, 4), np.int8)), TypeError, "k"),
        (lambda: core.knn_graph(np.zeros((3, 3)), 2, np.zeros((4, 4), np.int8)), ValueError, "points"),
        (lambda: core.knn_graph(np.array([[0, np.nan]]), 2, np.zeros((4, 4), np.int8)), ValueError, "points"),
        (lambda: core.knn_graph(np.zeros((3, 2)), 2, np.zeros((4, 4), np.uint8)), TypeError, "grid"),
        (lambda: core.knn_graph(np.zeros((3, 2)), 2, np.zeros((4, 4, 1), np.int8)), ValueError, "grid"),
        (lambda: core.knn_graph(np.zeros((3, 2)), 2, np.zeros((4, 4), np.int8), method="fast"), ValueError, "method"),
        (lambda: core.knn_neighbours(np.zeros((3, 2)), 0), ValueError, "k"),
    ],
)
def test_bad_input_names_the_argument(call, exc, name):
    with pytest.raises(exc, match=name):
        call()
