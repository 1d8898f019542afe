"""SR and SPL as docs/method.md §9 defines them (analytic cases), and the evaluation harness and demo end to end."""

from __future__ import annotations

import argparse
import csv
import json

import pytest

from macronav.envs import NavConfig
from macronav.evaluation import demo
from macronav.evaluation.metrics import EpisodeResult, markdown_table, spl, spl_term, success_rate, summarize
from macronav.evaluation.runner import EvalOptions, evaluate


def test_spl_analytic_cases():
    assert spl_term(True, 10.0, 10.0) == 1.0  # drove the optimal length
    assert spl_term(True, 10.0, 20.0) == 0.5  # twice as long
    assert spl_term(True, 10.0, 40.0) == 0.25
    assert spl_term(True, 10.0, 9.0) == 1.0  # shorter than L (discretisation): capped by max(P, L)
    assert spl_term(False, 10.0, 10.0) == 0.0  # failures count zero however short
    # (1/N) sum S_i L_i / max(P_i, L_i)
    assert spl([True, True, False, True], [10, 4, 7, 3], [10, 8, 7, 12]) == pytest.approx((1 + 0.5 + 0 + 0.25) / 4)
    assert success_rate([True, False, False, True]) == 0.5


def test_spl_rejects_unknown_optimal_length():
    # docs/method.md §12: an optimal length that was never computed must not silently give SPL = 0
    for bad in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="optimal_length"):
            spl_term(True, bad, 5.0)
    with pytest.raises(ValueError, match="path_length"):
        spl_term(True, 5.0, float("nan"))
    with pytest.raises(ValueError):
        spl([], [], [])
    with pytest.raises(ValueError):
        spl([True], [1.0, 2.0], [1.0])
    with pytest.raises(ValueError):
        success_rate([])


def test_summary_per_level():
    results = [
        EpisodeResult("a", "easy", True, 10.0, 10.0, 5),
        EpisodeResult("b", "easy", False, 30.0, 10.0, 128),
        EpisodeResult("c", "hard", True, 40.0, 20.0, 60),
    ]
    s = summarize(results)
    assert s["easy"] == {"sr": 0.5, "spl": 0.5, "n": 2}
    assert s["medium"] == {"sr": None, "spl": None, "n": 0}
    assert s["hard"] == {"sr": 1.0, "spl": 0.5, "n": 1}
    assert s["all"]["n"] == 3 and s["all"]["sr"] == pytest.approx(2 / 3) and s["all"]["spl"] == pytest.approx(0.5)
    table = markdown_table(s)
    assert "| easy | 2 | 50.0 | 50.0 |" in table and "| medium | 0 | – | – |" in table


def small_procedural() -> NavConfig:
    return NavConfig(map_width=160, map_height=120, map_style="field", min_goal_distance_m=5.0,
                     max_goal_distance_m=10.0, procedural_seed_offset=800_000)


def test_harness_is_deterministic_across_workers(tmp_path):
    runs = {}
    for workers in (1, 2):
        options = EvalOptions(policy="greedy", nav_config=small_procedural(), episode_indices=[0, 1, 2, 3],
                              workers=workers, out_dir=tmp_path / f"w{workers}", png_indices={1}, gif_index=2,
                              progress=False)
        runs[workers] = evaluate(options)
    assert runs[1] == runs[2]
    out = tmp_path / "w2"
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary) == {"easy", "medium", "hard", "all"}
    assert summary["all"]["n"] == 4 and set(summary["all"]) == {"sr", "spl", "n"}
    rows = list(csv.DictReader(open(out / "episodes.csv")))
    assert [int(r["index"]) for r in rows] == [0, 1, 2, 3]
    assert {r["episode_id"] for r in rows} == {f"procedural-field-{800_000 + i}" for i in range(4)}
    assert len(list((out / "trajectories").glob("0001_*.png"))) == 1
    assert (out / "episode_0002.gif").stat().st_size > 0
    assert "| all | 4 |" in (out / "summary.md").read_text()


