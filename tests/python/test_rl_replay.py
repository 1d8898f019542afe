"""Sequence replay buffer: windows stay inside one episode, in order, with correct masks, across wrap-around."""

from __future__ import annotations

import numpy as np
import pytest

from macronav.rl.replay import SequenceReplay

K = 4
SHAPES = {"nodes": (K, 2), "node_mask": (K,), "action_mask": (K,), "adjacency": (K, K), "robot_index": ()}


def make_episode(episode: int, steps: int, terminated: bool):
    """Observations encode (episode, step) so every sampled entry can be checked."""
    t = np.arange(steps + 1)
    nodes = np.zeros((steps + 1, K, 2), np.float32)
    nodes[:, :, 0] = episode
    nodes[:, :, 1] = t[:, None]
    obs = {
        "nodes": nodes,
        "node_mask": np.ones((steps + 1, K), bool),
        "action_mask": np.ones((steps + 1, K), bool),
        "adjacency": np.ones((steps + 1, K, K), bool),
        "robot_index": np.zeros(steps + 1, np.int16),
    }
    actions = (episode + np.arange(steps)) % K
    rewards = 1000.0 * episode + np.arange(steps, dtype=np.float32)
    return obs, actions, rewards, terminated


def check_batch(batch, seq_len, burn_in, lengths, terminal):
    obs = batch["obs"]
    b, w = obs["nodes"].shape[:2]
    assert w == burn_in + seq_len + 1
    for i in range(b):
        valid = batch["valid"][i]
        ep = int(obs["nodes"][i, 0, 0, 0])
        start = int(obs["nodes"][i, 0, 0, 1])
        assert batch["episode_id"][i, 0] == ep
        for o in range(w - 1):
            if not valid[o]:
                continue
            # consecutive entries of the same episode, in order
            assert obs["nodes"][i, o, 0, 0] == ep and obs["nodes"][i, o + 1, 0, 0] == ep
            assert obs["nodes"][i, o, 0, 1] == start + o
            assert obs["nodes"][i, o + 1, 0, 1] == start + o + 1
            assert batch["action"][i, o] == (ep + start + o) % K
            assert batch["reward"][i, o] == 1000.0 * ep + start + o
            last = start + o == lengths[ep] - 1
            assert batch["terminated"][i, o] == (last and terminal[ep])
        # the loss covers seq_len transitions right after the burn-in, only where valid
        back = int(batch["burn_in"][i])
        assert 0 <= back <= burn_in and back <= start + back  # never before the episode start
        expected = np.zeros(w - 1, bool)
        expected[back : back + seq_len] = True
        assert np.array_equal(batch["loss_mask"][i], expected & valid)
        assert valid[back]  # the sampled transition itself
        # entries past the episode end are padding: no nodes, no actions
        outside = batch["episode_id"][i] != ep
        assert not obs["node_mask"][i][outside].any() and not obs["action_mask"][i][outside].any()


def test_windows_respect_episode_boundaries_and_wraparound():
    rng = np.random.default_rng(0)
    buffer = SequenceReplay(capacity=57, obs_shapes=SHAPES, seed=1)
    lengths, terminal = {}, {}
    for episode in range(40):  # many times the capacity: overwrites and wrap-around
        steps = int(rng.integers(1, 12))
        terminated = bool(rng.random() < 0.5)
        got = buffer.add_episode(*make_episode(episode, steps, terminated))
        assert got == episode
        lengths[episode], terminal[episode] = steps, terminated
        if len(buffer):
            batch = buffer.sample(32, seq_len=4, burn_in=3)
            check_batch(batch, 4, 3, lengths, terminal)
    # the oldest episodes are gone; only the newest can be sampled
    ids = set(buffer.sample(256, 2, 0)["episode_id"][:, 0].tolist())
    assert min(ids) > 30


def test_burn_in_is_clipped_at_the_episode_start_and_at_overwritten_entries():
    buffer = SequenceReplay(capacity=10, obs_shapes=SHAPES, seed=0)
    buffer.add_episode(*make_episode(0, 8, False))  # entries 0..8
    buffer.add_episode(*make_episode(1, 3, True))  # entries 9, 0, 1, 2: overwrites episode 0's start
    for _ in range(20):
        batch = buffer.sample(16, seq_len=2, burn_in=5)
        for i in range(16):
            ep = batch["episode_id"][i, 0]
            first_step = batch["step"][i, 0]
            assert ep in (0, 1)
            if ep == 0:
                assert first_step >= 3  # steps 0..2 of episode 0 were overwritten
            else:
                assert first_step >= 0


def test_terminal_flag_only_on_success_last_transition():
    buffer = SequenceReplay(capacity=100, obs_shapes=SHAPES, seed=0)
    buffer.add_episode(*make_episode(0, 5, terminated=False))  # time-out: bootstrap everywhere
    buffer.add_episode(*make_episode(1, 5, terminated=True))
    assert not buffer.terminated[:6].any()
    assert buffer.terminated[6:12].tolist() == [False] * 4 + [True, False]
    assert buffer.action[5] == -1 and buffer.action[11] == -1  # final observations carry no transition
    assert len(buffer) == 10


def test_bad_episodes_are_rejected():
    buffer = SequenceReplay(capacity=8, obs_shapes=SHAPES)
    obs, actions, rewards, _ = make_episode(0, 3, False)
    with pytest.raises(ValueError, match="does not fit"):
        buffer.add_episode(*make_episode(0, 8, False)[:3], False)
    with pytest.raises(ValueError, match="shape"):
        buffer.add_episode({**obs, "nodes": obs["nodes"][:-1]}, actions, rewards, False)
    with pytest.raises(ValueError):
        buffer.add_episode(obs, actions[:-1], rewards, False)
    with pytest.raises(ValueError, match="empty"):
        buffer.sample(1, 1, 0)


def test_save_and_load_round_trip(tmp_path):
    buffer = SequenceReplay(capacity=30, obs_shapes=SHAPES, seed=0)
    for episode in range(6):
        buffer.add_episode(*make_episode(episode, 4 + episode, episode % 2 == 0))
    path = tmp_path / "replay.npz"
    buffer.save(path)
    other = SequenceReplay(capacity=30, obs_shapes=SHAPES, seed=0)
    other.load(path)
    for key in buffer.obs:
        assert np.array_equal(buffer.obs[key], other.obs[key])
    assert (other.cursor, other.next_episode_id, other.total_transitions) == (
        buffer.cursor, buffer.next_episode_id, buffer.total_transitions,
    )
    a, b = buffer.sample(8, 3, 2), other.sample(8, 3, 2)
    assert np.array_equal(a["action"], b["action"])
    with pytest.raises(ValueError, match="capacity"):
        SequenceReplay(capacity=31, obs_shapes=SHAPES).load(path)
