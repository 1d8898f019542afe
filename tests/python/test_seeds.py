"""Map-seed ranges (macronav/seeds.py): disjoint where they must be, and used by every module that picks seeds."""

import itertools
import json
from pathlib import Path

import pytest

from macronav import seeds

ROOT = Path(__file__).resolve().parents[2]


def test_ranges_that_must_not_share_a_seed_are_disjoint():
    for a, b in itertools.combinations(seeds.DISJOINT, 2):
        assert a.stop <= b.start or b.stop <= a.start, (a, b)
    for r in seeds.DISJOINT + (seeds.SSL_TRAIN, seeds.SSL_VAL):
        assert 0 <= r.start < r.stop, r


def test_ssl_splits_are_disjoint_training_maps():
    assert seeds.SSL_TRAIN.stop <= seeds.SSL_VAL.start
    for r in (seeds.SSL_TRAIN, seeds.SSL_VAL):
        assert r.start in seeds.TRAINING and r.stop - 1 in seeds.TRAINING


def test_the_package_uses_the_table():
    from macronav.envs.config import TRAINING_SEED_OFFSET, NavConfig
    from macronav.evaluation.demo import DEMO_SEED_OFFSET
    from macronav.rl.cli import VALIDATION_SEED_BASE
    from macronav.ssl import data

    assert TRAINING_SEED_OFFSET == NavConfig().procedural_seed_offset == seeds.TRAINING.start
    assert DEMO_SEED_OFFSET == seeds.DEMO.start
    assert VALIDATION_SEED_BASE == seeds.VALIDATION.start
    assert (data.TRAIN_SEED_BASE, data.VAL_SEED_BASE) == (seeds.SSL_TRAIN.start, seeds.SSL_VAL.start)
    assert seeds.DEMO.seed(3) == seeds.DEMO.start + 3
    with pytest.raises(ValueError, match="demo"):
        seeds.DEMO.seed(seeds.DEMO.stop - seeds.DEMO.start)


@pytest.mark.parametrize("name, span", [("procedural_test", seeds.TEST_LISTS), ("procedural_val", seeds.VALIDATION_LISTS)])
def test_shipped_lists_lie_in_their_ranges(name, span):
    doc = json.loads((ROOT / "benchmarks" / "episodes" / f"{name}.json").read_text())
    map_seeds = {int(ep["map"]["seed"]) for ep in doc["episodes"]}
    assert map_seeds and all(s in span for s in map_seeds)
