"""render_context against a plain-numpy exact area-resampling reference."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from macronav import core

FREE, OCC, UNK = 0, 100, -1


def values(belief):
    v = np.zeros(belief.shape, np.float64)
    v[(belief >= 0) & (belief < 25)] = 1.0
    v[belief >= 65] = -1.0
    return v


def window_patch(belief, center, window):
    """Context values of the window cells, starting at round(center - window / 2); outside = 0."""
    col0 = int(np.floor(center[0] - window / 2 + 0.5))
    row0 = int(np.floor(center[1] - window / 2 + 0.5))
    patch = np.zeros((window, window))
    v = values(belief)
    for i in range(window):
        for j in range(window):
            r, c = row0 + i, col0 + j
            if 0 <= r < belief.shape[0] and 0 <= c < belief.shape[1]:
                patch[i, j] = v[r, c]
    return patch


def area_weights(window, size):
    """(size, window) matrix: overlap of output pixel i's footprint with cell j, divided by its length."""
    scale = window / size
    w = np.zeros((size, window))
    for i in range(size):
        lo, hi = i * scale, (i + 1) * scale
        for j in range(int(np.floor(lo)), min(window, int(np.ceil(hi)))):
            w[i, j] = max(0.0, min(hi, j + 1) - max(lo, j)) / scale
    return w


def reference(belief, center, window, size):
    a = area_weights(window, size)
    return a @ window_patch(belief, center, window) @ a.T


def random_belief(rng, shape):
    return rng.choice(np.array([FREE, FREE, OCC, UNK, 40, 10], np.int8), size=shape)


def test_integer_downsampling_is_block_mean():
    rng = np.random.default_rng(0)
    belief = random_belief(rng, (50, 60))
    center = (30.0, 25.0)
    for window, size in [(32, 8), (48, 16), (40, 40), (36, 12)]:
        got = core.render_context(belief, center, window, size)
        f = window // size
        patch = window_patch(belief, center, window)
        want = patch.reshape(size, f, size, f).mean(axis=(1, 3))
        np.testing.assert_allclose(got, want, atol=1e-6)
        assert got.dtype == np.float32 and got.shape == (size, size)


@pytest.mark.parametrize("window,size", [(30, 8), (7, 3), (5, 10), (3, 8), (17, 64), (64, 64), (1, 4)])
def test_matches_exact_area_reference(window, size):
    rng = np.random.default_rng(window * 100 + size)
    belief = random_belief(rng, (40, 45))
    for center in [(20.5, 20.5), (0.2, 0.3), (44.9, 39.9), (13.0, 7.0)]:
        got = core.render_context(belief, center, window, size)
        np.testing.assert_allclose(got, reference(belief, center, window, size), atol=1e-5)


def test_outside_of_map_is_unknown():
    belief = np.full((10, 10), OCC, np.int8)
    got = core.render_context(belief, (0.5, 0.5), 20, 20)  # window cells -9..10
    np.testing.assert_array_equal(got[:9, :], 0.0)
    np.testing.assert_array_equal(got[:, :9], 0.0)
    np.testing.assert_array_equal(got[9:19, 9:19], -1.0)
    np.testing.assert_array_equal(got[19, :], 0.0)
    assert (core.render_context(np.full((3, 3), FREE, np.int8), (1.5, 1.5), 9, 3) == [[0, 0, 0], [0, 1, 0], [0, 0, 0]]).all()


def test_value_mapping_and_intermediate_probabilities():
    belief = np.array([[0, 24, 25, 64], [65, 100, -1, 1]], np.int8)
    got = core.render_context(belief, (2.0, 1.0), 4, 4)  # window rows -1..2, cols 0..3
    np.testing.assert_array_equal(got[1], [1, 1, 0, 0])
    np.testing.assert_array_equal(got[2], [-1, -1, 0, 1])
    np.testing.assert_array_equal(got[0], 0)
    np.testing.assert_array_equal(got[3], 0)