def test_demo_runs_and_writes_png_and_gif(tmp_path, capsys):
    parser = argparse.ArgumentParser()
    demo.add_arguments(parser)
    args = parser.parse_args(["--episodes", "2", "--workers", "1", "--map-size", "160x120", "--out", str(tmp_path)])
    assert demo.run(args) == 0
    printed = capsys.readouterr().out
    assert "SR " in printed and "SPL " in printed
    assert len(list((tmp_path / "trajectories").glob("*.png"))) == 2
    assert list(tmp_path.glob("*.gif"))
    chosen = printed.splitlines()[0]
    if "optimistic" in chosen:  # no shipped checkpoint here: nothing to compare against
        assert "reference on the same maps" not in printed
    else:
        assert "reference on the same maps, optimistic: SR " in printed


def test_demo_reference_can_be_skipped(tmp_path, capsys):
    parser = argparse.ArgumentParser()
    demo.add_arguments(parser)
    args = parser.parse_args(["--episodes", "1", "--workers", "1", "--map-size", "160x120", "--out", str(tmp_path),
                              "--policy", "greedy", "--compare", "none"])
    assert demo.run(args) == 0
    printed = capsys.readouterr().out
    assert printed.startswith("policy: greedy") and "reference on the same maps" not in printed


def test_combined_report_table(tmp_path):
    from macronav.evaluation.report import combined_table

    folders = []
    for name in ("greedy", "oracle"):
        out = tmp_path / name
        evaluate(EvalOptions(policy=name, nav_config=small_procedural(), episode_indices=[0, 1], out_dir=out,
                             progress=False))
        folders.append(out)
    table = combined_table(folders)
    lines = table.splitlines()
    assert lines[2].startswith("| policy | easy | medium | hard | all |")
    assert lines[4].startswith("| greedy |") and lines[5].startswith("| oracle |")
    assert "all 2" in lines[0]


@pytest.mark.dungeon
def test_eval_cli_on_dungeon_split(tmp_path, capsys):
    from macronav.evaluation import cli
    from macronav.maps import dungeon_root

    if dungeon_root() is None:
        pytest.skip("dungeon-nav data not present")
    parser = argparse.ArgumentParser()
    cli.add_arguments(parser)
    args = parser.parse_args(["--policy", "oracle", "--episodes", "dungeon:test", "--limit", "2", "--workers", "1", "--gif", "-1",
                              "--out", str(tmp_path), "--no-progress", "--pngs", "0"])
    assert cli.run(args) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["all"]["n"] == 2 and summary["all"]["sr"] == 1.0 and summary["all"]["spl"] > 0.9
    rows = list(csv.DictReader(open(tmp_path / "episodes.csv")))
    assert [r["episode_id"] for r in rows] == ["dungeon-test-1", "dungeon-test-2"]
    assert "oracle on dungeon_test" in capsys.readouterr().out


