"""Context-aware navigation policy and critic (docs/method.md §7, paper §III-C).

Both networks share one trunk design:

1. node features -> linear embedding -> ``num_layers`` pre-norm self-attention blocks over the nodes -> ``z_N``
   (attention restricted to the observed kNN edges plus self when ``use_adjacency``; padding is never attended);
2. an LSTM over the trajectory; its input at step ``t`` is the robot node's embedding and the mean node
   embedding, giving ``h_t``;
3. ``h1 = MHCA(h_t, z_C, z_C) + h_t`` (skipped when there is no context encoder);
4. ``h2 = MHCA(h1, z_N, z_N) + h1``.

Two architectures (``PolicyConfig.arch``):

- ``"paper"``: exactly the above (the paper's design). One query vector reads the map; nodes never see it.
- ``"nodemap"`` (default): the map tokens ``z_C`` and a *goal token* (the goal's position in the context frame,
  clipped to the window border, with its direction and distance) form one token set, with Fourier position
  encodings of their centres in the context frame; node embeddings get the same position encoding of their own
  context-frame position (node features ``context_x, context_y``). Halfway through the node blocks every node
  cross-attends to that token set (``z_N += MHCA(z_N, z_C ∪ goal)``), so each candidate reads the map around and
  beyond it in one shared frame; step 3 reads the same token set. Without a context encoder the token set is the
  goal token alone.

The actor ends in a pointer attention ``softmax(q(h2)·k(z_i)/sqrt(d))`` over the valid candidates; the critic ends in
an MLP on ``[h2, z_i]`` giving ``Q(s, i)`` for every node. Only the last layer differs, and the critic sees exactly
the policy's observation (no privileged information: the authors' release is not followed on purpose,
docs/method.md §12).

Shapes: ``B`` batch, ``T`` time, ``K`` = K_max nodes, ``F`` node features, ``N`` context tokens, ``C`` token width,
``d`` = ``embed_dim``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import torch
from torch import nn
from torch.nn import functional as F

from macronav.envs.config import NODE_FEATURE_SETS, PRIVILEGED_FEATURES

LSTMState = tuple[torch.Tensor, torch.Tensor]


@dataclass
class PolicyConfig:
    """Sizes of the policy / critic trunk.

    embed_dim:
        ``d'``, width of node embeddings, LSTM state and attention (paper 128).
    num_layers:
        Self-attention blocks over the nodes (paper 6).
    num_heads:
        Attention heads in every attention layer (paper 8); must divide ``embed_dim``.
    ffn_ratio:
        Hidden width of the feed-forward blocks, as a multiple of ``embed_dim``.
    use_adjacency:
        Restrict node self-attention to the observed kNN edges (plus self). The paper writes plain MHSA; the edges
        are the only way the graph structure reaches the network, so they are used by default.
    use_lstm:
        Keep the trajectory LSTM (the paper's design). ``False`` feeds the LSTM input straight through (ablation).
    arch:
        ``"nodemap"`` (goal token, node-to-map cross-attention, shared position frame) or ``"paper"`` (the paper's
        trunk); see the module docstring. Checkpoints written before this field existed are ``"paper"``.
    node_map_layers:
        Node-to-map cross-attention blocks (``"nodemap"`` only), inserted after the first half of the node blocks.
    position_frequencies:
        Octaves of the Fourier position encoding of context-frame positions (``"nodemap"`` only).
    token_pool:
        Average ``token_pool`` x ``token_pool`` blocks of the encoder's token grid before the policy reads them
        (1 = all tokens). The small preset pools its 16 x 16 grid to 8 x 8 tokens of 12.8 m: the learner's cost is
        dominated by projecting and attending to tokens (five trunk passes per update), and 4x fewer tokens make
        training with a ViT fast enough for 2 CPU cores.
    prior_weight:
        Initial weight ``β`` of a classical prior added to the actor's pointer logits: ``logit_i += β · p_i`` with
        ``p_i`` the node feature ``belief_progress`` (the decrease of the belief cost-to-go, unknown as free, from
        the robot to node ``i``; ``--node-features extended`` only). ``β = exp(log β)`` is learnt with the actor.
        0 (default) leaves the paper's pointer unchanged. With ``β`` of a few units, the untrained actor's greedy
        choice is the node of greatest belief progress, the choice of the classical ``optimistic`` planner, and RL
        learns the residual: where the map or the history says that the free-space assumption is wrong.
    prior_kind:
        What the prior scores (``prior_weight > 0`` only). ``"progress"``: ``p_i = belief_progress_i``, the node
        that gets furthest along the belief cost-to-go. ``"optimistic"``: the ``optimistic`` planner's criterion,
        ``p_i = -(s·|c_i| - belief_progress_i) + PRIOR_TIE · belief_progress_i``, minus the detour of going
        through node ``i`` (straight step to the node plus its cost-to-go, against the robot's own cost-to-go,
        both in units of ``2 local_radius_m``) with the planner's tie-break toward the node furthest along.
        ``"progress"`` ignores the step and so prefers off-path nodes of a little more progress; on the 20
        validation episodes it started RL at SPL 0.835 against the planner's 0.899.
    prior_step_scale:
        ``s``: converts the node features ``(context_x, context_y)`` into the unit of ``belief_progress``,
        ``(context_window_m / 2) / (2 local_radius_m)``. Set from the environment by the trainer; needed by
        ``prior_kind="optimistic"``.
    """

    embed_dim: int = 128
    num_layers: int = 6
    num_heads: int = 8
    ffn_ratio: int = 2
    use_adjacency: bool = True
    use_lstm: bool = True
    arch: str = "nodemap"
    node_map_layers: int = 1
    position_frequencies: int = 6
    token_pool: int = 1
    prior_weight: float = 0.0
    prior_kind: str = "progress"
    prior_step_scale: float = 0.0

    def __post_init__(self) -> None:
        if self.arch not in ARCHS:
            raise ValueError(f"arch must be one of {ARCHS}, got {self.arch!r}")
        for name in ("embed_dim", "num_layers", "num_heads", "ffn_ratio", "node_map_layers", "position_frequencies",
                     "token_pool"):
            value = getattr(self, name)
            if not isinstance(value, int) or value <= 0:
                raise ValueError(f"{name} must be a positive int, got {value!r}")
        if self.embed_dim % self.num_heads:
            raise ValueError(f"num_heads ({self.num_heads}) must divide embed_dim ({self.embed_dim})")
        if isinstance(self.prior_weight, bool) or not isinstance(self.prior_weight, (int, float)) \
                or not 0.0 <= self.prior_weight <= 100.0:
            raise ValueError(f"prior_weight must be a number in [0, 100], got {self.prior_weight!r}")
        if self.prior_kind not in PRIOR_KINDS:
            raise ValueError(f"prior_kind must be one of {PRIOR_KINDS}, got {self.prior_kind!r}")
        if isinstance(self.prior_step_scale, bool) or not isinstance(self.prior_step_scale, (int, float)) \
                or not 0.0 <= self.prior_step_scale <= 1e4:
            raise ValueError(f"prior_step_scale must be a number in [0, 1e4], got {self.prior_step_scale!r}")
        if self.prior_weight > 0 and self.prior_kind == "optimistic" and self.prior_step_scale <= 0:
            raise ValueError("prior_kind 'optimistic' needs prior_step_scale > 0 (context_window_m / 2 over "
                             "2 local_radius_m; the trainer sets it from the environment)")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "PolicyConfig":
        data = dict(data)
        data.setdefault("arch", "paper")  # checkpoints from before the field existed
        return cls(**data)


ARCHS = ("nodemap", "paper")
PRIOR_KINDS = ("progress", "optimistic")
# Weight of belief progress among nodes of equal detour in the "optimistic" prior: nodes on one shortest path tie
# on the detour, and the planner takes the one furthest along (the robot node, which makes no progress, loses).
PRIOR_TIE = 0.1

POLICY_PRESETS: dict[str, PolicyConfig] = {
    # The paper's sizes.
    "paper": PolicyConfig(embed_dim=128, num_layers=6, num_heads=8),
    # Narrow and shallow, so SAC runs on 2 CPU cores.
    "small": PolicyConfig(embed_dim=64, num_layers=2, num_heads=4, token_pool=2),
}


def policy_config(preset: str, **overrides: Any) -> PolicyConfig:
    """The named preset (``"small"`` or ``"paper"``) with some fields replaced."""
    if preset not in POLICY_PRESETS:
        raise ValueError(f"preset must be one of {sorted(POLICY_PRESETS)}, got {preset!r}")
    return PolicyConfig(**{**POLICY_PRESETS[preset].to_dict(), **overrides})


def masked_log_softmax(logits: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """``log softmax`` over the last axis restricted to ``mask`` (bool, same shape).

    Invalid entries get ``-inf`` (probability exactly 0). Rows without any valid entry (only sequence padding in
    replay batches) return all ``-inf``; callers must drop them with a step mask. Never modifies its inputs.
    """
    any_valid = mask.any(dim=-1, keepdim=True)
    safe_mask = mask | ~any_valid  # padding rows: softmax over everything, result replaced below
    masked = logits.masked_fill(~safe_mask, float("-inf"))
    log_probs = masked - torch.logsumexp(masked, dim=-1, keepdim=True)
    return log_probs.masked_fill(~mask, float("-inf"))


def masked_probs_and_log_probs(logits: torch.Tensor, mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """``(probs, log_probs)`` with ``probs = 0`` and ``log_probs = 0`` (not ``-inf``) on invalid entries, so that
    expectations ``sum(probs * (... log_probs ...))`` stay finite."""
    log_probs = masked_log_softmax(logits, mask)
    probs = log_probs.exp()  # exp(-inf) = 0 on invalid entries
    return probs, log_probs.masked_fill(~mask, 0.0)


def attention_bias(allowed: torch.Tensor) -> torch.Tensor:
    """Boolean ``allowed`` (M, Lq, Lk) -> additive float mask (M, 1, Lq, Lk): 0 where allowed, -inf elsewhere.
    Every row must allow at least one key (otherwise its softmax is NaN)."""
    bias = torch.zeros(allowed.shape, dtype=torch.float32, device=allowed.device)
    return bias.masked_fill(~allowed, float("-inf")).unsqueeze(1)


class MultiHeadAttention(nn.Module):
    """Multi-head scaled dot-product attention (``F.scaled_dot_product_attention``) with an additive mask.

    The mask is built once per forward by :func:`attention_bias` and shared by all layers and heads: on CPU with
    node sets this small (K <= 22) that is ~1.5x faster than ``nn.MultiheadAttention`` with boolean masks (measured).
    """

    def __init__(self, dim: int, heads: int) -> None:
        super().__init__()
        self.heads = heads
        self.head_dim = dim // heads
        self.q = nn.Linear(dim, dim)
        self.kv = nn.Linear(dim, 2 * dim)
        self.out = nn.Linear(dim, dim)

    def forward(self, query: torch.Tensor, keys: torch.Tensor, bias: torch.Tensor | None = None) -> torch.Tensor:
        """query (M, Lq, d), keys (M, Lk, d), bias (M, 1, Lq or 1, Lk) float from :func:`attention_bias` or None
        -> (M, Lq, d)."""
        m, lq, d = query.shape
        lk = keys.shape[1]
        q = self.q(query).view(m, lq, self.heads, self.head_dim).transpose(1, 2)  # (M, H, Lq, dh)
        k, v = self.kv(keys).view(m, lk, 2, self.heads, self.head_dim).permute(2, 0, 3, 1, 4)
        out = F.scaled_dot_product_attention(q, k, v, attn_mask=bias)
        return self.out(out.transpose(1, 2).reshape(m, lq, d))


class SelfAttentionBlock(nn.Module):
    """Pre-norm transformer block: ``x + MHA(LN(x), keys)`` then ``x + FFN(LN(x))``; the keys are ``LN(x)`` itself
    (self-attention) unless other, already normalised, ``keys`` are given (nodes reading map tokens)."""

    def __init__(self, dim: int, heads: int, ffn_ratio: int) -> None:
        super().__init__()
        self.norm1 = nn.LayerNorm(dim)
        self.attn = MultiHeadAttention(dim, heads)
        self.norm2 = nn.LayerNorm(dim)
        self.ffn = nn.Sequential(nn.Linear(dim, dim * ffn_ratio), nn.GELU(), nn.Linear(dim * ffn_ratio, dim))

    def forward(self, x: torch.Tensor, bias: torch.Tensor | None, keys: torch.Tensor | None = None) -> torch.Tensor:
        """x: (B, K, d); bias: (B, 1, K, L) additive mask (:func:`attention_bias`) or None; keys: (B, L, d)."""
        h = self.norm1(x)
        x = x + self.attn(h, h if keys is None else keys, bias)
        return x + self.ffn(self.norm2(x))


class CrossAttention(nn.Module):
    """``query + MHCA(LN(query), keys, keys)`` for a single query vector per sample."""

    def __init__(self, dim: int, heads: int) -> None:
        super().__init__()
        self.norm = nn.LayerNorm(dim)
        self.attn = MultiHeadAttention(dim, heads)

    def forward(self, query: torch.Tensor, keys: torch.Tensor, allowed: torch.Tensor | None = None) -> torch.Tensor:
        """query: (B, d); keys: (B, M, d); allowed: (B, M) bool (>= 1 True per row) or None for all."""
        bias = attention_bias(allowed.unsqueeze(1)) if allowed is not None else None
        return query + self.attn(self.norm(query).unsqueeze(1), keys, bias).squeeze(1)


# Columns of the node features holding the node's position in the context frame ([-1, 1], x then y): NavEnv's
# ``context_x, context_y`` and the toy environment's ``rel_x, rel_y``.
NODE_POSITION_COLUMNS = (4, 5)
# Width of the ``goal`` observation (``macronav.envs.config.GOAL_FEATURES``); its first two entries are the goal's
# position in the context frame.
GOAL_TOKEN_FEATURES = 6


class FourierPositions(nn.Module):
    """Context-frame positions ``(..., 2)`` in [-1, 1] -> ``(..., d)``: sin / cos at ``octaves`` frequencies
    ``2^k π`` per axis, then a linear layer. One instance per trunk encodes nodes, map tokens and the goal alike,
    so all three share one positional frame."""

    def __init__(self, dim: int, octaves: int) -> None:
        super().__init__()
        self.register_buffer("freqs", (2.0 ** torch.arange(octaves, dtype=torch.float32)) * math.pi, persistent=False)
        self.proj = nn.Linear(4 * octaves, dim)

    def forward(self, xy: torch.Tensor) -> torch.Tensor:
        angles = xy.unsqueeze(-1) * self.freqs  # (..., 2, octaves)
        return self.proj(torch.cat([angles.sin(), angles.cos()], dim=-1).flatten(-2))


def token_grid_positions(num_tokens: int) -> torch.Tensor:
    """Centres ``(N, 2)`` (x, y) in the context frame [-1, 1] of a row-major square token grid (rows along +y, as the
    context map's rows); zeros when ``N`` is not a square (no known layout)."""
    g = int(round(math.sqrt(num_tokens)))
    if g * g != num_tokens:
        return torch.zeros(num_tokens, 2)
    centres = (torch.arange(g, dtype=torch.float32) + 0.5) / g * 2.0 - 1.0
    rows, cols = torch.meshgrid(centres, centres, indexing="ij")
    return torch.stack([cols.reshape(-1), rows.reshape(-1)], dim=1)


class NavTrunk(nn.Module):
    """Shared trunk of actor and critic; see the module docstring.

    node_features: ``F``; context_dim: token width ``C`` of the context encoder, or ``None`` without one. The
    encoder's tokens are taken as a row-major square grid over the context window (:func:`token_grid_positions`).
    """

    def __init__(self, config: PolicyConfig, node_features: int, context_dim: int | None) -> None:
        super().__init__()
        d = config.embed_dim
        self.config = config
        self.nodemap = config.arch == "nodemap"
        self.node_embed = nn.Linear(node_features, d)
        self.node_blocks = nn.ModuleList(
            SelfAttentionBlock(d, config.num_heads, config.ffn_ratio) for _ in range(config.num_layers)
        )
        self.node_norm = nn.LayerNorm(d)
        self.lstm_in = nn.Sequential(nn.Linear(2 * d, d), nn.GELU())
        self.lstm = nn.LSTM(d, d, batch_first=True) if config.use_lstm else None
        self.context_proj = (
            nn.Sequential(nn.Linear(context_dim, d), nn.LayerNorm(d)) if context_dim is not None else None
        )
        reads_tokens = context_dim is not None or self.nodemap
        self.context_attn = CrossAttention(d, config.num_heads) if reads_tokens else None
        self.node_attn = CrossAttention(d, config.num_heads)
        if self.nodemap:
            self.positions = FourierPositions(d, config.position_frequencies)
            self.goal_embed = nn.Linear(GOAL_TOKEN_FEATURES, d)
            self.token_norm = nn.LayerNorm(d)
            self.node_map_blocks = nn.ModuleList(
                SelfAttentionBlock(d, config.num_heads, config.ffn_ratio) for _ in range(config.node_map_layers)
            )
            self.map_after = config.num_layers // 2  # node blocks before the node-to-map blocks
            self._token_xy: dict[tuple[int, str], torch.Tensor] = {}

    def token_positions(self, num_tokens: int, device: torch.device) -> torch.Tensor:
        """Cached :func:`token_grid_positions` (N, 2) on ``device``."""
        key = (num_tokens, str(device))
        if key not in self._token_xy:
            self._token_xy[key] = token_grid_positions(num_tokens).to(device)
        return self._token_xy[key]

    def token_set(self, obs: dict[str, torch.Tensor], context_tokens: torch.Tensor | None, m: int) -> torch.Tensor:
        """``"nodemap"``: the (M, N + 1, d) map tokens and goal token, position-encoded and normalised.
        ``"paper"``: the projected context tokens (M, N, d)."""
        parts = []
        if context_tokens is not None:
            tokens = self.context_proj(context_tokens.reshape(m, *context_tokens.shape[2:]))
            if self.nodemap:
                tokens = tokens + self.positions(self.token_positions(tokens.shape[1], tokens.device))
            parts.append(tokens)
        if self.nodemap:
            if "goal" not in obs:
                raise ValueError("the nodemap policy needs the observation field 'goal'")
            goal = obs["goal"].reshape(m, 1, -1)
            parts.append(self.goal_embed(goal) + self.positions(goal[..., :2]))
            return self.token_norm(torch.cat(parts, dim=1))
        return parts[0]

    def encode_nodes(self, nodes: torch.Tensor, node_mask: torch.Tensor, adjacency: torch.Tensor,
                     tokens: torch.Tensor | None = None) -> torch.Tensor:
        """nodes (M, K, F) float, node_mask (M, K) bool, adjacency (M, K, K) bool, tokens (M, L, d) for
        ``"nodemap"`` -> z_N (M, K, d)."""
        k = nodes.shape[1]
        eye = torch.eye(k, dtype=torch.bool, device=nodes.device)
        allowed = node_mask.unsqueeze(1).expand(-1, k, -1)
        if self.config.use_adjacency:
            allowed = allowed & adjacency
        allowed = allowed | eye  # every row attends at least to itself (no NaN rows for padding)
        bias = attention_bias(allowed)
        x = self.node_embed(nodes)
        if not self.nodemap:
            for block in self.node_blocks:
                x = block(x, bias)
            return self.node_norm(x)
        x = x + self.positions(nodes[..., list(NODE_POSITION_COLUMNS)])
        for block in self.node_blocks[: self.map_after]:
            x = block(x, bias)
        for block in self.node_map_blocks:
            x = block(x, None, tokens)
        for block in self.node_blocks[self.map_after :]:
            x = block(x, bias)
        return self.node_norm(x)

    def forward(
        self,
        obs: dict[str, torch.Tensor],
        context_tokens: torch.Tensor | None,
        state: LSTMState | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor, LSTMState | None]:
        """Unroll over a sequence.

        obs: ``nodes`` (B, T, K, F), ``node_mask`` (B, T, K) bool, ``adjacency`` (B, T, K, K) bool,
        ``robot_index`` (B, T) long, and for ``"nodemap"`` ``goal`` (B, T, 6). context_tokens: (B, T, N, C) or None.
        state: LSTM ``(h, c)`` each (1, B, d), or None for zeros. Returns ``h2`` (B, T, d), ``z_N`` (B, T, K, d)
        and the final LSTM state.
        """
        nodes = obs["nodes"]
        b, t, k, _ = nodes.shape
        if self.context_proj is not None and context_tokens is None:
            raise ValueError("this network was built with a context encoder: context_tokens are required")
        tokens = self.token_set(obs, context_tokens, b * t) if self.context_attn is not None else None
        node_mask = obs["node_mask"].reshape(b * t, k)
        z_n = self.encode_nodes(nodes.reshape(b * t, k, -1), node_mask, obs["adjacency"].reshape(b * t, k, k),
                                tokens)
        robot = obs["robot_index"].reshape(b * t)
        robot_emb = z_n[torch.arange(b * t, device=nodes.device), robot]
        weights = node_mask.unsqueeze(-1).to(z_n.dtype)
        mean_emb = (z_n * weights).sum(1) / weights.sum(1).clamp_min(1.0)
        x = self.lstm_in(torch.cat([robot_emb, mean_emb], dim=-1)).reshape(b, t, -1)
        if self.lstm is not None:
            h, state = self.lstm(x, state)
        else:
            h, state = x, None
        h = h.reshape(b * t, -1)
        if tokens is not None:
            h = self.context_attn(h, tokens)
        # Rows without any node exist only as replay padding; let them attend everything rather than produce NaN.
        allowed = node_mask | ~node_mask.any(dim=1, keepdim=True)
        h = self.node_attn(h, z_n, allowed)
        return h.reshape(b, t, -1), z_n.reshape(b, t, k, -1), state


class Actor(nn.Module):
    """Policy ``π(a | o)`` over node indices: trunk + pointer attention (+ the classical prior, ``prior_weight``)."""

    def __init__(self, config: PolicyConfig, node_features: int, context_dim: int | None) -> None:
        super().__init__()
        self.trunk = NavTrunk(config, node_features, context_dim)
        d = config.embed_dim
        self.query = nn.Linear(d, d)
        self.key = nn.Linear(d, d)
        self.scale = 1.0 / math.sqrt(d)
        self.prior_index: int | None = None
        self.log_prior_weight: nn.Parameter | None = None
        if config.prior_weight > 0:
            extended = NODE_FEATURE_SETS["extended"]
            if node_features != len(extended):
                raise ValueError(f"prior_weight > 0 needs the extended node features ({len(extended)} per node, "
                                 f"with belief_progress), got {node_features}: train with --node-features extended")
            self.prior_index = extended.index("belief_progress")
            self.position_index = (extended.index("context_x"), extended.index("context_y"))
            self.prior_kind = config.prior_kind
            self.prior_step_scale = float(config.prior_step_scale)
            self.initial_prior_weight = float(config.prior_weight)
            self.log_prior_weight = nn.Parameter(torch.tensor(math.log(config.prior_weight)))

    def head_parameters(self) -> list[nn.Parameter]:
        """The parameters after the trunk: the pointer's query and key, and the prior's log weight."""
        params = [*self.query.parameters(), *self.key.parameters()]
        return params + ([self.log_prior_weight] if self.has_prior else [])

    @property
    def has_prior(self) -> bool:
        return self.log_prior_weight is not None

    def prior_score(self, nodes: torch.Tensor) -> torch.Tensor:
        """The prior's score ``p_i`` of every node (``PolicyConfig.prior_kind``): nodes (..., K, F) -> (..., K)."""
        progress = nodes[..., self.prior_index]
        if self.prior_kind == "progress":
            return progress
        x, y = nodes[..., self.position_index[0]], nodes[..., self.position_index[1]]
        step = torch.sqrt((x * x + y * y).clamp_min(1e-12)) * self.prior_step_scale
        return (1.0 + PRIOR_TIE) * progress - step

    def initial_prior_logits(self, nodes: torch.Tensor) -> torch.Tensor:
        """``β₀ · p_i`` with the initial, fixed weight: the logits of the classical prior as a policy of its own
        (the reference of ``SACConfig.prior_kl``). nodes (..., K, F) -> (..., K)."""
        return self.initial_prior_weight * self.prior_score(nodes)

    def oracle_logits(self, nodes: torch.Tensor, privileged: torch.Tensor) -> torch.Tensor:
        """``β₀ · p*_i``: the prior's logits with each node's ground-truth progress (``privileged``, columns
        ``PRIVILEGED_FEATURES``) in place of its belief progress, i.e. the ``oracle`` planner's criterion, whose
        argmax is the teacher of ``SACConfig.oracle_imitation``. nodes (..., K, F), privileged (..., K, 2) ->
        (..., K)."""
        if not self.has_prior:
            raise ValueError("oracle_logits needs the classical prior (prior_weight > 0)")
        truth = nodes.clone()
        truth[..., self.prior_index] = privileged[..., PRIVILEGED_FEATURES.index("true_progress")]
        return self.initial_prior_logits(truth)

    def pointer(self, h2: torch.Tensor, z_n: torch.Tensor, nodes: torch.Tensor) -> torch.Tensor:
        """Pointer logits ``q(h2)·k(z_i)/sqrt(d)`` (+ ``β · p_i``, the prior): h2 (B, T, d), z_n (B, T, K, d),
        nodes (B, T, K, F) the node features -> (B, T, K)."""
        logits = torch.einsum("btd,btkd->btk", self.query(h2), self.key(z_n)) * self.scale
        if self.has_prior:
            logits = logits + self.log_prior_weight.exp() * self.prior_score(nodes)
        return logits

    def forward(
        self, obs: dict[str, torch.Tensor], context_tokens: torch.Tensor | None, state: LSTMState | None = None
    ) -> tuple[torch.Tensor, LSTMState | None]:
        """Logits (B, T, K), unmasked; apply :func:`masked_log_softmax` with ``obs["action_mask"]``."""
        h2, z_n, state = self.trunk(obs, context_tokens, state)
        return self.pointer(h2, z_n, obs["nodes"]), state


class QHead(nn.Module):
    """``Q(o, a)`` for every node from the trunk's outputs: an MLP on ``[h2, z_a]``, its first layer split into an
    ``h2`` part and a ``z_a`` part (the same function without a (B, T, K, 2d) concatenation)."""

    def __init__(self, dim: int) -> None:
        super().__init__()
        self.head_state = nn.Linear(dim, dim)
        self.head_node = nn.Linear(dim, dim, bias=False)
        self.head_out = nn.Sequential(nn.GELU(), nn.Linear(dim, 1))

    def forward(self, h2: torch.Tensor, z_n: torch.Tensor) -> torch.Tensor:
        """h2 (B, T, d), z_n (B, T, K, d) -> Q (B, T, K)."""
        return self.head_out(self.head_state(h2).unsqueeze(2) + self.head_node(z_n)).squeeze(-1)


class Critic(nn.Module):
    """``Q(o, a)`` for every node ``a`` with a trunk of its own: trunk + :class:`QHead`."""

    def __init__(self, config: PolicyConfig, node_features: int, context_dim: int | None) -> None:
        super().__init__()
        self.trunk = NavTrunk(config, node_features, context_dim)
        self.head = QHead(config.embed_dim)

    def forward(
        self, obs: dict[str, torch.Tensor], context_tokens: torch.Tensor | None, state: LSTMState | None = None
    ) -> tuple[torch.Tensor, LSTMState | None]:
        """Q values (B, T, K); entries of invalid actions are meaningless and must be masked by the caller."""
        h2, z_n, state = self.trunk(obs, context_tokens, state)
        return self.head(h2, z_n), state
