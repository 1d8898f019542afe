"""NavEnv: reward and termination arithmetic by hand, truncation vs termination, observation layout, determinism."""

from __future__ import annotations

import math

import numpy as np
import pytest

from macronav import core
from macronav.envs import NavConfig, NavEnv

RES = 0.2
START = (5.5, 6.5)
GOAL = (40.5, 6.5)  # 35 cells = 7 m along a straight, open corridor


def corridor() -> np.ndarray:
    """14 x 60 cells: a 10-cell-wide free corridor inside a 2-cell wall."""
    g = np.full((14, 60), 100, dtype=np.int8)
    g[2:12, 2:58] = 0
    return g


def reset_corridor(env: NavEnv, seed: int = 0):
    return env.reset(seed=seed, options={"grid": corridor(), "start": START, "goal": GOAL, "resolution": RES})


def euclid_m(a, b) -> float:
    return math.hypot(a[0] - b[0], a[1] - b[1]) * RES


def valid_nodes(obs) -> np.ndarray:
    return np.flatnonzero(obs["action_mask"])


def toward_goal(env: NavEnv, obs) -> int:
    """The goal slot when valid, else the candidate nearest to the goal."""
    valid = valid_nodes(obs)
    if obs["action_mask"][-1]:
        return len(obs["action_mask"]) - 1
    d = np.hypot(*(env.node_xy[valid] - np.asarray(GOAL)).T)
    return int(valid[np.argmin(d)])


def test_reward_and_termination_arithmetic_by_hand():
    cfg = NavConfig()
    env = NavEnv(cfg)
    obs, info = reset_corridor(env)
    # the geodesic in an open corridor is the straight line: 35 cells * 0.2 m
    assert info["optimal_length"] == pytest.approx(7.0, rel=0.01)
    assert info["path_length"] == 0.0 and info["is_success"] is False
    assert not obs["action_mask"][-1], "the goal is 7 m away, beyond r_local = 3 m"
    position = np.asarray(START)
    driven = 0.0
    for step in range(1, cfg.max_steps + 1):
        action = toward_goal(env, obs)
        target = env.node_xy[action]
        is_goal = action == cfg.max_nodes - 1
        d_before, d_after = euclid_m(position, GOAL), euclid_m(target, GOAL)
        obs, reward, terminated, truncated, info = env.step(action)
        driven += euclid_m(position, target)  # open corridor: every node is in line of sight
        expected = 20.0 * is_goal - 1.0 + 2.0 * (d_before - d_after)
        assert reward == pytest.approx(expected, abs=0.1), f"step {step}"
        assert info["path_length"] == pytest.approx(driven, abs=1e-9)
        assert info["steps"] == step
        position = target
        if is_goal:
            assert terminated is True and truncated is False and info["is_success"] is True
            break
        assert terminated is False and truncated is False
    else:
        pytest.fail("never reached the goal in an open corridor")
    assert step <= 4, "7 m in steps of up to 3 m"
    with pytest.raises(RuntimeError):
        env.step(1)


def test_truncation_is_not_termination():
    env = NavEnv(NavConfig(max_steps=3))
    obs, _ = reset_corridor(env)
    for step in range(1, 4):
        valid = valid_nodes(obs)
        away = int(valid[np.argmax(np.hypot(*(env.node_xy[valid] - np.asarray(GOAL)).T))])
        obs, reward, terminated, truncated, info = env.step(away)
        assert terminated is False
        assert truncated is (step == 3)
        assert info["is_success"] is False
    with pytest.raises(RuntimeError):
        env.step(1)


def test_success_on_the_last_step_is_a_success():
    env = NavEnv(NavConfig())
    obs, _ = reset_corridor(env)
    steps = 0
    terminated = False
    while not terminated:
        obs, _, terminated, _, _ = env.step(toward_goal(env, obs))
        steps += 1
    env = NavEnv(NavConfig(max_steps=steps))
    obs, _ = reset_corridor(env)
    for _ in range(steps):
        obs, _, terminated, truncated, info = env.step(toward_goal(env, obs))
    assert terminated is True and truncated is False and info["is_success"] is True


def test_invalid_actions_raise_value_error():
    env = NavEnv(NavConfig())
    obs, _ = reset_corridor(env)
    k_max = env.config.max_nodes
    assert obs["action_mask"][0] == 0 and obs["action_mask"][k_max - 1] == 0
    for bad in (0, k_max - 1, k_max, -1, 1.5, "3", np.array([1, 2])):
        with pytest.raises(ValueError):
            env.step(bad)
    env.step(np.int64(valid_nodes(obs)[0]))  # numpy integers are fine


