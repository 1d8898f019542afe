"""benchmarks/learning/readout_scaling.py: a readout's held-out R² against the number of probe maps it is fitted on."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import load_benchmark
from test_map_readout_planner import synthetic_probe_data

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "benchmarks" / "learning" / "readout_scaling.py"


@pytest.fixture(scope="module")
def mod():
    return load_benchmark("learning/readout_scaling.py")


def probe_like(n_maps: int = 60, per_map: int = 3, nodes: int = 4) -> dict:
    rng = np.random.default_rng(3)
    n = n_maps * per_map
    return {"group": np.repeat(np.arange(n_maps) * 7 + 1, per_map), "node_sample": np.repeat(np.arange(n), nodes),
            "node_ratio": rng.uniform(1.0, 2.0, n * nodes)}


def test_map_subsets_draw_whole_fitting_maps_only(mod):
    data = probe_like()
    test, inner = mod.M.probe_split(data)
    groups = data["group"][data["node_sample"]]
    fitting = np.unique(groups[~test & ~inner])
    for fraction in (0.1, 0.5):
        draws = mod.map_subsets(data, fraction, repeats=3, seed=0)
        assert len(draws) == 3
        for mask in draws:
            chosen = np.unique(groups[mask])
            assert len(chosen) == round(fraction * len(fitting)) and set(chosen) <= set(fitting)
            assert not (mask & (test | inner)).any()
            assert np.array_equal(mask, np.isin(groups, chosen))  # every node of a chosen map, none of the others
        assert len({tuple(np.unique(groups[m])) for m in draws}) == 3  # different maps per draw
        again = mod.map_subsets(data, fraction, repeats=3, seed=0)
        assert all(np.array_equal(a, b) for a, b in zip(draws, again))  # reproducible
    whole = mod.map_subsets(data, 1.0, repeats=3, seed=0)
    assert len(whole) == 1 and np.array_equal(whole[0], ~test & ~inner)


def test_ridge_readout_picks_its_weight_on_the_inner_maps_and_reads_only_its_own_rows(mod):
    M = mod.M
    rng = np.random.default_rng(0)
    n = 600
    x = rng.normal(size=(n, 5))
    y = x @ [1.0, -0.5, 0.0, 0.2, 0.0] + rng.normal(scale=0.5, size=n)
    test = np.arange(n) % 10 < 3
    inner = (np.arange(n) % 10 == 3)
    weight, model, r2 = M.fit_ridge_readout(x, y, test, inner)
    # by hand: each weight fitted on the rest, scored on inner; the best refitted on all but the test rows
    rest = ~test & ~inner
    scores = {w: M.r_squared(y[inner], M.predict(M.fit_ridge(x[rest], y[rest], w), x[inner])) for w in M.RIDGE}
    assert weight == max(scores, key=scores.get)
    expected = M.fit_ridge(x[~test], y[~test], weight)
    np.testing.assert_allclose(M.predict(model, x), M.predict(expected, x))
    assert r2 == pytest.approx(M.r_squared(y[test], M.predict(expected, x[test]))) and r2 > 0.5
    # with a fit mask, the rows outside it (and outside inner) change nothing but the test score's inputs
    fit = rest & (np.arange(n) % 2 == 0)
    noisy = y.copy()
    noisy[rest & ~fit] = 1e6
    w1, m1, _ = M.fit_ridge_readout(x, y, test, inner, fit=fit, weights=mod.RIDGE_WIDE)
    w2, m2, _ = M.fit_ridge_readout(x, noisy, test, inner, fit=fit, weights=mod.RIDGE_WIDE)
    assert w1 == w2 and np.allclose(M.predict(m1, x), M.predict(m2, x))


def test_a_within_snapshot_fit_learns_the_ranking_that_a_pooled_fit_misses(mod):
    """log r = a snapshot-wide offset (unpredictable from x) + 0.1 x1 within it: the pooled fit of x explains
    little of log r, the centred fit ranks the candidates exactly."""
    M = mod.M
    rng = np.random.default_rng(5)
    snapshots, per = 400, 5
    groups = np.repeat(np.arange(snapshots), per)
    x = rng.normal(size=(snapshots * per, 2))
    y = np.repeat(rng.normal(0.0, 1.0, snapshots), per) + 0.1 * x[:, 0]
    centred = M.centred_within(x, groups)
    np.testing.assert_allclose(centred.reshape(snapshots, per, 2).mean(1), 0.0, atol=1e-12)
    np.testing.assert_allclose(M.centred_within(y, groups).reshape(snapshots, per).mean(1), 0.0, atol=1e-12)
    model = M.fit_ridge(centred, M.centred_within(y, groups), 1e-6)
    assert M.r_squared_within(y, M.predict(model, x), groups) == pytest.approx(1.0, abs=1e-6)
    assert M.r_squared(y, M.predict(M.fit_ridge(x, y, 1e-6), x)) < 0.05


def test_the_script_writes_its_curve_and_refuses_bad_arguments(tmp_path):
    data = tmp_path / "probe.npz"
    synthetic_probe_data(data, n=80)
    out = tmp_path / "scaling.json"
    cmd = [sys.executable, str(SCRIPT), "--data", str(data), "--encoder", "unused.pt", "--kinds", "nomap",
           "--out", str(out)]
    done = subprocess.run([*cmd, "--fractions", "0.5,1", "--repeats", "2"], capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    result = json.loads(out.read_text())
    rows = result["readouts"]["nomap"]["rows"]
    assert [r["fraction"] for r in rows] == [0.5, 0.5, 1.0]  # two draws below the whole set, one at it
    assert all(np.isfinite(r["r2"]) and r["chosen"] in result["ridge_grid"] for r in rows)
    assert rows[-1]["maps"] == result["fitting_maps"] and "| nomap |" in done.stdout
    assert all(r["r2_within"] is None or r["r2_within"] <= 1.0 for r in rows) and result["within"] is False
    # --within: fitted on snapshot-centred log r, scored within snapshots only
    within = subprocess.run([*cmd, "--fractions", "1", "--within"], capture_output=True, text=True, timeout=300)
    assert within.returncode == 0, within.stderr
    result = json.loads(out.read_text())
    (row,) = result["readouts"]["nomap"]["rows"]
    assert result["within"] is True and row["r2"] is None and np.isfinite(row["r2_within"])
    assert "within snapshots" in within.stdout
    for extra, needle in ((["--fractions", "0,1"], "--fractions"), (["--fractions", "a"], "--fractions"),
                          (["--kinds", "magic"], "magic"), (["--repeats", "0"], "--repeats"),
                          (["--data", str(tmp_path / "missing.npz")], "missing.npz")):
        refused = subprocess.run([*cmd, *extra], capture_output=True, text=True, timeout=60)
        assert refused.returncode == 2 and needle in refused.stderr and "Traceback" not in refused.stderr
