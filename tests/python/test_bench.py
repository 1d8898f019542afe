"""The benchmark suites check every peer against our output; those checks must pass on real maps."""

import pytest

import macronav.core as core
from macronav.bench import core_fields


@pytest.fixture(scope="module")
def small_maps():
    return [core.generate_map(200, 160, seed) for seed in (1, 2)]


def test_field_peers_agree_with_the_core(small_maps):
    rows = core_fields.run(small_maps, repeats=1)
    names = [r.op for r in rows]
    assert any(n.startswith("coarsen_obstacles") for n in names)
    assert any("keep_obstacles" in n for n in names)
    for row in rows:
        assert "DISAGREES" not in row.note, row
        if row.op.startswith("render_context"):
            assert float(row.note.split()[-1]) < 1e-5, row
        if row.peer_ms is not None:
            assert row.ours_ms > 0 and row.peer_ms > 0