def test_observation_layout():
    cfg = NavConfig()
    env = NavEnv(cfg)
    obs, _ = reset_corridor(env)
    assert obs in env.observation_space
    k_max, f = cfg.max_nodes, len(NavEnv.NODE_FEATURES)
    assert obs["nodes"].shape == (k_max, f) and obs["context"].shape == (1, cfg.context_size, cfg.context_size)
    node_mask, action_mask, adj = obs["node_mask"], obs["action_mask"], obs["adjacency"]
    assert node_mask[0] == 1 and int(obs["robot_index"]) == 0
    assert np.all(action_mask <= node_mask)
    assert np.array_equal(adj, adj.T) and not adj.diagonal().any()
    assert not adj[node_mask == 0].any()
    assert not obs["nodes"][node_mask == 0].any(), "padding features are zero"
    names = NavEnv.NODE_FEATURES
    robot = dict(zip(names, obs["nodes"][0]))
    assert robot["is_robot"] == 1 and robot["is_goal"] == 0
    assert robot["context_x"] == 0 and robot["context_y"] == 0
    assert robot["goal_dir_x"] == pytest.approx(1.0) and robot["goal_dir_y"] == pytest.approx(0.0, abs=1e-6)
    assert robot["goal_distance"] == pytest.approx(7.0 / cfg.goal_distance_clip_m, rel=1e-6)
    assert robot["visited"] == 1
    # candidates lie within r_local, in free space with clearance, and their features match their positions
    cand = env.node_xy[1 : 1 + int(node_mask[1:-1].sum())]
    assert len(cand) == cfg.num_candidates
    assert np.all(np.hypot(*(cand - np.asarray(START)).T) <= cfg.local_radius_m / RES + 1e-9)
    half = cfg.context_window_m / RES / 2
    np.testing.assert_allclose(obs["nodes"][1 : 1 + len(cand), 4:6], (cand - np.asarray(START)) / half, atol=1e-6)
    # the context map shows free space (+1) and unknown (0) around the robot, walls as -1
    ctx = obs["context"][0]
    assert ctx.min() >= -1 and ctx.max() <= 1 and ctx.max() > 0.5 and ctx.min() < -0.1


def test_utilities_count_visible_frontier_cells():
    env = NavEnv(NavConfig())
    obs, _ = reset_corridor(env)
    frontier = core.frontier_mask(env.belief)
    rows, cols = np.nonzero(frontier)
    targets = np.column_stack([cols + 0.5, rows + 0.5])
    valid = np.flatnonzero(obs["node_mask"])
    expected = core.count_visible(env.belief, env.node_xy[valid], targets, 20.0 / RES)
    got = obs["nodes"][valid, NavEnv.NODE_FEATURES.index("utility")] * env.config.utility_norm
    np.testing.assert_allclose(got, np.minimum(expected, env.config.utility_norm), atol=1e-3)


def test_incremental_frontiers_match_a_full_recompute():
    env = NavEnv(NavConfig(map_width=200, map_height=150))
    obs, _ = env.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(8):
        obs, _, terminated, truncated, _ = env.step(int(rng.choice(valid_nodes(obs))))
        assert np.array_equal(env._frontier, core.frontier_mask(env.belief))
        if terminated or truncated:
            break


