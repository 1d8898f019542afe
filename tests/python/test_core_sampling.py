"""sample_waypoints against a brute-force scipy reference (clearance, reachability) and uniformity checks."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import ndimage, stats

from macronav import core

FREE, OCC, UNK = 0, 100, -1


def reference_candidates(belief, center, radius, clearance):
    """Set of candidate cells (row, col), computed on the full map with scipy."""
    blocking = (belief >= 65) | (belief < 0)
    padded = np.pad(~blocking, 1, constant_values=False)  # the border ring blocks
    dist = ndimage.distance_transform_edt(padded)[1:-1, 1:-1]
    rows, cols = np.mgrid[0 : belief.shape[0], 0 : belief.shape[1]]
    disk = np.hypot(cols + 0.5 - center[0], rows + 0.5 - center[1]) <= radius
    ok = disk & (belief >= 0) & (belief < 25) & (dist >= clearance)
    cr, cc = int(np.floor(center[1])), int(np.floor(center[0]))
    seeded = ok.copy()
    seeded[cr, cc] = True  # the fill starts at the robot's cell whatever it holds
    labels, _ = ndimage.label(seeded)
    reach = (labels == labels[cr, cc]) & ok
    return {(int(r), int(c)) for r, c in zip(*np.nonzero(reach))}


def as_cells(points):
    return [(int(np.floor(y)), int(np.floor(x))) for x, y in points]


def test_points_are_cell_centres_of_candidates():
    rng = np.random.default_rng(0)
    belief = np.where(rng.random((60, 70)) < 0.15, OCC, FREE).astype(np.int8)
    belief[rng.random(belief.shape) < 0.05] = UNK
    center = (35.3, 30.6)
    belief[30, 35] = FREE
    for radius, clearance in [(15.0, 0.0), (15.0, 1.0), (8.0, 1.5), (20.0, 0.5)]:
        want = reference_candidates(belief, center, radius, clearance)
        pts = core.sample_waypoints(belief, center, radius, 10_000, clearance=clearance, seed=3)
        assert pts.dtype == np.float64 and pts.shape == (len(want), 2)
        assert set(as_cells(pts)) == want
        np.testing.assert_array_equal(pts % 1.0, 0.5)
        few = core.sample_waypoints(belief, center, radius, 20, clearance=clearance, seed=3)
        assert len(few) == min(20, len(want))
        assert len(set(as_cells(few))) == len(few)
        assert set(as_cells(few)) <= want


def test_wall_and_unknown_cut_reachability():
    belief = np.zeros((40, 40), np.int8)
    belief[:, 25] = OCC
    belief[5:15, 10] = UNK
    pts = core.sample_waypoints(belief, (20.5, 20.5), 12.0, 1000)
    assert (pts[:, 0] < 25).all()
    assert not {(r, 10) for r in range(5, 15)} & set(as_cells(pts))


def test_same_seed_same_points_and_known_values():
    belief = np.zeros((50, 50), np.int8)
    a = core.sample_waypoints(belief, (25.5, 25.5), 15.0, 20, clearance=1.0, seed=123)
    b = core.sample_waypoints(belief, (25.5, 25.5), 15.0, 20, clearance=1.0, seed=123)
    c = core.sample_waypoints(belief, (25.5, 25.5), 15.0, 20, clearance=1.0, seed=124)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    # Portable scheme: SplitMix64 + partial Fisher-Yates over the row-major candidate list, reproduced here.
    cells = sorted(reference_candidates(belief, (25.5, 25.5), 15.0, 1.0))
    mask = (1 << 64) - 1
    state = 123

    def nxt():
        nonlocal state
        state = (state + 0x9E3779B97F4A7C15) & mask
        z = state
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & mask
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & mask
        return z ^ (z >> 31)

    def below(n):
        limit = mask - mask % n
        while True:
            x = nxt()
            if x < limit:
                return x % n

    for i in range(20):
        j = i + below(len(cells) - i)
        cells[i], cells[j] = cells[j], cells[i]
    want = np.array([(c + 0.5, r + 0.5) for r, c in cells[:20]])
    np.testing.assert_array_equal(a, want)


def test_uniform_over_candidates():
    belief = np.zeros((30, 30), np.int8)
    belief[10:20, 18] = OCC
    center = (15.5, 15.5)
    cells = sorted(reference_candidates(belief, center, 6.0, 0.0))
    index = {c: i for i, c in enumerate(cells)}
    counts = np.zeros(len(cells))
    draws = 4000
    for seed in range(draws):
        for cell in as_cells(core.sample_waypoints(belief, center, 6.0, 3, seed=seed)):
            counts[index[cell]] += 1
    assert counts.sum() == 3 * draws
    assert stats.chisquare(counts).pvalue > 1e-3
    # The first draw alone is uniform too.
    first = np.zeros(len(cells))
    for seed in range(draws):
        first[index[as_cells(core.sample_waypoints(belief, center, 6.0, 1, seed=seed))[0]]] += 1
    assert stats.chisquare(first).pvalue > 1e-3


def test_center_cell_handling_and_edge_cases():
    belief = np.zeros((20, 20), np.int8)
    belief[9, :] = OCC
    # Robot next to the wall lacks clearance 1.5 but still seeds the fill; it is never returned.
    pts = core.sample_waypoints(belief, (10.5, 10.5), 5.0, 1000, clearance=1.5)
    assert len(pts) > 0 and (10, 10) not in as_cells(pts)
    assert set(as_cells(pts)) == reference_candidates(belief, (10.5, 10.5), 5.0, 1.5)
    # Radius 0: only the robot's cell when its centre is the point itself.
    np.testing.assert_array_equal(core.sample_waypoints(belief, (3.5, 3.5), 0.0, 5), [[3.5, 3.5]])
    assert core.sample_waypoints(belief, (3.2, 3.5), 0.0, 5).shape == (0, 2)
    # All occupied / all unknown: nothing; 1x1 free map: its cell.
    assert core.sample_waypoints(np.full((5, 5), OCC, np.int8), (2.5, 2.5), 3.0, 4).shape == (0, 2)
    assert core.sample_waypoints(np.full((5, 5), UNK, np.int8), (2.5, 2.5), 3.0, 4).shape == (0, 2)
    np.testing.assert_array_equal(core.sample_waypoints(np.zeros((1, 1), np.int8), (0.5, 0.5), 3.0, 4), [[0.5, 0.5]])
    assert core.sample_waypoints(np.zeros((1, 1), np.int8), (0.5, 0.5), 3.0, 4, clearance=1.5).shape == (0, 2)
    # A huge disk covers the whole map.
    assert len(core.sample_waypoints(np.zeros((7, 9), np.int8), (4.5, 3.5), 1e300, 100)) == 63


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**31),
    rows=st.integers(1, 40),
    cols=st.integers(1, 40),
    radius=st.floats(0.0, 25.0),
    clearance=st.sampled_from([0.0, 0.5, 1.0, 1.5, 2.2, 4.0]),
    k=st.integers(1, 50),
)
def test_random_grids_match_reference(seed, rows, cols, radius, clearance, k):
    rng = np.random.default_rng(seed)
    belief = rng.choice(np.array([FREE, FREE, FREE, OCC, UNK, 40], np.int8), size=(rows, cols))
    before = belief.copy()
    center = (rng.uniform(0, cols - 1e-9), rng.uniform(0, rows - 1e-9))
    want = reference_candidates(belief, center, radius, clearance)
    pts = core.sample_waypoints(belief, center, radius, k, clearance=clearance, seed=seed)
    np.testing.assert_array_equal(belief, before)
    got = as_cells(pts)
    assert len(got) == min(k, len(want)) == len(set(got))
    assert set(got) <= want


def test_bad_input_names_the_argument():
    belief = np.zeros((10, 10), np.int8)
    with pytest.raises(TypeError, match="belief"):
        core.sample_waypoints(belief.astype(np.int32), (5, 5), 3.0, 4)
    with pytest.raises(ValueError, match="belief"):
        core.sample_waypoints(np.zeros((10,), np.int8), (5, 5), 3.0, 4)
    with pytest.raises(ValueError, match="belief"):
        core.sample_waypoints(belief.T[::2], (1, 1), 3.0, 4)
    with pytest.raises(ValueError, match="center"):
        core.sample_waypoints(belief, (10.5, 5), 3.0, 4)
    with pytest.raises(ValueError, match="center"):
        core.sample_waypoints(belief, (5, np.inf), 3.0, 4)
    with pytest.raises(ValueError, match="k"):
        core.sample_waypoints(belief, (5, 5), 3.0, 0)
    with pytest.raises(ValueError, match="k"):
        core.sample_waypoints(belief, (5, 5), 3.0, -2)
    with pytest.raises(TypeError, match="k"):
        core.sample_waypoints(belief, (5, 5), 3.0, 2.0)
    with pytest.raises(ValueError, match="radius"):
        core.sample_waypoints(belief, (5, 5), -1.0, 4)
    with pytest.raises(ValueError, match="radius"):
        core.sample_waypoints(belief, (5, 5), np.nan, 4)
    with pytest.raises(ValueError, match="clearance"):
        core.sample_waypoints(belief, (5, 5), 3.0, 4, clearance=-0.1)
    with pytest.raises(ValueError, match="seed"):
        core.sample_waypoints(belief, (5, 5), 3.0, 4, seed=-1)
