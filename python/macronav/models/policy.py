"""Context-aware navigation policy and critic (SPEC §7, paper §III-C).

Both networks share one trunk design:

1. node features -> linear embedding -> ``num_layers`` pre-norm self-attention blocks over the nodes -> ``z_N``
   (attention restricted to the observed kNN edges plus self when ``use_adjacency``; padding is never attended);
2. an LSTM over the trajectory; its input at step ``t`` is the robot node's embedding and the mean node
   embedding, giving ``h_t``;
3. ``h1 = MHCA(h_t, z_C, z_C) + h_t`` (skipped when there is no context encoder);
4. ``h2 = MHCA(h1, z_N, z_N) + h1``.

The actor ends in a pointer attention ``softmax(q(h2)·k(z_i)/sqrt(d))`` over the valid candidates; the critic ends in
an MLP on ``[h2, z_i]`` giving ``Q(s, i)`` for every node. Only the last layer differs, and the critic sees exactly
the policy's observation (no privileged information, SPEC §7 [code] is not followed on purpose).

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
    """

    embed_dim: int = 128
    num_layers: int = 6
    num_heads: int = 8
    ffn_ratio: int = 2
    use_adjacency: bool = True
    use_lstm: bool = True

    def __post_init__(self) -> None:
        for name in ("embed_dim", "num_layers", "num_heads", "ffn_ratio"):
            value = getattr(self, name)
            if not isinstance(value, int) or value <= 0:
                raise ValueError(f"{name} must be a positive int, got {value!r}")
        if self.embed_dim % self.num_heads:
            raise ValueError(f"num_heads ({self.num_heads}) must divide embed_dim ({self.embed_dim})")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "PolicyConfig":
        return cls(**data)


POLICY_PRESETS: dict[str, PolicyConfig] = {
    # The paper's sizes.
    "paper": PolicyConfig(embed_dim=128, num_layers=6, num_heads=8),
    # Narrow and shallow, so SAC runs on 2 CPU cores.
    "small": PolicyConfig(embed_dim=64, num_layers=2, num_heads=4),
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
    """Pre-norm transformer block: ``x + MHSA(LN(x))`` then ``x + FFN(LN(x))``."""

    def __init__(self, dim: int, heads: int, ffn_ratio: int) -> None:
        super().__init__()
        self.norm1 = nn.LayerNorm(dim)
        self.attn = MultiHeadAttention(dim, heads)
        self.norm2 = nn.LayerNorm(dim)
        self.ffn = nn.Sequential(nn.Linear(dim, dim * ffn_ratio), nn.GELU(), nn.Linear(dim * ffn_ratio, dim))

    def forward(self, x: torch.Tensor, bias: torch.Tensor) -> torch.Tensor:
        """x: (B, K, d); bias: (B, 1, K, K) additive mask (:func:`attention_bias`)."""
        h = self.norm1(x)
        x = x + self.attn(h, h, bias)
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


class NavTrunk(nn.Module):
    """Shared trunk of actor and critic; see the module docstring.

    node_features: ``F``; context_dim: token width ``C`` of the context encoder, or ``None`` without one.
    """

    def __init__(self, config: PolicyConfig, node_features: int, context_dim: int | None) -> None:
        super().__init__()
        d = config.embed_dim
        self.config = config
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
        self.context_attn = CrossAttention(d, config.num_heads) if context_dim is not None else None
        self.node_attn = CrossAttention(d, config.num_heads)

    def encode_nodes(self, nodes: torch.Tensor, node_mask: torch.Tensor, adjacency: torch.Tensor) -> torch.Tensor:
        """nodes (M, K, F) float, node_mask (M, K) bool, adjacency (M, K, K) bool -> z_N (M, K, d)."""
        k = nodes.shape[1]
        eye = torch.eye(k, dtype=torch.bool, device=nodes.device)
        allowed = node_mask.unsqueeze(1).expand(-1, k, -1)
        if self.config.use_adjacency:
            allowed = allowed & adjacency
        allowed = allowed | eye  # every row attends at least to itself (no NaN rows for padding)
        bias = attention_bias(allowed)
        x = self.node_embed(nodes)
        for block in self.node_blocks:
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
        ``robot_index`` (B, T) long. context_tokens: (B, T, N, C) or None. state: LSTM ``(h, c)`` each (1, B, d),
        or None for zeros. Returns ``h2`` (B, T, d), ``z_N`` (B, T, K, d) and the final LSTM state.
        """
        nodes = obs["nodes"]
        b, t, k, _ = nodes.shape
        node_mask = obs["node_mask"].reshape(b * t, k)
        z_n = self.encode_nodes(nodes.reshape(b * t, k, -1), node_mask, obs["adjacency"].reshape(b * t, k, k))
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
        if self.context_attn is not None:
            if context_tokens is None:
                raise ValueError("this network was built with a context encoder: context_tokens are required")
            tokens = self.context_proj(context_tokens.reshape(b * t, *context_tokens.shape[2:]))
            h = self.context_attn(h, tokens)
        # Rows without any node exist only as replay padding; let them attend everything rather than produce NaN.
        allowed = node_mask | ~node_mask.any(dim=1, keepdim=True)
        h = self.node_attn(h, z_n, allowed)
        return h.reshape(b, t, -1), z_n.reshape(b, t, k, -1), state


class Actor(nn.Module):
    """Policy ``π(a | o)`` over node indices: trunk + pointer attention."""

    def __init__(self, config: PolicyConfig, node_features: int, context_dim: int | None) -> None:
        super().__init__()
        self.trunk = NavTrunk(config, node_features, context_dim)
        d = config.embed_dim
        self.query = nn.Linear(d, d)
        self.key = nn.Linear(d, d)
        self.scale = 1.0 / math.sqrt(d)

    def forward(
        self, obs: dict[str, torch.Tensor], context_tokens: torch.Tensor | None, state: LSTMState | None = None
    ) -> tuple[torch.Tensor, LSTMState | None]:
        """Logits (B, T, K), unmasked; apply :func:`masked_log_softmax` with ``obs["action_mask"]``."""
        h2, z_n, state = self.trunk(obs, context_tokens, state)
        logits = torch.einsum("btd,btkd->btk", self.query(h2), self.key(z_n)) * self.scale
        return logits, state


class Critic(nn.Module):
    """``Q(o, a)`` for every node ``a``: trunk + MLP on ``[h2, z_a]``."""

    def __init__(self, config: PolicyConfig, node_features: int, context_dim: int | None) -> None:
        super().__init__()
        self.trunk = NavTrunk(config, node_features, context_dim)
        d = config.embed_dim
        # MLP on [h2, z_a]; its first layer is split into an h2 part and a z_a part (same function, no (B, T, K, 2d)
        # concatenation).
        self.head_state = nn.Linear(d, d)
        self.head_node = nn.Linear(d, d, bias=False)
        self.head_out = nn.Sequential(nn.GELU(), nn.Linear(d, 1))

    def forward(
        self, obs: dict[str, torch.Tensor], context_tokens: torch.Tensor | None, state: LSTMState | None = None
    ) -> tuple[torch.Tensor, LSTMState | None]:
        """Q values (B, T, K); entries of invalid actions are meaningless and must be masked by the caller."""
        h2, z_n, state = self.trunk(obs, context_tokens, state)
        hidden = self.head_state(h2).unsqueeze(2) + self.head_node(z_n)
        return self.head_out(hidden).squeeze(-1), state
