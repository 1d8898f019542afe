"""Episode lists: levels, reachability and clearance (independent references), determinism, CLI, shipped lists."""

import json
import shlex
from pathlib import Path

import numpy as np
import pytest
from scipy import ndimage

import argparse
import importlib
from macronav.maps import dungeon_root
from macronav.maps.episodes import (
    DEFAULT_THRESHOLDS,
    LEVELS,
    EpisodeConfig,
    LevelThresholds,
    load_episodes,
    make_procedural_episodes,
    write_episodes,
)

def main(argv):
    """``macronav <command> ...`` through the command modules themselves (as macronav.cli.main dispatches them),
    so these tests do not depend on the other subcommands importing cleanly."""
    module = importlib.import_module({"maps": "macronav.maps.cli", "episodes": "macronav.maps.episodes_cli"}[argv[0]])
    parser = argparse.ArgumentParser(prog=f"macronav {argv[0]}")
    module.add_arguments(parser)
    return int(module.run(parser.parse_args(argv[1:])) or 0)


REPO = Path(__file__).resolve().parents[2]
SHIPPED = REPO / "benchmarks" / "episodes"


def test_level_thresholds():
    t = LevelThresholds()
    assert t.level(69.9, 1.11) == "easy"
    assert t.level(70.0, 1.0) == "medium"
    assert t.level(50.0, 1.12) == "medium"
    assert t.level(95.0, 1.0) == "hard"
    assert t.level(30.0, 1.25) == "hard"
    geo = np.array([69.9, 70.0, 50.0, 95.0, 30.0])
    tau = np.array([1.11, 1.0, 1.12, 1.0, 1.25])
    assert [LEVELS[c] for c in t.level_codes(geo, tau)] == ["easy", "medium", "medium", "hard", "hard"]


@pytest.fixture(scope="module")
def small_list():
    cfg = EpisodeConfig(per_level=2, seed=4242)
    return cfg, make_procedural_episodes(cfg)


def test_procedural_episodes_reachable_with_clearance(small_list):
    from skimage.graph import MCP_Geometric

    cfg, episodes = small_list
    assert [sum(e.level == lv for e in episodes) for lv in LEVELS] == [2, 2, 2]
    for ep in episodes:
        gm = ep.load_map()
        grid = gm.grid
        assert ep.map["seed"] >= cfg.seed and ep.map["seed"] < 1_000_000
        # Clearance, by scipy's exact EDT (centre-to-centre distance to the nearest blocking cell centre).
        edt = ndimage.distance_transform_edt(np.pad(grid == 0, 1, constant_values=False))[1:-1, 1:-1]
        for p in (ep.start, ep.goal):
            assert edt[int(p[1]), int(p[0])] >= 1.5
        # Reachability and length, by scikit-image's geometric minimum-cost path on the clearance-free cells.
        costs = np.where(edt >= 1.5, 1.0, np.inf)
        mcp = MCP_Geometric(costs, fully_connected=True)
        cum, _ = mcp.find_costs([(int(ep.goal[1]), int(ep.goal[0]))])
        ref = cum[int(ep.start[1]), int(ep.start[0])] * gm.resolution
        assert np.isfinite(ref)
        # 8-connected paths overestimate by up to ~8 %; the geodesic (fast marching) must not exceed them.
        assert ep.geodesic <= ref * 1.01 and ep.geodesic >= ref * 0.9
        euc = np.hypot(ep.start[0] - ep.goal[0], ep.start[1] - ep.goal[1]) * gm.resolution
        assert ep.euclidean == pytest.approx(euc, abs=1e-3)
        assert ep.tortuosity == pytest.approx(max(ep.geodesic / ep.euclidean, 1.0), abs=1e-3)
        assert ep.level == DEFAULT_THRESHOLDS.level(ep.geodesic, ep.tortuosity)
        assert ep.geodesic >= cfg.min_geodesic_m


def test_lists_are_deterministic_and_round_trip(tmp_path, small_list):
    cfg, episodes = small_list
    again = make_procedural_episodes(cfg)
    write_episodes(tmp_path / "a.json", episodes, "cmd", cfg, "procedural")
    write_episodes(tmp_path / "b.json", again, "cmd", cfg, "procedural")
    assert (tmp_path / "a.json").read_bytes() == (tmp_path / "b.json").read_bytes()
    back = load_episodes(tmp_path / "a.json")
    assert back == episodes
    (tmp_path / "bad.json").write_text('{"episodes": [{"id": 1}]}')
    with pytest.raises(ValueError, match="bad.json.*episode 0"):
        load_episodes(tmp_path / "bad.json")
    (tmp_path / "trunc.json").write_text((tmp_path / "a.json").read_text()[:100])
    with pytest.raises(ValueError, match="trunc.json"):
        load_episodes(tmp_path / "trunc.json")