def test_bad_input_names_the_argument():
    belief = np.zeros((10, 10), np.int8)
    with pytest.raises(TypeError, match="belief"):
        core.render_context(belief.astype(np.float32), (5, 5), 8, 4)
    with pytest.raises(TypeError, match="belief"):
        core.render_context(belief.tolist(), (5, 5), 8, 4)
    with pytest.raises(ValueError, match="belief"):
        core.render_context(belief[:, ::2], (2, 2), 8, 4)
    with pytest.raises(ValueError, match="belief"):
        core.render_context(belief[None], (2, 2), 8, 4)
    with pytest.raises(ValueError, match="center"):
        core.render_context(belief, (10.0, 5.0), 8, 4)
    with pytest.raises(ValueError, match="center"):
        core.render_context(belief, (np.nan, 5.0), 8, 4)
    with pytest.raises(ValueError, match="window"):
        core.render_context(belief, (5, 5), 0, 4)
    with pytest.raises(ValueError, match="window"):
        core.render_context(belief, (5, 5), -3, 4)
    with pytest.raises(ValueError, match="size"):
        core.render_context(belief, (5, 5), 8, -1)
    with pytest.raises(TypeError, match="size"):
        core.render_context(belief, (5, 5), 8, 4.5)
    with pytest.raises(ValueError, match="window"):
        core.render_context(belief, (5, 5), 10**6, 4)
    with pytest.raises(ValueError, match="size"):
        core.render_context(belief, (5, 5), 8, 5000)


def keep_obstacles_reference(belief, center, window, size):
    """The area mean with every pixel whose footprint holds an occupied cell set to -1: any occupied cell of the
    block for an integer factor, an occupied area share above 1e-6 of the pixel otherwise (float64 weights)."""
    a = area_weights(window, size)
    occupied = (window_patch(belief, center, window) == -1.0).astype(np.float64)
    share = a @ occupied @ a.T
    blocked = share > 0 if window % size == 0 else share > 1e-6
    return np.where(blocked, -1.0, reference(belief, center, window, size)), blocked


@settings(max_examples=80, deadline=None)
@given(
    seed=st.integers(0, 2**31),
    rows=st.integers(1, 30),
    cols=st.integers(1, 30),
    window=st.integers(1, 40),
    size=st.integers(1, 24),
)
def test_random_windows_match_reference(seed, rows, cols, window, size):
    rng = np.random.default_rng(seed)
    belief = random_belief(rng, (rows, cols))
    before = belief.copy()
    center = (rng.uniform(0, cols - 1e-9), rng.uniform(0, rows - 1e-9))
    plain = core.render_context(belief, center, window, size)
    np.testing.assert_array_equal(belief, before)
    assert plain.min() >= -1.0 and plain.max() <= 1.0
    np.testing.assert_allclose(plain, reference(belief, center, window, size), atol=1e-5)

    got = core.render_context(belief, center, window, size, keep_obstacles=True)
    want, blocked = keep_obstacles_reference(belief, center, window, size)
    np.testing.assert_array_equal(got == -1.0, blocked | (want == -1.0))
    np.testing.assert_allclose(got, want, atol=1e-5)
    np.testing.assert_array_equal(got[~blocked], plain[~blocked])  # only obstacle pixels change


@pytest.mark.parametrize("window,size", [(512, 128), (32, 8), (30, 8), (7, 3), (5, 10), (64, 64)])
def test_keep_obstacles_thin_walls_borders_and_full_maps(window, size):
    belief = np.full((64, 70), FREE, np.int8)
    belief[:, 33] = OCC  # a wall one cell thick, thinner than a pixel
    centre = (35.2, 31.7)
    kept = core.render_context(belief, centre, window, size, keep_obstacles=True)
    want, _ = keep_obstacles_reference(belief, centre, window, size)
    np.testing.assert_allclose(kept, want, atol=1e-5)
    assert (kept == -1.0).any(axis=0).sum() >= 1  # the wall survives as a column of -1
    np.testing.assert_array_equal(core.render_context(belief, centre, window, size, False),
                                  core.render_context(belief, centre, window, size))
    # an all-unknown map has nothing to keep; an all-occupied one is -1 inside the map and 0 outside
    unknown = np.full((20, 20), UNK, np.int8)
    np.testing.assert_array_equal(core.render_context(unknown, (3.0, 3.0), window, size, keep_obstacles=True), 0.0)
    full = np.full((20, 20), OCC, np.int8)
    got = core.render_context(full, (3.0, 3.0), window, size, keep_obstacles=True)
    want, _ = keep_obstacles_reference(full, (3.0, 3.0), window, size)
    np.testing.assert_array_equal(got, want)


def test_keep_obstacles_must_be_a_bool():
    belief = np.zeros((10, 10), np.int8)
    with pytest.raises(TypeError, match="keep_obstacles"):
        core.render_context(belief, (5, 5), 8, 4, keep_obstacles="yes")