def rollout(seed: int, n: int = 6):
    env = NavEnv(NavConfig(map_width=200, map_height=150))
    obs, info = env.reset(seed=seed)
    out = [(obs, 0.0, info["episode_id"])]
    for _ in range(n):
        valid = valid_nodes(obs)
        obs, reward, terminated, truncated, info = env.step(int(valid[len(valid) // 2]))
        out.append((obs, reward, info["path_length"]))
        if terminated or truncated:
            break
    return out


def test_reset_seed_is_deterministic():
    a, b, c = rollout(5), rollout(5), rollout(6)
    assert len(a) == len(b)
    for (oa, ra, ia), (ob, rb, ib) in zip(a, b):
        assert ra == rb and ia == ib
        for key in oa:
            assert np.array_equal(oa[key], ob[key]), key
    assert a[0][2] != c[0][2], "another seed gives another map"


def test_boxed_in_robot_may_stay():
    g = np.full((9, 9), 100, dtype=np.int8)
    g[4, 4] = 0  # a single free cell: no candidate has clearance
    g[4, 5] = 0
    env = NavEnv(NavConfig())
    obs, _ = env.reset(seed=0, options={"grid": g, "start": (4.5, 4.5), "goal": (5.5, 4.5)})
    # the goal is one cell (0.2 m) away and visible, so it is the way out
    assert obs["action_mask"][-1] == 1
    g[4, 5] = 100
    g[4, 3] = 0
    obs, _ = env.reset(seed=0, options={"grid": g, "start": (4.5, 4.5), "goal": (3.5, 4.5)})
    assert obs["action_mask"].sum() >= 1


def test_custom_world_errors_name_the_option():
    env = NavEnv(NavConfig())
    with pytest.raises(ValueError, match="start"):
        env.reset(options={"grid": corridor(), "start": (0.5, 0.5), "goal": GOAL})  # on a wall
    with pytest.raises(ValueError, match="grid"):
        env.reset(options={"grid": corridor().astype(np.int16), "start": START, "goal": GOAL})


def test_render_frame_is_rgb():
    env = NavEnv(NavConfig(), render_mode="rgb_array")
    obs, _ = reset_corridor(env)
    env.step(toward_goal(env, obs))
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.shape[0] >= 14 and frame.shape[1] >= 60
    packed = (frame[..., 0].astype(np.int64) << 16) | (frame[..., 1].astype(np.int64) << 8) | frame[..., 2]
    assert len(np.unique(packed)) >= 5  # walls, free, trajectory, nodes, goal


def test_config_validation():
    with pytest.raises(ValueError, match="sensor_range_m"):
        NavConfig(sensor_range_m=0)
    with pytest.raises(ValueError, match="map_source"):
        NavConfig(map_source="nowhere")
    with pytest.raises(ValueError, match="num_candidates"):
        NavConfig(num_candidates=0)
    cfg = NavConfig(episodes="x.json")
    assert cfg.map_source == "episodes"
    assert NavConfig.from_dict(NavConfig().to_dict()) == NavConfig()
    with pytest.raises(ValueError, match="unknown"):
        NavConfig.from_dict({"nope": 1})


@pytest.mark.dungeon
def test_dungeon_source_uses_the_marked_start_and_goal():
    from macronav.maps import dungeon_root, read_dungeon

    root = dungeon_root()
    if root is None:
        pytest.skip("dungeon-nav data not present")
    env = NavEnv(NavConfig(map_source="dungeon", dungeon_split="test", dungeon_root=str(root)))
    obs, info = env.reset(seed=0)
    gridmap, start, goal = read_dungeon(root / "test" / "1.png")
    assert info["episode_id"] == "dungeon-test-1"
    np.testing.assert_allclose(env.robot_xy, start)
    np.testing.assert_allclose(env.goal_xy, goal)
    assert env.resolution == pytest.approx(gridmap.resolution)
    # the optimal length is the ground-truth geodesic, at least the straight line
    assert info["optimal_length"] >= euclid_m(start, goal) * (0.2 / RES) - 1e-6
    assert obs in env.observation_space


def test_visited_flags_follow_the_driven_path():
    env = NavEnv(NavConfig())
    obs, _ = reset_corridor(env)
    action = toward_goal(env, obs)
    target = env.node_xy[action].copy()
    env.step(action)
    start = np.asarray(START)
    radius = 0.5 / RES  # visited_radius_m in cells
    on_path = (start + target) / 2
    normal = np.array([-(target - start)[1], (target - start)[0]]) / np.hypot(*(target - start))
    probes = np.array([on_path, on_path + normal * (radius - 0.6), on_path + normal * (radius + 1.5), start - 4.0])
    probes = np.floor(probes) + 0.5  # the flags are decided at cell centres
    flags = env._visited.flags(probes)
    distances = []
    for p in probes:  # distance from each probe to the segment start -> target, by hand
        t = np.clip(np.dot(p - start, target - start) / np.dot(target - start, target - start), 0, 1)
        distances.append(np.hypot(*(p - (start + t * (target - start)))))
    np.testing.assert_array_equal(flags, np.asarray(distances) <= radius)
    assert flags[0] and not flags[2]


def test_episode_list_source(tmp_path):
    from macronav.maps.episodes import EpisodeConfig, load_episodes, make_procedural_episodes, write_episodes

    cfg = EpisodeConfig(per_level=1, seed=700_000, width=200, height=150, min_geodesic_m=5.0,
                        thresholds=EpisodeConfig().thresholds)
    episodes = make_procedural_episodes(cfg, max_maps=40)
    assert episodes
    path = tmp_path / "list.json"
    write_episodes(path, episodes, "test", cfg, "procedural")
    listed = load_episodes(path)
    env = NavEnv(NavConfig(episodes=str(path)))
    seen = []
    for i in range(len(listed) + 1):  # iterates in order and wraps around
        obs, info = env.reset()
        ep = listed[i % len(listed)]
        assert info["episode_id"] == ep.id and info["level"] == ep.level
        assert info["optimal_length"] == pytest.approx(ep.geodesic)
        np.testing.assert_allclose(env.robot_xy, ep.start)
        np.testing.assert_allclose(env.goal_xy, ep.goal)
        seen.append(info["episode_id"])
    _, info = env.reset(options={"episode_index": len(listed) - 1})
    assert info["episode_id"] == listed[-1].id
    _, info = env.reset(seed=len(listed) + 0)  # a seed restarts the cycle at seed % n
    assert info["episode_id"] == listed[0].id
    with pytest.raises(ValueError, match="episode_index"):
        env.reset(options={"episode_index": len(listed)})


def test_goal_token_in_the_context_frame():
    cfg = NavConfig()
    env = NavEnv(cfg)
    obs, _ = reset_corridor(env)
    from macronav.envs.config import GOAL_FEATURES

    goal = dict(zip(GOAL_FEATURES, obs["goal"]))
    half = cfg.context_window_m / RES / 2
    assert goal["window_x"] == pytest.approx((GOAL[0] - START[0]) / half) and goal["window_y"] == pytest.approx(0.0)
    assert goal["dir_x"] == pytest.approx(1.0) and goal["in_window"] == 1.0
    assert goal["distance"] == pytest.approx(7.0 / cfg.goal_distance_clip_m, rel=1e-6)
    # a goal beyond the window sits on its border, in the right direction, flagged outside
    far = NavEnv(cfg.replace(context_window_m=4.0))
    obs, _ = reset_corridor(far)
    goal = dict(zip(GOAL_FEATURES, obs["goal"]))
    assert goal["window_x"] == 1.0 and goal["in_window"] == 0.0 and goal["dir_x"] == pytest.approx(1.0)


def test_extended_features_are_the_optimistic_cost_to_go():
    from macronav.envs.observation import OptimisticCostToGo

    cfg = NavConfig(node_features="extended")
    env = NavEnv(cfg)
    obs, _ = reset_corridor(env)
    names = env.node_features
    assert names[-2:] == ("belief_cost_to_go", "belief_progress") and obs["nodes"].shape[1] == len(names)
    assert obs in env.observation_space
    valid = np.flatnonzero(obs["node_mask"])
    points = env.node_xy[valid]
    h = OptimisticCostToGo()(env.belief, env.goal_xy, env.robot_xy, env.clearance_cells, points)
    expected = np.minimum(h * RES / cfg.goal_distance_clip_m, 1.0)
    np.testing.assert_allclose(obs["nodes"][valid, names.index("belief_cost_to_go")], expected, rtol=1e-5, atol=1e-6)
    progress = obs["nodes"][valid, names.index("belief_progress")]
    # in an open corridor toward the goal, nodes nearer the goal have positive progress, the robot exactly 0
    assert progress[0] == 0.0
    ahead = env.node_xy[valid][:, 0] > START[0] + 3
    assert np.all(progress[ahead] > 0) and np.all(np.abs(progress) <= 1.0)
    # the paper set is the same observation minus the two extra columns
    paper_obs, _ = reset_corridor(NavEnv(NavConfig()))
    np.testing.assert_array_equal(paper_obs["nodes"], obs["nodes"][:, :-2])


def test_privileged_features_are_the_ground_truth_cost_to_go_and_change_nothing_else():
    from macronav.envs.config import PRIVILEGED_FEATURES
    from macronav.envs.observation import field_at

    cfg = NavConfig(node_features="extended", privileged_features=True)
    env = NavEnv(cfg)
    obs, _ = reset_corridor(env)
    assert obs["privileged"].shape == (cfg.max_nodes, len(PRIVILEGED_FEATURES)) and obs in env.observation_space
    valid = np.flatnonzero(obs["node_mask"])
    h = field_at(env.goal_field, env.node_xy[valid])
    np.testing.assert_allclose(obs["privileged"][valid, 0], np.minimum(h * RES / cfg.goal_distance_clip_m, 1.0),
                               rtol=1e-5, atol=1e-6)
    local_cells = cfg.local_radius_m / RES
    np.testing.assert_allclose(obs["privileged"][valid, 1], np.clip((h[0] - h) / (2 * local_cells), -1, 1),
                               rtol=1e-5, atol=1e-6)
    assert obs["privileged"][valid[0], 1] == 0.0  # the robot's own progress
    padding = np.flatnonzero(~obs["node_mask"].astype(bool))
    assert len(padding) and not obs["privileged"][padding].any()
    # an open corridor hides nothing: the truth agrees with the belief's optimistic cost-to-go
    names = env.node_features
    np.testing.assert_allclose(obs["privileged"][valid, 0], obs["nodes"][valid, names.index("belief_cost_to_go")],
                               atol=0.02)
    # every other field is the observation without it
    plain, _ = reset_corridor(NavEnv(NavConfig(node_features="extended")))
    assert set(obs) - set(plain) == {"privileged"}
    for key, value in plain.items():
        np.testing.assert_array_equal(obs[key], value)
    step, *_ = env.step(int(np.flatnonzero(obs["action_mask"])[-1]))
    assert step["privileged"].shape == obs["privileged"].shape and np.isfinite(step["privileged"]).all()


def test_context_keeps_thin_walls_and_average_is_the_area_mean():
    def render_context(*args, keep_obstacles):
        return core.render_context(*args, keep_obstacles=keep_obstacles)

    grid = np.zeros((64, 64), dtype=np.int8)
    grid[:, 30] = 100  # a wall one cell thick
    grid[:8, :8] = -1
    centre = np.array([32.5, 32.5])
    plain = core.render_context(grid, centre, 32, 8)  # 4 x 4 cells per pixel
    kept = render_context(grid, centre, 32, 8, keep_obstacles=True)
    np.testing.assert_array_equal(render_context(grid, centre, 32, 8, keep_obstacles=False), plain)
    # the wall (column 30, pixel column (30 - 17) // 4 = 3) averages to +0.5 but is kept as -1
    assert np.allclose(plain[:, 3], 0.5) and np.all(kept[:, 3] == -1.0)
    others = np.ones(8, dtype=bool)
    others[3] = False
    np.testing.assert_array_equal(kept[:, others], plain[:, others])
    # fractional footprints (window 30 -> 8 px) follow the same rule: any occupied cell with weight -> -1
    frac = render_context(grid, centre, 30, 8, keep_obstacles=True)
    plain_frac = core.render_context(grid, centre, 30, 8)
    assert np.all(frac[plain_frac < 0.999] <= plain_frac[plain_frac < 0.999])
    assert np.all(frac[:, plain_frac.min(axis=0) < 0.99].min(axis=0) == -1.0)
    # the env's default renders this way; stored configs from before the option keep the area mean
    assert NavConfig().context_obstacles == "keep"
    assert NavConfig.from_dict({**NavConfig().to_dict(), "context_obstacles": "keep"}).context_obstacles == "keep"
    legacy = {k: v for k, v in NavConfig().to_dict().items() if k != "context_obstacles"}
    assert NavConfig.from_dict(legacy).context_obstacles == "average"


@pytest.mark.parametrize("margin", [0.0, 4.0, 32.0])
def test_bounded_cost_to_go_equals_the_full_march(margin):
    # The bounded march (and its reuse while the queries stay inside what it computed) must give exactly the
    # values of a full march on every query of an episode, also when the robot wanders away from the goal.
    from macronav.envs.observation import OptimisticCostToGo

    env = NavEnv(NavConfig(node_features="extended"))
    bounded, full = OptimisticCostToGo(2, margin), OptimisticCostToGo(2, 1e9)
    rng = np.random.default_rng(3)
    truncated = 0
    for episode in range(2):
        obs, _ = env.reset(seed=40 + episode)
        bounded.reset()
        full.reset()
        for _ in range(60):
            points = np.vstack([env.robot_xy, rng.uniform(0, 1, (12, 2)) * env.belief.shape[::-1]])
            a = bounded(env.belief, env.goal_xy, env.robot_xy, env.clearance_cells, points)
            b = full(env.belief, env.goal_xy, env.robot_xy, env.clearance_cells, points)
            np.testing.assert_array_equal(a, b)
            truncated += not bounded._complete
            obs, _, terminated, truncated_ep, _ = env.step(int(rng.choice(np.flatnonzero(obs["action_mask"]))))
            if terminated or truncated_ep:
                break
    assert truncated > 0


def test_cost_to_go_rejects_a_bad_margin():
    from macronav.envs.observation import OptimisticCostToGo

    for margin in (-1.0, math.inf, math.nan):
        with pytest.raises(ValueError, match="margin"):
            OptimisticCostToGo(2, margin)
