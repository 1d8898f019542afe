"""Discrete SAC arithmetic: target entropy, temperature update, soft targets with time-out bootstrap, masks."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from macronav.models.policy import policy_config
from macronav.models.registry import build_context_branch
from macronav.rl.sac import (
    PolicyModel,
    SACConfig,
    SACLearner,
    alpha_loss,
    obs_to_tensors,
    polyak_update,
    n_step_targets,
    target_entropy,
)

pytestmark = pytest.mark.usefixtures("one_thread")

K, F = 6, 7


def make_learner(context: bool = False, freeze: bool = False, **sac) -> SACLearner:
    torch.manual_seed(0)
    branch = build_context_branch("resnet18", preset="small", context_size=32, freeze=freeze) if context else None
    pc = policy_config("small", embed_dim=16, num_layers=1, num_heads=2)
    # one-step, unscaled targets unless a test asks otherwise (the reference below is the one-step formula)
    return SACLearner(PolicyModel(pc, F, K, 32, branch), SACConfig(**{"n_step": 1, "reward_scale": 1.0, "shared_trunk": False, **sac}))


def make_batch(b: int = 3, w: int = 4, seed: int = 0, context: bool = False) -> dict:
    rng = np.random.default_rng(seed)
    node_mask = np.ones((b, w, K), bool)
    action_mask = rng.random((b, w, K)) < 0.6
    action_mask[..., 0] = False
    action_mask[..., 1] = True
    obs = {
        "nodes": rng.standard_normal((b, w, K, F)).astype(np.float32),
        "node_mask": node_mask,
        "action_mask": action_mask,
        "adjacency": np.ones((b, w, K, K), bool),
        "robot_index": np.zeros((b, w), np.int64),
        "goal": rng.uniform(-1, 1, (b, w, 6)).astype(np.float32),
    }
    if context:
        obs["context"] = rng.uniform(-1, 1, (b, w, 1, 32, 32)).astype(np.float32)
    action = np.ones((b, w - 1), np.int64)
    return {
        "obs": obs,
        "action": action,
        "reward": rng.standard_normal((b, w - 1)).astype(np.float32),
        "terminated": np.zeros((b, w - 1), bool),
        "valid": np.ones((b, w - 1), bool),
        "loss_mask": np.ones((b, w - 1), bool),
    }


def test_target_entropy_is_a_fraction_of_log_valid_actions():
    mask = torch.tensor([[1, 1, 1, 1, 0, 0], [1, 0, 0, 0, 0, 0], [1] * 6, [0] * 6], dtype=torch.bool)
    got = target_entropy(mask, 0.5)
    torch.testing.assert_close(got, torch.tensor([0.5 * math.log(4), 0.0, 0.5 * math.log(6), 0.0]))


def test_alpha_loss_gradient_and_direction():
    log_alpha = torch.tensor(math.log(0.2), requires_grad=True)
    entropy = torch.tensor([0.1, 0.4, 2.0])
    target = torch.tensor([0.5, 0.5, 0.5])
    weight = torch.tensor([1.0, 1.0, 0.0])  # the third (high-entropy) sample is masked out
    alpha_loss(log_alpha, entropy, target, weight).backward()
    # d/dlogα = mean over weighted samples of (H - H̄) = ((0.1-0.5) + (0.4-0.5)) / 2
    assert log_alpha.grad.item() == pytest.approx(-0.25)
    opt = torch.optim.SGD([log_alpha], lr=0.1)
    opt.step()  # entropy below target -> temperature goes up
    assert log_alpha.item() == pytest.approx(math.log(0.2) + 0.025)


def test_alpha_rises_when_policy_entropy_is_below_target():
    learner = make_learner(target_entropy_frac=1.0, alpha_lr=0.01)  # target = log|valid|, above any real entropy
    before = learner.log_alpha.item()
    learner.update(make_batch())
    assert learner.log_alpha.item() > before
    learner = make_learner(target_entropy_frac=0.0, alpha_lr=0.01)  # target 0, below any non-greedy entropy
    before = learner.log_alpha.item()
    learner.update(make_batch())
    assert learner.log_alpha.item() < before


def reference_target(learner: SACLearner, batch: dict) -> torch.Tensor:
    """r + γ (1 - terminated) Σ_a π(a|s') [min Q'(s', a) - α log π(a|s')], computed independently."""
    obs = obs_to_tensors(batch["obs"])
    with torch.no_grad():
        logits, _ = learner.policy(obs)
        tq = torch.minimum(learner.target1(obs, None)[0], learner.target2(obs, None)[0])
    alpha = learner.alpha
    b, w, _ = logits.shape
    out = torch.zeros(b, w - 1)
    for i in range(b):
        for t in range(w - 1):
            valid = obs["action_mask"][i, t + 1]
            p = torch.softmax(logits[i, t + 1][valid], 0)
            v = (p * (tq[i, t + 1][valid] - alpha * torch.log(p))).sum()
            done = float(batch["terminated"][i, t])
            out[i, t] = float(batch["reward"][i, t]) + learner.config.gamma * (1 - done) * v
    return out


def test_truncation_bootstraps_and_success_does_not():
    learner = make_learner()
    batch = make_batch()
    batch["terminated"][0, -1] = True  # success at the window's last transition of sample 0
    # sample 1 ends in a time-out: not terminated, so it must bootstrap from the final observation
    losses = learner.losses(batch)
    expected = reference_target(learner, batch)
    assert expected[0, -1].item() == pytest.approx(float(batch["reward"][0, -1]))
    assert expected[1, -1].item() != pytest.approx(float(batch["reward"][1, -1]))
    torch.testing.assert_close(losses["target_mean"], expected.mean(), rtol=1e-4, atol=1e-4)


def test_critic_loss_matches_reference_and_ignores_masked_steps():
    learner = make_learner()
    batch = make_batch()
    batch["loss_mask"][2, :] = False
    batch["loss_mask"][0, 0] = False
    obs = obs_to_tensors(batch["obs"])
    target = reference_target(learner, batch)
    with torch.no_grad():
        q1 = learner.critic1(obs, None)[0][:, :-1].gather(-1, torch.as_tensor(batch["action"])[..., None])[..., 0]
        q2 = learner.critic2(obs, None)[0][:, :-1].gather(-1, torch.as_tensor(batch["action"])[..., None])[..., 0]
    m = torch.as_tensor(batch["loss_mask"]).float()
    expected = (((q1 - target) ** 2 + (q2 - target) ** 2) * m).sum() / m.sum()
    torch.testing.assert_close(learner.losses(batch)["critic"], expected, rtol=1e-4, atol=1e-4)


def test_actor_loss_is_the_masked_soft_expectation():
    learner = make_learner()
    batch = make_batch(seed=5)
    obs = obs_to_tensors(batch["obs"])
    with torch.no_grad():
        logits, _ = learner.policy(obs)
        q = torch.minimum(learner.critic1(obs, None)[0], learner.critic2(obs, None)[0])
    total = 0.0
    for i in range(3):
        for t in range(3):
            valid = obs["action_mask"][i, t]
            p = torch.softmax(logits[i, t][valid], 0)
            total += float((p * (learner.alpha * torch.log(p) - q[i, t][valid])).sum())
    assert learner.losses(batch)["actor"].item() == pytest.approx(total / 9, rel=1e-4, abs=1e-4)


def test_invalid_q_values_cannot_leak_into_targets():
    """Huge Q values on invalid actions of s' must not move the target (masks in every expectation)."""
    learner = make_learner()
    batch = make_batch()
    base = learner.losses(batch)["target_mean"].item()
    # Drop the invalid nodes from the graph and give them absurd features: their own Q values explode, yet
    # they carry zero probability, so the soft value (and the target) must not move.
    poisoned = {**batch, "obs": {**batch["obs"]}}
    nodes = batch["obs"]["nodes"].copy()
    invalid = ~batch["obs"]["action_mask"]
    invalid[..., 0] = False  # the robot node is a real (non-action) node and stays as it is
    poisoned["obs"]["node_mask"] = batch["obs"]["node_mask"] & ~invalid
    nodes[invalid] = 1e3
    poisoned["obs"]["nodes"] = nodes
    clean = {**batch, "obs": {**batch["obs"], "node_mask": poisoned["obs"]["node_mask"]}}
    assert learner.losses(poisoned)["target_mean"].item() == pytest.approx(
        learner.losses(clean)["target_mean"].item(), rel=1e-5
    )
    assert math.isfinite(base)


