"""Discrete soft actor-critic over candidate nodes (docs/method.md §8; Christodoulou 2019), with recurrent networks.

- Twin critics ``Q1, Q2`` with target copies updated by Polyak averaging (``tau``) or a periodic hard copy
  (``target_copy_every``), discount ``gamma``.
- Soft value of a state: ``V(s) = Σ_a π(a|s) [min_j Q'_j(s, a) - α log π(a|s)]`` over the *valid* actions only.
- Critic target: the ``n``-step return ``y_t = Σ_{k<m} γ^k c·r_{t+k} + γ^m (1 - terminated) V(s_{t+m})`` with
  ``m = min(n, steps to the end of the episode)`` and ``c = reward_scale``. ``terminated`` is true only on success,
  so a time-out bootstraps from its final observation (docs/method.md). n-step returns carry the goal reward ``n``
  decisions back per update instead of one, which is what lets values reach a goal 30-60 decisions away within a
  budget of ~10^4 updates.
- Actor loss ``Σ_a π(a|s) [α log π(a|s) - min_j Q_j(s, a)]``; temperature loss ``log α · (H(π(·|s)) - H̄(s))`` with
  the per-state target entropy ``H̄(s) = target_entropy_frac · log |valid actions of s|``.
- Masks enter every softmax and expectation; invalid actions get probability exactly 0. No tensor handed in is
  modified in place.
- One context encoder is shared by actor and critics and fine-tuned through the critic loss (the actor sees
  detached tokens, as in SAC-AE / DrQ); the target critics use a Polyak copy of it. A frozen encoder is never
  updated and serves as its own target. With ``shared_trunk`` (the default) the whole trunk is shared the same
  way: twin Q heads on it, trained by the critic loss, and the actor's pointer head on its detached outputs.
"""

from __future__ import annotations

import copy
import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import torch
from torch import nn

from macronav.envs.config import PRIVILEGED_FEATURES
from macronav.models.policy import (
    Actor, Critic, LSTMState, PolicyConfig, QHead, masked_log_softmax, masked_probs_and_log_probs,
)
from macronav.models.registry import ContextBranch, branch_metadata, rebuild_context_branch