def test_cli_regenerates_bit_identically_from_stored_command(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["episodes", "make", "--maps", "procedural", "--n", "1", "--seed", "77", "--out", "one.json"]) == 0
    doc = json.loads(Path("one.json").read_text())
    argv = shlex.split(doc["command"])
    assert argv[:3] == ["macronav", "episodes", "make"]
    Path("one.json").rename("first.json")
    assert main(argv[1:]) == 0
    assert Path("one.json").read_bytes() == Path("first.json").read_bytes()
    assert doc["counts"] == {"easy": 1, "medium": 1, "hard": 1}
    with pytest.raises(ValueError, match="reserved for training"):  # macronav.cli: one line, exit 2
        main(["episodes", "make", "--maps", "procedural", "--n", "1", "--seed", "1000000", "--out", "x.json"])


def test_maps_cli_generate_show_stats(tmp_path, capsys):
    assert main(["maps", "generate", "--out", str(tmp_path), "--count", "2", "--seed", "3", "--width", "320",
                 "--height", "240", "--format", "npz"]) == 0
    files = sorted(tmp_path.glob("*.npz"))
    assert [f.name for f in files] == ["dungeon_3.npz", "dungeon_4.npz"]
    assert main(["maps", "stats", str(tmp_path)]) == 0
    assert "free area" in capsys.readouterr().out
    assert main(["maps", "show", str(files[0]), "--out", str(tmp_path / "m.png")]) == 0
    from macronav import _core

    img = _core.read_image(tmp_path / "m.png")
    assert img.shape == (240, 320, 3)
    cfg = EpisodeConfig(per_level=1, seed=9)
    write_episodes(tmp_path / "e.json", make_procedural_episodes(cfg), "cmd", cfg, "procedural")
    assert main(["maps", "show", str(tmp_path / "e.json"), "--episode", "1", "--out", str(tmp_path / "e.png")]) == 0
    img = _core.read_image(tmp_path / "e.png")
    assert ((img == (30, 90, 230)).all(-1)).sum() > 20  # the geodesic path is drawn
    assert ((img == (238, 22, 31)).all(-1)).sum() > 0 and ((img == (255, 217, 0)).all(-1)).sum() > 0
    assert main(["maps", "stats", str(tmp_path / "e.json")]) == 0
    assert "levels: easy 1, medium 1, hard 1" in capsys.readouterr().out
    with pytest.raises(FileNotFoundError, match="nothing.npy"):  # macronav.cli: one line, exit 2
        main(["maps", "show", str(tmp_path / "nothing.npy"), "--out", str(tmp_path / "z.png")])


@pytest.mark.parametrize("name, per_level", [("procedural_test.json", 200), ("procedural_val.json", 50)])
def test_shipped_procedural_lists(name, per_level):
    path = SHIPPED / name
    if not path.exists():
        pytest.skip(f"{name} not generated")
    doc = json.loads(path.read_text())
    episodes = load_episodes(path)
    assert doc["counts"] == {lv: per_level for lv in LEVELS}
    assert doc["command"].startswith("macronav episodes make --maps procedural")
    seeds = {e.map["seed"] for e in episodes}
    assert max(seeds) < 1_000_000
    other = "procedural_val.json" if name == "procedural_test.json" else "procedural_test.json"
    if (SHIPPED / other).exists():
        assert not seeds & {e.map["seed"] for e in load_episodes(SHIPPED / other)}
    from macronav import core

    for ep in episodes[:: max(1, len(episodes) // 4)]:  # spot checks: the stored geodesic reproduces
        grid = ep.load_map().grid
        f = core.geodesic_field(grid, ep.goal, False, 1.5)
        assert float(f[int(ep.start[1]), int(ep.start[0])]) * ep.resolution == pytest.approx(ep.geodesic, abs=1e-3)


@pytest.mark.skipif(dungeon_root() is None, reason="dungeon-nav not present")
def test_shipped_dungeon_list():
    path = SHIPPED / "dungeon_test.json"
    if not path.exists():
        pytest.skip("dungeon_test.json not generated")
    episodes = load_episodes(path)
    marked = [e for e in episodes if e.marked]
    assert len(marked) == 200 and len({e.map["index"] for e in marked}) == 200
    assert {lv: sum(e.level == lv for e in episodes) for lv in LEVELS} == {lv: 200 for lv in LEVELS}
    from macronav import core
    from macronav.maps import read_dungeon

    ep = marked[16]
    gm, start, goal = read_dungeon(dungeon_root() / "test" / f"{ep.map['index']}.png")
    assert tuple(start) == ep.start and tuple(goal) == ep.goal
    f = core.geodesic_field(gm.grid, goal, False, 1.5)
    assert float(f[int(start[1]), int(start[0])]) * 0.2 == pytest.approx(ep.geodesic, abs=1e-3)