def test_update_changes_networks_polyak_moves_targets_and_inputs_stay_untouched():
    learner = make_learner(tau=0.5)
    batch = make_batch()
    snapshot = {k: v.copy() for k, v in batch["obs"].items()}
    actor_before = [p.detach().clone() for p in learner.policy.actor.parameters()]
    critic_before = [p.detach().clone() for p in learner.critic1.parameters()]
    target_before = [p.detach().clone() for p in learner.target1.parameters()]
    stats = learner.update(batch)
    assert all(math.isfinite(v) for v in stats.values())
    assert any(not torch.equal(a, p) for a, p in zip(actor_before, learner.policy.actor.parameters()))
    for t0, t1, c1 in zip(target_before, learner.target1.parameters(), learner.critic1.parameters()):
        torch.testing.assert_close(t1, 0.5 * t0 + 0.5 * c1.detach())
    assert any(not torch.equal(a, p) for a, p in zip(critic_before, learner.critic1.parameters()))
    for key, value in snapshot.items():
        assert np.array_equal(batch["obs"][key], value)
    assert learner.updates == 1


def test_polyak_update_arithmetic():
    online, target = torch.nn.Linear(3, 2), torch.nn.Linear(3, 2)
    expected = [0.005 * o.detach() + 0.995 * t.detach() for o, t in zip(online.parameters(), target.parameters())]
    polyak_update(target, online, 0.005)
    for e, t in zip(expected, target.parameters()):
        torch.testing.assert_close(t, e)


