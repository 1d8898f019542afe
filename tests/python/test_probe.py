"""``macronav probe``: probe data from NavEnv episodes, the neighbourhood features, AUC / bootstrap, and the CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from macronav.ssl import data as D
from macronav.ssl import probe as P

TINY = D.DataConfig(size=32, window_cells=128, max_steps=6, map_width=160, map_height=120, snapshot_p=1.0,
                    min_move_cells=0.0, behaviours="random:1,optimistic:1")


@pytest.fixture(scope="module")
def probe_data():
    return P.make_probe_data(["procedural"], 24, TINY, seed=3, max_per_map=4)


def test_probe_data_shapes_and_labels(probe_data):
    d = probe_data
    n = len(d["context"])
    assert n == 24 and d["context"].shape == d["truth"].shape == (n, 32, 32) and d["context"].dtype == np.int8
    assert len(np.unique(d["group"])) >= 6  # at most 4 snapshots per map
    m = len(d["node_sample"])
    assert m > 0 and d["node_pix"].shape == (m, 2) and d["node_goal"].shape == (m, 6)
    assert ((d["node_sample"] >= 0) & (d["node_sample"] < n)).all()
    # dead end <=> the true cost through the node exceeds the belief's by more than 25 %
    np.testing.assert_array_equal(d["node_dead_end"], d["node_ratio"] > P.DEAD_END_FACTOR)
    assert (d["node_ratio"] >= 0.9).all()  # unknown-as-free hardly overestimates (only block coarsening can)
    # nodes lie within r_local (3 m = 0.75 px at 32 px / 25.6 m) of the robot at the centre pixel
    assert np.abs(d["node_pix"] - 16).max() <= 3 * 32 / 25.6 + 1e-3
    # the truth is known wherever the belief is
    known = d["context"] != 0
    assert (d["truth"][known] != 0).mean() > 0.9


def test_patch_rows_is_the_three_by_three_neighbourhood():
    fmap = torch.arange(2 * 3 * 4 * 4, dtype=torch.float32).reshape(2, 3, 4, 4)
    rows = P.patch_rows(fmap, np.array([1, 0]), np.array([5, 0]))  # patch (1, 1) of sample 1, (0, 0) of sample 0
    assert rows.shape == (2, 27)
    torch.testing.assert_close(rows[0].reshape(9, 3), fmap[1, :, 0:3, 0:3].permute(1, 2, 0).reshape(9, 3))
    corner = rows[1].reshape(9, 3)
    assert (corner[:4] == 0).all() and (corner[6] == 0).all()  # outside the grid
    torch.testing.assert_close(corner[4], fmap[0, :, 0, 0])


def test_point_rows_at_a_patch_centre_equal_patch_rows():
    fmap = torch.randn(1, 2, 4, 4)
    centre = torch.tensor([[1.5 * 8, 2.5 * 8]], dtype=torch.float64)  # (col, row) pixels of patch (2, 1)
    torch.testing.assert_close(P.point_rows(fmap, np.array([0]), centre, 8), P.patch_rows(fmap, np.array([0]), np.array([9])))


def test_auc_of_perfect_random_and_inverted_scores():
    rng = np.random.default_rng(0)
    labels = rng.random(4000) < 0.3
    groups = rng.integers(0, 20, size=4000)
    perfect = P.summarise(np.where(labels, 5.0, -5.0), labels, groups)
    assert perfect["auc"] == pytest.approx(1.0) and perfect["accuracy"] == pytest.approx(1.0)
    noise = P.summarise(rng.normal(size=4000), labels, groups)
    assert abs(noise["auc"] - 0.5) < 0.05 and noise["auc_ci"][0] < 0.5 < noise["auc_ci"][1]
    assert P.summarise(np.where(labels, -5.0, 5.0), labels, groups)["auc"] == pytest.approx(0.0)
    assert perfect["majority_accuracy"] == pytest.approx(max(labels.mean(), 1 - labels.mean()))


def test_paired_difference_of_the_same_and_of_a_better_scorer():
    rng = np.random.default_rng(1)
    labels = rng.random(6000) < 0.4
    groups = rng.integers(0, 30, size=6000)
    weak = rng.normal(size=6000) + 0.5 * labels
    strong = weak + 1.5 * labels  # the same noise, a larger signal: better on every map
    a, b = P.summarise(strong, labels, groups), P.summarise(weak, labels, groups)
    same = P.paired_difference(b, b)
    assert same["auc_diff"] == 0.0 and same["auc_diff_ci"] == [0.0, 0.0]
    diff = P.paired_difference(a, b)
    assert diff["auc_diff"] == pytest.approx(a["auc"] - b["auc"]) and 0 < diff["auc_diff_ci"][0] < diff["auc_diff"]
    # paired: narrower than the gap between the two unpaired intervals suggests
    assert diff["auc_diff_ci"][1] - diff["auc_diff_ci"][0] < (a["auc_ci"][1] - a["auc_ci"][0]) + (b["auc_ci"][1] - b["auc_ci"][0])
    other = P.summarise(weak[:3000], labels[:3000], groups[:3000])
    with pytest.raises(ValueError, match="same test set"):
        P.paired_difference(a, other)


def test_logistic_head_learns_a_linear_rule():
    g = torch.Generator().manual_seed(0)
    x = torch.randn(3000, 5, generator=g)
    y = (x[:, 0] - 2 * x[:, 3] > 0).float()[:, None]
    score = P.fit_logistic(x, y, epochs=40, batch=256, lr=3e-2)
    assert ((score(x)[:, 0] > 0).float() == y[:, 0]).float().mean() > 0.97


def test_run_probes_and_cli(probe_data, tmp_path):
    from macronav.cli import main

    path = tmp_path / "probe.npz"
    np.savez_compressed(path, **probe_data)
    out = tmp_path / "probe.json"
    enc = tmp_path / "enc.pt"
    from macronav.models import ContextEncoder, EncoderConfig, save_encoder

    save_encoder(ContextEncoder(EncoderConfig(input_size=32, patch_size=8, dim=16, depth=1, heads=2)), enc)
    assert main(["probe", "--data", str(path), "--encoder", "none", f"ssl:{enc}", "--epochs", "2", "--out", str(out)]) == 0
    written = json.loads(out.read_text())
    results = written["results"]
    assert [r["encoder"] for r in results] == ["none", f"ssl:{enc}"]
    assert [(c["encoder"], c["versus"]) for c in written["comparisons"]] == [(f"ssl:{enc}", "none")] * 3
    for c in written["comparisons"]:
        m = {r["encoder"]: r for r in results}
        if not np.isnan(c["auc_diff"]):
            assert c["auc_diff"] == pytest.approx(m[c["encoder"]][c["probe"]]["auc"] - m["none"][c["probe"]]["auc"])
    assert all(len(r[task]["auc_draws"]) == 200 for r in results for task in P.PROBES)
    # --reuse: stored encoders are not probed again (same spec and file contents), new ones are, and the paired
    # comparisons span both
    enc2 = tmp_path / "enc2.pt"
    save_encoder(ContextEncoder(EncoderConfig(input_size=32, patch_size=8, dim=8, depth=1, heads=2)), enc2)
    out2 = tmp_path / "probe2.json"
    calls = []
    original = P.run_probes
    P.run_probes = lambda spec, *a, **k: calls.append(spec) or original(spec, *a, **k)
    try:
        assert main(["probe", "--data", str(path), "--encoder", "none", f"ssl:{enc}", f"ssl:{enc2}", "--epochs", "2",
                     "--reuse", str(out), "--out", str(out2)]) == 0
    finally:
        P.run_probes = original
    assert calls == [f"ssl:{enc2}"]
    again = json.loads(out2.read_text())
    assert again["results"][:2] == results and len(again["comparisons"]) == 3 * 3
    with pytest.raises(ValueError, match="other data, seed"):
        P.reusable_results(out2, again["data_sha256"], 1, "small", 2)
    with pytest.raises(ValueError, match="not a regular file"):
        P.reusable_results(tmp_path, again["data_sha256"], 0, "small", 2)
    (tmp_path / "bad.json").write_text("{")
    with pytest.raises(ValueError, match="not a `macronav probe --out` file"):
        P.reusable_results(tmp_path / "bad.json", again["data_sha256"], 0, "small", 2)
    assert results[0]["features"] == 9 * 64 and results[1]["features"] == 9 * 16
    for r in results:
        for task in ("completion", "completion_all", "dead_end"):
            m = r[task]
            assert 0 <= m["accuracy"] <= 1 and m["n"] > 0
            assert np.isnan(m["auc"]) or 0 <= m["auc"] <= 1
    with pytest.raises(ValueError, match="ssl:PATH, vit-scratch or none"):
        P.load_probe_encoder("resnet18")


def test_probe_groups_are_maps_when_episodes_reuse_a_map(tmp_path):
    """The plan reuses each held-out dungeon map for several episodes; their snapshots must share one group, so that
    a split by group never puts one map on both sides (the first probe-data format grouped by episode)."""
    from macronav import core
    from macronav.maps import GridMap
    from macronav.maps.files import write_dungeon

    folder = tmp_path / "dungeon" / "train"
    folder.mkdir(parents=True)
    for i in range(1, 41):  # 40 maps: the last 2 are the held-out (val) ones
        grid = core.generate_map(160, 120, D.TRAIN_SEED_BASE + i, "dungeon")
        free = np.argwhere(grid == 0)[:, ::-1].astype(float)  # (x, y) cells
        write_dungeon(folder / f"{i}.png", GridMap(grid), free[0] + 0.5, free[-1] + 0.5)
    d = P.make_probe_data([str(tmp_path / "dungeon")], 24, TINY, seed=3, max_per_map=4)
    assert len(d["context"]) == 24  # >= 6 episodes (at most 4 snapshots each) on the 2 val maps
    assert len(np.unique(d["group"])) <= 2
    saved = tmp_path / "probe.npz"
    np.savez_compressed(saved, **d)
    assert P.load_probe_data(saved)["group"].tolist() == d["group"].tolist()
    old = {**d, "format": np.array(P.FIRST_PROBE_FORMAT)}  # the first format: refused with the reason
    np.savez_compressed(tmp_path / "old.npz", **old)
    with pytest.raises(ValueError, match="groups are episodes"):
        P.load_probe_data(tmp_path / "old.npz")
    with pytest.raises(ValueError, match="not a regular file"):
        P.load_probe_data(tmp_path)


def test_load_probe_data_refuses_hostile_files_with_one_error_naming_them(probe_data, tmp_path):
    """A stranger's probe file: each defect is one ValueError naming the file, raised before numpy allocates what a
    header declares; a well-formed file round-trips."""
    import io
    import zipfile

    good = tmp_path / "good.npz"
    np.savez_compressed(good, **probe_data)
    loaded = P.load_probe_data(good)
    assert set(loaded) == set(P.PROBE_ARRAYS)
    np.testing.assert_array_equal(loaded["context"], probe_data["context"])

    def saved(name, **changes):
        out = tmp_path / name
        arrays = {k: v for k, v in {**probe_data, **changes}.items() if v is not None}
        np.savez_compressed(out, **arrays)
        return out

    (tmp_path / "text.npz").write_text("not an archive\n")
    bomb = tmp_path / "bomb.npz"  # a header declaring 8 TB over a few bytes
    member = io.BytesIO()
    np.lib.format.write_array_header_1_0(member, {"descr": "<f8", "fortran_order": False, "shape": (10**12,)})
    member.write(b"\0" * 64)
    with zipfile.ZipFile(bomb, "w") as archive:
        archive.writestr("context.npy", member.getvalue())
    n = len(probe_data["context"])
    cases = [
        (tmp_path / "text.npz", "not usable probe data"),
        (bomb, "declares shape"),
        (saved("no-truth.npz", truth=None), "missing array 'truth'"),
        (saved("object.npz", group=np.array([object()] * n, dtype=object)), "not usable probe data"),
        (saved("short-group.npz", group=probe_data["group"][:-1]), "'group' has"),
        (saved("flat-context.npz", context=probe_data["context"].reshape(n, -1)), "'context' has"),
        (saved("wide-goal.npz", node_goal=np.zeros((len(probe_data["node_sample"]), 7), np.float32)), "node_goal"),
        (saved("bad-index.npz", node_sample=probe_data["node_sample"] + n), "node_sample indices"),
        (saved("bad-scale.npz", px_per_m=np.array(-1.0)), "px_per_m"),
        (saved("other-format.npz", format=np.array("something-else")), "'something-else'"),
    ]
    for path, message in cases:
        with pytest.raises(ValueError, match=message) as err:
            P.load_probe_data(path)
        assert str(err.value).startswith(f"{path}: ") and "\n" not in str(err.value)