@dataclass
class SACConfig:
    """Hyper-parameters of the SAC update.

    Attributes:
        gamma: discount (0.99, the paper's).
        n_step: length ``n`` of the bootstrapped return (1 = the one-step SAC target).
        reward_scale: factor ``c`` applied to rewards in the critic target. Episode returns are ~100 in metres of
            progress; 0.1 keeps Q values and TD errors O(1-10), so gradient clipping is the exception.
        tau: Polyak rate of the target networks per update (used when ``target_copy_every`` is 0).
        target_copy_every: copy the critics into their targets every this many updates instead (0 = Polyak).
        actor_lr, critic_lr, alpha_lr: Adam learning rates (the paper uses 1e-5 for its 500k-step GPU run).
        encoder_lr: learning rate of the fine-tuned context encoder (critic optimiser).
        init_alpha: initial temperature.
        target_entropy_frac: ``H̄`` as a fraction of ``log |valid actions|``.
        grad_clip: max global gradient norm per optimiser. Chosen by measurement so that clipping is the exception:
            on two 60k-step small-preset runs (``runs/rl-none-*-s0``, reward scale 0.1) the critic's pre-clip norm,
            averaged per round, had a median of 35, a 99th percentile of 61-77 and a maximum of 100; with the former
            clip of 5, 87-93 % of updates were clipped.
        batch_size: windows per update.
        shared_trunk: the twin Q heads sit on the policy's trunk, trained by the critic loss only; the actor's
            pointer head reads detached trunk outputs (as SAC-AE / DrQ share an encoder). One trunk pass with
            gradients instead of three made an update 1.6-1.8x cheaper (small preset, batch 8, measured with and
            without the ViT). ``False`` gives each critic its own trunk.
        seq_len: transitions with a loss per window.
        burn_in: warm-up steps of the LSTM per window (see ``SequenceReplay``).
        actor_starts: updates of the critic alone before the actor (and SAC's temperature) are first updated:
            policy evaluation of the initial actor before policy improvement. With ``--prior-weight`` the initial
            actor is the classical planner, and an actor that follows a critic still near its initialisation
            drifts away from it; 0 (default) updates both from the first step. With a shared trunk the trunk
            still trains, so the actor's residual logits change during the warm-up while its head stays fixed.
            SAC and TD3 only (PPO has no separate critic phase).
        prior_kl: weight ``λ`` of ``KL(π || π₀)`` in the actor loss, ``π₀ = softmax(β₀ · p)`` the classical prior
            as a policy (``--prior-weight β₀``, fixed at its initial weight). It keeps the actor near the planner
            where the critic's differences between candidates are still noise, and lets it move where they are
            consistent: behaviour-regularised policy improvement. 0 (default) = off. All three algorithms: PPO adds
            the same term to its loss, and TD3 holds its deterministic simplex action ``μ`` near ``π₀`` by
            ``λ · KL(μ || π₀)``, TD3+BC's behaviour term with the prior as the behaviour (``macronav.rl.td3``).
        privileged_critic: an asymmetric critic (Pinto et al. 2018): each critic reads, besides the observation,
            every node's ground-truth cost-to-go (``obs["privileged"]``, ``NavConfig.privileged_features``, which
            the trainer switches on for its rollouts). The critic then knows which candidates lead into dead ends
            that the belief hides, and the actor, which never sees the ground truth, can only match its values by
            reading the map: this turns the actor loss into a per-candidate lesson in what the context map
            predicts. Needs ``shared_trunk`` off (the actor's trunk must learn from the actor loss). Acting,
            evaluation and export are unchanged.
        critic_trunks: with ``shared_trunk`` off, 2 (default) gives each critic a trunk of its own; 1 puts the
            second critic's Q head on the first critic's trunk (twin heads, as the shared trunk has them): one
            trunk pass fewer per update.
        oracle_imitation: weight ``η`` of a privileged teacher in the actor loss, ``η · (-log π(a*))``, where
            ``a* = argmax p*`` is the ``oracle`` planner's choice: the node that maximises the optimistic prior's
            score with each node's ground-truth progress (``obs["privileged"]``) in place of its belief progress
            (needs ``--prior-weight``, ``--prior-kind optimistic`` and ``--no-shared-trunk``, so that the teacher
            trains the actor's own trunk and its node-to-map attention, not only the pointer head on the critic's
            detached features). A hard label, because the prior's own
            temperature spreads the teacher too thinly (entropy 2.1 nats over ~20 candidates at ``β₀ = 10``). The
            states are the learner's own (its replay), the labels the ground truth's, as in DAgger (Ross et al.
            2011) and learning by cheating (Chen et al. 2019): the actor, which never sees the ground truth, can
            only follow the teacher where the belief prior disagrees with it by reading the map. 0 (default) =
            off, the paper's pure SAC. SAC only; acting, evaluation and export are unchanged.
    """

    gamma: float = 0.99
    n_step: int = 5
    reward_scale: float = 0.1
    tau: float = 0.01
    target_copy_every: int = 0
    actor_lr: float = 3e-4
    critic_lr: float = 3e-4
    alpha_lr: float = 3e-4
    encoder_lr: float = 1e-4
    init_alpha: float = 0.2
    target_entropy_frac: float = 0.3
    grad_clip: float = 100.0
    batch_size: int = 16
    shared_trunk: bool = True
    seq_len: int = 8
    burn_in: int = 4
    actor_starts: int = 0
    prior_kl: float = 0.0
    privileged_critic: bool = False
    critic_trunks: int = 2
    oracle_imitation: float = 0.0

    def __post_init__(self) -> None:
        if not 0.0 < self.gamma <= 1.0:
            raise ValueError(f"gamma must be in (0, 1], got {self.gamma!r}")
        if not 0.0 < self.tau <= 1.0:
            raise ValueError(f"tau must be in (0, 1], got {self.tau!r}")
        if not self.reward_scale > 0:
            raise ValueError(f"reward_scale must be > 0, got {self.reward_scale!r}")
        require_at_least(self, ("n_step", "batch_size", "seq_len"), 1)
        require_at_least(self, ("burn_in", "target_copy_every", "actor_starts", "prior_kl", "oracle_imitation"), 0)
        if self.critic_trunks not in (1, 2):
            raise ValueError(f"critic_trunks must be 1 or 2, got {self.critic_trunks!r}")
        if self.oracle_imitation and self.shared_trunk:
            raise ValueError("oracle_imitation needs shared_trunk off (--no-shared-trunk): on the shared trunk the "
                             "actor reads detached trunk outputs, so the teacher could train its pointer head only")
        if self.privileged_critic and self.shared_trunk:
            raise ValueError("privileged_critic needs shared_trunk off (--no-shared-trunk): a critic that reads the "
                             "ground truth cannot share its trunk with the actor")

    @property
    def needs_privileged(self) -> bool:
        """Whether the learner reads ``obs["privileged"]`` (the asymmetric critic or the oracle teacher)."""
        return self.privileged_critic or self.oracle_imitation > 0

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "SACConfig":
        """Inverse of :meth:`to_dict`; runs from before n-step returns keep their one-step, unscaled targets."""
        data = dict(data)
        data.setdefault("n_step", 1)
        data.setdefault("reward_scale", 1.0)
        data.setdefault("shared_trunk", False)
        return cls(**data)


def require_at_least(config: Any, names: tuple[str, ...], bound: float) -> None:
    """ValueError naming the first of ``names`` whose value on ``config`` is below ``bound`` (or NaN)."""
    for name in names:
        value = getattr(config, name)
        if not value >= bound:
            raise ValueError(f"{name} must be >= {bound}, got {value!r}")