@pytest.mark.parametrize("freeze", [False, True])
def test_encoder_fine_tuned_through_critic_or_frozen(freeze):
    learner = make_learner(context=True, freeze=freeze, encoder_lr=1e-2)
    encoder = learner.policy.branch.encoder
    before = [p.detach().clone() for p in encoder.parameters()]
    learner.update(make_batch(context=True))
    changed = any(not torch.equal(a, p) for a, p in zip(before, encoder.parameters()))
    assert changed is (not freeze)
    assert (learner.target_branch is learner.policy.branch) is freeze


def test_learner_state_round_trip():
    learner = make_learner()
    learner.update(make_batch())
    state = learner.state_dict()
    other = make_learner()
    other.load_state_dict(state)
    batch = make_batch(seed=9)
    a, b = learner.losses(batch), other.losses(batch)
    for key in ("critic", "actor", "alpha_loss"):
        torch.testing.assert_close(a[key], b[key])
    assert other.updates == 1


def test_cached_tokens_give_the_same_losses_as_contexts():
    learner = make_learner(context=True, freeze=True)
    batch = make_batch(context=True)
    ctx = batch["obs"]["context"]
    tokens = np.stack([[learner.policy.single_tokens(c) for c in row] for row in ctx])
    cached = {**batch, "obs": {**{k: v for k, v in batch["obs"].items() if k != "context"}, "context_tokens": tokens}}
    a, b = learner.losses(batch), learner.losses(cached)
    for key in ("critic", "actor", "target_mean"):
        torch.testing.assert_close(a[key], b[key], rtol=2e-3, atol=2e-3)  # float16 storage of the tokens
    fine_tuned = make_learner(context=True, freeze=False)
    with pytest.raises(ValueError, match="frozen"):
        fine_tuned.losses(cached)


# ---------------------------------------------------------------------------------------------- n-step targets


def test_n_step_target_hand_computed():
    reward = torch.tensor([[1.0, 2.0, 3.0, 4.0]])
    value = torch.tensor([[10.0, 20.0, 30.0, 40.0, 50.0]])
    valid = torch.ones(1, 4, dtype=torch.bool)
    done = torch.zeros(1, 4, dtype=torch.bool)
    got = n_step_targets(reward, done, valid, value, 0.5, 2)
    # t: r_t + 0.5 r_{t+1} + 0.25 V_{t+2}; the last transition has only one step left in the window: r_3 + 0.5 V_4
    expected = torch.tensor([[1 + 1 + 7.5, 2 + 1.5 + 10, 3 + 2 + 12.5, 4 + 25.0]])
    torch.testing.assert_close(got, expected)
    # n = 1 is the one-step SAC target
    torch.testing.assert_close(n_step_targets(reward, done, valid, value, 0.5, 1), reward + 0.5 * value[:, 1:])


def test_n_step_target_terminal_stops_and_time_out_bootstraps():
    reward = torch.tensor([[1.0, 2.0, 3.0, 0.0], [1.0, 2.0, 3.0, 0.0]])
    value = torch.tensor([[10.0, 20.0, 30.0, 40.0, 50.0]] * 2)
    # row 0: success at transition 1 (entries 2.. are outside the episode); row 1: time-out after transition 1
    # (its final observation, entry 2, is valid but no transition leaves it)
    valid = torch.tensor([[True, True, False, False], [True, True, False, False]])
    done = torch.tensor([[False, True, False, False], [False, False, False, False]])
    got = n_step_targets(reward, done, valid, value, 0.5, 3)
    assert got[0, 0].item() == pytest.approx(1 + 0.5 * 2)  # no bootstrap after the terminal
    assert got[0, 1].item() == pytest.approx(2.0)
    assert got[1, 0].item() == pytest.approx(1 + 0.5 * 2 + 0.25 * 30)  # bootstraps from the final observation
    assert got[1, 1].item() == pytest.approx(2 + 0.5 * 30)


