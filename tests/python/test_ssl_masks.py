"""Mask generators of SPM, FOV and MAE against their formulas (paper §III-B)."""

import math

import numpy as np
import pytest

from macronav.ssl import masks as M


@pytest.mark.parametrize("grid_h,grid_w", [(16, 16), (28, 28), (5, 9), (1, 7), (2, 2)])
@pytest.mark.parametrize("smoothness", [0.0, 0.6, 1.0])
def test_spm_walk_is_8_connected_inside_grid_and_has_T_steps(grid_h, grid_w, smoothness):
    rng = np.random.default_rng(1)
    n = grid_h * grid_w
    rho = np.full(20, 0.3)
    walks = M.spm_walks(grid_h, grid_w, rho, np.full(20, smoothness), rng)
    steps = M.spm_steps(n, 0.3)
    assert steps == math.floor(0.3 * n)
    for walk in walks:
        assert walk.shape == (steps + 1, 2)
        assert (walk[:, 0] >= 0).all() and (walk[:, 0] < grid_h).all()
        assert (walk[:, 1] >= 0).all() and (walk[:, 1] < grid_w).all()
        moves = np.abs(np.diff(walk, axis=0))
        # every step goes to one of the 8 neighbours: Chebyshev distance exactly 1
        assert (moves.max(axis=1) == 1).all()


def test_spm_mask_is_the_set_of_visited_patches():
    rng_a, rng_b = np.random.default_rng(7), np.random.default_rng(7)
    mask = M.spm(16, 16, 0.3, 0.6, rng_a)
    walk = M.spm_walks(16, 16, np.array([0.3]), np.array([0.6]), rng_b)[0]
    expected = np.zeros(256, bool)
    expected[walk[:, 0] * 16 + walk[:, 1]] = True
    assert mask.dtype == bool and mask.shape == (256,)
    np.testing.assert_array_equal(mask, expected)
    assert 1 <= mask.sum() <= math.floor(0.3 * 256) + 1


def test_spm_smoothness_one_keeps_direction_until_a_border():
    rng = np.random.default_rng(3)
    for walk in M.spm_walks(40, 40, np.full(30, 0.01), np.ones(30), rng):  # T = 16 steps
        d = np.diff(walk, axis=0)
        changes = np.any(d[1:] != d[:-1], axis=1)
        # a straight walk may only turn where it would otherwise leave the grid
        for t in np.nonzero(changes)[0]:
            nxt = walk[t + 1] + d[t]
            assert not (0 <= nxt[0] < 40 and 0 <= nxt[1] < 40)


def test_spm_smoothness_zero_turns_often_and_one_is_straighter():
    turns = {}
    for s in (0.0, 1.0):
        rng = np.random.default_rng(5)
        walks = M.spm_walks(64, 64, np.full(50, 0.005), np.full(50, s), rng)
        turns[s] = np.mean([np.any(np.diff(w, axis=0)[1:] != np.diff(w, axis=0)[:-1], axis=1).mean() for w in walks])
    assert turns[0.0] > 0.7  # a fresh uniform draw keeps the old direction 1/8 of the time
    assert turns[1.0] < 0.05


def test_spm_batch_draws_rho_and_s_per_sample_in_range():
    rng = np.random.default_rng(0)
    masks = M.spm_batch(200, 16, 16, (0.1, 0.5), (0.2, 0.9), rng)
    counts = masks.sum(axis=1)
    assert masks.shape == (200, 256)
    assert counts.min() >= 1 and counts.max() <= math.floor(0.5 * 256) + 1
    assert len(np.unique(counts)) > 20  # varying rho gives varying sizes


@pytest.mark.parametrize("bad", [dict(rho=1.0), dict(rho=-0.1), dict(smoothness=1.5), dict(rho=float("nan"))])
def test_spm_rejects_bad_parameters(bad):
    kw = dict(rho=0.3, smoothness=0.5) | bad
    with pytest.raises(ValueError, match=list(bad)[0]):
        M.spm(8, 8, kw["rho"], kw["smoothness"], np.random.default_rng(0))
    with pytest.raises(ValueError, match="grid_h"):
        M.spm(0, 8, 0.3, 0.5, np.random.default_rng(0))


@pytest.mark.parametrize("grid", [16, 28, 8])
def test_fov_radii_and_sets_match_the_formulas(grid):
    n = grid * grid
    r_fov, r_exp = M.fov_radii(n, 0.5, 0.2)
    assert r_fov == pytest.approx(math.sqrt(0.5 * n / math.pi))
    assert r_exp == pytest.approx(math.sqrt(0.7 * n / math.pi))
    if grid == 28:  # the paper's formula on 28 x 28 (the authors' release's radii 7 / 9 do not follow it)
        assert abs(r_fov - 11.170) < 1e-3 and abs(r_exp - 13.217) < 1e-3
    rng = np.random.default_rng(2)
    for _ in range(20):
        visible, predict = M.fov(grid, grid, 0.5, 0.2, rng)
        assert not (visible & predict).any()
        # recover the centre: the visible patch closest to the visible set's mean must reproduce both sets
        rows, cols = np.divmod(np.arange(n), grid)
        found = False
        for c in np.nonzero(visible)[0]:
            d = np.hypot(rows - rows[c], cols - cols[c])
            if np.array_equal(visible, d <= r_fov + 1e-9) and np.array_equal(predict, (d > r_fov + 1e-9) & (d <= r_exp + 1e-9)):
                found = True
                break
        assert found


def test_fov_interior_counts_are_close_to_the_area_ratios():
    grid = 28
    visible, predict = M.fov_from_centres(grid, grid, np.array([[14, 14]]), 0.5, 0.2)
    n = grid * grid
    # lattice points in a disc of area rho*N: within 5% of rho*N
    assert abs(visible.sum() - 0.5 * n) / (0.5 * n) < 0.05
    assert abs((visible | predict).sum() - 0.7 * n) / (0.7 * n) < 0.05


def test_fov_batch_has_one_centre_per_sample():
    rng = np.random.default_rng(4)
    visible, predict = M.fov_batch(64, 16, 16, 0.5, 0.2, rng)
    assert visible.shape == predict.shape == (64, 256)
    assert len({v.tobytes() for v in visible}) > 20  # not one centre for the whole batch


@pytest.mark.parametrize("n,ratio", [(256, 0.75), (784, 0.75), (10, 0.3), (7, 0.0)])
def test_mae_masks_exactly_floor_ratio_n(n, ratio):
    rng = np.random.default_rng(0)
    masks = M.mae_batch(50, n, ratio, rng)
    assert (masks.sum(axis=1) == math.floor(ratio * n)).all()
    assert M.mae(n, ratio, rng).sum() == math.floor(ratio * n)


def test_mae_mask_is_uniform_over_patches():
    rng = np.random.default_rng(11)
    freq = M.mae_batch(4000, 16, 0.75, rng).mean(axis=0)
    assert np.abs(freq - 0.75).max() < 0.03


def test_masks_are_reproducible_from_the_seed():
    a = M.spm_batch(8, 16, 16, (0.2, 0.4), (0.4, 0.8), np.random.default_rng(9))
    b = M.spm_batch(8, 16, 16, (0.2, 0.4), (0.4, 0.8), np.random.default_rng(9))
    np.testing.assert_array_equal(a, b)
