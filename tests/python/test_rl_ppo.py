"""Recurrent PPO: GAE and the clipped objective on hand-computed numbers, the full loss against a step-by-step
reference, masks, segments and their stored LSTM states, exact resume, checkpoints, and a tiny run that learns."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from macronav.models.policy import policy_config
from macronav.rl.agent import load_policy
from macronav.rl.ppo import PPOConfig, PPOLearner, clipped_policy_loss, gae_advantages, pad_segments
from macronav.rl.rollout import EnvSpec, RolloutWorker
from macronav.rl.sac import PolicyModel, SACConfig
from macronav.rl.toy_env import ToyNavConfig, ToyNavEnv, random_success_rate
from macronav.rl.trainer import TrainConfig, Trainer, greedy_validation

pytestmark = pytest.mark.usefixtures("one_thread")

TINY = {"embed_dim": 16, "num_layers": 1, "num_heads": 2}
TOY = ToyNavConfig(num_candidates=6, max_steps=12, context_size=16)


def test_gae_hand_computed():
    gamma, lam = 0.5, 0.5
    reward = torch.tensor([[1.0, 2.0, 3.0], [1.0, 2.0, 0.0], [1.0, 2.0, 0.0]])
    value = torch.tensor([[0.5, 1.0, 1.5, 2.0], [0.5, 1.0, 9.0, 7.0], [0.5, 1.0, 9.0, 7.0]])
    valid = torch.tensor([[True, True, True], [True, True, False], [True, True, False]])
    # row 1 ends in a success after two steps (no bootstrap from its final observation, value 9); row 2 in a
    # time-out or the round's end (bootstraps from it); entry 3 of rows 1-2 is padding
    terminated = torch.tensor([[False, False, False], [False, True, False], [False, False, False]])
    got = gae_advantages(reward, value, terminated, valid, gamma, lam)
    # row 0: δ = (1 + .5 - .5, 2 + .75 - 1, 3 + 1 - 1.5) = (1, 1.75, 2.5); A_t = δ_t + .25 A_{t+1}
    # row 1: δ_1 = 2 - 1 = 1, δ_0 = 1 + .5 - .5 = 1; row 2: δ_1 = 2 + 4.5 - 1 = 5.5
    expected = torch.tensor([[1 + 0.25 * (1.75 + 0.25 * 2.5), 1.75 + 0.25 * 2.5, 2.5],
                             [1 + 0.25 * 1.0, 1.0, 0.0],
                             [1 + 0.25 * 5.5, 5.5, 0.0]])
    torch.testing.assert_close(got, expected)
    # λ = 1, γ = 1: the advantage is the return minus the value
    full = gae_advantages(reward[:1], value[:1], terminated[:1], valid[:1], 1.0, 1.0)
    torch.testing.assert_close(full, torch.tensor([[6 + 2.0 - 0.5, 5 + 2.0 - 1.0, 3 + 2.0 - 1.5]]))


def test_clipped_policy_loss_hand_computed():
    ratio = torch.tensor([1.5, 0.5, 1.1, 1.5, 3.0])
    old = torch.tensor([-1.0, -2.0, -0.5, -1.2, -0.3])
    new = (old + ratio.log()).requires_grad_(True)
    adv = torch.tensor([1.0, 1.0, -2.0, -1.0, 100.0])
    weight = torch.tensor([1.0, 1.0, 1.0, 1.0, 0.0])  # the last step is padding
    loss, kl, clipped = clipped_policy_loss(new, old, adv, weight, 0.2)
    # min(ρA, clip(ρ)A): 1.2 (clipped), 0.5, -2.2, -1.5 -> mean -0.5
    assert loss.item() == pytest.approx(0.5, abs=1e-6)
    assert clipped.item() == pytest.approx(0.75)
    r = ratio[:4]
    assert kl.item() == pytest.approx(float(((r - 1) - r.log()).mean()), abs=1e-6)
    loss.backward()
    # d/dlog π: 0 where the clipped term is the minimum, -ρA/4 where the unclipped one is; nothing on padding
    assert new.grad[0].item() == 0.0 and new.grad[4].item() == 0.0
    assert new.grad[1].item() == pytest.approx(-0.5 / 4)
    assert new.grad[3].item() == pytest.approx(1.5 / 4)


def make_learner(**ppo) -> PPOLearner:
    torch.manual_seed(0)
    model = PolicyModel(policy_config("small", **TINY), 7, TOY.max_nodes, 16, None)
    return PPOLearner(model, SACConfig(gamma=0.9, reward_scale=0.5), PPOConfig(**ppo))


def collect_segments(learner: PPOLearner, rounds: int = 3, steps: int = 15, envs: int = 3):
    worker = RolloutWorker(EnvSpec("toy", TOY.to_dict()), learner.policy.metadata(), 0, (1, 0, 0), num_envs=envs)
    segments, episodes = [], []
    for _ in range(rounds):
        result = worker.collect(learner.policy.numpy_weights(), steps, False, segments=True)
        assert sum(s.length for s in result.segments) == result.steps == steps
        segments += result.segments
        episodes += result.episodes
    return worker, segments, episodes


def keep_pointer_logits(learner: PPOLearner) -> dict:
    """Wraps the learner's pointer head so that the next pass keeps its logits, with their gradient, in the dict
    returned (key ``"logits"``)."""
    captured = {}
    pointer = learner.policy.actor.pointer

    def keep(h2, z_n, nodes):
        logits = pointer(h2, z_n, nodes)
        logits.retain_grad()
        captured["logits"] = logits
        return logits

    learner.policy.actor.pointer = keep
    return captured


def test_segments_cover_every_step_and_their_lstm_states_reproduce_the_behaviour_log_probs():
    learner = make_learner()
    worker, segments, episodes = collect_segments(learner)
    assert any(np.any(s.h0 != 0) for s in segments)  # some segments continue an episode from an earlier round
    assert any(s.terminated for s in segments) or any(ep.truncated for ep in episodes)
    # one environment's segments, in order, are its episodes cut at round ends: a segment either starts an episode
    # (zero LSTM state) or continues the previous one from its last observation with the state it had reached
    continued = 0
    for i in range(3):
        chain = [s for s in segments if s.env_index == i]
        assert sum(s.length for s in chain) == 3 * 5
        for prev, nxt in zip(chain, chain[1:]):
            if np.all(nxt.h0 == 0) and np.all(nxt.c0 == 0):
                continue
            continued += 1
            assert not prev.terminated
            for key in worker.fields:
                assert np.array_equal(nxt.observations[key][0], prev.observations[key][-1])
    assert continued >= 3 and len(episodes) >= 1
    batch = learner.prepare(pad_segments(segments, worker.fields))
    with torch.no_grad():
        _, log_probs, _ = learner.evaluate(batch["obs"], learner._state(batch))
    new = log_probs[:, :-1].gather(-1, batch["action"][..., None])[..., 0]
    valid = batch["valid"]
    torch.testing.assert_close(new[valid], batch["old_log_prob"][valid], rtol=0, atol=1e-5)
    # unrolled from zeros instead, the continuing segments would act differently
    zero = (torch.zeros_like(batch["h0"])[None], torch.zeros_like(batch["c0"])[None])
    with torch.no_grad():
        _, cold, _ = learner.evaluate(batch["obs"], zero)
    cold = cold[:, :-1].gather(-1, batch["action"][..., None])[..., 0]
    assert (cold[valid] - batch["old_log_prob"][valid]).abs().max() > 1e-4


def test_losses_match_a_step_by_step_reference():
    learner = make_learner(entropy_coef=0.05, value_coef=0.7, clip_ratio=0.1)
    worker, segments, _ = collect_segments(learner, rounds=2)
    batch = learner.prepare(pad_segments(segments, worker.fields))
    # move the policy so ratios differ from 1 and some are clipped
    with torch.no_grad():
        for p in learner.policy.actor.parameters():
            p.add_(0.3 * torch.randn_like(p))
    out = learner.losses(batch)
    with torch.no_grad():
        logits, _, values = learner.evaluate(batch["obs"], learner._state(batch))
    surrogate, value_err, entropy, n = 0.0, 0.0, 0.0, 0
    for i in range(len(segments)):
        for t in range(segments[i].length):
            ok = batch["obs"]["action_mask"][i, t]
            p = torch.softmax(logits[i, t][ok], 0)
            a = int(batch["action"][i, t])
            log_p = float(torch.log(p[int(ok[:a].sum())]))
            ratio = math.exp(log_p - float(batch["old_log_prob"][i, t]))
            adv = float(batch["advantage"][i, t])
            surrogate += min(ratio * adv, min(max(ratio, 0.9), 1.1) * adv)
            value_err += (float(values[i, t]) - float(batch["returns"][i, t])) ** 2
            entropy += float(-(p * p.log()).sum())
            n += 1
    assert out["actor"].item() == pytest.approx(-surrogate / n, rel=1e-4, abs=1e-5)
    assert out["critic"].item() == pytest.approx(value_err / n, rel=1e-4, abs=1e-5)
    assert out["entropy"].item() == pytest.approx(entropy / n, rel=1e-4, abs=1e-5)
    expected_total = -surrogate / n + 0.7 * value_err / n - 0.05 * entropy / n
    assert out["total"].item() == pytest.approx(expected_total, rel=1e-4, abs=1e-5)
    assert 0 < out["clip_fraction"].item() < 1
    # advantages are standardised over the rollout; returns are advantages (raw) plus values
    adv = batch["advantage"][batch["valid"]]
    assert abs(adv.mean().item()) < 1e-5 and adv.std().item() == pytest.approx(1.0, abs=1e-4)


def test_no_probability_or_gradient_on_invalid_nodes():
    learner = make_learner()
    worker, segments, _ = collect_segments(learner, rounds=1)
    batch = learner.prepare(pad_segments(segments, worker.fields))
    captured = keep_pointer_logits(learner)
    out = learner.losses(batch)
    out["total"].backward()
    grad, mask = captured["logits"].grad, batch["obs"]["action_mask"]
    assert torch.count_nonzero(grad[~mask]) == 0 and torch.count_nonzero(grad[mask]) > 0
    _, log_probs, _ = learner.evaluate(batch["obs"], learner._state(batch))
    probs = torch.softmax(captured["logits"].masked_fill(~mask, float("-inf")), -1)
    assert torch.all(probs[~mask & mask.any(-1, keepdim=True)] == 0)
    assert torch.all(torch.isfinite(out["total"]))


def test_prior_kl_adds_the_kl_to_the_fixed_prior_on_real_steps_only():
    """``prior_kl`` λ adds λ · KL(π || π₀) to PPO's loss, averaged over real steps (padding has no weight), with no
    gradient on invalid nodes; the other terms are unchanged, and a strong KL pulls the policy toward the prior."""
    from macronav.envs.config import NODE_FEATURE_SETS
    from macronav.models.policy import masked_log_softmax
    from macronav.rl.sac import obs_to_tensors

    k, f_ext, p, t = 6, len(NODE_FEATURE_SETS["extended"]), 3, 4  # 3 segments, the longest of 4 steps
    rng = np.random.default_rng(5)
    action_mask = rng.random((p, t + 1, k)) < 0.6
    action_mask[..., 0], action_mask[..., 1] = False, True
    obs = {"nodes": rng.uniform(-0.5, 0.5, (p, t + 1, k, f_ext)).astype(np.float32),
           "node_mask": np.ones((p, t + 1, k), bool), "action_mask": action_mask,
           "adjacency": np.ones((p, t + 1, k, k), bool), "robot_index": np.zeros((p, t + 1), np.int64),
           "goal": rng.uniform(-1, 1, (p, t + 1, 6)).astype(np.float32)}
    valid = np.ones((p, t), bool)
    valid[1, 2:], valid[2, 1:] = False, False  # padded segments
    pc = policy_config("small", **TINY, prior_weight=4.0, prior_kind="optimistic", prior_step_scale=8.0)

    def learner_with(kl: float) -> PPOLearner:
        torch.manual_seed(0)
        model = PolicyModel(pc, f_ext, k, 16, None)
        return PPOLearner(model, SACConfig(gamma=0.9, reward_scale=0.5, prior_kl=kl), PPOConfig())

    def batch_for(learner: PPOLearner) -> dict:
        batch = {"obs": obs_to_tensors(obs), "action": torch.ones((p, t), dtype=torch.long),
                 "valid": torch.as_tensor(valid), "advantage": torch.as_tensor(rng.standard_normal((p, t)),
                                                                               dtype=torch.float32),
                 "returns": torch.zeros((p, t)), "h0": torch.zeros((p, 16)), "c0": torch.zeros((p, 16))}
        with torch.no_grad():
            _, log_probs, _ = learner.evaluate(batch["obs"], learner._state(batch))
        batch["old_log_prob"] = log_probs[:, :-1].gather(-1, batch["action"].unsqueeze(-1)).squeeze(-1)
        return batch

    plain_learner, learner = learner_with(0.0), learner_with(0.7)
    batch = batch_for(learner)
    plain, regularised = plain_learner.losses(batch), learner.losses(batch)
    assert "prior_kl" not in plain
    with torch.no_grad():
        logits, _, _ = learner.evaluate(batch["obs"], learner._state(batch))
    mask = batch["obs"]["action_mask"][:, :-1]
    log_pi = masked_log_softmax(logits[:, :-1], mask)
    log_prior = masked_log_softmax(4.0 * learner.policy.actor.prior_score(batch["obs"]["nodes"][:, :-1]), mask)
    per_step = torch.where(mask, log_pi.exp() * (log_pi - log_prior), torch.zeros(())).sum(-1)  # by hand
    kl = per_step[torch.as_tensor(valid)].mean()  # real steps only
    torch.testing.assert_close(regularised["prior_kl"], kl, rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(regularised["total"], plain["total"] + 0.7 * kl, rtol=1e-5, atol=1e-6)
    for key in ("actor", "critic", "entropy"):
        torch.testing.assert_close(regularised[key], plain[key])
    captured = keep_pointer_logits(learner)
    learner.losses(batch)["prior_kl"].backward()
    grad = captured["logits"].grad[:, :-1]
    assert torch.count_nonzero(grad[~mask]) == 0 and torch.count_nonzero(grad[mask]) > 0
    strong = learner_with(50.0)
    first = float(strong.losses(batch)["prior_kl"].detach())
    for _ in range(20):
        out = strong.losses(batch)
        strong.opt.zero_grad()
        out["total"].backward()
        strong.opt.step()
    assert float(strong.losses(batch)["prior_kl"].detach()) < 0.5 * first


def test_detach_actor_keeps_the_policy_loss_off_the_trunk():
    learner = make_learner(detach_actor=True)
    worker, segments, _ = collect_segments(learner, rounds=1)
    out = learner.losses(learner.prepare(pad_segments(segments, worker.fields)))
    trunk = list(learner.policy.actor.trunk.parameters())
    head = learner.policy.actor.head_parameters()
    grads = torch.autograd.grad(out["actor"] - 0.01 * out["entropy"], trunk + head, allow_unused=True)
    assert all(g is None or torch.count_nonzero(g) == 0 for g in grads[: len(trunk)])
    assert any(g is not None and torch.count_nonzero(g) > 0 for g in grads[len(trunk):])
    value_grads = torch.autograd.grad(out["critic"], trunk, allow_unused=True)
    assert any(g is not None and torch.count_nonzero(g) > 0 for g in value_grads)


def test_configs_from_before_the_algo_field_are_sac():
    stored = TrainConfig().to_dict()
    for key in ("algo", "ppo", "td3"):
        stored.pop(key)
    config = TrainConfig.from_dict(stored)
    assert config.algo == "sac" and config.ppo == PPOConfig()
    with pytest.raises(ValueError, match="algo"):
        TrainConfig(algo="a2c")


def ppo_config(**changes) -> TrainConfig:
    val = ToyNavConfig(num_candidates=6, max_steps=12, context_size=16, episode_seeds=[7, 8, 9])
    base = dict(algo="ppo", env=EnvSpec("toy", TOY.to_dict()), val_env=EnvSpec("toy", val.to_dict()), val_episodes=3,
                total_steps=96, backend="inline", workers=0, envs_per_worker=3, eval_every=48, checkpoint_every=48,
                policy_overrides=TINY, ppo=PPOConfig(rollout_steps=24, ppo_epochs=2, minibatches=2))
    base.update(changes)
    return TrainConfig(**base)


def test_resume_gives_the_uninterrupted_run(tmp_path):
    whole = Trainer(ppo_config(), tmp_path / "whole", progress=False)
    whole.run()
    assert whole.replay is None and not (tmp_path / "whole" / "replay.npz").exists()
    Trainer(ppo_config(total_steps=48), tmp_path / "split", progress=False).run()
    resumed = Trainer(ppo_config(), tmp_path / "split", resume=True, progress=False)
    assert resumed.learner.rollouts == 2
    resumed.run()
    assert resumed.learner.updates == whole.learner.updates == 4 * 2 * 2
    a = torch.load(tmp_path / "whole" / "final.pt", weights_only=True)["policy_state"]
    b = torch.load(tmp_path / "split" / "final.pt", weights_only=True)["policy_state"]
    assert all(torch.equal(a[k], b[k]) for k in a)
    for name in ("value_head", "opt"):
        assert str(whole.learner.state_dict()[name]) == str(resumed.learner.state_dict()[name])


def test_checkpoints_load_as_policies_and_the_command_line_runs(tmp_path, capsys):
    from macronav.cli import main

    out = tmp_path / "cli"
    args = ["train", "--algo", "ppo", "--maps", "toy", "--out", str(out), "--steps", "32", "--workers", "0",
            "--rollout-steps", "16", "--ppo-epochs", "1", "--minibatches", "2", "--eval-every", "16", "--val-count", "2",
            "--checkpoint-every", "16", "--no-progress"]
    assert main(args) == 0
    assert '"env_steps": 32' in capsys.readouterr().out
    policy = load_policy(out / "best.pt")
    assert policy.metadata["updates"] > 0 and policy.model.max_nodes == ToyNavConfig().max_nodes
    env = ToyNavEnv(ToyNavConfig.from_dict(policy.env_config))
    obs, _ = env.reset(seed=2)
    policy.reset(env)
    assert obs["action_mask"][policy.act(obs, env)] == 1
    assert main(["train", "--maps", "toy", "--out", str(out), "--steps", "48", "--workers", "0", "--resume",
                 "--no-progress"]) == 0
    assert '"env_steps": 48' in capsys.readouterr().out


# 2048 steps left seed 0 at SR 0.325 on another CPU (float noise changes a tiny run's course): twice that learns
# clearly (0.675 and 0.725 on seeds 0 and 1 against the random policy's 0.175).
LEARN_STEPS = 4096


def test_a_tiny_run_learns_above_the_random_policy(tmp_path):
    val = ToyNavConfig(num_candidates=6, max_steps=12, context_size=16, episode_seeds=list(range(100, 140)))
    config = ppo_config(val_env=EnvSpec("toy", val.to_dict()), val_episodes=40, total_steps=LEARN_STEPS,
                        envs_per_worker=4, eval_every=10**9, checkpoint_every=10**9,
                        ppo=PPOConfig(rollout_steps=64, ppo_epochs=4, minibatches=2, ppo_lr=3e-3, entropy_coef=0.0))
    trainer = Trainer(config, tmp_path / "learn", progress=False)
    trainer.run()
    learnt = greedy_validation(trainer.learner.policy, config.val_env, 40)
    baseline = random_success_rate(val, 40)
    assert learnt["sr"] > baseline + 0.2, (learnt, baseline)
