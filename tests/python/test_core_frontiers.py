"""macronav.core frontier_mask / frontiers against scipy.ndimage references."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import ndimage

from macronav import core

UNKNOWN, FREE, OCC = -1, 0, 100
EIGHT = np.ones((3, 3), bool)


def reference_mask(belief):
    free = (belief >= 0) & (belief < 25)
    unknown_near = ndimage.binary_dilation(belief < 0, structure=EIGHT, border_value=0)
    return free & unknown_near


def reference_clusters(belief, min_size=1):
    """scipy labels renumbered by raster order of first cell, small clusters dropped."""
    mask = reference_mask(belief)
    labels, n = ndimage.label(mask, structure=EIGHT)
    rows, cols = np.nonzero(mask)  # raster order
    lab = labels[rows, cols]
    _, first = np.unique(lab, return_index=True)
    order = lab[np.sort(first)]  # scipy labels in order of first appearance
    sizes = np.bincount(lab, minlength=n + 1)
    kept = [l for l in order if sizes[l] >= min_size]
    remap = {l: i for i, l in enumerate(kept)}
    keep = np.array([l in remap for l in lab], bool)
    cells = np.stack([cols, rows], 1)[keep]
    new_labels = np.array([remap[l] for l in lab[keep]], np.int64)
    out_sizes = np.array([sizes[l] for l in kept], np.int64)
    centroids = np.array([cells[new_labels == i].mean(0) + 0.5 for i in range(len(kept))]).reshape(-1, 2)
    return cells, new_labels, out_sizes, centroids


@st.composite
def beliefs(draw):
    h, w = draw(st.integers(1, 30)), draw(st.integers(1, 30))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    p = rng.dirichlet(np.ones(4))
    return rng.choice(np.array([FREE, UNKNOWN, OCC, 50], np.int8), size=(h, w), p=p)


@settings(max_examples=150, deadline=None)
@given(belief=beliefs(), min_size=st.integers(1, 6))
def test_frontiers_match_scipy(belief, min_size):
    before = belief.copy()
    mask = core.frontier_mask(belief)
    assert mask.dtype == np.bool_ and mask.shape == belief.shape
    np.testing.assert_array_equal(mask, reference_mask(belief))
    f = core.frontiers(belief, min_size)
    cells, labels, sizes, centroids = reference_clusters(belief, min_size)
    assert f.cells.dtype == np.int32 and f.cells.shape == (len(cells), 2)
    np.testing.assert_array_equal(f.cells, cells)
    np.testing.assert_array_equal(f.labels, labels)
    np.testing.assert_array_equal(f.sizes, sizes)
    assert f.centroids.dtype == np.float64 and f.centroids.shape == (len(sizes), 2)
    np.testing.assert_allclose(f.centroids, centroids, rtol=0, atol=1e-9)
    assert len(f) == len(sizes)
    np.testing.assert_array_equal(belief, before)


def test_frontier_edge_cases():
    for belief in (np.zeros((1, 1), np.int8), np.full((1, 1), UNKNOWN, np.int8), np.full((7, 9), OCC, np.int8),
                   np.full((7, 9), UNKNOWN, np.int8), np.zeros((7, 9), np.int8)):
        assert not core.frontier_mask(belief).any()  # the map border is not unknown
        f = core.frontiers(belief)
        assert f.cells.shape == (0, 2) and f.labels.shape == (0,) and f.sizes.shape == (0,)
        assert f.centroids.shape == (0, 2)
    b = np.zeros((3, 3), np.int8)
    b[1, 1] = UNKNOWN
    assert core.frontier_mask(b).sum() == 8
    f = core.frontiers(b)
    assert list(f.sizes) == [8] and np.allclose(f.centroids, [[1.5, 1.5]])
    b2 = np.array([[FREE, UNKNOWN]], np.int8)
    assert core.frontier_mask(b2).tolist() == [[True, False]]
    b3 = np.array([[10, 24, 25, -5]], np.int8)  # free is 0 <= v < 25; any negative is unknown
    assert core.frontier_mask(b3).tolist() == [[False, False, False, False]]
    b4 = np.array([[10, 24, -5]], np.int8)
    assert core.frontier_mask(b4).tolist() == [[False, True, False]]


def test_frontiers_on_a_scanned_map():
    truth = np.zeros((120, 160), np.int8)
    truth[:, 80] = OCC
    truth[50:70, 80] = FREE
    belief = np.full_like(truth, UNKNOWN)
    core.simulate_scan(truth, belief, (40.5, 60.5), 30.0)
    f = core.frontiers(belief, 3)
    cells, labels, sizes, centroids = reference_clusters(belief, 3)
    np.testing.assert_array_equal(f.cells, cells)
    np.testing.assert_array_equal(f.sizes, sizes)
    assert f.sizes.sum() > 50


@pytest.mark.parametrize(
    "call, exc, name",
    [
        (lambda: core.frontier_mask(np.zeros((4, 4), np.float64)), TypeError, "belief"),
        (lambda: core.frontier_mask(np.zeros((4, 8), np.int8)[:, ::2]), ValueError, "belief"),
        (lambda: core.frontier_mask(np.zeros(4, np.int8)), ValueError, "belief"),
        (lambda: core.frontier_mask([[0, 1]]), TypeError, "belief"),
        (lambda: core.frontiers(np.zeros((4, 4), np.int32)), TypeError, "belief"),
        (lambda: core.frontiers(np.zeros((0, 4), np.int8)), ValueError, "belief"),
        (lambda: core.frontiers(np.zeros((4, 4), np.int8), 0), ValueError, "min_cluster_size"),
        (lambda: core.frontiers(np.zeros((4, 4), np.int8), 1.5), TypeError, "min_cluster_size"),
    ],
)
def test_bad_input_names_the_argument(call, exc, name):
    with pytest.raises(exc, match=name):
        call()
