"""geodesic_field / shortest_path / path_length against analytic cases, scikit-fmm and brute force."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import ndimage

from macronav import core
from macronav.bench.core_fields import numpy_coarsen  # the benchmark's numpy peer is the reference

FREE, OCC, UNK = 0, 100, -1


def cell_centres(shape):
    rows, cols = np.mgrid[0 : shape[0], 0 : shape[1]]
    return cols + 0.5, rows + 0.5


def euclid(shape, goal):
    x, y = cell_centres(shape)
    return np.hypot(x - goal[0], y - goal[1])


@pytest.mark.parametrize("goal", [(60.5, 60.5), (60.2, 59.9), (3.7, 110.1), (0.1, 0.1)])
def test_open_map_within_two_percent_of_euclidean(goal):
    grid = np.zeros((121, 121), np.int8)
    field = core.geodesic_field(grid, goal)
    e = euclid(grid.shape, goal)
    far = e >= 10
    rel = np.abs(field[far] - e[far]) / e[far]
    assert rel.max() < 0.02
    assert rel.mean() < 0.01
    near = e <= 3.0
    np.testing.assert_allclose(field[near], e[near], atol=1e-5)


def test_wall_with_gap_goes_through_gap():
    grid = np.zeros((40, 40), np.int8)
    grid[:, 20] = OCC
    grid[30, 20] = FREE
    goal, start = (10.5, 10.5), (30.5, 10.5)
    field = core.geodesic_field(grid, goal)
    # Taut string over the gap corners (20, 30) and (21, 30). Fast marching overestimates bends around
    # corners (the front restarts there like a point source): about 3% for this one-cell gap.
    corner_a, corner_b = np.array([20.0, 30.0]), np.array([21.0, 30.0])
    taut = np.linalg.norm(corner_a - goal) + 1.0 + np.linalg.norm(np.array(start) - corner_b)
    assert taut * 0.995 <= field[10, 30] <= taut * 1.04
    path = core.shortest_path(field, start, goal)
    np.testing.assert_array_equal(path[0], start)
    np.testing.assert_array_equal(path[-1], goal)
    # Where the path crosses the wall line it is inside the gap.
    xs = path[:, 0]
    crossing = np.nonzero((xs[:-1] - 20.5) * (xs[1:] - 20.5) <= 0)[0]
    assert len(crossing) == 1
    a, b = path[crossing[0]], path[crossing[0] + 1]
    y = a[1] + (b[1] - a[1]) * (20.5 - a[0]) / (b[0] - a[0])
    assert 30.0 <= y <= 31.0
    assert taut * 0.999 <= core.path_length(path) <= field[10, 30] * 1.01


def test_unreachable_pocket_is_inf_and_path_raises():
    grid = np.zeros((12, 12), np.int8)
    grid[6, 6:] = OCC
    grid[6:, 6] = OCC
    field = core.geodesic_field(grid, (1.5, 1.5))
    assert np.isinf(field[7:, 7:]).all()
    assert np.isinf(field[grid == OCC]).all()
    assert np.isfinite(field[:6, :]).all()
    with pytest.raises(ValueError, match="start"):
        core.shortest_path(field, (9.5, 9.5))


def test_reachability_matches_connected_components():
    rng = np.random.default_rng(1)
    for _ in range(10):
        grid = np.where(rng.random((30, 40)) < 0.35, OCC, FREE).astype(np.int8)
        grid[15, 20] = FREE
        field = core.geodesic_field(grid, (20.5, 15.5))
        labels, _ = ndimage.label(grid == FREE)  # 4-connectivity, as the marching front moves
        np.testing.assert_array_equal(np.isfinite(field), labels == labels[15, 20])


def test_tiny_and_degenerate_maps():
    one = np.zeros((1, 1), np.int8)
    field = core.geodesic_field(one, (0.5, 0.5))
    assert field.shape == (1, 1) and field[0, 0] == 0.0
    np.testing.assert_array_equal(core.shortest_path(field, (0.5, 0.5)), [[0.5, 0.5]])
    assert np.isinf(core.geodesic_field(np.full((1, 1), OCC, np.int8), (0.5, 0.5))).all()
    assert np.isinf(core.geodesic_field(np.full((5, 7), OCC, np.int8), (2.5, 2.5))).all()
    unknown = np.full((9, 11), UNK, np.int8)
    assert np.isinf(core.geodesic_field(unknown, (4.5, 4.5))).all()
    optimistic = core.geodesic_field(unknown, (4.5, 4.5), unknown_is_free=True)
    assert np.isfinite(optimistic).all()
    assert optimistic[4, 4] == 0.0
    assert optimistic[4, 10] == pytest.approx(6.0, abs=1e-4)
    # Intermediate probabilities block in both modes.
    mixed = unknown.copy()
    mixed[:, 6] = 40
    assert np.isinf(core.geodesic_field(mixed, (4.5, 4.5), unknown_is_free=True)[:, 7:]).all()


def test_start_equals_goal_and_goal_off_centre():
    grid = np.zeros((10, 10), np.int8)
    field = core.geodesic_field(grid, (3.2, 4.7))
    assert field[4, 3] == pytest.approx(np.hypot(0.3, 0.2), abs=1e-6)
    np.testing.assert_array_equal(core.shortest_path(field, (3.2, 4.7), goal=(3.2, 4.7)), [[3.2, 4.7]])
    np.testing.assert_array_equal(core.shortest_path(field, (3.9, 4.1), goal=(3.2, 4.7)), [[3.9, 4.1], [3.2, 4.7]])
    path = core.shortest_path(field, (9.5, 0.5), goal=(3.2, 4.7))
    assert len(path) == 2  # open map: one straight segment
    assert core.path_length(path) == pytest.approx(np.hypot(6.3, 4.2))


def test_clearance_closes_narrow_gap_and_border():
    grid = np.zeros((20, 30), np.int8)
    grid[:, 15] = OCC
    grid[10, 15] = FREE
    goal = (5.5, 10.5)
    assert np.isfinite(core.geodesic_field(grid, goal, clearance=1.0)[10, 25])
    field = core.geodesic_field(grid, goal, clearance=1.5)
    assert np.isinf(field[10, 25])
    assert np.isinf(field[0, :]).all()  # one cell from the border ring
    # The blocked set is exactly distance_to_obstacle < clearance (goal cell aside).
    dist = core.distance_to_obstacle(grid)
    reach = np.isfinite(field)
    assert not (reach & (dist < 1.5)).any()


def test_matches_scikit_fmm_on_a_room_map():
    skfmm = pytest.importorskip("skfmm")
    grid = np.zeros((120, 160), np.int8)
    grid[:4, :] = grid[-4:, :] = grid[:, :4] = grid[:, -4:] = OCC
    grid[4:90, 60:63] = OCC
    grid[40:, 110:113] = OCC
    goal = (30.5, 60.5)
    ours = core.geodesic_field(grid, goal)
    r0 = 2.0
    phi = np.ma.MaskedArray(euclid(grid.shape, goal) - r0, mask=grid == OCC)
    theirs = np.ma.filled(skfmm.distance(phi, order=2), np.inf) + r0
    both = np.isfinite(ours) & np.isfinite(theirs) & (euclid(grid.shape, goal) >= 10)
    assert both.sum() > 0.8 * (grid == FREE).sum()
    rel = np.abs(ours[both] - theirs[both]) / theirs[both]
    assert rel.max() < 0.03
    assert rel.mean() < 0.01


@settings(max_examples=30, deadline=None)
@given(
    seed=st.integers(0, 2**31),
    rows=st.integers(1, 24),
    cols=st.integers(1, 24),
    density=st.floats(0.0, 0.5),
)
def test_random_grids_properties(seed, rows, cols, density):
    rng = np.random.default_rng(seed)
    grid = np.where(rng.random((rows, cols)) < density, OCC, FREE).astype(np.int8)
    grid[rng.random((rows, cols)) < 0.1] = UNK
    goal = (rng.uniform(0, cols - 1e-9), rng.uniform(0, rows - 1e-9))
    before = grid.copy()
    field = core.geodesic_field(grid, goal)
    np.testing.assert_array_equal(grid, before)
    assert field.dtype == np.float32 and field.shape == grid.shape
    gr, gc = int(goal[1]), int(goal[0])
    finite = np.isfinite(field)
    if grid[gr, gc] != FREE:
        assert not finite.any()
        return
    # Hardly shorter than the straight line (fast marching undershoots it by up to ~4% among cluttered
    # random cells, under 0.6% on open maps); finite
    # exactly on the goal's 4-connected component.
    e = euclid(grid.shape, goal)
    assert (field[finite] >= e[finite] * 0.95 - 1e-5).all()
    labels, _ = ndimage.label(grid == FREE)
    np.testing.assert_array_equal(finite, labels == labels[gr, gc])
    # A path from every reachable cell: starts there, ends at the goal, stays on finite cells.
    for r, c in zip(*np.nonzero(finite)):
        start = (c + 0.5, r + 0.5)
        path = core.shortest_path(field, start, goal)
        np.testing.assert_array_equal(path[0], start)
        np.testing.assert_array_equal(path[-1], goal)
        for a, b in zip(path[:-1], path[1:]):
            t = np.linspace(0, 1, 64)[:, None]
            q = a + (b - a) * t
            cells = np.minimum(np.floor(q).astype(int), [cols - 1, rows - 1])
            assert finite[cells[:, 1], cells[:, 0]].all()
        assert core.path_length(path) >= np.hypot(start[0] - goal[0], start[1] - goal[1]) - 1e-9


def test_bad_input_names_the_argument():
    grid = np.zeros((8, 8), np.int8)
    with pytest.raises(TypeError, match="grid"):
        core.geodesic_field(grid.astype(np.int16), (1.5, 1.5))
    with pytest.raises(ValueError, match="grid"):
        core.geodesic_field(np.zeros((8, 8, 1), np.int8), (1.5, 1.5))
    with pytest.raises(ValueError, match="grid"):
        core.geodesic_field(np.zeros((8, 16), np.int8)[:, ::2], (1.5, 1.5))
    with pytest.raises(ValueError, match="goal"):
        core.geodesic_field(grid, (8.0, 1.0))
    with pytest.raises(ValueError, match="goal"):
        core.geodesic_field(grid, (np.nan, 1.0))
    with pytest.raises(ValueError, match="goal"):
        core.geodesic_field(grid, (np.inf, 1.0))
    with pytest.raises(ValueError, match="clearance"):
        core.geodesic_field(grid, (1.5, 1.5), clearance=-1.0)
    with pytest.raises(TypeError, match="goal"):
        core.geodesic_field(grid, "xy")
    field = core.geodesic_field(grid, (1.5, 1.5))
    with pytest.raises(TypeError, match="field"):
        core.shortest_path(field.astype(np.float64), (2.5, 2.5))
    with pytest.raises(ValueError, match="field"):
        core.shortest_path(np.asfortranarray(np.zeros((3, 4), np.float32)), (0.5, 0.5))
    with pytest.raises(ValueError, match="start"):
        core.shortest_path(field, (-0.5, 2.5))
    with pytest.raises(ValueError, match="goal"):
        core.shortest_path(field, (5.5, 5.5), goal=(6.5, 6.5))
    with pytest.raises(ValueError, match="points"):
        core.path_length(np.zeros((3, 3)))


def test_field_input_untouched():
    grid = np.zeros((10, 10), np.int8)
    field = core.geodesic_field(grid, (1.5, 1.5))
    copy = field.copy()
    core.shortest_path(field, (8.5, 8.5))
    np.testing.assert_array_equal(field, copy)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31), rows=st.integers(1, 40), cols=st.integers(1, 40), factor=st.integers(1, 45),
       density=st.floats(0.0, 1.0))
def test_coarsen_obstacles_matches_reference(seed, rows, cols, factor, density):
    rng = np.random.default_rng(seed)
    grid = np.where(rng.random((rows, cols)) < density, rng.choice(np.array([65, 100], np.int8), (rows, cols)),
                    rng.choice(np.array([-1, 0, 10, 40, 64], np.int8), (rows, cols))).astype(np.int8)
    before = grid.copy()
    got = core.coarsen_obstacles(grid, factor)
    np.testing.assert_array_equal(grid, before)
    assert got.dtype == np.int8 and got.shape == (-(-rows // factor), -(-cols // factor))
    np.testing.assert_array_equal(got, numpy_coarsen(grid, factor))


def test_coarsen_obstacles_edges_and_bad_input():
    np.testing.assert_array_equal(core.coarsen_obstacles(np.zeros((5, 7), np.int8), 2), -1)
    np.testing.assert_array_equal(core.coarsen_obstacles(np.full((5, 7), 100, np.int8), 3), 100)
    one = np.zeros((480, 640), np.int8)
    one[479, 639] = 100  # the last cell, in the partial corner block
    got = core.coarsen_obstacles(one, 7)
    assert got.shape == (69, 92) and got[-1, -1] == 100 and (got == 100).sum() == 1
    np.testing.assert_array_equal(core.coarsen_obstacles(one, 1), np.where(one >= 65, 100, -1))
    assert core.coarsen_obstacles(one, 4096).shape == (1, 1)
    for bad in (0, -2, 4097):
        with pytest.raises(ValueError, match="factor"):
            core.coarsen_obstacles(one, bad)
    for bad in (2.0, True, None):
        with pytest.raises(TypeError, match="factor"):
            core.coarsen_obstacles(one, bad)
    with pytest.raises(TypeError, match="grid"):
        core.coarsen_obstacles(one.astype(np.float32), 2)
    with pytest.raises(ValueError, match="grid"):
        core.coarsen_obstacles(np.zeros((0, 4), np.int8), 2)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31), rows=st.integers(1, 40), cols=st.integers(1, 40), n_targets=st.integers(0, 5),
       margin=st.floats(0.0, 8.0), unknown_is_free=st.booleans())
def test_bounded_march_is_exact_where_it_computes(seed, rows, cols, n_targets, margin, unknown_is_free):
    rng = np.random.default_rng(seed)
    grid = rng.choice(np.array([FREE, FREE, UNK, UNK, OCC], np.int8), (rows, cols))
    goal = (rng.uniform(0, cols - 1e-9), rng.uniform(0, rows - 1e-9))
    targets = np.stack([rng.uniform(0, cols - 1e-9, n_targets), rng.uniform(0, rows - 1e-9, n_targets)], axis=1)
    full = core.geodesic_field(grid, goal, unknown_is_free)
    part, complete = core.geodesic_field_to(grid, goal, targets, margin, unknown_is_free)
    assert part.dtype == np.float32 and part.shape == grid.shape and isinstance(complete, bool)
    cells = np.floor(targets).astype(int)
    np.testing.assert_array_equal(part[cells[:, 1], cells[:, 0]], full[cells[:, 1], cells[:, 0]])
    computed = np.isfinite(part)
    np.testing.assert_array_equal(part[computed], full[computed])
    if complete:
        np.testing.assert_array_equal(part, full)
    else:
        reached = full[cells[:, 1], cells[:, 0]]
        bound = max(reached[np.isfinite(reached)].max(initial=0.0), 0.0) + margin
        assert (full[~computed] > bound - 1e-4).all()


def test_bounded_march_stops_early_and_names_bad_arguments():
    grid = np.zeros((60, 60), np.int8)
    part, complete = core.geodesic_field_to(grid, (2.5, 2.5), [(6.5, 2.5)], margin=1.0)
    assert not complete and part[2, 6] == pytest.approx(4.0, abs=1e-4) and np.isinf(part[59, 59])
    assert np.isfinite(part).sum() < 0.05 * part.size
    part, complete = core.geodesic_field_to(grid, (2.5, 2.5), np.zeros((0, 2)), margin=1e6)
    assert complete and np.isfinite(part).all()
    for kwargs, name, error in [
        (dict(targets=[(60.0, 1.0)]), "targets", ValueError),
        (dict(targets=[(np.nan, 1.0)]), "targets", ValueError),
        (dict(targets=[(1.0, 1.0, 1.0)]), "targets", ValueError),
        (dict(targets="here"), "targets", TypeError),
        (dict(targets=[(1.0, 1.0)], margin=-1.0), "margin", ValueError),
        (dict(targets=[(1.0, 1.0)], margin=np.inf), "margin", ValueError),
        (dict(targets=[(1.0, 1.0)], margin="far"), "margin", TypeError),
        (dict(targets=[(1.0, 1.0)], clearance=-0.5), "clearance", ValueError),
    ]:
        with pytest.raises(error, match=name):
            core.geodesic_field_to(grid, (2.5, 2.5), **kwargs)