def test_learner_uses_scaled_n_step_targets():
    learner = make_learner(n_step=3, reward_scale=0.1, gamma=0.9)
    batch = make_batch(w=6, seed=7)
    batch["terminated"][0, 2] = True
    batch["valid"][0, 3:] = False
    batch["loss_mask"] &= batch["valid"]
    obs = obs_to_tensors(batch["obs"])
    with torch.no_grad():
        logits, _ = learner.policy(obs)
        tq = torch.minimum(learner.target1(obs, None)[0], learner.target2(obs, None)[0])
    alpha = learner.alpha
    b, w, _ = logits.shape
    v = torch.zeros(b, w)
    for i in range(b):
        for t in range(w):
            ok = obs["action_mask"][i, t]
            p = torch.softmax(logits[i, t][ok], 0)
            v[i, t] = (p * (tq[i, t][ok] - alpha * torch.log(p))).sum()
    expected = torch.zeros(b, w - 1)
    for i in range(b):
        for t in range(w - 1):
            total, disc, j = 0.0, 1.0, t
            while j < w - 1 and j < t + 3 and batch["valid"][i, j]:
                total += disc * 0.1 * float(batch["reward"][i, j])
                disc *= 0.9
                if batch["terminated"][i, j]:
                    disc = 0.0
                    break
                j += 1
            expected[i, t] = total + disc * v[i, min(j if disc == 0.0 else j, w - 1)]
    m = torch.as_tensor(batch["loss_mask"]).float()
    got = learner.losses(batch)["target_mean"]
    torch.testing.assert_close(got, (expected * m).sum() / m.sum(), rtol=1e-4, atol=1e-4)


def test_shared_trunk_critic_trains_the_trunk_and_the_actor_only_its_head():
    learner = make_learner(shared_trunk=True, n_step=2, reward_scale=0.5)
    batch = make_batch(seed=11)
    out = learner.losses(batch)
    trunk = list(learner.policy.actor.trunk.parameters())
    head = learner.policy.actor.head_parameters()
    grads = torch.autograd.grad(out["actor"], trunk + head, allow_unused=True)
    assert all(g is None or torch.count_nonzero(g) == 0 for g in grads[: len(trunk)])  # detached trunk outputs
    assert any(g is not None and torch.count_nonzero(g) > 0 for g in grads[len(trunk):])
    critic_grads = torch.autograd.grad(out["critic"], trunk, allow_unused=True)
    assert any(g is not None and torch.count_nonzero(g) > 0 for g in critic_grads)
    # targets come from the target trunk and heads: equal to the online ones before any update
    obs = obs_to_tensors(batch["obs"])
    with torch.no_grad():
        torch.testing.assert_close(learner.q1(obs), learner.critic1(*learner.target_trunk(obs, None)[:2]))
    before = [p.clone() for p in learner.target_trunk.parameters()]
    learner.update(batch)
    moved = [not torch.equal(a, b) for a, b in zip(before, learner.target_trunk.parameters())]
    assert any(moved)  # Polyak-averaged toward the trained trunk


def test_rollout_worker_caches_pooled_frozen_tokens_equal_to_a_fresh_pass():
    from macronav.rl.rollout import EnvSpec, RolloutWorker
    from macronav.rl.sac import pool_tokens
    from macronav.rl.toy_env import ToyNavConfig

    torch.manual_seed(0)
    branch = build_context_branch("resnet18", preset="small", context_size=64, freeze=True)
    pc = policy_config("small", embed_dim=16, num_layers=1, num_heads=2, token_pool=2)
    model = PolicyModel(pc, 7, 22, 64, branch)
    worker = RolloutWorker(EnvSpec("toy", ToyNavConfig(context_size=64).to_dict()), model.metadata(), 0, (0, 0, 0),
                           cache_tokens=True, num_envs=2)
    worker.model.load_state_dict(model.state_dict())
    result = worker.collect(None, 40, random_actions=False)
    assert result.steps == 40 and "context" not in worker.fields
    for i, obs in enumerate(worker._obs):
        if obs is None:
            continue
        fresh = pool_tokens(model.branch(torch.as_tensor(obs["context"])[None]), 2)[0]
        assert obs["context_tokens"].shape == tuple(fresh.shape) == (1, 512)  # 2 x 2 tokens pooled to 1
        torch.testing.assert_close(torch.as_tensor(obs["context_tokens"]).float(), fresh, rtol=1e-2, atol=1e-2)


