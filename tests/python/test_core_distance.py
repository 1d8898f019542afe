"""distance_to_obstacle against scipy.ndimage.distance_transform_edt."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import ndimage

from macronav import core

FREE, OCC, UNK = 0, 100, -1


def reference(grid, unknown_is_obstacle=True, border_is_obstacle=True):
    blocking = grid >= 65
    if unknown_is_obstacle:
        blocking |= grid < 0
    if border_is_obstacle:
        return ndimage.distance_transform_edt(np.pad(~blocking, 1, constant_values=False))[1:-1, 1:-1]
    if not blocking.any():
        return np.full(grid.shape, np.inf)
    return ndimage.distance_transform_edt(~blocking)


def random_grid(rng, shape):
    return rng.choice(np.array([FREE, FREE, FREE, FREE, OCC, UNK, 40], np.int8), size=shape)


@pytest.mark.parametrize("unknown", [True, False])
@pytest.mark.parametrize("border", [True, False])
def test_matches_scipy(unknown, border):
    rng = np.random.default_rng(0)
    grid = random_grid(rng, (120, 90))
    got = core.distance_to_obstacle(grid, unknown_is_obstacle=unknown, border_is_obstacle=border)
    assert got.dtype == np.float32 and got.shape == grid.shape
    np.testing.assert_allclose(got, reference(grid, unknown, border), rtol=1e-5, atol=1e-4)


def test_border_counts_as_obstacle():
    grid = np.zeros((7, 11), np.int8)
    got = core.distance_to_obstacle(grid)
    np.testing.assert_allclose(got[0], 1.0)
    np.testing.assert_allclose(got[:, 0], 1.0)
    assert got[3, 5] == 4.0  # 4 rows to either border ring
    assert np.isinf(core.distance_to_obstacle(grid, border_is_obstacle=False)).all()
    sparse = grid.copy()
    sparse[0, 0] = OCC
    got = core.distance_to_obstacle(sparse, border_is_obstacle=False)
    assert got[6, 10] == pytest.approx(np.hypot(6, 10))
    assert got[0, 0] == 0.0


def test_degenerate_maps():
    assert core.distance_to_obstacle(np.zeros((1, 1), np.int8))[0, 0] == 1.0
    np.testing.assert_array_equal(core.distance_to_obstacle(np.full((4, 5), OCC, np.int8)), 0.0)
    unknown = np.full((4, 5), UNK, np.int8)
    np.testing.assert_array_equal(core.distance_to_obstacle(unknown), 0.0)
    np.testing.assert_array_equal(core.distance_to_obstacle(unknown, unknown_is_obstacle=False),
                                  reference(unknown, False))


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31), rows=st.integers(1, 50), cols=st.integers(1, 50),
       unknown=st.booleans(), border=st.booleans())
def test_random_grids(seed, rows, cols, unknown, border):
    rng = np.random.default_rng(seed)
    grid = random_grid(rng, (rows, cols))
    before = grid.copy()
    got = core.distance_to_obstacle(grid, unknown, border)
    np.testing.assert_array_equal(grid, before)
    np.testing.assert_allclose(got, reference(grid, unknown, border), rtol=1e-5, atol=1e-4)


def test_bad_input_names_the_argument():
    with pytest.raises(TypeError, match="grid"):
        core.distance_to_obstacle(np.zeros((4, 4), np.uint8))
    with pytest.raises(TypeError, match="grid"):
        core.distance_to_obstacle([[0, 0], [0, 0]])
    with pytest.raises(ValueError, match="grid"):
        core.distance_to_obstacle(np.zeros((2, 4, 4), np.int8))
    with pytest.raises(ValueError, match="grid"):
        core.distance_to_obstacle(np.zeros((4, 8), np.int8)[:, 1::2])
    with pytest.raises(ValueError, match="grid"):
        core.distance_to_obstacle(np.zeros((0, 4), np.int8))