def test_eval_cli_on_an_episode_list(tmp_path, capsys):
    from macronav.evaluation import cli
    from macronav.maps.episodes import EpisodeConfig, make_procedural_episodes, write_episodes

    cfg = EpisodeConfig(per_level=1, seed=710_000, width=160, height=120, min_geodesic_m=5.0)
    episodes = make_procedural_episodes(cfg, max_maps=40)
    path = tmp_path / "list.json"
    write_episodes(path, episodes, "test", cfg, "procedural")
    parser = argparse.ArgumentParser()
    cli.add_arguments(parser)
    out = tmp_path / "out"
    args = parser.parse_args(["--policy", "oracle", "--episodes", str(path), "--workers", "1", "--out", str(out),
                              "--no-progress", "--pngs", "1", "--gif", "-1"])
    assert cli.run(args) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["all"]["n"] == len(episodes)
    assert sum(summary[level]["n"] for level in ("easy", "medium", "hard")) == len(episodes)
    rows = list(csv.DictReader(open(out / "episodes.csv")))
    assert [r["episode_id"] for r in rows] == [ep.id for ep in episodes]
    assert [r["level"] for r in rows] == [ep.level for ep in episodes]
    # --spread N runs the episodes diagnose --limit N picks, first and last included, with their own indices
    spread_out = tmp_path / "spread"
    args = parser.parse_args(["--policy", "oracle", "--episodes", str(path), "--workers", "1", "--out", str(spread_out),
                              "--no-progress", "--pngs", "0", "--gif", "-1", "--spread", "2"])
    assert cli.run(args) == 0
    spread_rows = list(csv.DictReader(open(spread_out / "episodes.csv")))
    assert [r["episode_id"] for r in spread_rows] == [episodes[0].id, episodes[-1].id]
    assert [r["spl"] for r in spread_rows] == [rows[0]["spl"], rows[-1]["spl"]]
    for bad_args, message in ((["--spread", "2", "--limit", "2"], "give one of them"), (["--spread", "-1"], "--spread"),
                              (["--limit", "0"], "no episodes")):
        args = parser.parse_args(["--policy", "oracle", "--episodes", str(path), "--no-progress", *bad_args])
        with pytest.raises(ValueError, match=message):
            cli.run(args)
    # a list that reaches into the training seeds is refused
    bad = [type(ep)(**{**ep.__dict__, "map": {**ep.map, "seed": 1_000_000}}) for ep in episodes[:1]]
    write_episodes(tmp_path / "bad.json", bad, "test", cfg, "procedural")
    args = parser.parse_args(["--policy", "oracle", "--episodes", str(tmp_path / "bad.json"), "--no-progress"])
    with pytest.raises(ValueError, match="training range"):  # macronav.cli prints it as one line, exit 2
        cli.run(args)


def test_paired_difference_matches_hand_computed_means():
    from macronav.evaluation.metrics import EpisodeResult
    from macronav.evaluation.report import paired_difference

    def result(i, success, path):
        return EpisodeResult(episode_id=f"e{i}", level="easy", success=success, path_length=path, optimal_length=10.0,
                             steps=5)

    a = [result(0, True, 10.0), result(1, True, 20.0), result(2, False, 30.0), result(3, True, 10.0)]
    b = [result(1, False, 20.0), result(2, False, 30.0), result(3, True, 12.5), result(9, True, 10.0)]
    d = paired_difference(a, b, samples=2000)
    assert d["n"] == 3  # e1, e2, e3 are common; e0 and e9 are not
    # SR: (1-0 + 0-0 + 1-1) / 3; SPL: (0.5-0 + 0-0 + 1-0.8) / 3
    assert d["sr"]["diff"] == pytest.approx(100 / 3)
    assert d["spl"]["diff"] == pytest.approx(100 * 0.7 / 3)
    for key in ("sr", "spl"):
        assert d[key]["lo"] <= d[key]["diff"] <= d[key]["hi"]
    same = paired_difference(a, a, samples=100)
    assert same["sr"] == {"diff": 0.0, "lo": 0.0, "hi": 0.0}
    with pytest.raises(ValueError, match="no episode id"):
        paired_difference(a, [result(7, True, 10.0)])


def test_paired_lines_give_each_level_its_own_bootstrap(tmp_path):
    from macronav.evaluation.report import paired_lines

    def write(folder, rows):
        folder.mkdir()
        lines = ["index,episode_id,level,success,steps,path_length_m,optimal_length_m,spl"]
        lines += [f"{i},e{i},{level},{int(ok)},5,{path},10.0,0" for i, (level, ok, path) in enumerate(rows)]
        (folder / "episodes.csv").write_text("\n".join(lines) + "\n")

    write(tmp_path / "a", [("easy", True, 10.0), ("easy", True, 20.0), ("hard", True, 10.0), ("hard", False, 10.0)])
    write(tmp_path / "b", [("easy", True, 10.0), ("easy", True, 10.0), ("hard", True, 12.5), ("hard", True, 10.0)])
    table = paired_lines([tmp_path / "a", tmp_path / "b"], ["A", "B"])
    rows = {line.split(" | ")[1]: line for line in table.splitlines() if line.startswith("| B − A")}
    assert set(rows) == {"easy", "hard", "all"}  # no medium episodes: no medium row
    # easy: SPL (1 - 1) and (1 - 0.5) -> +25.0, SR 0; hard: SPL (0.8 - 1) and (1 - 0) -> +40.0, SR +50.0
    assert "| 2 | +0.0 [+0.0, +0.0] | +25.0 [" in rows["easy"]
    assert "| 2 | +50.0 [" in rows["hard"] and "| +40.0 [" in rows["hard"]
    assert "| 4 | +25.0 [" in rows["all"] and "| +32.5 [" in rows["all"]
    # only the episodes both finish: hard keeps e2 alone, SPL 0.8 - 1 -> -20.0, and SR is 0 by construction
    table = paired_lines([tmp_path / "a", tmp_path / "b"], ["A", "B"], both_succeed=True)
    assert "on the episodes both finish" in table
    rows = {line.split(" | ")[1]: line for line in table.splitlines() if line.startswith("| B − A")}
    assert "| 1 | +0.0 [+0.0, +0.0] | -20.0 [-20.0, -20.0] |" in rows["hard"]
    assert "| 3 | +0.0 [+0.0, +0.0] | +10.0 [" in rows["all"]  # (0 + 50 - 20) / 3