@pytest.mark.parametrize("encoder,size", [("resnet18", 64), ("vit-scratch", 128)])
def test_rollout_worker_batches_cached_tokens_and_a_restored_worker_recomputes_them_bit_for_bit(encoder, size):
    """Tokens are encoded in one zero-padded batch of num_envs rows (a ResNet's on channels-last input): each one is
    the same with any company in the batch, and a restored worker, replaying the unfinished episodes one observation
    at a time, recomputes every cached token exactly."""
    from macronav.rl.rollout import EnvSpec, RolloutWorker
    from macronav.rl.toy_env import ToyNavConfig

    torch.manual_seed(0)
    branch = build_context_branch(encoder, preset="small", context_size=size, freeze=True)
    pc = policy_config("small", embed_dim=16, num_layers=1, num_heads=2, token_pool=1)
    model = PolicyModel(pc, 7, 22, size, branch)
    spec = EnvSpec("toy", ToyNavConfig(context_size=size, max_steps=30).to_dict())
    worker = RolloutWorker(spec, model.metadata(), 0, (0, 0, 0), cache_tokens=True, num_envs=3)
    weights = model.numpy_weights()
    worker.collect(weights, 24, random_actions=False)
    convs = [m for m in worker.model.branch.encoder.modules() if isinstance(m, torch.nn.Conv2d)]
    assert worker._channels_last == (encoder == "resnet18")
    assert all(c.weight.is_contiguous(memory_format=torch.channels_last) == worker._channels_last for c in convs)
    live = [obs for obs in worker._obs if obs is not None]
    assert live and all(obs["context_tokens"].dtype == np.float16 for obs in live)
    alone = worker._with_tokens([{"context": live[0]["context"]}])[0]["context_tokens"]
    np.testing.assert_array_equal(alone, live[0]["context_tokens"])  # the same in a batch of three and alone
    with pytest.raises(ValueError, match="expected 1 to 3 observations"):
        worker._with_tokens([live[0]] * 4)
    restored = RolloutWorker(spec, model.metadata(), 0, (9, 9, 9), cache_tokens=True, num_envs=3)
    assert restored.load_state(worker.state(), weights)
    for before, after in zip(worker._episodes, restored._episodes):
        assert len(before["observations"]) == len(after["observations"]) > 0
        for a, b in zip(before["observations"], after["observations"]):
            np.testing.assert_array_equal(a["context_tokens"], b["context_tokens"])
    assert worker.collect(None, 9, False).steps == restored.collect(None, 9, False).steps == 9
    for a, b in zip(worker._obs, restored._obs):
        assert (a is None) == (b is None)
        if a is not None:
            np.testing.assert_array_equal(a["context_tokens"], b["context_tokens"])


@pytest.mark.parametrize("shared,context,trunks", [(True, False, 2), (False, False, 2), (True, True, 2),
                                                   (False, False, 1)])
def test_tail_without_autograd_gives_the_full_unroll_losses_and_gradients(shared, context, trunks):
    """The n-step tail of a window (no loss) runs without autograd: same losses, same gradients as one unroll."""
    from macronav.rl.sac import loss_extent

    learner = make_learner(context=context, shared_trunk=shared, n_step=3, critic_trunks=trunks)
    batch = make_batch(b=4, w=9, seed=5, context=context)
    batch["loss_mask"][:, 5:] = False  # the last 3 transitions only feed the 3-step targets
    batch["loss_mask"][0, :2] = False  # a row with a burn-in
    assert loss_extent(batch["loss_mask"]) == 5
    assert loss_extent(np.zeros((2, 4), bool)) is None
    params = [p for p in learner.policy.parameters() if p.requires_grad]
    params += list(learner.critic1.parameters()) + list(learner.critic2.parameters())

    def losses_and_grads(split: bool):
        original = learner.online_outputs
        if not split:
            learner.online_outputs = lambda obs, grad_steps=None: original(obs, None)
        try:
            out = learner.losses(batch)
        finally:
            learner.online_outputs = original
        total = out["critic"] + out["actor"] + out["alpha_loss"]
        grads = torch.autograd.grad(total, params, allow_unused=True)
        return out, grads

    full, full_grads = losses_and_grads(False)
    split, split_grads = losses_and_grads(True)
    for key in ("critic", "actor", "alpha_loss", "entropy", "q_mean", "target_mean"):
        torch.testing.assert_close(split[key], full[key], rtol=1e-5, atol=1e-6)
    assert any(g is not None and torch.count_nonzero(g) > 0 for g in full_grads)
    for a, b in zip(split_grads, full_grads):
        if a is None or b is None:
            assert (a is None or torch.count_nonzero(a) == 0) and (b is None or torch.count_nonzero(b) == 0)
        else:
            torch.testing.assert_close(a, b, rtol=1e-4, atol=1e-6)


