"""TD3 on the simplex of candidates: clipped double-Q targets and the actor loss against hand-computed references,
target policy smoothing, delayed actor and target updates, masks, exact resume, and a tiny run that learns."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from macronav.models.policy import masked_probs_and_log_probs, policy_config
from macronav.rl.agent import load_policy
from macronav.rl.rollout import EnvSpec, RolloutWorker
from macronav.rl.sac import PolicyModel, SACConfig, obs_to_tensors
from macronav.rl.td3 import TD3Config, TD3Learner, smoothed_action, snap
from macronav.rl.toy_env import ToyNavConfig, ToyNavEnv, random_success_rate
from macronav.rl.trainer import TrainConfig, Trainer, greedy_validation

pytestmark = pytest.mark.usefixtures("one_thread")

K, F = 6, 7
TINY = {"embed_dim": 16, "num_layers": 1, "num_heads": 2}


def make_learner(shared: bool = False, sac: dict | None = None, **td3) -> TD3Learner:
    torch.manual_seed(0)
    pc = policy_config("small", **TINY)
    config = SACConfig(**{"n_step": 1, "reward_scale": 1.0, "shared_trunk": shared, **(sac or {})})
    return TD3Learner(PolicyModel(pc, F, K, 32, None), config, TD3Config(**td3))


def make_batch(b: int = 3, w: int = 4, seed: int = 0) -> dict:
    rng = np.random.default_rng(seed)
    action_mask = rng.random((b, w, K)) < 0.6
    action_mask[..., 0] = False
    action_mask[..., 1] = True
    obs = {
        "nodes": rng.standard_normal((b, w, K, F)).astype(np.float32),
        "node_mask": np.ones((b, w, K), bool),
        "action_mask": action_mask,
        "adjacency": np.ones((b, w, K, K), bool),
        "robot_index": np.zeros((b, w), np.int64),
        "goal": rng.uniform(-1, 1, (b, w, 6)).astype(np.float32),
    }
    terminated = np.zeros((b, w - 1), bool)
    terminated[0, -1] = True
    return {"obs": obs, "action": np.ones((b, w - 1), np.int64), "reward": rng.standard_normal((b, w - 1)).astype(np.float32),
            "terminated": terminated, "valid": np.ones((b, w - 1), bool), "loss_mask": np.ones((b, w - 1), bool)}


def test_snap_and_smoothing_stay_on_valid_near_ties():
    mu = torch.tensor([[0.5, 0.4, 0.1, 0.0]])
    mask = torch.tensor([[True, True, True, False]])
    assert snap(torch.tensor([[0.1, 0.2, 0.3, 5.0]]), mask).item() == 2  # the invalid node is never the nearest
    gen = torch.Generator().manual_seed(0)
    wide = smoothed_action(mu.expand(4000, 4), mask.expand(4000, 4), 1.0, 0.06, gen)
    assert set(wide.tolist()) == {0, 1}  # within 2c = 0.12 of the top coordinate: 0.4 yes, 0.1 never
    narrow = smoothed_action(mu.expand(4000, 4), mask.expand(4000, 4), 1.0, 0.04, gen)
    assert set(narrow.tolist()) == {0}
    assert smoothed_action(mu, mask, 0.0, 0.5).item() == 0  # no noise: the target actor's own choice


def test_critic_target_is_clipped_double_q_at_the_target_actor_action_and_actor_loss_is_q1_of_mu():
    learner = make_learner(target_noise=0.0)
    batch = make_batch()
    obs = obs_to_tensors(batch["obs"])
    with torch.no_grad():  # perturb the target actor and critics so they differ from the online ones
        for net in (learner.target_actor, learner.target1):
            for p in net.parameters():
                p.add_(0.2 * torch.randn_like(p))
    out = learner.losses(batch)
    with torch.no_grad():
        tlogits, _ = learner.target_actor(obs, None)
        tq = torch.minimum(learner.target1(obs, None)[0], learner.target2(obs, None)[0])
        logits, _ = learner.policy(obs)
        q1 = learner.critic1(obs, None)[0]
        q2 = learner.critic2(obs, None)[0]
    b, w, _ = tlogits.shape
    target, critic, actor = torch.zeros(b, w - 1), 0.0, 0.0
    for i in range(b):
        for t in range(w - 1):
            ok = obs["action_mask"][i, t + 1]
            nxt = int(torch.nonzero(ok)[torch.argmax(tlogits[i, t + 1][ok]), 0])
            done = float(batch["terminated"][i, t])
            target[i, t] = float(batch["reward"][i, t]) + learner.config.gamma * (1 - done) * tq[i, t + 1, nxt]
            a = int(batch["action"][i, t])
            critic += float((q1[i, t, a] - target[i, t]) ** 2 + (q2[i, t, a] - target[i, t]) ** 2)
            cur = obs["action_mask"][i, t]
            actor -= float((torch.softmax(logits[i, t][cur], 0) * q1[i, t][cur]).sum())
    n = b * (w - 1)
    assert target[0, -1].item() == pytest.approx(float(batch["reward"][0, -1]))  # success: no bootstrap
    assert out["target_mean"].item() == pytest.approx(target.mean().item(), rel=1e-4, abs=1e-5)
    assert out["critic"].item() == pytest.approx(critic / n, rel=1e-4, abs=1e-5)
    assert out["actor"].item() == pytest.approx(actor / n, rel=1e-4, abs=1e-5)


@pytest.mark.parametrize("shared", [True, False])
def test_delayed_actor_and_target_updates(shared):
    learner = make_learner(shared=shared, sac={"tau": 0.5}, policy_delay=2)
    batch = make_batch(seed=3)
    head = learner.policy.actor.head_parameters()
    snapshot = lambda params: [p.detach().clone() for p in params]  # noqa: E731
    changed = lambda before, params: any(not torch.equal(a, p) for a, p in zip(before, params))  # noqa: E731
    actor0, critic0 = snapshot(head), snapshot(learner.critic1.parameters())
    target_actor0, target0 = snapshot(learner.target_actor.parameters()), snapshot(learner.target1.parameters())
    stats = learner.update(batch)
    assert stats["actor_step"] == 0.0 and np.isnan(stats["grad_norm_actor"])
    assert changed(critic0, learner.critic1.parameters()) and not changed(actor0, head)
    assert not changed(target0, learner.target1.parameters())
    assert not changed(target_actor0, learner.target_actor.parameters())
    assert learner.update(batch)["actor_step"] == 1.0
    assert changed(actor0, head)
    for t0, t1, c1 in zip(target0, learner.target1.parameters(), learner.critic1.parameters()):
        torch.testing.assert_close(t1, 0.5 * t0 + 0.5 * c1.detach())
    for t0, t1, a1 in zip(target_actor0, learner.target_actor.parameters(), learner.policy.actor.parameters()):
        torch.testing.assert_close(t1, 0.5 * t0 + 0.5 * a1.detach())
    if shared:
        assert learner.target_trunk is learner.target_actor.trunk


def test_no_probability_or_gradient_on_invalid_nodes():
    learner = make_learner(shared=True)
    batch = make_batch(seed=4)
    captured = {}
    pointer = learner.policy.actor.pointer

    def keep(h2, z_n, nodes):
        logits = pointer(h2, z_n, nodes)
        if logits.requires_grad:  # the online actor's entries with a loss (the tail and the target run without)
            logits.retain_grad()
            captured.setdefault("logits", logits)
        return logits

    learner.policy.actor.pointer = keep
    learner.losses(batch)["actor"].backward()
    grad = captured["logits"].grad
    mask = torch.as_tensor(batch["obs"]["action_mask"])[:, : grad.shape[1]]
    assert torch.count_nonzero(grad[~mask]) == 0 and torch.count_nonzero(grad[mask]) > 0
    mu, _ = masked_probs_and_log_probs(captured["logits"].detach(), mask)
    assert torch.all(mu[~mask] == 0)
    # exploration with huge noise still picks valid candidates only
    spec = EnvSpec("toy", ToyNavConfig(num_candidates=4, max_steps=6, context_size=16).to_dict())
    model = PolicyModel(policy_config("small", **TINY), F, 6, 16, None)
    worker = RolloutWorker(spec, model.metadata(), 0, (0, 0, 0), num_envs=2)
    result = worker.collect(model.numpy_weights(), 40, False, action_noise=10.0)
    for ep in result.episodes:
        assert np.all(ep.observations["action_mask"][np.arange(ep.length), ep.actions] == 1)


def test_prior_kl_holds_the_simplex_action_near_the_prior():
    """``prior_kl`` λ adds λ · KL(μ || π₀) to TD3's actor loss (μ the simplex action, π₀ the fixed prior), by hand on
    a batch; the critic loss is unchanged, no gradient reaches invalid nodes, a strong λ pulls μ to π₀, and the
    actor's optimum over the simplex, μ ∝ π₀ exp(Q1 / λ), is a stationary point of the loss."""
    from macronav.envs.config import NODE_FEATURE_SETS
    from macronav.models.policy import masked_log_softmax

    f_ext = len(NODE_FEATURE_SETS["extended"])
    pc = policy_config("small", **TINY, prior_weight=4.0, prior_kind="optimistic", prior_step_scale=8.0)

    def learner_with(kl: float) -> TD3Learner:
        torch.manual_seed(0)
        config = SACConfig(n_step=1, reward_scale=1.0, shared_trunk=True, prior_kl=kl, actor_lr=0.05)
        return TD3Learner(PolicyModel(pc, f_ext, K, 32, None), config, TD3Config(target_noise=0.0))

    rng = np.random.default_rng(6)
    batch = make_batch(seed=6)
    batch["obs"]["nodes"] = rng.uniform(-0.5, 0.5, batch["obs"]["nodes"].shape[:-1] + (f_ext,)).astype(np.float32)
    batch["loss_mask"][1, :2] = False  # steps without a loss carry no KL either
    plain_learner, learner = learner_with(0.0), learner_with(0.7)
    plain, regularised = plain_learner.losses(batch), learner.losses(batch)
    assert "prior_kl" not in plain
    obs = obs_to_tensors(batch["obs"])
    with torch.no_grad():
        logits, _ = learner.policy(obs)
    mask = obs["action_mask"][:, :-1]
    log_mu = masked_log_softmax(logits[:, :-1], mask)
    log_prior = masked_log_softmax(4.0 * learner.policy.actor.prior_score(obs["nodes"][:, :-1]), mask)
    per_step = torch.where(mask, log_mu.exp() * (log_mu - log_prior), torch.zeros(())).sum(-1)  # by hand
    kl = per_step[torch.as_tensor(batch["loss_mask"])].mean()
    torch.testing.assert_close(regularised["prior_kl"], kl, rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(regularised["actor"], plain["actor"] + 0.7 * kl, rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(regularised["critic"], plain["critic"])

    captured = {}
    pointer = learner.policy.actor.pointer

    def keep(h2, z_n, nodes):
        out = pointer(h2, z_n, nodes)
        if out.requires_grad:
            out.retain_grad()
            captured.setdefault("logits", out)
        return out

    learner.policy.actor.pointer = keep
    learner.losses(batch)["prior_kl"].backward()
    grad = captured["logits"].grad[:, : mask.shape[1]]
    assert torch.count_nonzero(grad[~mask]) == 0 and torch.count_nonzero(grad[mask]) > 0

    # the closed-form optimum: with logits log π₀ + Q / λ, the gradient of -Σ μ Q + λ KL(μ || π₀) vanishes
    q = torch.randn(mask.shape)
    at_optimum = (log_prior + q / 0.7).masked_fill(~mask, -1e9).requires_grad_(True)
    mu, log_mu_opt = masked_probs_and_log_probs(at_optimum, mask)
    loss = (-(mu * q).sum(-1) + 0.7 * (mu * (log_mu_opt - log_prior.masked_fill(~mask, 0.0))).sum(-1)).sum()
    (g,) = torch.autograd.grad(loss, at_optimum)
    assert g[mask].abs().max() < 1e-5

    strong = learner_with(50.0)
    first = float(strong.losses(batch)["prior_kl"].detach())
    for _ in range(30):
        strong.update(batch)
    assert float(strong.losses(batch)["prior_kl"].detach()) < 0.5 * first


def td3_config(**changes) -> TrainConfig:
    toy = ToyNavConfig(num_candidates=6, max_steps=12, context_size=16)
    val = ToyNavConfig(num_candidates=6, max_steps=12, context_size=16, episode_seeds=[7, 8, 9])
    base = dict(algo="td3", env=EnvSpec("toy", toy.to_dict()), val_env=EnvSpec("toy", val.to_dict()), val_episodes=3,
                total_steps=96, backend="inline", workers=0, envs_per_worker=2, steps_per_round=16, learning_starts=32,
                updates_per_step=0.1, replay_capacity=400, eval_every=32, checkpoint_every=32, policy_overrides=TINY,
                sac=SACConfig(batch_size=4, seq_len=3, burn_in=2))
    base.update(changes)
    return TrainConfig(**base)


def test_resume_gives_the_uninterrupted_run(tmp_path):
    whole = Trainer(td3_config(), tmp_path / "whole", progress=False)
    whole.run()
    Trainer(td3_config(total_steps=64), tmp_path / "split", progress=False).run()
    resumed = Trainer(td3_config(), tmp_path / "split", resume=True, progress=False)
    resumed.run()
    assert resumed.learner.updates == whole.learner.updates == int(0.1 * (96 - 16 - 32))
    a = torch.load(tmp_path / "whole" / "last.pt", weights_only=True)["learner"]
    b = torch.load(tmp_path / "split" / "last.pt", weights_only=True)["learner"]
    for part in ("policy", "critic1", "target1", "target_actor"):
        assert all(torch.equal(a[part][k], b[part][k]) for k in a[part]), part
    assert torch.equal(a["gen"], b["gen"])
    policy = load_policy(tmp_path / "split" / "final.pt")  # what `macronav eval --policy checkpoint:PATH` reads
    env = ToyNavEnv(ToyNavConfig.from_dict(policy.env_config))
    obs, _ = env.reset(seed=5)
    policy.reset(env)
    assert obs["action_mask"][policy.act(obs, env)] == 1


def test_local_worker_processes_resume_exactly_too(tmp_path):
    whole = Trainer(td3_config(backend="local", workers=1), tmp_path / "whole", progress=False)
    whole.run()
    Trainer(td3_config(backend="local", workers=1, total_steps=64), tmp_path / "split", progress=False).run()
    resumed = Trainer(td3_config(backend="local", workers=1), tmp_path / "split", resume=True, progress=False)
    assert len(resumed._worker_states) == 1
    resumed.run()
    a, b = whole.learner.state_dict()["policy"], resumed.learner.state_dict()["policy"]
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_a_tiny_run_learns_above_the_random_policy(tmp_path):
    val = ToyNavConfig(num_candidates=6, max_steps=12, context_size=16, episode_seeds=list(range(100, 140)))
    config = td3_config(val_env=EnvSpec("toy", val.to_dict()), val_episodes=40, total_steps=1024, envs_per_worker=4,
                        steps_per_round=32, learning_starts=128, updates_per_step=0.25, replay_capacity=5000,
                        eval_every=10**9, checkpoint_every=10**9, save_replay=False,
                        sac=SACConfig(batch_size=16, seq_len=4, burn_in=1, actor_lr=1e-3, critic_lr=1e-3, tau=0.05,
                                      n_step=3))
    trainer = Trainer(config, tmp_path / "learn", progress=False)
    trainer.run()
    learnt = greedy_validation(trainer.learner.policy, config.val_env, 40)
    baseline = random_success_rate(val, 40)
    assert learnt["sr"] > baseline + 0.2, (learnt, baseline)


def test_resume_with_cached_frozen_tokens_and_the_command_line(tmp_path, capsys):
    """Restored workers recompute the cached tokens of their replayed observations with the learner's (frozen,
    randomly initialised) encoder, so the resumed run still equals the uninterrupted one."""
    toy = ToyNavConfig(num_candidates=6, max_steps=10, context_size=32)  # episodes in progress at the checkpoint
    val = ToyNavConfig(num_candidates=6, max_steps=10, context_size=32, episode_seeds=[7])
    frozen = dict(env=EnvSpec("toy", toy.to_dict()), val_env=EnvSpec("toy", val.to_dict()), val_episodes=1,
                  encoder="resnet18", freeze_encoder=True, cache_tokens=True)
    whole = Trainer(td3_config(total_steps=80, **frozen), tmp_path / "whole", progress=False)
    whole.run()
    Trainer(td3_config(total_steps=48, **frozen), tmp_path / "split", progress=False).run()
    resumed = Trainer(td3_config(total_steps=80, **frozen), tmp_path / "split", resume=True, progress=False)
    assert any(seed >= 0 for w in resumed._worker_states for seed in w["seeds"])
    resumed.run()
    a, b = whole.learner.state_dict()["policy"], resumed.learner.state_dict()["policy"]
    assert resumed.learner.updates == whole.learner.updates > 0
    assert all(torch.equal(a[k], b[k]) for k in a)

    from macronav.cli import main

    out = tmp_path / "cli"
    assert main(["train", "--algo", "td3", "--maps", "toy", "--out", str(out), "--steps", "64", "--workers", "0",
                 "--learning-starts", "32", "--batch-size", "4", "--seq-len", "3", "--burn-in", "1",
                 "--policy-delay", "3", "--eval-every", "32", "--val-count", "2", "--steps-per-round", "16",
                 "--no-progress"]) == 0
    assert '"env_steps": 64' in capsys.readouterr().out
    stored = torch.load(out / "last.pt", weights_only=True)["train_config"]
    assert stored["algo"] == "td3" and stored["td3"]["policy_delay"] == 3
    assert load_policy(out / "best.pt").model.max_nodes == ToyNavConfig().max_nodes


def test_a_privileged_critic_changes_the_critic_target_and_never_the_actor():
    batch = make_batch(seed=4)
    batch["obs"]["privileged"] = np.random.default_rng(4).uniform(-1, 1, (3, 4, K, 2)).astype(np.float32)
    learner = make_learner(sac={"privileged_critic": True})
    assert learner.critic1.trunk.node_embed.in_features == F + 2
    base = learner.losses(batch)
    other = {**batch, "obs": {**batch["obs"], "privileged": batch["obs"]["privileged"][..., ::-1, :].copy()}}
    moved = learner.losses(other)
    assert not torch.allclose(base["critic"], moved["critic"])
    obs = obs_to_tensors(batch["obs"])
    with torch.no_grad():
        logits = learner.policy(obs)[0]
        torch.testing.assert_close(learner.policy(obs_to_tensors(other["obs"]))[0], logits)
    assert np.isfinite(learner.update(batch)["critic"])
