"""TD3 (Fujimoto et al. 2018) for the discrete choice of a candidate node, on the policy's own architecture
(``--algo td3``).

**The discrete adaptation: a deterministic action on the simplex, snapped to the nearest candidate.** The paper applies
TD3 to the node choice without saying how. Here the action space is the probability simplex ``Δ`` over the valid
candidates and the deterministic actor is ``μ(o) = softmax(scores)``, the masked softmax of the pointer head's scores:
the softmax plays the part of TD3's ``tanh``, squashing the actor's output into a bounded action set. An action
``a ∈ Δ`` is executed as the nearest vertex of ``Δ``, the candidate ``argmax_i a_i``; the greedy policy is therefore the
argmax of the scores, exactly what ``PolicyModel.act`` does, so TD3 checkpoints evaluate unchanged. The critic of a
simplex point is the linear extension of the per-node critic, ``Q(o, a) = Σ_i a_i Q(o, i)``, exact at the vertices,
which are the only actions ever executed and stored. Then TD3's three parts keep their meaning:

- **Twin critics with clipped double-Q**: the target is ``y = c r + γ min_j Q'_j(o', ã)`` (as ``n``-step returns,
  ``sac.n_step_targets``, with SAC's reward scale and time-out bootstrap);
- **Target policy smoothing**: ``ã`` is the target actor's action plus clipped Gaussian noise,
  ``μ'(o') + clip(N(0, σ̃), -c, c)`` on the valid coordinates, snapped to its nearest vertex. The noise only changes
  the target action among candidates the target actor nearly ties with (their coordinates within ``2c``), the discrete
  counterpart of averaging the target over nearby actions;
- **Delayed actor updates**: the actor, and all target networks, move once every ``policy_delay`` critic updates. The
  actor ascends ``Q1(o, μ(o)) = Σ_i μ_i(o) Q1(o, i)``, the deterministic policy gradient through the linear critic.

**Held near the prior** (``--prior-kl λ``, off by default). TD3's actor drifts off a prior-initialised start as
PPO's does (docs/learning.md §8). With ``λ > 0`` the actor loss is ``-Q1(o, μ(o)) + λ · KL(μ(o) || π₀(o))``, ``π₀`` the
classical prior as a point of the simplex (``softmax`` of the actor's initial prior logits, as SAC's and PPO's
``prior_kl``): TD3+BC's behaviour term (Fujimoto & Gu 2021), with the prior in place of the data's actions and the
simplex's own divergence in place of the squared distance. Over the simplex this objective is minimised by
``μ ∝ π₀ · exp(Q1 / λ)``, so the node executed, ``argmax μ``, is ``argmax(log π₀ + Q1 / λ)``: the prior, moved by the
critic's differences in units of ``λ``.

Exploration adds ``N(0, σ)`` (``action_noise``) to ``μ(o)`` and snaps (``RolloutWorker.collect(action_noise=σ)``), as
TD3 adds Gaussian noise to its action. The alternatives are worse fits: a continuous waypoint snapped to the nearest
candidate would need a critic of continuous actions and a regressing actor, i.e. another architecture whose greedy
policy is not the pointer head's argmax; Gumbel-softmax straight-through gives the same actor gradient as the linear
critic in the limit but adds a temperature and a biased estimator without changing what is optimised.

Everything else is shared with SAC (:class:`~macronav.rl.sac.SACLearner`, which this class extends): the trunk shared
by the twin Q heads and trained by the critic loss, the actor's pointer head on detached trunk outputs, the fine-tuned
encoder and its Polyak target, the replay windows, ``gamma``, ``n_step``, ``reward_scale``, ``tau`` and learning rates
(``SACConfig``). The temperature of SAC is not used.
"""

from __future__ import annotations

import copy
from dataclasses import asdict, dataclass
from typing import Any

import torch
from torch import nn

from macronav.models.policy import masked_probs_and_log_probs
from macronav.rl.sac import (
    PolicyModel,
    SACConfig,
    SACLearner,
    loss_extent,
    n_step_targets,
    obs_to_tensors,
    polyak_update,
    require_at_least,
    twin_critic_loss,
)