@pytest.mark.parametrize("algo", ["sac", "td3"])
@pytest.mark.parametrize("shared", [True, False])
def test_the_classical_prior_weight_is_trained_with_the_actor(algo, shared):
    from macronav.envs.config import NODE_FEATURE_SETS
    from macronav.rl.td3 import TD3Config, TD3Learner

    f_ext = len(NODE_FEATURE_SETS["extended"])
    torch.manual_seed(0)
    pc = policy_config("small", embed_dim=16, num_layers=1, num_heads=2, prior_weight=5.0)
    config = SACConfig(n_step=1, reward_scale=1.0, shared_trunk=shared)
    model = PolicyModel(pc, f_ext, K, 32, None)
    learner = TD3Learner(model, config, TD3Config(policy_delay=1)) if algo == "td3" else SACLearner(model, config)
    weight = learner.policy.actor.log_prior_weight
    assert any(p is weight for p in learner.actor_params)
    rng = np.random.default_rng(3)
    batch = make_batch(seed=3)
    batch["obs"]["nodes"] = rng.uniform(-0.5, 0.5, (3, 4, K, f_ext)).astype(np.float32)
    before = float(weight.detach())
    assert before == pytest.approx(np.log(5.0))
    for _ in range(3):
        learner.update(batch)
    assert float(weight.detach()) != before


@pytest.mark.parametrize("algo", ["sac", "td3"])
def test_actor_starts_trains_the_critic_alone_first(algo):
    from macronav.rl.td3 import TD3Config, TD3Learner

    torch.manual_seed(0)
    pc = policy_config("small", embed_dim=16, num_layers=1, num_heads=2)
    config = SACConfig(n_step=1, reward_scale=1.0, shared_trunk=False, actor_starts=3)
    model = PolicyModel(pc, F, K, 32, None)
    learner = TD3Learner(model, config, TD3Config(policy_delay=1)) if algo == "td3" else SACLearner(model, config)
    batch = make_batch(seed=5)
    actor = [p.detach().clone() for p in learner.actor_params]
    critic = [p.detach().clone() for p in learner.critic1.parameters()]
    target = [p.detach().clone() for p in learner.target1.parameters()]
    alpha = learner.alpha
    for _ in range(3):
        stats = learner.update(batch)
        assert stats["actor_step"] == 0.0
    assert all(torch.equal(a, b) for a, b in zip(actor, learner.actor_params))
    assert learner.alpha == alpha
    assert not all(torch.equal(a, b) for a, b in zip(critic, learner.critic1.parameters()))
    assert not all(torch.equal(a, b) for a, b in zip(target, learner.target1.parameters()))  # targets follow
    assert learner.update(batch)["actor_step"] == 1.0
    assert not all(torch.equal(a, b) for a, b in zip(actor, learner.actor_params))
    with pytest.raises(ValueError, match="actor_starts"):
        SACConfig(actor_starts=-1)


