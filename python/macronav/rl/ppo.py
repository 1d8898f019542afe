"""Recurrent PPO over candidate nodes (Schulman et al. 2017) on the policy's own architecture (``--algo ppo``).

- **Rollouts.** One round is one rollout: every worker runs ``rollout_steps`` steps with its environments in lockstep
  (``RolloutWorker.collect(..., segments=True)``) and returns them as *segments*: the steps of one environment within
  one episode, cut at episode ends and at the round's end, each with the behaviour log-probabilities of its actions.
  The data is used for ``ppo_epochs`` passes of minibatch updates and discarded.
- **LSTM state per segment.** A segment stores the LSTM state ``(h0, c0)`` the acting policy had before its first
  observation (zeros at an episode's start). The learner unrolls every segment from its stored state, so a segment
  that continues an episode from the previous round sees the same history summary it acted with. The stored state is
  that of the behaviour policy and is kept through the epochs (as in the usual recurrent PPO implementations); no
  burn-in is needed.
- **Value head on the shared trunk.** ``V(o)`` is an MLP on the trunk's ``h2``: the trunk the pointer head reads, as
  SAC's twin Q heads sit on it (``SACConfig.shared_trunk``). A separate critic trunk would need its own LSTM state at
  every segment start, which the workers, holding only the policy, cannot store. The loss is the classic
  shared-network one, ``L = L_clip + c_v L_V - c_e H``; with ``detach_actor`` the policy loss reaches only the pointer
  head and the trunk (and a fine-tuned encoder) learn from the value loss alone, SAC's convention.
- **GAE(λ).** ``δ_t = c r_t + γ V(o_{t+1}) - V(o_t)`` with ``c = reward_scale``, ``A_t = δ_t + γλ A_{t+1}`` within a
  segment; the value after a segment's last step bootstraps unless the step was a success (a time-out and a segment
  cut by the round's end bootstrap from their last observation, as SAC's targets do). Returns ``R_t = A_t + V(o_t)``
  are the value targets. Values come from one pass of the network before the epochs.
- **Advantage normalisation.** Advantages are standardised once per rollout, over all its steps (mean 0, std 1), so
  that every minibatch of one rollout sees the same scale; ``normalize_advantages=False`` keeps them raw.
- **Clipped objective.** ``L_clip = -mean min(ρ A, clip(ρ, 1-ε, 1+ε) A)`` with ``ρ = π(a|o) / π_old(a|o)``; the value
  loss is the mean squared error to ``R_t`` (no value clipping); the entropy bonus ``H`` is the mean entropy of the
  masked categorical over the valid candidates. All means run over the real (unpadded) steps.
- **KL to the prior** (``SACConfig.prior_kl`` λ, ``--prior-kl``, as SAC's). With ``--prior-weight`` the initial
  policy is the classical planner's, and the loss gains ``λ · mean KL(π || π₀)`` over the rollout's real steps,
  ``π₀`` the prior at its initial weight: without it, PPO's first rollouts, whose advantages come from a value head
  still near its initialisation, move the policy off the planner and it does not come back (session 7, 13).
- **Masks.** Invalid candidates get probability exactly 0 (``masked_probs_and_log_probs``), so they carry neither
  probability nor gradient; padding steps (segments are padded to one length) have weight 0.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import torch
from torch import nn

from macronav.models.policy import masked_probs_and_log_probs
from macronav.rl.sac import (
    PolicyModel, SACConfig, branch_tokens, obs_to_tensors, prior_kl_divergence, require_at_least,
)


@dataclass
class PPOConfig:
    """Hyper-parameters of the PPO update (``--algo ppo``). The discount, the reward scale, the gradient clip, the
    encoder's learning rate and the KL to the prior are ``SACConfig``'s (``--gamma``, ``--reward-scale``,
    ``--grad-clip``, ``--encoder-lr``, ``--prior-kl``), shared with the other algorithms.

    Attributes:
        rollout_steps: environment steps per worker in one rollout (one round; replaces ``steps_per_round``).
        gae_lambda: λ of the generalised advantage estimate.
        clip_ratio: ε of the clipped objective.
        ppo_epochs: passes over each rollout.
        minibatches: minibatches per epoch; the rollout's segments are shuffled and split into this many groups.
        ppo_lr: Adam learning rate of the trunk, pointer head and value head.
        entropy_coef: weight ``c_e`` of the entropy bonus.
        value_coef: weight ``c_v`` of the value loss.
        normalize_advantages: standardise the advantages over all steps of each rollout.
        detach_actor: the policy loss trains only the pointer head; trunk and encoder learn from the value loss.
        target_kl: stop a rollout's epochs once the mean approximate KL of a minibatch exceeds this (0 = never).
    """

    rollout_steps: int = 256
    gae_lambda: float = 0.95
    clip_ratio: float = 0.2
    ppo_epochs: int = 4
    minibatches: int = 4
    ppo_lr: float = 3e-4
    entropy_coef: float = 0.01
    value_coef: float = 0.5
    normalize_advantages: bool = True
    detach_actor: bool = False
    target_kl: float = 0.0

    def __post_init__(self) -> None:
        require_at_least(self, ("rollout_steps", "ppo_epochs", "minibatches"), 1)
        require_at_least(self, ("gae_lambda", "entropy_coef", "value_coef", "target_kl"), 0)
        if not self.gae_lambda <= 1.0:
            raise ValueError(f"gae_lambda must be in [0, 1], got {self.gae_lambda!r}")
        if not self.clip_ratio > 0:
            raise ValueError(f"clip_ratio must be > 0, got {self.clip_ratio!r}")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


class ValueHead(nn.Module):
    """``V(o)`` from the trunk's ``h2``: (B, T, d) -> (B, T)."""

    def __init__(self, dim: int) -> None:
        super().__init__()
        self.net = nn.Sequential(nn.Linear(dim, dim), nn.GELU(), nn.Linear(dim, 1))

    def forward(self, h2: torch.Tensor) -> torch.Tensor:
        return self.net(h2).squeeze(-1)


