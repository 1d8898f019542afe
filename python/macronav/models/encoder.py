"""ViT context encoder over the rendered context map (paper §III-A, docs/method.md §5).

The context map ``(B, 1, S, S)`` (free +1, unknown 0, occupied -1) is cut into ``N = (S/P)^2`` non-overlapping
``P x P`` patches, each linearly projected to ``d`` and given a positional encoding (learnable per the paper,
fixed 2-D sin-cos as an option), then ``L`` transformer blocks (MHSA + FFN with residuals and LayerNorm,
post-norm as in the paper's equations, pre-norm as an option) produce ``N`` tokens of width ``d``.

Two presets, each a factory function:

- :func:`paper_config`: 224 input, P = 8 (784 tokens), d = 512, L = 6, 4 heads, MLP ratio 2.
- :func:`small_config`: 128 input (the env's default ``context_size``: a 102.4 m window at 0.8 m pixels), P = 8
  (a 16 x 16 patch grid, 256 tokens, 6.4 m patches), d = 64, L = 4, 4 heads, MLP ratio 2 (0.16 M parameters).
  Why: keeping a 16 x 16 patch grid keeps the SSL masks meaningful (FOV radii 6.4 / 7.6 patches, SPM walks of
  ~77 steps) and the token count, hence the attention cost, of the earlier 64 px / P = 4 preset, while d = 64
  and L = 4 cut the training compute per sample ~60x against the paper preset. Measured on the shared 2-core
  machine (1 thread, under load), d = 64 trains 2.2x faster than d = 128 for the uniform task mix.
  Checkpoints store their own config, so encoders trained on the previous 64 px context still load.

The input is the 1-channel belief context alone: the goal is not drawn into it (the policy adds its own goal
token, observation ``goal``), so neither the encoder nor the SSL tasks need a goal channel.

The SSL tasks use the building blocks directly: :meth:`ContextEncoder.embed` (projection, no position),
:attr:`ContextEncoder.pos_embedding`, and :meth:`ContextEncoder.encode` (blocks over any token subset, with an
optional padding mask). The position embedding is added exactly once, by whoever assembles the token sequence.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

POS_EMBED_KINDS = ("learnable", "sincos")
NORM_KINDS = ("post", "pre")


@dataclass(frozen=True)
class EncoderConfig:
    """Size and variant of a :class:`ContextEncoder`.

    Attributes:
        input_size: side ``S`` of the square context map, in pixels.
        patch_size: side ``P`` of a patch; must divide ``input_size``.
        dim: token width ``d``.
        depth: number of transformer blocks ``L``.
        heads: attention heads per block; must divide ``dim``.
        mlp_ratio: FFN hidden width as a multiple of ``dim``.
        pos_embed: ``"learnable"`` (paper; initialised from 2-D sin-cos) or ``"sincos"`` (fixed buffer).
        norm: ``"post"`` (paper eq.: ``LN(z + MHSA(z))``) or ``"pre"`` (``z + MHSA(LN(z))`` plus a final LN).
        in_chans: input channels (1 for a context map).
    """

    input_size: int = 128
    patch_size: int = 8
    dim: int = 64
    depth: int = 4
    heads: int = 4
    mlp_ratio: float = 2.0
    pos_embed: str = "learnable"
    norm: str = "post"
    in_chans: int = 1

    def __post_init__(self) -> None:
        for name in ("input_size", "patch_size", "dim", "depth", "heads", "in_chans"):
            value = getattr(self, name)
            if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value <= 0:
                raise ValueError(f"EncoderConfig.{name} must be a positive integer, got {value!r}")
        if self.input_size % self.patch_size:
            raise ValueError(f"EncoderConfig.patch_size ({self.patch_size}) must divide input_size ({self.input_size})")
        if self.dim % self.heads:
            raise ValueError(f"EncoderConfig.heads ({self.heads}) must divide dim ({self.dim})")
        if not self.mlp_ratio > 0:
            raise ValueError(f"EncoderConfig.mlp_ratio must be positive, got {self.mlp_ratio!r}")
        if self.pos_embed not in POS_EMBED_KINDS:
            raise ValueError(f"EncoderConfig.pos_embed must be one of {POS_EMBED_KINDS}, got {self.pos_embed!r}")
        if self.norm not in NORM_KINDS:
            raise ValueError(f"EncoderConfig.norm must be one of {NORM_KINDS}, got {self.norm!r}")

    @property
    def grid_size(self) -> int:
        """Patches per side, ``S / P``."""
        return self.input_size // self.patch_size

    @property
    def num_tokens(self) -> int:
        """Number of patch tokens ``N``."""
        return self.grid_size**2

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> "EncoderConfig":
        known = {f.name for f in fields(cls)}
        unknown = set(data) - known
        if unknown:
            raise ValueError(f"unknown EncoderConfig fields: {sorted(unknown)}")
        return cls(**data)


def paper_config(**overrides) -> EncoderConfig:
    """The paper's encoder: 224 x 224 input, P = 8 (784 tokens), d = 512, L = 6, 4 heads, MLP ratio 2."""
    return replace(EncoderConfig(input_size=224, patch_size=8, dim=512, depth=6, heads=4, mlp_ratio=2.0), **overrides)