def test_paired_difference_on_the_episodes_both_finish():
    from macronav.evaluation.metrics import EpisodeResult
    from macronav.evaluation.report import paired_difference

    def result(i, success, path):
        return EpisodeResult(episode_id=f"e{i}", level="hard", success=success, path_length=path, optimal_length=10.0,
                             steps=5)

    a = [result(0, True, 10.0), result(1, True, 20.0), result(2, False, 30.0)]
    b = [result(0, True, 12.5), result(1, False, 20.0), result(2, True, 10.0)]
    d = paired_difference(a, b, samples=500, both_succeed=True)
    assert d["n"] == 1 and d["spl"]["diff"] == pytest.approx(100 * (1.0 - 0.8))
    with pytest.raises(ValueError, match="both finish"):
        paired_difference(a[1:], b[1:], both_succeed=True)


def test_report_cli_refuses_both_succeed_without_paired(tmp_path, capsys):
    from macronav.evaluation import report

    _write_episodes_csv(tmp_path / "a", [["h1", "hard", 1, 10.0, 10.0, 3]])
    with pytest.raises(SystemExit) as exc:
        report.main([str(tmp_path / "a"), "--both-succeed"])
    assert exc.value.code == 2 and "--both-succeed needs --paired" in capsys.readouterr().err


def test_t_quantiles_and_seed_intervals_match_scipy():
    scipy_stats = pytest.importorskip("scipy.stats")
    import numpy as np

    from macronav.evaluation.report import seed_interval, t975, welch_difference

    for df in range(1, 31):
        assert t975(df) == pytest.approx(scipy_stats.t.ppf(0.975, df), abs=6e-4)
    assert t975(2.7) == t975(2) and t975(200) == 1.960
    with pytest.raises(ValueError, match="degrees of freedom"):
        t975(0.5)
    x = [81.7, 84.0, 79.1]
    got = seed_interval(x)
    lo, hi = scipy_stats.t.interval(0.95, len(x) - 1, loc=np.mean(x), scale=scipy_stats.sem(x))
    assert got["n"] == 3 and got["mean"] == pytest.approx(np.mean(x))
    assert (got["lo"], got["hi"]) == (pytest.approx(lo, abs=1e-3), pytest.approx(hi, abs=1e-3))
    assert seed_interval([90.0]) == {"mean": 90.0, "lo": None, "hi": None, "n": 1}
    a, b = [90.0, 92.5, 88.0, 91.0], [85.0, 80.0, 86.5]
    d = welch_difference(a, b)
    va, vb = np.var(a, ddof=1) / 4, np.var(b, ddof=1) / 3
    df = (va + vb) ** 2 / (va**2 / 3 + vb**2 / 2)
    half = scipy_stats.t.ppf(0.975, int(df)) * np.sqrt(va + vb)
    assert d["diff"] == pytest.approx(np.mean(a) - np.mean(b))
    assert (d["lo"], d["hi"]) == (pytest.approx(d["diff"] - half, abs=2e-3), pytest.approx(d["diff"] + half, abs=2e-3))
    assert welch_difference([1.0], b)["lo"] is None


