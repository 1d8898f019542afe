"""The three pre-training tasks around a :class:`~macronav.models.ContextEncoder` (paper §III-B, docs/method.md §6).

- **SPM**: masked patches are replaced by a learnable token ``m_SPM``, position is added once, and the full
  sequence of ``N`` tokens goes through the encoder; a linear head predicts every patch.
- **FOV**: the core patches keep their embedding, the ring patches get a learnable token ``m_FOV``, position is
  added once, and only core + ring (per-sample lengths, padded, padding never attended) enter the encoder; a
  linear head predicts the ring.
- **MAE**: only the visible 25% (with position) enter the encoder; a light decoder interleaves a learnable
  token ``m_MAE`` at the masked positions (in their original order), adds its own position table, and predicts.

Every loss is the per-pixel MSE averaged over the masked (predicted) patches only:
``sum_{b,i in M} mean_p (pred - target)^2 / |M|``. Targets are the raw patches in [-1, 1] (no clamping).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np
import torch
from torch import nn

from macronav.models.encoder import Block, ContextEncoder, init_weights, sincos_2d
from macronav.ssl import masks as M

TASKS = ("fov", "spm", "mae")


@dataclass(frozen=True)
class TaskConfig:
    """Mask parameters of the tasks and the size of the MAE decoder.

    Attributes:
        spm_rho: range of the SPM walk-length ratio ``rho`` (``T = floor(rho N)``), drawn per sample.
        spm_smoothness: range of the SPM direction persistence ``s``, drawn per sample.
        fov_rho: FOV core area ratio ``rho_fov`` (core radius ``sqrt(rho_fov N / pi)``).
        fov_expand: FOV ring area ratio ``rho_expand`` (outer radius ``sqrt((rho_fov + rho_expand) N / pi)``).
        mae_ratio: MAE mask ratio (paper: 0.75).
        decoder_dim: MAE decoder width (paper preset: 256).
        decoder_depth: MAE decoder blocks (paper preset: 3).
        decoder_heads: MAE decoder heads (paper preset: 4).
        decoder_mlp_ratio: MAE decoder FFN ratio.
    """

    spm_rho: tuple[float, float] = (0.2, 0.4)
    spm_smoothness: tuple[float, float] = (0.4, 0.8)
    fov_rho: float = 0.5
    fov_expand: float = 0.2
    mae_ratio: float = 0.75
    decoder_dim: int = 32
    decoder_depth: int = 2
    decoder_heads: int = 2
    decoder_mlp_ratio: float = 2.0

    def to_dict(self) -> dict:
        d = asdict(self)
        d["spm_rho"], d["spm_smoothness"] = list(self.spm_rho), list(self.spm_smoothness)
        return d

    @classmethod
    def from_dict(cls, data: dict) -> "TaskConfig":
        data = dict(data)
        for key in ("spm_rho", "spm_smoothness"):
            if key in data:
                data[key] = tuple(data[key])
        return cls(**data)


def task_config_for(preset: str, **overrides) -> TaskConfig:
    """Decoder sizes per encoder preset: paper 3 x 256 (4 heads), small 2 x 32 (2 heads)."""
    base = {"paper": dict(decoder_dim=256, decoder_depth=3, decoder_heads=4), "small": {}}
    if preset not in base:
        raise ValueError(f"preset must be one of {sorted(base)}, got {preset!r}")
    return TaskConfig(**{**base[preset], **overrides})


@dataclass
class TaskMasks:
    """Masks of one task for a batch (all ``bool (B, N)``).

    Attributes:
        task: ``"spm"``, ``"fov"`` or ``"mae"``.
        predict: patches whose reconstruction is scored (the masked set ``M``).
        visible: patches whose own content enters the encoder.
    """

    task: str
    predict: np.ndarray
    visible: np.ndarray
    extra: dict = field(default_factory=dict)


def make_masks(task: str, batch: int, grid: int, config: TaskConfig, generator: np.random.Generator) -> TaskMasks:
    """Draw the masks of ``task`` for ``batch`` samples on a ``grid x grid`` patch grid."""
    if task == "spm":
        m = M.spm_batch(batch, grid, grid, config.spm_rho, config.spm_smoothness, generator)
        return TaskMasks("spm", m, ~m)
    if task == "fov":
        visible, predict = M.fov_batch(batch, grid, grid, config.fov_rho, config.fov_expand, generator)
        return TaskMasks("fov", predict, visible)
    if task == "mae":
        m = M.mae_batch(batch, grid * grid, config.mae_ratio, generator)
        return TaskMasks("mae", m, ~m)
    raise ValueError(f"task must be one of {TASKS}, got {task!r}")


def masked_mse(pred: torch.Tensor, target: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Per-pixel MSE over masked patches only: ``pred, target (B, N, P*P)``, ``mask (B, N) bool`` -> scalar.

    Values at unmasked patches never reach the result (not even as NaN), so they cannot leak into the loss.
    """
    if pred.shape != target.shape or mask.shape != pred.shape[:2]:
        raise ValueError(f"shape mismatch: pred {tuple(pred.shape)}, target {tuple(target.shape)}, mask {tuple(mask.shape)}")
    count = mask.sum()
    if int(count) == 0:
        raise ValueError("masked_mse: the mask selects no patch")
    per_patch = (pred[mask].float() - target[mask].float()).square().mean(dim=-1)
    return per_patch.sum() / count