def small_config(**overrides) -> EncoderConfig:
    """The CPU preset: 128 x 128 input, P = 8 (256 tokens), d = 64, L = 4, 4 heads, MLP ratio 2 (see module doc)."""
    return replace(EncoderConfig(input_size=128, patch_size=8, dim=64, depth=4, heads=4, mlp_ratio=2.0), **overrides)


PRESETS = {"paper": paper_config, "small": small_config}


def sincos_2d(grid_size: int, dim: int) -> torch.Tensor:
    """Fixed 2-D sine-cosine position table ``(grid_size**2, dim)``, row-major over the patch grid.

    Half the channels encode the row, half the column, each as sin/cos at geometrically spaced frequencies.
    """
    if dim % 4:
        raise ValueError(f"sin-cos position embedding needs dim divisible by 4, got {dim}")
    quarter = dim // 4
    omega = 1.0 / (10000.0 ** (torch.arange(quarter, dtype=torch.float64) / quarter))
    coords = torch.arange(grid_size, dtype=torch.float64)
    rows, cols = torch.meshgrid(coords, coords, indexing="ij")
    parts = []
    for axis in (rows.reshape(-1), cols.reshape(-1)):
        angles = axis[:, None] * omega[None, :]
        parts += [torch.sin(angles), torch.cos(angles)]
    return torch.cat(parts, dim=1).float()


def patchify(images: torch.Tensor, patch_size: int) -> torch.Tensor:
    """``(B, C, S, S)`` -> ``(B, N, C*P*P)``, patches row-major over the patch grid, pixels row-major inside."""
    b, c, h, w = images.shape
    g_h, g_w = h // patch_size, w // patch_size
    x = images.reshape(b, c, g_h, patch_size, g_w, patch_size)
    return x.permute(0, 2, 4, 1, 3, 5).reshape(b, g_h * g_w, c * patch_size * patch_size)


def unpatchify(patches: torch.Tensor, patch_size: int, channels: int = 1) -> torch.Tensor:
    """Inverse of :func:`patchify`: ``(B, N, C*P*P)`` -> ``(B, C, S, S)`` for a square patch grid."""
    b, n, _ = patches.shape
    g = int(round(math.sqrt(n)))
    if g * g != n:
        raise ValueError(f"unpatchify needs a square patch grid, got N={n}")
    x = patches.reshape(b, g, g, channels, patch_size, patch_size)
    return x.permute(0, 3, 1, 4, 2, 5).reshape(b, channels, g * patch_size, g * patch_size)