@dataclass
class TD3Config:
    """TD3's own hyper-parameters (``--algo td3``); the rest is ``SACConfig``'s. Noise is in units of the simplex
    coordinates (an action's entries sum to 1).

    Attributes:
        policy_delay: critic updates per actor and target-network update.
        action_noise: std ``σ`` of the Gaussian exploration noise added to the actor's simplex action before snapping.
        target_noise: std ``σ̃`` of the target policy smoothing noise.
        noise_clip: the smoothing noise is clipped to ``[-c, c]``.
    """

    policy_delay: int = 2
    action_noise: float = 0.3
    target_noise: float = 0.1
    noise_clip: float = 0.25

    def __post_init__(self) -> None:
        require_at_least(self, ("policy_delay",), 1)
        require_at_least(self, ("action_noise", "target_noise", "noise_clip"), 0)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def snap(action: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """The nearest valid vertex of the simplex to each point ``action`` (..., K): ``argmax`` over the valid entries."""
    return action.masked_fill(~mask, float("-inf")).argmax(-1)


def smoothed_action(mu: torch.Tensor, mask: torch.Tensor, std: float, clip: float,
                    generator: torch.Generator | None = None) -> torch.Tensor:
    """Target policy smoothing: the node nearest to ``μ + clip(N(0, std), -clip, clip)`` (..., K) among the valid
    ones. Only candidates whose coordinate is within ``2 clip`` of the largest can be chosen."""
    noise = (torch.randn(mu.shape, generator=generator) * std).clamp(-clip, clip).to(mu.device)
    return snap(mu + noise, mask)


class TD3Learner(SACLearner):
    """SAC's networks and optimisers with TD3's target actor, smoothing and delayed actor; see the module docstring.

    ``seed`` drives the smoothing noise (its generator is part of the state)."""

    def __init__(self, policy: PolicyModel, config: SACConfig, td3: TD3Config, device: str = "cpu",
                 seed: int = 0) -> None:
        super().__init__(policy, config, device)
        self.td3 = td3
        self.target_actor = copy.deepcopy(self.policy.actor).requires_grad_(False)
        if self.shared:  # the target trunk is the target actor's: one Polyak copy of the shared trunk
            self.target_trunk = self.target_actor.trunk
        self.gen = torch.Generator().manual_seed(int(seed))

    def losses(self, batch: dict[str, Any]) -> dict[str, torch.Tensor]:
        """Critic loss with the smoothed clipped double-Q target, and the actor loss ``-Q1(o, μ(o))``."""
        cfg, td3 = self.config, self.td3
        obs = obs_to_tensors(batch["obs"], self.device)
        action = torch.as_tensor(batch["action"], device=self.device).long()
        reward = torch.as_tensor(batch["reward"], device=self.device).float()
        done = torch.as_tensor(batch["terminated"], device=self.device).bool()
        valid = torch.as_tensor(batch["valid"], device=self.device).bool()
        weight = torch.as_tensor(batch["loss_mask"], device=self.device).float()
        mask = obs["action_mask"]

        self.policy.train()
        q1, q2, logits = self.online_outputs(obs, loss_extent(batch["loss_mask"]))
        mu, log_mu = masked_probs_and_log_probs(logits, mask)  # the deterministic simplex action

        with torch.no_grad():
            tq1, tq2, features = self.target_outputs(obs)
            if self.shared:
                target_logits = self.target_actor.pointer(*features, obs["nodes"])
            else:
                target_logits = self.target_actor(obs, features)[0]
            target_mu, _ = masked_probs_and_log_probs(target_logits, mask)
            smoothed = smoothed_action(target_mu, mask, td3.target_noise, td3.noise_clip, self.gen)
            value = torch.minimum(tq1, tq2).gather(-1, smoothed.unsqueeze(-1)).squeeze(-1)  # (B, W)
            target = n_step_targets(reward * cfg.reward_scale, done, valid, value, cfg.gamma, cfg.n_step)

        norm = weight.sum().clamp_min(1.0)
        critic_loss, q1_a = twin_critic_loss(q1, q2, action, target, weight)
        actor_loss = -((mu[:, :-1] * q1[:, :-1].detach()).sum(-1) * weight).sum() / norm
        stats = {}
        if cfg.prior_kl > 0:
            kl = self.prior_kl_divergence(obs["nodes"][:, :-1], mask[:, :-1], mu[:, :-1], log_mu[:, :-1])
            stats["prior_kl"] = (kl * weight).sum() / norm
            actor_loss = actor_loss + cfg.prior_kl * stats["prior_kl"]
        return {
            "critic": critic_loss,
            "actor": actor_loss,
            "q_mean": (q1_a.detach() * weight).sum() / norm,
            "target_mean": (target * weight).sum() / norm,
            "max_prob": ((mu[:, :-1].detach().max(-1).values * weight).sum() / norm),
            **stats,
        }

    def update(self, batch: dict[str, Any]) -> dict[str, float]:
        """One critic step; every ``policy_delay``-th update also the target update and, once ``actor_starts``
        updates are done, an actor step."""
        cfg = self.config
        target_step = (self.updates + 1) % self.td3.policy_delay == 0
        actor_step = target_step and self.updates >= cfg.actor_starts
        out = self.losses(batch)
        self.critic_opt.zero_grad(set_to_none=True)
        self.actor_opt.zero_grad(set_to_none=True)
        (out["critic"] + out["actor"] if actor_step else out["critic"]).backward()  # disjoint parameter sets
        critic_params = [p for g in self.critic_opt.param_groups for p in g["params"]]
        grad_critic = nn.utils.clip_grad_norm_(critic_params, cfg.grad_clip)
        self.critic_opt.step()
        grad_actor = float("nan")
        if actor_step:
            grad_actor = float(nn.utils.clip_grad_norm_(self.actor_params, cfg.grad_clip))
            self.actor_opt.step()
        self.updates += 1
        if cfg.target_copy_every > 0:
            rate = 1.0 if self.updates % cfg.target_copy_every == 0 else 0.0
        else:
            rate = cfg.tau if target_step else 0.0
        if rate > 0:
            polyak_update(self.target1, self.critic1, rate)
            polyak_update(self.target2, self.critic2, rate)
            polyak_update(self.target_actor, self.policy.actor, rate)  # holds the shared target trunk
            if self.encoder_trained:
                polyak_update(self.target_branch, self.policy.branch, rate)
        stats = {k: float(v.detach()) for k, v in out.items()}
        if self.policy.actor.has_prior:
            stats["prior_weight"] = float(self.policy.actor.log_prior_weight.detach().exp())
        stats.update(actor_step=float(actor_step), grad_norm_critic=float(grad_critic), grad_norm_actor=grad_actor,
                     critic_clipped=float(float(grad_critic) > cfg.grad_clip))
        return stats

    def state_dict(self) -> dict[str, Any]:
        return {**super().state_dict(), "target_actor": self.target_actor.state_dict(), "gen": self.gen.get_state()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        super().load_state_dict(state)
        self.target_actor.load_state_dict(state["target_actor"])
        self.gen.set_state(state["gen"])