def test_prior_kl_adds_the_kl_to_the_fixed_prior_to_the_actor_loss():
    from macronav.envs.config import NODE_FEATURE_SETS
    from macronav.models.policy import masked_log_softmax

    f_ext = len(NODE_FEATURE_SETS["extended"])
    batch = make_batch(seed=11)
    batch["obs"]["nodes"] = np.random.default_rng(11).uniform(-0.5, 0.5, (3, 4, K, f_ext)).astype(np.float32)
    pc = policy_config("small", embed_dim=16, num_layers=1, num_heads=2, prior_weight=4.0, prior_kind="optimistic",
                       prior_step_scale=8.0)

    def learner_with(kl: float) -> SACLearner:
        torch.manual_seed(0)
        return SACLearner(PolicyModel(pc, f_ext, K, 32, None), SACConfig(n_step=1, reward_scale=1.0, prior_kl=kl))

    plain, regularised = learner_with(0.0).losses(batch), learner_with(0.7).losses(batch)
    assert "prior_kl" not in plain
    learner = learner_with(0.7)
    obs = obs_to_tensors(batch["obs"])
    mask = obs["action_mask"][:, :-1]
    with torch.no_grad():
        logits, _ = learner.policy(obs)
    log_pi = masked_log_softmax(logits[:, :-1], mask)
    log_prior = masked_log_softmax(4.0 * learner.policy.actor.prior_score(obs["nodes"][:, :-1]), mask)
    kl = torch.where(mask, log_pi.exp() * (log_pi - log_prior), torch.zeros(())).sum(-1)  # by hand, valid nodes
    torch.testing.assert_close(regularised["prior_kl"], kl.mean(), rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(regularised["actor"], plain["actor"] + 0.7 * kl.mean(), rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(regularised["critic"], plain["critic"])
    # KL(π0 || π0) = 0, and the gradient never reaches invalid nodes' logits
    probs, log_probs = log_prior.exp(), log_prior.masked_fill(~mask, 0.0)
    zero = learner.prior_kl_divergence(obs["nodes"][:, :-1], mask, probs, log_probs)
    torch.testing.assert_close(zero, torch.zeros_like(zero), rtol=0, atol=1e-6)
    raw = logits[:, :-1].clone().requires_grad_(True)
    p = masked_log_softmax(raw, mask)
    learner.prior_kl_divergence(obs["nodes"][:, :-1], mask, p.exp(), p.masked_fill(~mask, 0.0)).sum().backward()
    assert torch.count_nonzero(raw.grad[~mask]) == 0 and torch.count_nonzero(raw.grad[mask]) > 0
    # a few updates on a strong KL pull the actor toward the prior
    strong = learner_with(50.0)
    first = float(strong.losses(batch)["prior_kl"])
    for _ in range(20):
        strong.update(batch)
    assert float(strong.losses(batch)["prior_kl"]) < first
    with pytest.raises(ValueError, match="prior_kl"):
        SACConfig(prior_kl=-0.1)


def test_oracle_imitation_is_cross_entropy_to_the_prior_on_the_ground_truth():
    from macronav.envs.config import NODE_FEATURE_SETS, PRIVILEGED_FEATURES
    from macronav.models.policy import masked_log_softmax

    f_ext = len(NODE_FEATURE_SETS["extended"])
    progress = NODE_FEATURE_SETS["extended"].index("belief_progress")
    batch = make_batch(seed=12)
    rng = np.random.default_rng(12)
    batch["obs"]["nodes"] = rng.uniform(-0.5, 0.5, (3, 4, K, f_ext)).astype(np.float32)
    batch["obs"]["privileged"] = rng.uniform(-0.5, 0.5, (3, 4, K, 2)).astype(np.float32)
    batch["obs"]["action_mask"][0, 1] = False  # a padding step: no valid node
    batch["loss_mask"][0, 1] = False
    pc = policy_config("small", embed_dim=16, num_layers=1, num_heads=2, prior_weight=4.0, prior_kind="optimistic",
                       prior_step_scale=8.0)

    def learner_with(eta: float, actor_lr: float = 3e-4) -> SACLearner:
        torch.manual_seed(0)
        return SACLearner(PolicyModel(pc, f_ext, K, 32, None),
                          SACConfig(n_step=1, reward_scale=1.0, oracle_imitation=eta, actor_lr=actor_lr,
                                    shared_trunk=False, critic_trunks=1))

    plain, taught = learner_with(0.0).losses(batch), learner_with(0.3).losses(batch)
    assert "oracle_ce" not in plain and SACConfig(oracle_imitation=0.3, shared_trunk=False).needs_privileged
    learner = learner_with(0.3)
    obs = obs_to_tensors(batch["obs"])
    actor = learner.policy.actor
    # the teacher's logits: the prior's formula with true_progress in belief_progress's column
    truth = obs["nodes"].clone()
    truth[..., progress] = obs["privileged"][..., PRIVILEGED_FEATURES.index("true_progress")]
    torch.testing.assert_close(actor.oracle_logits(obs["nodes"], obs["privileged"]), 4.0 * actor.prior_score(truth))
    assert not torch.equal(actor.oracle_logits(obs["nodes"], obs["privileged"]), actor.initial_prior_logits(obs["nodes"]))
    # -log π(a*) by hand, a* the best valid node by the oracle's score, averaged over the steps with a loss
    mask = obs["action_mask"][:, :-1]
    with torch.no_grad():
        logits, _ = learner.policy(obs)
    log_pi = masked_log_softmax(logits[:, :-1], mask)
    score = actor.prior_score(truth[:, :-1])
    ce = torch.zeros(mask.shape[:2])
    agree = torch.zeros(mask.shape[:2])
    for b, t in np.ndindex(*mask.shape[:2]):
        valid = torch.nonzero(mask[b, t]).flatten()
        if len(valid):
            best = valid[score[b, t, valid].argmax()]
            ce[b, t] = -log_pi[b, t, best]
            agree[b, t] = float(valid[log_pi[b, t, valid].argmax()] == best)
    weight = torch.as_tensor(batch["loss_mask"]).float()
    assert ce[0, 1] == 0  # the padding step contributes nothing (and no NaN)
    expected = (ce * weight).sum() / weight.sum()
    torch.testing.assert_close(taught["oracle_ce"], expected, rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(taught["actor"], plain["actor"] + 0.3 * expected, rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(taught["critic"], plain["critic"])
    torch.testing.assert_close(taught["oracle_agreement"], (agree * weight).sum() / weight.sum())
    # a strong teacher pulls the actor's choices onto the oracle's
    strong = learner_with(50.0, actor_lr=3e-3)
    first = strong.losses(batch)
    for _ in range(100):
        strong.update(batch)
    last = strong.losses(batch)
    assert float(last["oracle_ce"]) < float(first["oracle_ce"])
    assert float(last["oracle_agreement"]) > float(first["oracle_agreement"]) and float(last["oracle_agreement"]) > 0.9
    del batch["obs"]["privileged"]
    with pytest.raises(ValueError, match="privileged"):
        strong.losses(batch)
    with pytest.raises(ValueError, match="oracle_imitation"):
        SACConfig(oracle_imitation=-1.0, shared_trunk=False)
    with pytest.raises(ValueError, match="oracle_imitation needs shared_trunk off"):
        SACConfig(oracle_imitation=1.0)


def test_privileged_critic_reads_the_ground_truth_and_the_actor_never_does():
    batch = make_batch(seed=5)
    batch["obs"]["privileged"] = np.random.default_rng(5).uniform(-1, 1, (3, 4, K, 2)).astype(np.float32)
    learner = make_learner(privileged_critic=True)
    assert learner.critic1.trunk.node_embed.in_features == F + 2 == learner.target1.trunk.node_embed.in_features
    assert learner.policy.actor.trunk.node_embed.in_features == F
    obs = obs_to_tensors(batch["obs"])
    q1, q2, logits = learner.online_outputs(obs)
    # Q is the critic on (nodes | privileged); the actor's logits ignore the privileged columns
    joined = {**obs, "nodes": torch.cat([obs["nodes"], obs["privileged"]], dim=-1)}
    torch.testing.assert_close(q1, learner.critic1(joined, None)[0])
    torch.testing.assert_close(learner.q1(obs), q1)
    other = {**obs, "privileged": obs["privileged"].flip(-2)}
    q1_other, _, logits_other = learner.online_outputs(other)
    assert not torch.allclose(q1_other, q1)
    torch.testing.assert_close(logits_other, logits)
    with torch.no_grad():
        torch.testing.assert_close(learner.policy(obs)[0], logits)
    tq1, _, _ = learner.target_outputs(other)
    assert not torch.allclose(tq1, learner.target_outputs(obs)[0])
    stats = learner.update(batch)
    assert math.isfinite(stats["critic"]) and math.isfinite(stats["actor"])
    del batch["obs"]["privileged"]
    with pytest.raises(ValueError, match="privileged"):
        learner.losses(batch)
    with pytest.raises(ValueError, match="shared_trunk"):
        SACConfig(privileged_critic=True, shared_trunk=True)


def test_one_critic_trunk_carries_both_q_heads_and_round_trips():
    from macronav.models.policy import QHead

    batch = make_batch(seed=6)
    batch["obs"]["privileged"] = np.random.default_rng(6).uniform(-1, 1, (3, 4, K, 2)).astype(np.float32)
    learner = make_learner(privileged_critic=True, critic_trunks=1)
    assert isinstance(learner.critic2, QHead) and isinstance(learner.target2, QHead)
    obs = obs_to_tensors(batch["obs"])
    q1, q2, _ = learner.online_outputs(obs)
    joined = {**obs, "nodes": torch.cat([obs["nodes"], obs["privileged"]], dim=-1)}
    h2, z_n, _ = learner.critic1.trunk(joined, None)
    torch.testing.assert_close(q1, learner.critic1.head(h2, z_n))
    torch.testing.assert_close(q2, learner.critic2(h2, z_n))
    assert not torch.allclose(q1, q2)  # two heads, two estimates
    tq1, tq2, _ = learner.target_outputs(obs)
    torch.testing.assert_close(tq1, q1.detach())  # the targets start as copies
    torch.testing.assert_close(tq2, q2.detach())
    learner.update(batch)
    other = make_learner(privileged_critic=True, critic_trunks=1)
    other.load_state_dict(learner.state_dict())
    a, b = learner.losses(batch), other.losses(batch)
    for key in ("critic", "actor", "alpha_loss"):
        torch.testing.assert_close(a[key], b[key])
    with pytest.raises(ValueError, match="critic_trunks"):
        SACConfig(critic_trunks=3)