class Attention(nn.Module):
    """Multi-head self-attention with one fused qkv projection and ``scaled_dot_product_attention``."""

    def __init__(self, dim: int, heads: int) -> None:
        super().__init__()
        self.heads = heads
        self.qkv = nn.Linear(dim, 3 * dim)
        self.proj = nn.Linear(dim, dim)

    def _qkv(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        b, n, d = x.shape
        qkv = self.qkv(x).reshape(b, n, 3, self.heads, d // self.heads).permute(2, 0, 3, 1, 4)
        return qkv[0], qkv[1], qkv[2]

    def forward(self, x: torch.Tensor, valid: torch.Tensor | None = None) -> torch.Tensor:
        """``x (B, L, d)``, ``valid (B, L) bool`` (keys that may be attended; None = all) -> ``(B, L, d)``."""
        b, n, d = x.shape
        q, k, v = self._qkv(x)
        mask = None if valid is None else valid[:, None, None, :]
        out = F.scaled_dot_product_attention(q, k, v, attn_mask=mask)
        return self.proj(out.transpose(1, 2).reshape(b, n, d))

    def weights(self, x: torch.Tensor, valid: torch.Tensor | None = None) -> torch.Tensor:
        """Attention probabilities ``(B, heads, L, L)`` (explicit softmax; for figures, not training)."""
        q, k, _ = self._qkv(x)
        logits = q @ k.transpose(-2, -1) / math.sqrt(q.shape[-1])
        if valid is not None:
            logits = logits.masked_fill(~valid[:, None, None, :], float("-inf"))
        return logits.softmax(dim=-1)


class Block(nn.Module):
    """Transformer block: MHSA then FFN (GELU), each with a residual; post- or pre-LayerNorm."""

    def __init__(self, dim: int, heads: int, mlp_ratio: float, norm: str = "post") -> None:
        super().__init__()
        self.post_norm = norm == "post"
        self.norm1 = nn.LayerNorm(dim)
        self.attn = Attention(dim, heads)
        self.norm2 = nn.LayerNorm(dim)
        hidden = int(round(dim * mlp_ratio))
        self.mlp = nn.Sequential(nn.Linear(dim, hidden), nn.GELU(), nn.Linear(hidden, dim))

    def forward(self, x: torch.Tensor, valid: torch.Tensor | None = None) -> torch.Tensor:
        """``(B, L, d)`` -> ``(B, L, d)``."""
        if self.post_norm:
            x = self.norm1(x + self.attn(x, valid))
            return self.norm2(x + self.mlp(x))
        x = x + self.attn(self.norm1(x), valid)
        return x + self.mlp(self.norm2(x))

    def attention_weights(self, x: torch.Tensor, valid: torch.Tensor | None = None) -> torch.Tensor:
        """The probabilities this block's MHSA uses on input ``x``: ``(B, heads, L, L)``."""
        return self.attn.weights(x if self.post_norm else self.norm1(x), valid)


def init_weights(module: nn.Module) -> None:
    """Truncated-normal (std 0.02) linear weights, zero biases, unit LayerNorms."""
    for m in module.modules():
        if isinstance(m, nn.Linear):
            nn.init.trunc_normal_(m.weight, std=0.02)
            if m.bias is not None:
                nn.init.zeros_(m.bias)
        elif isinstance(m, nn.LayerNorm):
            nn.init.ones_(m.weight)
            nn.init.zeros_(m.bias)


class ContextEncoder(nn.Module):
    """ViT over a context map: ``(B, 1, S, S)`` -> ``(B, N, d)`` tokens.

    Attributes:
        config: the :class:`EncoderConfig`.
        out_dim: ``d``. num_tokens: ``N``. input_size: ``S``. patch_size: ``P``. grid_size: ``S / P``.
    """

    def __init__(self, config: EncoderConfig | None = None) -> None:
        super().__init__()
        self.config = config or EncoderConfig()
        c = self.config
        self.out_dim = c.dim
        self.num_tokens = c.num_tokens
        self.input_size = c.input_size
        self.patch_size = c.patch_size
        self.grid_size = c.grid_size
        self.proj = nn.Linear(c.in_chans * c.patch_size**2, c.dim)
        table = sincos_2d(c.grid_size, c.dim)[None] if c.dim % 4 == 0 else torch.zeros(1, c.num_tokens, c.dim)
        if c.pos_embed == "learnable":
            self.pos = nn.Parameter(table.clone())
            if c.dim % 4:
                nn.init.trunc_normal_(self.pos, std=0.02)
        else:
            if c.dim % 4:
                raise ValueError(f"pos_embed='sincos' needs dim divisible by 4, got {c.dim}")
            self.register_buffer("pos", table, persistent=True)
        self.blocks = nn.ModuleList(Block(c.dim, c.heads, c.mlp_ratio, c.norm) for _ in range(c.depth))
        self.norm = nn.LayerNorm(c.dim) if c.norm == "pre" else nn.Identity()
        init_weights(self)

    @property
    def pos_embedding(self) -> torch.Tensor:
        """Position table ``(1, N, d)`` (a parameter or a fixed buffer)."""
        return self.pos

    def check_images(self, images: torch.Tensor, name: str = "images") -> None:
        """Raise ValueError unless ``images`` is a float tensor ``(B, in_chans, S, S)``."""
        c = self.config
        if not isinstance(images, torch.Tensor):
            raise TypeError(f"{name} must be a torch.Tensor, got {type(images).__name__}")
        if images.ndim != 4 or tuple(images.shape[1:]) != (c.in_chans, c.input_size, c.input_size):
            raise ValueError(
                f"{name} must have shape (B, {c.in_chans}, {c.input_size}, {c.input_size}), got {tuple(images.shape)}"
            )
        if not images.is_floating_point():
            raise TypeError(f"{name} must be a floating-point tensor, got {images.dtype}")

    def patchify(self, images: torch.Tensor) -> torch.Tensor:
        """``(B, C, S, S)`` -> ``(B, N, C*P*P)``."""
        return patchify(images, self.patch_size)

    def unpatchify(self, patches: torch.Tensor) -> torch.Tensor:
        """``(B, N, C*P*P)`` -> ``(B, C, S, S)``."""
        return unpatchify(patches, self.patch_size, self.config.in_chans)

    def embed(self, images: torch.Tensor) -> torch.Tensor:
        """Linear patch projection without position: ``(B, C, S, S)`` -> ``(B, N, d)``."""
        self.check_images(images)
        return self.proj(self.patchify(images))

    def encode(self, tokens: torch.Tensor, valid: torch.Tensor | None = None) -> torch.Tensor:
        """Run the blocks on an assembled sequence (position already added): ``(B, L, d)`` -> ``(B, L, d)``.

        ``valid (B, L) bool`` marks real tokens when sequences are padded to a common length; padding is
        never attended to (its own outputs are meaningless and must be ignored by the caller).
        """
        for block in self.blocks:
            tokens = block(tokens, valid)
        return self.norm(tokens)

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        """``(B, 1, S, S)`` context maps -> ``(B, N, d)`` tokens."""
        return self.encode(self.embed(images) + self.pos)

    @torch.no_grad()
    def last_attention(self, images: torch.Tensor) -> torch.Tensor:
        """Attention probabilities of the last block on full maps: ``(B, heads, N, N)``."""
        x = self.embed(images) + self.pos
        for block in self.blocks[:-1]:
            x = block(x)
        return self.blocks[-1].attention_weights(x)

    def count_parameters(self) -> tuple[int, int]:
        """``(trainable, fixed)``: trainable parameters and fixed buffer entries (the sin-cos table)."""
        trainable = sum(p.numel() for p in self.parameters() if p.requires_grad)
        fixed = sum(p.numel() for p in self.parameters() if not p.requires_grad)
        fixed += sum(b.numel() for b in self.buffers())
        return trainable, fixed


def build_encoder(preset: str = "small", **overrides) -> ContextEncoder:
    """Build a :class:`ContextEncoder` from a preset (``"small"`` or ``"paper"``) with field overrides.

    Example: ``build_encoder("paper", pos_embed="sincos")``; forward ``(B, 1, S, S)`` -> ``(B, N, d)``.
    """
    if preset not in PRESETS:
        raise ValueError(f"preset must be one of {sorted(PRESETS)}, got {preset!r}")
    return ContextEncoder(PRESETS[preset](**overrides))


ENCODER_FORMAT = "macronav-encoder"


def encoder_payload(encoder: ContextEncoder) -> dict:
    """The serialisable encoder part of a checkpoint: ``{"config": dict, "state": state_dict}``."""
    return {"config": encoder.config.to_dict(), "state": {k: v.detach().cpu() for k, v in encoder.state_dict().items()}}


def save_encoder(encoder: ContextEncoder, path: str | Path) -> None:
    """Write an encoder-only file atomically (temporary file, then ``os.replace``)."""
    from macronav.models.checkpoint import atomic_torch_save  # noqa: PLC0415

    atomic_torch_save({"format": ENCODER_FORMAT, "version": 1, "encoder": encoder_payload(encoder)}, path)


def encoder_from_payload(payload: object, source: str) -> ContextEncoder:
    """Rebuild an encoder from ``{"config", "state"}``; ValueError naming ``source`` on any mismatch."""
    if not isinstance(payload, dict) or "config" not in payload or "state" not in payload:
        raise ValueError(f"{source}: checkpoint has no encoder section with 'config' and 'state'")
    from macronav.models.checkpoint import check_metadata_sizes  # noqa: PLC0415

    try:
        check_metadata_sizes(payload["config"], source, "encoder.config")
        config = EncoderConfig.from_dict(dict(payload["config"]))
    except (TypeError, ValueError) as err:
        raise ValueError(f"{source}: bad encoder config in checkpoint: {err}") from err
    state = payload["state"]
    if not isinstance(state, dict):
        raise ValueError(f"{source}: encoder state is not a state dict")
    with torch.device("meta"):  # shapes only: a config asking for terabytes allocates nothing before the check
        expected = ContextEncoder(config).state_dict()
    missing = sorted(set(expected) - set(state))
    unexpected = sorted(set(state) - set(expected))
    if missing or unexpected:
        raise ValueError(f"{source}: encoder weights do not match its config (missing {missing[:5]}, unexpected {unexpected[:5]})")
    for key, tensor in state.items():
        if not isinstance(tensor, torch.Tensor) or tuple(tensor.shape) != tuple(expected[key].shape):
            got = tuple(tensor.shape) if isinstance(tensor, torch.Tensor) else type(tensor).__name__
            raise ValueError(f"{source}: encoder weight {key!r} has shape {got}, config expects {tuple(expected[key].shape)}")
    encoder = ContextEncoder(config)
    encoder.load_state_dict(state)
    return encoder


def load_encoder(path: str | Path, map_location: str | torch.device = "cpu", expect: EncoderConfig | None = None) -> ContextEncoder:
    """Load the encoder alone from a pre-training checkpoint (``macronav pretrain``) or an encoder-only file.

    Raises FileNotFoundError when ``path`` is missing and ValueError, naming the file, when it is not a readable
    checkpoint, has no encoder, its weights do not fit its config, or its config differs from ``expect``.
    """
    from macronav.models.checkpoint import read_checkpoint  # noqa: PLC0415

    data = read_checkpoint(path, map_location)
    encoder = encoder_from_payload(data.get("encoder"), str(path))
    if expect is not None and encoder.config != expect:
        raise ValueError(f"{path}: encoder config {encoder.config} does not match the expected {expect}")
    return encoder