def n_step_targets(
    reward: torch.Tensor, terminated: torch.Tensor, valid: torch.Tensor, value: torch.Tensor, gamma: float, n: int
) -> torch.Tensor:
    """n-step bootstrapped targets for every transition of a window.

    reward, terminated, valid: (B, L) for the transitions leaving entries 0..L-1; value: (B, L + 1) the soft value
    of every entry's observation. Transition ``t`` sums ``γ^k r_{t+k}`` over ``k < m``, where ``m <= n`` stops at
    the first invalid transition (episode or window end) or after a terminal one, then adds ``γ^m V(s_{t+m})``
    unless it hit a terminal. A time-out leaves its final observation valid, so it bootstraps. Entries with
    ``valid[t]`` false get meaningless targets (callers mask them). Returns (B, L).
    """
    b, length = reward.shape
    pad = lambda x, v: torch.cat([x, torch.full((b, n), v, dtype=x.dtype, device=x.device)], dim=1)  # noqa: E731
    r, term, ok = pad(reward, 0.0), pad(terminated, False), pad(valid, False)
    alive = ok[:, :length].clone()
    total = torch.zeros_like(reward)
    discount = torch.ones_like(reward)
    steps = torch.zeros(b, length, dtype=torch.long, device=reward.device)
    ended = torch.zeros(b, length, dtype=torch.bool, device=reward.device)
    for k in range(n):
        total = total + discount * r[:, k : k + length] * alive
        discount = torch.where(alive, discount * gamma, discount)
        steps = steps + alive.long()
        hit = alive & term[:, k : k + length]
        ended = ended | hit
        alive = alive & ~hit & ok[:, k + 1 : k + 1 + length]
    index = torch.arange(length, device=reward.device).unsqueeze(0) + steps
    bootstrap = value.gather(1, index.clamp_max(value.shape[1] - 1))
    return total + (~ended).to(reward.dtype) * discount * bootstrap


# ---------------------------------------------------------------------------------------------------------------


def obs_to_tensors(obs: dict[str, np.ndarray], device: torch.device | str = "cpu") -> dict[str, torch.Tensor]:
    """Numpy observation fields with leading (B, T) axes -> tensors: floats as float32, masks as bool,
    ``robot_index`` as long."""
    out = {}
    for key, value in obs.items():
        t = torch.as_tensor(np.asarray(value))
        if key in ("context", "context_tokens", "nodes", "goal", "privileged"):
            t = t.float()
        elif key in ("node_mask", "action_mask", "adjacency"):
            t = t.bool()
        elif key == "robot_index":
            t = t.long()
        out[key] = t.to(device)
    return out


GRAPH_FIELDS = ("nodes", "node_mask", "action_mask", "adjacency", "robot_index")


def critic_node_features(node_features: int, privileged: bool) -> int:
    """Node-feature width a critic reads: the observation's, plus ``PRIVILEGED_FEATURES`` for an asymmetric one."""
    return node_features + (len(PRIVILEGED_FEATURES) if privileged else 0)


def require_privileged(obs: dict[str, Any], option: str) -> torch.Tensor:
    """``obs["privileged"]``, the ground truth that ``option`` reads; ValueError naming ``option`` without it."""
    if "privileged" not in obs:
        raise ValueError(f"{option} needs obs['privileged'] (NavConfig.privileged_features)")
    return obs["privileged"]