class MAEDecoder(nn.Module):
    """Light MAE decoder: ``(B, N_vis, d)`` visible tokens + restore order -> ``(B, N, P*P)`` patch predictions."""

    def __init__(self, encoder_dim: int, num_tokens: int, grid: int, patch_pixels: int, config: TaskConfig) -> None:
        super().__init__()
        dd = config.decoder_dim
        self.embed = nn.Linear(encoder_dim, dd)
        self.mask_token = nn.Parameter(torch.zeros(1, 1, dd))
        self.register_buffer("pos", sincos_2d(grid, dd)[None], persistent=True)
        self.blocks = nn.ModuleList(Block(dd, config.decoder_heads, config.decoder_mlp_ratio, "pre") for _ in range(config.decoder_depth))
        self.norm = nn.LayerNorm(dd)
        self.head = nn.Linear(dd, patch_pixels)
        self.num_tokens = num_tokens
        init_weights(self)
        nn.init.normal_(self.mask_token, std=0.02)

    def forward(self, visible_tokens: torch.Tensor, restore: torch.Tensor) -> torch.Tensor:
        """``visible_tokens (B, N_vis, d)``, ``restore (B, N) long`` (inverse of the visible-first order)."""
        b, n_vis, _ = visible_tokens.shape
        y = self.embed(visible_tokens)
        fill = self.mask_token.to(y.dtype).expand(b, self.num_tokens - n_vis, -1)
        y = torch.cat([y, fill], dim=1)
        y = torch.gather(y, 1, restore[..., None].expand(-1, -1, y.shape[-1])) + self.pos
        for block in self.blocks:
            y = block(y)
        return self.head(self.norm(y))


class SSLModel(nn.Module):
    """Encoder plus the task parts: learnable mask tokens ``m_SPM``, ``m_FOV``, linear heads, the MAE decoder."""

    def __init__(self, encoder: ContextEncoder, config: TaskConfig | None = None) -> None:
        super().__init__()
        self.encoder = encoder
        self.config = config or TaskConfig()
        d, n, g = encoder.out_dim, encoder.num_tokens, encoder.grid_size
        pixels = encoder.config.in_chans * encoder.patch_size**2
        self.spm_token = nn.Parameter(torch.zeros(1, 1, d))
        self.fov_token = nn.Parameter(torch.zeros(1, 1, d))
        nn.init.normal_(self.spm_token, std=0.02)
        nn.init.normal_(self.fov_token, std=0.02)
        self.spm_head = nn.Linear(d, pixels)
        self.fov_head = nn.Linear(d, pixels)
        init_weights(self.spm_head)
        init_weights(self.fov_head)
        self.mae_decoder = MAEDecoder(d, n, g, pixels, self.config)

    def head_state(self) -> dict:
        """State dict of everything but the encoder (the encoder is stored on its own)."""
        return {k: v for k, v in self.state_dict().items() if not k.startswith("encoder.")}

    def _as_tensor(self, mask: np.ndarray | torch.Tensor, device: torch.device) -> torch.Tensor:
        return torch.as_tensor(mask, dtype=torch.bool, device=device)

    def predict(self, task: str, inputs: torch.Tensor, masks: TaskMasks) -> torch.Tensor:
        """Patch predictions ``(B, N, P*P)`` for ``inputs (B, 1, S, S)``; only ``masks.predict`` entries are meaningful."""
        enc = self.encoder
        dev = inputs.device
        predict = self._as_tensor(masks.predict, dev)
        visible = self._as_tensor(masks.visible, dev)
        if predict.shape != (inputs.shape[0], enc.num_tokens):
            raise ValueError(f"masks must have shape (B, N) = {(inputs.shape[0], enc.num_tokens)}, got {tuple(predict.shape)}")
        tokens = enc.embed(inputs)
        if task == "spm":
            seq = torch.where(predict[..., None], self.spm_token.to(tokens.dtype), tokens) + enc.pos_embedding
            return self.spm_head(enc.encode(seq))
        if task == "fov":
            seq = torch.where(predict[..., None], self.fov_token.to(tokens.dtype), tokens) + enc.pos_embedding
            kept = visible | predict
            lengths = kept.sum(dim=1)
            length = int(lengths.max())
            # Kept positions first, in their original order (stable sort), then dropped ones as padding.
            order = torch.argsort((~kept).to(torch.int8), dim=1, stable=True)[:, :length]
            valid = torch.arange(length, device=dev)[None, :] < lengths[:, None]
            gathered = torch.gather(seq, 1, order[..., None].expand(-1, -1, seq.shape[-1]))
            out = self.fov_head(enc.encode(gathered, None if bool(valid.all()) else valid))
            out = out * valid[..., None].to(out.dtype)
            pred = out.new_zeros(inputs.shape[0], enc.num_tokens, out.shape[-1])
            return pred.scatter(1, order[..., None].expand(-1, -1, out.shape[-1]), out)
        if task == "mae":
            counts = visible.sum(dim=1)
            n_vis = int(counts[0])
            if not bool((counts == n_vis).all()) or n_vis == 0:
                raise ValueError("MAE masks must leave the same positive number of visible patches in every sample")
            order = torch.argsort((~visible).to(torch.int8), dim=1, stable=True)
            restore = torch.argsort(order, dim=1)
            seq = tokens + enc.pos_embedding
            vis = torch.gather(seq, 1, order[:, :n_vis, None].expand(-1, -1, seq.shape[-1]))
            return self.mae_decoder(enc.encode(vis), restore)
        raise ValueError(f"task must be one of {TASKS}, got {task!r}")

    def task_loss(
        self, task: str, inputs: torch.Tensor, masks: TaskMasks, targets: torch.Tensor | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """``(loss, pred)`` for one task. ``targets (B, 1, S, S)`` default to ``inputs`` (clean maps when inputs are noisy)."""
        pred = self.predict(task, inputs, masks)
        target = self.encoder.patchify(inputs if targets is None else targets)
        return masked_mse(pred, target, self._as_tensor(masks.predict, inputs.device)), pred