def _write_episodes_csv(folder, rows):
    folder.mkdir(parents=True)
    with open(folder / "episodes.csv", "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["episode_id", "level", "success", "path_length_m", "optimal_length_m", "steps"])
        writer.writerows(rows)


def test_seed_table_groups_folders_by_label(tmp_path, capsys):
    from macronav.evaluation import report

    # arm A: two seeds with hard SR 100 and 50; arm B: one seed with hard SR 0
    _write_episodes_csv(tmp_path / "a0", [["h1", "hard", 1, 10.0, 10.0, 3], ["h2", "hard", 1, 20.0, 10.0, 3]])
    _write_episodes_csv(tmp_path / "a1", [["h1", "hard", 1, 10.0, 10.0, 3], ["h2", "hard", 0, 20.0, 10.0, 3]])
    _write_episodes_csv(tmp_path / "b0", [["h1", "hard", 0, 10.0, 10.0, 3], ["h2", "hard", 0, 20.0, 10.0, 3]])
    folders = [tmp_path / n for n in ("a0", "a1", "b0")]
    table = report.seed_table(folders, ["A", "A", "B"], paired=True)
    rows = {line.split(" | ")[0]: line for line in table.splitlines() if line.startswith("| ")}
    # A hard: SR mean 75, half-width t(1) * 35.36 / sqrt(2) = 12.706 * 25 = 317.65; SPL per seed 75 and 50
    assert "| 2 | – | – | 75.0 [-242.6, 392.6] / 62.5 [-96.3, 221.3] |" in rows["| A"]
    assert "| 1 | – | – | 0.0 / 0.0 |" in rows["| B"]
    assert "| B − A | – | – | -75.0 / -62.5 |" in table  # one seed of B: no interval
    assert report.main([str(f) for f in folders] + ["--labels", "A", "A", "B", "--seeds"]) == 0
    assert "| A | 2 |" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        report.main([str(f) for f in folders] + ["--seeds"])
    assert "--seeds needs --labels" in capsys.readouterr().err


def test_seed_table_reads_compact_summaries_like_the_episodes(tmp_path, capsys):
    import json

    from macronav.evaluation import report
    from macronav.evaluation.metrics import summarize

    rows_by_seed = {
        "a0": [["e1", "easy", 1, 10.0, 10.0, 3], ["h1", "hard", 1, 12.0, 10.0, 3], ["h2", "hard", 0, 20.0, 10.0, 3]],
        "a1": [["e1", "easy", 1, 11.0, 10.0, 3], ["h1", "hard", 1, 10.0, 10.0, 3], ["h2", "hard", 1, 25.0, 10.0, 3]],
        "b0": [["e1", "easy", 0, 10.0, 10.0, 3], ["h1", "hard", 1, 10.0, 10.0, 3], ["h2", "hard", 0, 20.0, 10.0, 3]],
    }
    full, compact = [], []
    for name, rows in rows_by_seed.items():
        _write_episodes_csv(tmp_path / "full" / name, rows)
        full.append(tmp_path / "full" / name)
        # the compact copy: summary.json alone, as macronav eval writes it
        (tmp_path / "compact" / name).mkdir(parents=True)
        summary = summarize(report.read_results(tmp_path / "full" / name))
        (tmp_path / "compact" / name / "summary.json").write_text(json.dumps(summary))
        compact.append(tmp_path / "compact" / name)
        assert report.read_summary(compact[-1]) == summary
    labels = ["A", "A", "B"]
    assert report.seed_table(compact, labels, paired=True) == report.seed_table(full, labels, paired=True)
    assert report.main([str(f) for f in compact] + ["--labels", *labels, "--seeds", "--paired"]) == 0
    assert "| B − A |" in capsys.readouterr().out

    # relabelling needs the episodes; a folder with neither file, or a hostile summary, is one clear error
    with pytest.raises(ValueError, match="keeps only summary.json"):
        report.read_summary(compact[0], {"h1": "easy"})
    with pytest.raises(FileNotFoundError, match="neither episodes.csv nor summary.json"):
        report.read_summary(tmp_path)
    bad = tmp_path / "bad"
    bad.mkdir()
    good = json.loads((compact[0] / "summary.json").read_text())
    cases = {
        "not JSON": b"{",
        "expected an object": b"[1, 2]",
        "'medium' is missing": json.dumps({k: v for k, v in good.items() if k != "medium"}).encode(),
        "sr must be a fraction": json.dumps({**good, "hard": {"sr": 1.5, "spl": 0.5, "n": 2}}).encode(),
        "spl must be a fraction": json.dumps({**good, "all": {"sr": 1.0, "spl": float("nan"), "n": 3}}).encode(),
        "n must be a non-negative integer": json.dumps({**good, "easy": {"sr": 1.0, "spl": 1.0, "n": -1}}).encode(),
        "more than a summary.json": b" " * (report.SUMMARY_MAX_BYTES + 1),
        "RecursionError": b"[" * 30_000 + b"]" * 30_000,  # within the size bound, nested too deep
        "sr must be a fraction in .0, 1., got 1000": json.dumps(
            {**good, "medium": {"sr": 10**400, "spl": 0.5, "n": 1}}).encode(),
    }
    for message, content in cases.items():
        (bad / "summary.json").write_bytes(content)
        with pytest.raises(ValueError, match=message):
            report.read_summary(bad)
    (bad / "summary.json").unlink()
    (bad / "summary.json").symlink_to(compact[0] / "summary.json")
    with pytest.raises(ValueError, match="regular file"):
        report.read_summary(bad)
    assert report.main([str(bad), str(compact[0]), "--labels", "A", "A", "--seeds"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("macronav: error:") and err.count("\n") == 1


def test_seed_tables_group_committed_run_folders_into_arms(tmp_path, capsys):
    import json

    from conftest import load_benchmark

    seed_tables = load_benchmark("learning/seed_tables.py")

    def summary(hard_spl):
        row = {"sr": 1.0, "spl": 0.9, "n": 2}
        return {"easy": row, "medium": row, "hard": {"sr": 1.0, "spl": hard_spl, "n": 2}, "all": row}

    def put(run, folder, hard_spl):
        path = tmp_path / run / "eval" / folder
        path.mkdir(parents=True)
        (path / "summary.json").write_text(json.dumps(summary(hard_spl)))

    put("rl-ssl-frozen-extended-planner-oracle-s0", "best-50k-dungeon_test", 0.90)
    put("rl-ssl-frozen-extended-planner-oracle-s0", "best-50k-blank-dungeon_test", 0.80)
    put("rl-ssl-frozen-extended-planner-oracle-s1", "best-dungeon_test", 0.92)
    put("rl-none-extended-planner-oracle-s3", "best-dungeon_test", 0.88)
    put("rl-ppo-none-extended-planner-s0", "best-dungeon_test", 0.70)
    put("rl-ppo-none-extended-planner-s0", "best-procedural_test", 0.60)
    put("rl-ppo-none-extended-planner-kl-s0", "best-dungeon_test", 0.85)  # PRIOR_KL set: an arm of its own
    (tmp_path / "map-readout").mkdir()  # not a run folder: ignored
    arms = seed_tables.find_seeds(tmp_path, "dungeon_test")
    assert list(arms) == ["sac ssl-frozen extended-planner-oracle", "sac ssl-frozen extended-planner-oracle, map blanked",
                          "ppo none extended-planner", "ppo none extended-planner-kl",
                          "sac none extended-planner-oracle"]
    assert [f.parent.parent.name[-2:] for f in arms["sac ssl-frozen extended-planner-oracle"]] == ["s0", "s1"]
    assert list(seed_tables.find_seeds(tmp_path, "procedural_test")) == ["ppo none extended-planner"]
    assert seed_tables.main(["--results", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    # the SSL arm's hard SPL: mean of 90 and 92; the PPO arm's difference to it: 70 - 91
    assert "| sac ssl-frozen extended-planner-oracle | 2 |" in out and "/ 91.0 [" in out
    assert "| ppo none extended-planner − sac ssl-frozen extended-planner-oracle |" in out and "/ -21.0 |" in out
    put("rl-ssl-frozen-extended-planner-oracle-s1", "best-60k-dungeon_test", 0.91)  # two best evals of one seed
    assert seed_tables.main(["--results", str(tmp_path)]) == 2
    assert "2 evaluations count as" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        seed_tables.main(["--results", str(tmp_path), "--reference", "optimistic=no-pattern"])


def test_spread_indices_cover_the_list_evenly():
    from macronav.evaluation.metrics import spread_indices

    assert spread_indices(600, 60)[:3] == [0, 10, 20] and spread_indices(600, 60)[-1] == 599
    assert len(spread_indices(600, 60)) == 60
    assert spread_indices(5, 10) == [0, 1, 2, 3, 4]  # capped at the list
    assert spread_indices(7, 1) == [0] and spread_indices(7, 0) == [] and spread_indices(0, 3) == []
    assert spread_indices(3, 2) == [0, 2]
    with pytest.raises(ValueError, match="must be >= 0"):
        spread_indices(5, -1)


def test_blank_map_policy_zeroes_only_the_context_and_refuses_policies_without_a_map():
    import numpy as np

    from macronav.evaluation.policies import BlankMapPolicy, resolve_policy

    class Recorder:
        name = "checkpoint:fake.pt"
        nav_config = "trained config"

        class model:  # noqa: N801  (a stand-in for PolicyModel)
            uses_context = True

        def __init__(self):
            self.seen, self.resets = [], 0

        def reset(self, env):
            self.resets += 1

        def act(self, obs, env=None):
            self.seen.append(obs)
            return 3

    inner = Recorder()
    policy = BlankMapPolicy(inner)
    assert policy.name == "checkpoint:fake.pt (map blanked)" and policy.nav_config == "trained config"
    obs = {"context": np.full((1, 4, 4), 0.5, np.float32), "nodes": np.ones((3, 2), np.float32)}
    policy.reset(None)
    assert policy.act(obs) == 3 and inner.resets == 1
    assert not inner.seen[0]["context"].any() and inner.seen[0]["context"].shape == (1, 4, 4)
    assert inner.seen[0]["nodes"] is obs["nodes"] and obs["context"].all()  # the caller's observation is untouched
    with pytest.raises(ValueError, match="--blank-map: 'optimistic' reads no context map"):
        BlankMapPolicy(resolve_policy("optimistic"))
    inner.model.uses_context = False
    with pytest.raises(ValueError, match="reads no context map"):
        BlankMapPolicy(inner)


def test_eval_blank_map_plays_the_episodes_diagnose_plays_blanked():
    """``macronav eval --blank-map`` is diagnose's blanked re-run, episode for episode, on the shipped checkpoint."""
    from pathlib import Path

    from macronav.envs import NavEnv
    from macronav.evaluation.diagnose import diagnose
    from macronav.rl.agent import load_policy

    root = Path(__file__).resolve().parents[2]
    checkpoint, episodes = root / "checkpoints" / "small-ssl.pt", root / "benchmarks" / "episodes" / "procedural_val.json"
    if not checkpoint.is_file():
        pytest.skip("checkpoints/small-ssl.pt is not in this tree")
    policy = load_policy(checkpoint)
    nav = policy.nav_config.replace(map_source="episodes", episodes=str(episodes))
    blanked = evaluate(EvalOptions(policy=f"checkpoint:{checkpoint}", nav_config=nav, episode_indices=[0, 1],
                                   progress=False, blank_map=True))
    found = diagnose(policy.model, NavEnv(nav), [0, 1], NavEnv(nav).node_features)
    per_episode = [x for level in found.episodes.values() for x in level["spl_blank"]]
    assert sorted(r.spl for r in blanked) == pytest.approx(sorted(per_episode), abs=1e-9)


def test_eval_cli_refuses_blank_map_for_a_baseline(capsys):
    from macronav import cli

    root = __import__("pathlib").Path(__file__).resolve().parents[2]
    code = cli.main(["eval", "--policy", "optimistic", "--episodes", str(root / "benchmarks/episodes/procedural_val.json"),
                     "--limit", "1", "--blank-map", "--no-progress"])
    assert code == 2 and "--blank-map: 'optimistic' reads no context map" in capsys.readouterr().err