def with_privileged(obs: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """``obs`` with the ground-truth columns ``obs["privileged"]`` appended to ``nodes``: an asymmetric critic's
    input. ValueError without them."""
    return {**obs, "nodes": torch.cat([obs["nodes"], require_privileged(obs, "privileged_critic")], dim=-1)}


def stack_observations(observations: list[dict[str, Any]], fields: tuple[str, ...]) -> dict[str, np.ndarray]:
    """A list of observation dicts -> field -> (T, ...) arrays for each of ``fields``."""
    return {k: np.stack([np.asarray(o[k]) for o in observations]) for k in fields}


def time_slice(obs: dict[str, torch.Tensor], start: int, stop: int) -> dict[str, torch.Tensor]:
    """Entries ``start:stop`` of every (B, W, ...) observation field."""
    return {k: v[:, start:stop] for k, v in obs.items()}


def detach_state(state: LSTMState | None) -> LSTMState | None:
    return None if state is None else (state[0].detach(), state[1].detach())


def loss_extent(loss_mask: np.ndarray) -> int | None:
    """One past the last window entry (column of the (B, W-1) ``loss_mask``) that carries a loss in any row;
    None when no entry does."""
    cols = np.flatnonzero(np.asarray(loss_mask).any(axis=0))
    return int(cols[-1]) + 1 if len(cols) else None


def pool_tokens(tokens: torch.Tensor, factor: int) -> torch.Tensor:
    """Average ``factor`` x ``factor`` blocks of a row-major square token grid: (M, N, C) -> (M, N / factor², C).
    Unchanged for ``factor`` 1 or a grid that is not square or not divisible."""
    m, n, c = tokens.shape
    g = int(round(math.sqrt(n)))
    if factor <= 1 or g * g != n or g % factor:
        return tokens
    grid = tokens.reshape(m, g // factor, factor, g // factor, factor, c)
    return grid.mean(dim=(2, 4)).reshape(m, -1, c)


def branch_tokens(branch: ContextBranch | None, obs: dict[str, torch.Tensor], pool: int = 1) -> torch.Tensor | None:
    """Context tokens (B, T, N, C) of ``obs``: precomputed ``context_tokens`` when present (frozen encoder, already
    pooled), else ``branch`` applied to ``context`` (B, T, 1, S, S) and pooled by ``pool``; None without a branch."""
    if branch is None:
        return None
    if "context_tokens" in obs:
        if not branch.frozen:
            raise ValueError("precomputed context_tokens are only valid for a frozen encoder")
        return obs["context_tokens"]
    ctx = obs["context"]
    b, t = ctx.shape[:2]
    tokens = pool_tokens(branch(ctx.reshape(b * t, *ctx.shape[2:])), pool)
    return tokens.reshape(b, t, *tokens.shape[1:])


class PolicyModel(nn.Module):
    """What acting needs: the context branch (or none) and the actor. Rollout workers and checkpoints hold this.

    ``model_meta`` describes the architecture (see :meth:`metadata`) so that :meth:`from_metadata` rebuilds it.
    """

    def __init__(
        self, policy_config: PolicyConfig, node_features: int, max_nodes: int, context_size: int,
        branch: ContextBranch | None,
    ) -> None:
        super().__init__()
        self.policy_config = policy_config
        self.node_features = int(node_features)
        self.max_nodes = int(max_nodes)
        self.context_size = int(context_size)
        self.branch = branch
        self.actor = Actor(policy_config, node_features, self.context_dim)

    @property
    def uses_context(self) -> bool:
        return self.branch is not None

    @property
    def context_dim(self) -> int | None:
        """Token width ``C`` of the context branch (None without one)."""
        return self.branch.out_dim if self.branch is not None else None

    @property
    def observation_fields(self) -> tuple[str, ...]:
        """The observation keys this policy reads (``context`` only with a context encoder, ``goal`` only for the
        ``"nodemap"`` architecture)."""
        fields = GRAPH_FIELDS + (("goal",) if self.policy_config.arch == "nodemap" else ())
        return fields + (("context",) if self.uses_context else ())

    def initial_state(self, batch_size: int = 1) -> LSTMState:
        """Zero LSTM state ``(h, c)``, each (1, batch_size, d) (what ``state=None`` means)."""
        d = self.policy_config.embed_dim
        return torch.zeros(1, batch_size, d), torch.zeros(1, batch_size, d)

    def context_tokens(self, obs: dict[str, torch.Tensor]) -> torch.Tensor | None:
        """(B, T, 1, S, S) context -> (B, T, N, C) tokens, or None without a context branch. Precomputed
        ``obs["context_tokens"]`` (frozen encoders, see ``RolloutWorker``) are used as they are."""
        return branch_tokens(self.branch, obs, self.policy_config.token_pool)

    @torch.no_grad()
    def batch_tokens(self, contexts: np.ndarray, *, channels_last: bool = False) -> np.ndarray:
        """(M, 1, S, S) contexts -> their (M, N, C) pooled tokens as float16 (what the replay stores for frozen
        encoders). channels_last: feed the encoder NHWC input (for a convolutional encoder whose weights were
        converted with ``.to(memory_format=torch.channels_last)``)."""
        x = torch.as_tensor(np.asarray(contexts, np.float32))
        if channels_last:
            x = x.contiguous(memory_format=torch.channels_last)
        return pool_tokens(self.branch(x), self.policy_config.token_pool).numpy().astype(np.float16)

    def single_tokens(self, context: np.ndarray) -> np.ndarray:
        """One (1, S, S) context -> its (N, C) tokens as float16."""
        return self.batch_tokens(np.asarray(context, np.float32)[None])[0]

    def forward(
        self, obs: dict[str, torch.Tensor], state: LSTMState | None = None
    ) -> tuple[torch.Tensor, LSTMState | None]:
        """Unmasked logits (B, T, K) and the LSTM state."""
        return self.actor(obs, self.context_tokens(obs), state)

    @torch.no_grad()
    def act(
        self, obs: dict[str, Any], state: LSTMState | None, *, greedy: bool, generator: torch.Generator | None = None
    ) -> tuple[int, LSTMState | None]:
        """One env observation (numpy, no batch axes) -> (node index, new state). Greedy = argmax, else sample."""
        keep = set(self.observation_fields)
        if self.uses_context and "context_tokens" in obs:
            keep.discard("context")
            keep.add("context_tokens")
        device = next(self.actor.parameters()).device
        batch = obs_to_tensors({k: np.asarray(obs[k])[None, None] for k in keep}, device)
        logits, state = self.forward(batch, state)
        mask = batch["action_mask"][0, 0]
        if greedy:
            return int(torch.argmax(logits[0, 0].masked_fill(~mask, float("-inf")))), state
        probs, _ = masked_probs_and_log_probs(logits[0, 0], mask)
        return int(torch.multinomial(probs, 1, generator=generator)), state

    def metadata(self) -> dict[str, Any]:
        return {
            "policy_config": self.policy_config.to_dict(),
            "node_features": self.node_features,
            "max_nodes": self.max_nodes,
            "context_size": self.context_size,
            "branch": branch_metadata(self.branch),
        }

    @classmethod
    def from_metadata(cls, meta: dict[str, Any]) -> "PolicyModel":
        return cls(
            PolicyConfig.from_dict(meta["policy_config"]), meta["node_features"], meta["max_nodes"],
            meta["context_size"], rebuild_context_branch(meta["branch"]),
        )

    def numpy_weights(self) -> dict[str, np.ndarray]:
        """State dict as numpy arrays (cheap to pickle to worker processes / Ray)."""
        return {k: v.detach().cpu().numpy() for k, v in self.state_dict().items()}

    def load_numpy_weights(self, weights: dict[str, np.ndarray]) -> None:
        self.load_state_dict({k: torch.from_numpy(np.asarray(v)) for k, v in weights.items()})


def polyak_update(target: nn.Module, online: nn.Module, tau: float) -> None:
    """``target <- tau * online + (1 - tau) * target`` for parameters; buffers (BatchNorm stats) are copied."""
    with torch.no_grad():
        for t, o in zip(target.parameters(), online.parameters()):
            t.mul_(1.0 - tau).add_(o, alpha=tau)
        for t, o in zip(target.buffers(), online.buffers()):
            t.copy_(o)


def target_entropy(action_mask: torch.Tensor, fraction: float) -> torch.Tensor:
    """``fraction · log |valid actions|`` per state; action_mask (..., K) bool -> (...) float (0 for <= 1 action)."""
    count = action_mask.sum(dim=-1).clamp_min(1).to(torch.float32)
    return fraction * torch.log(count)


def alpha_loss(log_alpha: torch.Tensor, entropy: torch.Tensor, target: torch.Tensor, weight: torch.Tensor) -> torch.Tensor:
    """Temperature loss ``mean_w log α · (H - H̄)``: α grows when the entropy is below target, shrinks above."""
    return (log_alpha * (entropy - target).detach() * weight).sum() / weight.sum().clamp_min(1.0)


def twin_critic_loss(
    q1: torch.Tensor, q2: torch.Tensor, action: torch.Tensor, target: torch.Tensor, weight: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """``mean_w (Q1(s, a) - y)² + (Q2(s, a) - y)²`` over a window's transitions, and ``Q1(s, a)``. q1, q2: (B, W, K);
    action, target, weight: (B, W-1)."""
    q1_a = q1[:, :-1].gather(-1, action.unsqueeze(-1)).squeeze(-1)
    q2_a = q2[:, :-1].gather(-1, action.unsqueeze(-1)).squeeze(-1)
    return (((q1_a - target) ** 2 + (q2_a - target) ** 2) * weight).sum() / weight.sum().clamp_min(1.0), q1_a


def prior_kl_divergence(actor: Actor, nodes: torch.Tensor, mask: torch.Tensor, probs: torch.Tensor,
                        log_probs: torch.Tensor) -> torch.Tensor:
    """``KL(π || π₀)`` per step over the valid nodes, ``π₀`` the actor's prior at its initial weight (the reference
    of ``prior_kl``, SAC's, PPO's and TD3's): nodes (B, T, K, F), mask (B, T, K), probs / log_probs (B, T, K) of ``π`` (0 on
    invalid nodes) -> (B, T)."""
    prior_log_probs = masked_log_softmax(actor.initial_prior_logits(nodes), mask)
    return (probs * (log_probs - prior_log_probs.masked_fill(~mask, 0.0))).sum(-1)


class SACLearner:
    """Networks, optimisers and the update step. ``policy`` (a :class:`PolicyModel`) is what workers receive."""

    def __init__(self, policy: PolicyModel, config: SACConfig, device: str = "cpu") -> None:
        self.config = config
        self.device = torch.device(device)
        self.policy = policy.to(self.device)
        pc, nf = policy.policy_config, policy.node_features
        self.shared = config.shared_trunk
        actor = policy.actor
        if self.shared:  # twin Q heads on the policy's own trunk, which only the critic loss trains
            self.critic1 = QHead(pc.embed_dim).to(self.device)
            self.critic2 = QHead(pc.embed_dim).to(self.device)
            self.target_trunk = copy.deepcopy(actor.trunk).requires_grad_(False)
            trunk_params = list(actor.trunk.parameters())
            actor_params = actor.head_parameters()
        else:
            critic_features = critic_node_features(nf, config.privileged_critic)
            self.critic1 = Critic(pc, critic_features, policy.context_dim).to(self.device)
            # one critic trunk: the second critic is a Q head on the first one's trunk (``critic_trunks`` 1)
            self.critic2 = (Critic(pc, critic_features, policy.context_dim) if config.critic_trunks == 2
                            else QHead(pc.embed_dim)).to(self.device)
            self.target_trunk = None
            trunk_params = []
            actor_params = list(actor.parameters())
        self.actor_params = actor_params
        self.target1 = copy.deepcopy(self.critic1).requires_grad_(False)
        self.target2 = copy.deepcopy(self.critic2).requires_grad_(False)
        branch = policy.branch
        self.encoder_trained = branch is not None and not branch.frozen
        self.target_branch = copy.deepcopy(branch).requires_grad_(False) if self.encoder_trained else branch
        self.log_alpha = torch.tensor(math.log(config.init_alpha), device=self.device, requires_grad=True)
        critic_groups = [{"params": trunk_params + list(self.critic1.parameters()) + list(self.critic2.parameters()),
                          "lr": config.critic_lr}]
        if self.encoder_trained:
            critic_groups.append({"params": list(branch.parameters()), "lr": config.encoder_lr})
        self.critic_opt = torch.optim.Adam(critic_groups)
        self.actor_opt = torch.optim.Adam(actor_params, lr=config.actor_lr)
        self.alpha_opt = torch.optim.Adam([self.log_alpha], lr=config.alpha_lr)
        self.updates = 0

    @property
    def alpha(self) -> float:
        return float(self.log_alpha.detach().exp())

    def critic_obs(self, obs: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """What the critics read: ``obs``, with the privileged columns appended to ``nodes`` for an asymmetric
        critic (``privileged_critic``)."""
        return with_privileged(obs) if self.config.privileged_critic else obs

    def q1(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        """The first online critic's Q values (B, T, K) on a sequence, unrolled from a zero LSTM state."""
        tokens = branch_tokens(self.policy.branch, obs, self.policy.policy_config.token_pool)
        if self.shared:
            h2, z_n, _ = self.policy.actor.trunk(obs, tokens)
            return self.critic1(h2, z_n)
        return self.critic1(self.critic_obs(obs), tokens)[0]

    def online_outputs(
        self, obs: dict[str, torch.Tensor], grad_steps: int | None = None
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Online ``Q1, Q2`` and the actor's logits (B, W, K) on a window; the logits read detached trunk outputs
        (shared trunk) or detached tokens (a trunk per network), so only the critic loss trains what is shared.

        ``grad_steps``: only the first ``grad_steps`` entries of the window carry a loss; the rest (the n-step tail,
        read only through detached policy probabilities) is unrolled without autograd from the LSTM state reached
        there. The values and gradients are those of one unroll with autograd over the whole window (tested); the
        backward pass is shorter by the tail."""
        width = obs["nodes"].shape[1]
        # The encoder sees the whole window at once (batch-dependent layers such as BatchNorm see the same batch).
        tokens = branch_tokens(self.policy.branch, obs, self.policy.policy_config.token_pool)
        if grad_steps is None or grad_steps >= width:
            return self._online_segment(obs, tokens, None)[0]
        head_tokens, tail_tokens = (None, None) if tokens is None else (tokens[:, :grad_steps], tokens[:, grad_steps:])
        outputs, states = self._online_segment(time_slice(obs, 0, grad_steps), head_tokens, None)
        with torch.no_grad():
            tail, _ = self._online_segment(time_slice(obs, grad_steps, width), tail_tokens,
                                           tuple(detach_state(s) for s in states))
        return tuple(torch.cat([a, b], dim=1) for a, b in zip(outputs, tail))

    def _online_segment(self, obs: dict[str, torch.Tensor], tokens: torch.Tensor | None, states: tuple | None):
        """``(Q1, Q2, logits)`` on a sequence and its tokens from LSTM ``states`` (None = zeros; one state for the
        shared trunk, three otherwise), and the states at its end."""
        if self.shared:
            h2, z_n, state = self.policy.actor.trunk(obs, tokens, states[0] if states else None)
            q1, q2 = self.critic1(h2, z_n), self.critic2(h2, z_n)
            logits = self.policy.actor.pointer(h2.detach(), z_n.detach(), obs["nodes"])
            return (q1, q2, logits), (state,)
        s1, s2, sa = states if states else (None, None, None)
        q1, q2, s1, s2 = self._twin_q(self.critic1, self.critic2, self.critic_obs(obs), tokens, s1, s2)
        logits, sa = self.policy.actor(obs, tokens.detach() if tokens is not None else None, sa)
        return (q1, q2, logits), (s1, s2, sa)

    @torch.no_grad()
    def target_outputs(self, obs: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor, Any]:
        """Target ``Q'1, Q'2`` (B, W, K) on a window, and what produced them: the target trunk's ``(h2, z_N)``
        (shared trunk) or the target encoder's tokens."""
        target_tokens = branch_tokens(self.target_branch, obs, self.policy.policy_config.token_pool)
        if self.shared:
            th2, tz_n, _ = self.target_trunk(obs, target_tokens)
            return self.target1(th2, tz_n), self.target2(th2, tz_n), (th2, tz_n)
        q1, q2, _, _ = self._twin_q(self.target1, self.target2, self.critic_obs(obs), target_tokens, None, None)
        return q1, q2, target_tokens

    @staticmethod
    def _twin_q(critic1: nn.Module, critic2: nn.Module, obs: dict[str, torch.Tensor], tokens: torch.Tensor | None,
                s1: LSTMState | None, s2: LSTMState | None):
        """``(Q1, Q2, state1, state2)`` of two critics with trunks of their own (``shared_trunk`` off): two
        :class:`Critic` s, or a :class:`Critic` and a :class:`QHead` on its trunk (``critic_trunks`` 1, whose
        second state is then None)."""
        if isinstance(critic2, QHead):
            h2, z_n, s1 = critic1.trunk(obs, tokens, s1)
            return critic1.head(h2, z_n), critic2(h2, z_n), s1, None
        q1, s1 = critic1(obs, tokens, s1)
        q2, s2 = critic2(obs, tokens, s2)
        return q1, q2, s1, s2

    def losses(self, batch: dict[str, Any]) -> dict[str, torch.Tensor]:
        """All SAC losses for one replay batch (see ``SequenceReplay.sample``) without stepping optimisers."""
        cfg = self.config
        obs = obs_to_tensors(batch["obs"], self.device)
        action = torch.as_tensor(batch["action"], device=self.device).long()  # (B, W-1)
        reward = torch.as_tensor(batch["reward"], device=self.device).float()
        done = torch.as_tensor(batch["terminated"], device=self.device).float()
        weight = torch.as_tensor(batch["loss_mask"], device=self.device).float()
        mask = obs["action_mask"]  # (B, W, K)

        self.policy.train()
        q1, q2, logits = self.online_outputs(obs, loss_extent(batch["loss_mask"]))
        probs, log_probs = masked_probs_and_log_probs(logits, mask)
        alpha = self.log_alpha.exp().detach()

        with torch.no_grad():
            tq1, tq2, _ = self.target_outputs(obs)
            soft_v = (probs.detach() * (torch.minimum(tq1, tq2) - alpha * log_probs.detach())).sum(-1)  # (B, W)
            valid = torch.as_tensor(batch["valid"], device=self.device).bool()
            target = n_step_targets(reward * cfg.reward_scale, done.bool(), valid, soft_v, cfg.gamma, cfg.n_step)

        norm = weight.sum().clamp_min(1.0)
        critic_loss, q1_a = twin_critic_loss(q1, q2, action, target, weight)

        cur_probs, cur_log_probs = probs[:, :-1], log_probs[:, :-1]
        min_q = torch.minimum(q1, q2)[:, :-1].detach()
        actor_loss = ((cur_probs * (alpha * cur_log_probs - min_q)).sum(-1) * weight).sum() / norm
        stats = {}
        if cfg.prior_kl > 0:
            kl = self.prior_kl_divergence(obs["nodes"][:, :-1], mask[:, :-1], cur_probs, cur_log_probs)
            mean_kl = (kl * weight).sum() / norm
            actor_loss = actor_loss + cfg.prior_kl * mean_kl
            stats["prior_kl"] = mean_kl.detach()
        if cfg.oracle_imitation > 0:
            ce, agree = self.oracle_cross_entropy(obs, mask[:, :-1], cur_log_probs)
            mean_ce = (ce * weight).sum() / norm
            actor_loss = actor_loss + cfg.oracle_imitation * mean_ce
            stats["oracle_ce"] = mean_ce.detach()
            stats["oracle_agreement"] = ((agree * weight).sum() / norm).detach()
        entropy = -(cur_probs * cur_log_probs).sum(-1)
        h_target = target_entropy(mask[:, :-1], cfg.target_entropy_frac)
        temp_loss = alpha_loss(self.log_alpha, entropy, h_target, weight)
        return {
            "critic": critic_loss,
            "actor": actor_loss,
            "alpha_loss": temp_loss,
            "entropy": ((entropy * weight).sum() / norm).detach(),
            "target_entropy": ((h_target * weight).sum() / norm).detach(),
            "q_mean": ((q1_a.detach() * weight).sum() / norm),
            "target_mean": ((target * weight).sum() / norm),
            **stats,
        }

    def prior_kl_divergence(self, nodes: torch.Tensor, mask: torch.Tensor, probs: torch.Tensor,
                            log_probs: torch.Tensor) -> torch.Tensor:
        """:func:`prior_kl_divergence` of this learner's actor."""
        return prior_kl_divergence(self.policy.actor, nodes, mask, probs, log_probs)

    def oracle_cross_entropy(self, obs: dict[str, torch.Tensor], mask: torch.Tensor,
                             log_probs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``-log π(a*)`` per step, ``a*`` the oracle's choice, and whether ``π``'s mode is ``a*``
        (``oracle_imitation``): obs with nodes (B, W, K, F) and privileged (B, W, K, 2), mask (B, T, K) and
        log_probs (B, T, K) of ``π`` (0 on invalid nodes) for the first T = W - 1 steps -> two (B, T) tensors, 0 on
        steps without a valid node."""
        steps = mask.shape[1]
        truth = require_privileged(obs, "oracle_imitation")[:, :steps]
        teacher_logits = self.policy.actor.oracle_logits(obs["nodes"][:, :steps], truth)
        choice = teacher_logits.masked_fill(~mask, -torch.inf).argmax(-1, keepdim=True)  # (B, T, 1)
        any_valid = mask.any(-1)
        ce = -log_probs.gather(-1, choice).squeeze(-1) * any_valid
        agree = (log_probs.masked_fill(~mask, -torch.inf).argmax(-1, keepdim=True) == choice).squeeze(-1) & any_valid
        return ce, agree.float()

    def update(self, batch: dict[str, Any]) -> dict[str, float]:
        """One gradient step on critics (+ encoder), actor and temperature, then the target update."""
        cfg = self.config
        out = self.losses(batch)
        self.critic_opt.zero_grad(set_to_none=True)
        self.actor_opt.zero_grad(set_to_none=True)
        self.alpha_opt.zero_grad(set_to_none=True)
        # The three losses touch disjoint parameter sets (actor sees detached tokens and Q), so one backward works.
        (out["critic"] + out["actor"] + out["alpha_loss"]).backward()
        critic_params = [p for g in self.critic_opt.param_groups for p in g["params"]]
        grad_critic = nn.utils.clip_grad_norm_(critic_params, cfg.grad_clip)
        grad_actor = nn.utils.clip_grad_norm_(self.actor_params, cfg.grad_clip)
        self.critic_opt.step()
        actor_step = self.updates >= cfg.actor_starts
        if actor_step:
            self.actor_opt.step()
            self.alpha_opt.step()
        self.updates += 1
        if cfg.target_copy_every > 0:
            rate = 1.0 if self.updates % cfg.target_copy_every == 0 else 0.0
        else:
            rate = cfg.tau
        if rate > 0:
            polyak_update(self.target1, self.critic1, rate)
            polyak_update(self.target2, self.critic2, rate)
            if self.shared:
                polyak_update(self.target_trunk, self.policy.actor.trunk, rate)
            if self.encoder_trained:
                polyak_update(self.target_branch, self.policy.branch, rate)
        stats = {k: float(v.detach()) for k, v in out.items()}
        if self.policy.actor.has_prior:
            stats["prior_weight"] = float(self.policy.actor.log_prior_weight.detach().exp())
        stats.update(alpha=self.alpha, grad_norm_critic=float(grad_critic), grad_norm_actor=float(grad_actor),
                     critic_clipped=float(float(grad_critic) > cfg.grad_clip), actor_step=float(actor_step))
        return stats

    # ------------------------------------------------------------------ persistence
    def state_dict(self) -> dict[str, Any]:
        return {
            "policy": self.policy.state_dict(),
            "critic1": self.critic1.state_dict(),
            "critic2": self.critic2.state_dict(),
            "target1": self.target1.state_dict(),
            "target2": self.target2.state_dict(),
            "target_branch": self.target_branch.state_dict() if self.encoder_trained else None,
            "target_trunk": self.target_trunk.state_dict() if self.shared else None,
            "log_alpha": self.log_alpha.detach().cpu(),
            "critic_opt": self.critic_opt.state_dict(),
            "actor_opt": self.actor_opt.state_dict(),
            "alpha_opt": self.alpha_opt.state_dict(),
            "updates": self.updates,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.policy.load_state_dict(state["policy"])
        self.critic1.load_state_dict(state["critic1"])
        self.critic2.load_state_dict(state["critic2"])
        self.target1.load_state_dict(state["target1"])
        self.target2.load_state_dict(state["target2"])
        if self.encoder_trained:
            self.target_branch.load_state_dict(state["target_branch"])
        if self.shared:
            self.target_trunk.load_state_dict(state["target_trunk"])
        with torch.no_grad():
            self.log_alpha.copy_(state["log_alpha"])
        self.critic_opt.load_state_dict(state["critic_opt"])
        self.actor_opt.load_state_dict(state["actor_opt"])
        self.alpha_opt.load_state_dict(state["alpha_opt"])
        self.updates = int(state["updates"])