def gae_advantages(
    reward: torch.Tensor, value: torch.Tensor, terminated: torch.Tensor, valid: torch.Tensor, gamma: float, lam: float
) -> torch.Tensor:
    """GAE(λ) per segment. reward, terminated, valid: (P, T), each row's valid steps a prefix; value: (P, T + 1), the
    values of ``o_0..o_T`` (entry ``L`` of a segment of ``L`` steps is its bootstrap observation). A terminated step
    does not bootstrap. Returns (P, T) advantages, 0 on invalid steps."""
    p, length = reward.shape
    adv = torch.zeros_like(reward)
    running = torch.zeros(p, dtype=reward.dtype, device=reward.device)
    for t in range(length - 1, -1, -1):
        live = (~terminated[:, t]).to(reward.dtype)
        delta = reward[:, t] + gamma * live * value[:, t + 1] - value[:, t]
        running = (delta + gamma * lam * live * running) * valid[:, t].to(reward.dtype)
        adv[:, t] = running
    return adv


def clipped_policy_loss(
    log_prob: torch.Tensor, old_log_prob: torch.Tensor, advantage: torch.Tensor, weight: torch.Tensor, clip: float
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """``-mean_w min(ρ A, clip(ρ, 1-ε, 1+ε) A)``, the approximate KL ``mean_w (ρ - 1) - log ρ`` and the share of
    steps whose ratio was clipped. All inputs have one shape; ``weight`` is 1 on real steps and 0 on padding."""
    log_ratio = (log_prob - old_log_prob) * weight  # padding: ratio 1, no NaN from -inf log-probs
    ratio = log_ratio.exp()
    surrogate = torch.minimum(ratio * advantage, ratio.clamp(1.0 - clip, 1.0 + clip) * advantage)
    norm = weight.sum().clamp_min(1.0)
    with torch.no_grad():
        kl = (((ratio - 1.0) - log_ratio) * weight).sum() / norm
        clipped = (((ratio - 1.0).abs() > clip).float() * weight).sum() / norm
    return -(surrogate * weight).sum() / norm, kl, clipped


def pad_segments(segments: list[Any], fields: tuple[str, ...]) -> dict[str, Any]:
    """Rollout segments (``rollout.Segment``) -> padded numpy arrays: ``obs`` field -> (P, T + 1, ...) with
    ``T`` the longest segment (padding entries have no nodes and no actions), ``action``, ``old_log_prob``,
    ``reward``, ``terminated``, ``valid`` (P, T) and the initial LSTM states ``h0``, ``c0`` (P, d)."""
    p, length = len(segments), max(s.length for s in segments)
    obs = {}
    for key in fields:
        first = np.asarray(segments[0].observations[key])
        out = np.zeros((p, length + 1, *first.shape[1:]), first.dtype)
        for i, s in enumerate(segments):
            out[i, : s.length + 1] = s.observations[key]
        obs[key] = out
    data = {"obs": obs, "action": np.zeros((p, length), np.int64), "old_log_prob": np.zeros((p, length), np.float32),
            "reward": np.zeros((p, length), np.float32), "terminated": np.zeros((p, length), bool),
            "valid": np.zeros((p, length), bool)}
    for i, s in enumerate(segments):
        data["action"][i, : s.length] = s.actions
        data["old_log_prob"][i, : s.length] = s.log_probs
        data["reward"][i, : s.length] = s.rewards
        data["terminated"][i, s.length - 1] = s.terminated
        data["valid"][i, : s.length] = True
    data["h0"] = np.stack([s.h0 for s in segments]).astype(np.float32)
    data["c0"] = np.stack([s.c0 for s in segments]).astype(np.float32)
    return data


class PPOLearner:
    """Value head, optimiser and the rollout update. ``policy`` (a :class:`PolicyModel`) is what workers receive.

    ``sac`` supplies ``gamma``, ``reward_scale``, ``grad_clip`` and ``encoder_lr``; ``seed`` the minibatch shuffling.
    """

    def __init__(self, policy: PolicyModel, sac: SACConfig, config: PPOConfig, device: str = "cpu",
                 seed: int = 0) -> None:
        self.sac, self.config = sac, config
        self.device = torch.device(device)
        self.policy = policy.to(self.device)
        self.value_head = ValueHead(policy.policy_config.embed_dim).to(self.device)
        branch = policy.branch
        self.encoder_trained = branch is not None and not branch.frozen
        groups = [{"params": list(policy.actor.parameters()) + list(self.value_head.parameters()), "lr": config.ppo_lr}]
        if self.encoder_trained:
            groups.append({"params": list(branch.parameters()), "lr": sac.encoder_lr})
        self.opt = torch.optim.Adam(groups)
        self.params = [p for g in groups for p in g["params"]]
        self.gen = torch.Generator().manual_seed(int(seed))
        self.updates = 0
        self.rollouts = 0

    def evaluate(self, obs: dict[str, torch.Tensor], state: tuple[torch.Tensor, torch.Tensor]
                 ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Pointer logits (P, T, K) (the policy loss's: detached trunk outputs with ``detach_actor``), log-probs
        and values (P, T) of a padded segment batch unrolled from ``state`` = (h0, c0), each (1, P, d)."""
        tokens = branch_tokens(self.policy.branch, obs, self.policy.policy_config.token_pool)
        h2, z_n, _ = self.policy.actor.trunk(obs, tokens, state)
        values = self.value_head(h2)
        if self.config.detach_actor:
            h2, z_n = h2.detach(), z_n.detach()
        logits = self.policy.actor.pointer(h2, z_n, obs["nodes"])
        return logits, masked_probs_and_log_probs(logits, obs["action_mask"])[1], values

    def prepare(self, data: dict[str, Any]) -> dict[str, torch.Tensor]:
        """Tensors of a :func:`pad_segments` batch plus ``value`` (P, T + 1) before the update, GAE ``advantage``
        (normalised when configured) and ``returns`` (P, T)."""
        dev = self.device
        batch = {"obs": obs_to_tensors(data["obs"], dev)}
        for key in ("action", "old_log_prob", "reward", "terminated", "valid", "h0", "c0"):
            batch[key] = torch.as_tensor(data[key], device=dev)
        with torch.no_grad():
            self.policy.train()
            _, _, value = self.evaluate(batch["obs"], self._state(batch))
        reward = batch["reward"] * self.sac.reward_scale
        adv = gae_advantages(reward, value, batch["terminated"], batch["valid"], self.sac.gamma,
                             self.config.gae_lambda)
        batch["value"], batch["returns"] = value, adv + value[:, :-1]
        if self.config.normalize_advantages:
            real = adv[batch["valid"]]
            if real.numel() > 1:
                adv = torch.where(batch["valid"], (adv - real.mean()) / (real.std() + 1e-8), torch.zeros_like(adv))
        batch["advantage"] = adv
        return batch

    @staticmethod
    def _state(batch: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        return batch["h0"].unsqueeze(0).contiguous(), batch["c0"].unsqueeze(0).contiguous()

    def losses(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """PPO losses of a prepared (minibatch of a) rollout, without stepping the optimiser."""
        cfg = self.config
        obs = batch["obs"]
        logits, log_probs, values = self.evaluate(obs, self._state(batch))
        log_probs, values = log_probs[:, :-1], values[:, :-1]  # the bootstrap entries carry no step
        weight = batch["valid"].float()
        norm = weight.sum().clamp_min(1.0)
        new_log_prob = log_probs.gather(-1, batch["action"].unsqueeze(-1)).squeeze(-1)
        policy_loss, kl, clipped = clipped_policy_loss(new_log_prob, batch["old_log_prob"], batch["advantage"],
                                                       weight, cfg.clip_ratio)
        value_loss = (((values - batch["returns"]) ** 2) * weight).sum() / norm
        mask = obs["action_mask"][:, :-1]
        probs = log_probs.exp() * mask  # 0 on invalid candidates (their log-probs are 0 by convention, exp -> 1)
        entropy = ((-(probs * log_probs).sum(-1)) * weight).sum() / norm
        total = policy_loss + cfg.value_coef * value_loss - cfg.entropy_coef * entropy
        out = {"actor": policy_loss, "critic": value_loss, "entropy": entropy, "approx_kl": kl,
               "clip_fraction": clipped, "value_mean": ((values.detach() * weight).sum() / norm)}
        if self.sac.prior_kl > 0:
            step_kl = prior_kl_divergence(self.policy.actor, obs["nodes"][:, :-1], mask, probs, log_probs)
            out["prior_kl"] = (step_kl * weight).sum() / norm
            total = total + self.sac.prior_kl * out["prior_kl"]
        out["total"] = total
        return out

    @staticmethod
    def select(batch: dict[str, Any], index: torch.Tensor) -> dict[str, Any]:
        """The rows ``index`` of a prepared batch, trimmed to their longest segment."""
        length = int(batch["valid"][index].sum(1).max())
        out = {"obs": {k: v[index, : length + 1] for k, v in batch["obs"].items()}}
        for key, value in batch.items():
            if key == "obs":
                continue
            if key in ("h0", "c0"):
                out[key] = value[index]
            elif key == "value":
                out[key] = value[index, : length + 1]
            else:
                out[key] = value[index, :length]
        return out

    def update_rollout(self, segments: list[Any], fields: tuple[str, ...]) -> dict[str, float]:
        """``ppo_epochs`` passes of minibatch steps over one rollout's segments; the statistics of the last step
        plus ``epochs`` (those run before ``target_kl`` stopped them)."""
        cfg = self.config
        batch = self.prepare(pad_segments(segments, fields))
        p = len(segments)
        groups = max(1, min(cfg.minibatches, p))
        stats: dict[str, float] = {}
        epochs = 0
        for _ in range(cfg.ppo_epochs):
            epochs += 1
            order = torch.randperm(p, generator=self.gen)
            stop = False
            for index in torch.tensor_split(order, groups):
                out = self.losses(self.select(batch, index.to(self.device)))
                self.opt.zero_grad(set_to_none=True)
                out["total"].backward()
                grad = nn.utils.clip_grad_norm_(self.params, self.sac.grad_clip)
                self.opt.step()
                self.updates += 1
                stats = {k: float(v.detach()) for k, v in out.items()}
                stats["grad_norm"] = float(grad)
                if cfg.target_kl > 0 and stats["approx_kl"] > cfg.target_kl:
                    stop = True
                    break
            if stop:
                break
        self.rollouts += 1
        valid = batch["valid"]
        stats.update(epochs=float(epochs), segments=float(p),
                     return_mean=float(batch["returns"][valid].mean()) if valid.any() else float("nan"))
        return stats

    # ------------------------------------------------------------------ persistence
    def state_dict(self) -> dict[str, Any]:
        return {"policy": self.policy.state_dict(), "value_head": self.value_head.state_dict(),
                "opt": self.opt.state_dict(), "gen": self.gen.get_state(), "updates": self.updates,
                "rollouts": self.rollouts}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.policy.load_state_dict(state["policy"])
        self.value_head.load_state_dict(state["value_head"])
        self.opt.load_state_dict(state["opt"])
        self.gen.set_state(state["gen"])
        self.updates = int(state["updates"])
        self.rollouts = int(state["rollouts"])
