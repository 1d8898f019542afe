"""Map-seed ranges: the one table of which procedural map seeds serve which purpose.

A procedural map is ``generate_map(width, height, seed, style)``, so two uses that share a seed share a map. Test,
validation, evaluation and demo maps must therefore never be training maps, nor each other's; the ranges below are
disjoint (tests/python/test_seeds.py checks it, and that the shipped episode lists lie in their ranges). The SSL
data sets draw their maps from the training range on purpose (pre-training sees training maps only), as two
disjoint sub-ranges.

Each range is half-open, ``[start, stop)``. The names used across the package are aliases of these numbers:
``envs.config.TRAINING_SEED_OFFSET`` (training map seed = offset + episode seed), ``ssl.data.TRAIN_SEED_BASE`` /
``VAL_SEED_BASE``, the trainer's fallback validation seeds and the demo's map seeds.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class SeedRange:
    """Map seeds ``[start, stop)`` kept for one purpose."""

    name: str
    start: int
    stop: int

    def __contains__(self, seed: int) -> bool:
        return self.start <= seed < self.stop

    def seed(self, i: int) -> int:
        """The ``i``-th seed of the range; ValueError when ``i`` falls outside it."""
        if not 0 <= i < self.stop - self.start:
            raise ValueError(f"{self.name}: index {i} outside 0..{self.stop - self.start - 1}")
        return self.start + i


#: The shipped test list ``benchmarks/episodes/procedural_test.json`` (``episodes make --seed 100000``).
TEST_LISTS = SeedRange("test episode lists", 100_000, 200_000)
#: The shipped validation list ``benchmarks/episodes/procedural_val.json`` (``episodes make --seed 200000``).
VALIDATION_LISTS = SeedRange("validation episode lists", 200_000, 300_000)
#: ``macronav eval --episodes procedural:N`` (default offset) and the deployment self-check.
EVALUATION = SeedRange("ad-hoc evaluation", 500_000, 600_000)
#: ``macronav demo`` maps: ``DEMO.start + seed + i``.
DEMO = SeedRange("demo", 800_000, 900_000)
#: Greedy validation during training when no validation list is given: map seeds ``VALIDATION.start + i``.
VALIDATION = SeedRange("training validation", 900_000, 1_000_000)
#: Training maps: map seed = ``TRAINING.start`` + episode seed (``NavConfig.procedural_seed_offset``).
TRAINING = SeedRange("training", 1_000_000, 2**63)

#: SSL pre-training data, inside the training range: the training split, then the held-out validation split.
SSL_TRAIN = SeedRange("ssl train", 1_000_000, 1_900_000)
SSL_VAL = SeedRange("ssl validation", 1_900_000, 2_000_000)

#: The ranges that must not share a seed.
DISJOINT = (TEST_LISTS, VALIDATION_LISTS, EVALUATION, DEMO, VALIDATION, TRAINING)
