"""generate_map: determinism, connectivity (scipy reference), borders and argument errors."""

import numpy as np
import pytest
from scipy import ndimage

from macronav.core import generate_map, map_style_defaults, map_styles


@pytest.mark.parametrize("style", ["dungeon", "field"])
@pytest.mark.parametrize("seed", [0, 1, 17, 123456789, 2**64 - 1])
def test_one_connected_free_region_and_occupied_border(style, seed):
    g = generate_map(480, 320, seed, style=style)
    assert g.dtype == np.int8 and g.shape == (320, 480) and g.flags.c_contiguous
    assert set(np.unique(g).tolist()) <= {0, 100}
    _, n4 = ndimage.label(g == 0)  # 4-connectivity (scipy default structure)
    assert n4 == 1
    assert (g == 0).mean() > 0.05
    assert (g[0] == 100).all() and (g[-1] == 100).all() and (g[:, 0] == 100).all() and (g[:, -1] == 100).all()


def test_dungeon_parameters_keep_connectivity_under_clutter_and_loops():
    for seed in range(10):
        g = generate_map(640, 480, seed, clutter=4.0, clutter_size=10, loopiness=1.0, dead_ends=5)
        assert ndimage.label(g == 0)[1] == 1


def test_dungeon_resembles_dungeon_nav():
    # Thick walls: with the default margin the outer 16 cells are occupied; free area in the data set's range.
    fractions = []
    for seed in range(10):
        g = generate_map(640, 480, seed)
        assert (g[:16] == 100).all() and (g[:, :16] == 100).all() and (g[-16:] == 100).all()
        fractions.append((g == 0).mean())
    assert 0.12 < np.mean(fractions) < 0.45


def test_deterministic_and_seed_dependent():
    for style in map_styles():
        a = generate_map(320, 240, 5, style=style)
        assert np.array_equal(a, generate_map(320, 240, 5, style=style))
        assert not np.array_equal(a, generate_map(320, 240, 6, style=style))
    assert not np.array_equal(generate_map(320, 240, 5), generate_map(320, 240, 5, loopiness=0.0, dead_ends=0, rooms=3))


def test_params_change_the_layout():
    narrow = generate_map(640, 480, 3, corridor_width=8)
    wide = generate_map(640, 480, 3, corridor_width=40)
    assert (narrow == 0).sum() < (wide == 0).sum()
    few = generate_map(640, 480, 3, style="field", obstacles=5)
    many = generate_map(640, 480, 3, style="field", obstacles=300)
    assert (few == 100).sum() < (many == 100).sum()


@pytest.mark.parametrize(
    "kwargs, word",
    [
        ({"style": "maze"}, "style"),
        ({"roomz": 3}, "roomz"),
        ({"loopiness": 1.5}, "loopiness"),
        ({"rooms": 2.5}, "rooms"),
        ({"rooms": "three"}, "rooms"),
        ({"room_min": 60, "room_max": 50}, "room_max"),
        ({"style": "field", "obstacle_min": 0}, "obstacle_min"),
        ({"style": "field", "rooms": 3}, "rooms"),
    ],
)
def test_bad_params_raise_value_error_naming_them(kwargs, word):
    with pytest.raises(ValueError, match=word):
        generate_map(320, 240, 0, **kwargs)


def test_bad_sizes_and_seeds():
    with pytest.raises(ValueError, match="width"):
        generate_map(0, 240, 0)
    with pytest.raises(ValueError, match="seed"):
        generate_map(320, 240, -1)
    with pytest.raises(TypeError, match="seed"):
        generate_map(320, 240, 1.5)
    with pytest.raises(ValueError, match="room_min"):
        generate_map(40, 40, 0)


def test_defaults_are_listed():
    d = map_style_defaults("dungeon")
    assert d["corridor_width"] == 32 and "loopiness" in d
    assert set(map_style_defaults("field")) == {"border", "obstacles", "obstacle_min", "obstacle_max", "disc_fraction"}
