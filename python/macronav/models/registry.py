"""Context encoders for the policy, chosen by one string (``--encoder``).

=================  ==========================================================================================
spec               encoder
=================  ==========================================================================================
``none``           no context branch (the policy sees only the graph)
``ssl:PATH``       the pre-trained ViT of ``macronav.models.load_encoder(PATH)``, fine-tuned jointly
                   (``freeze=True`` keeps it fixed)
``vit-scratch``    the same ViT (``macronav.models.build_encoder(preset)``), randomly initialised
``resnet18``       ResNet-18 / ResNet-34 for 1-channel maps, random init (label says so)
``resnet34``
``resnet18:PATH``  the same with ImageNet weights from a local torchvision-format state dict; the first
``resnet34:PATH``  convolution's RGB filters are summed into one input channel
``file:PATH``      a local TorchScript module (``torch.jit.save``) mapping (B, 1, S, S) to (B, N, C), or a
                   state-dict file ``{"recipe": RECIPE, "state_dict": {...}}`` whose RECIPE is one that
                   :func:`rebuild_context_branch` knows (``resnet``, ``vit-config``, ``vit-preset``)
=================  ==========================================================================================

No file is ever unpickled with code execution: state dicts are read with ``torch.load(weights_only=True)``
and pickled ``nn.Module`` objects are refused.

Every encoder is wrapped in :class:`ContextBranch`, which records an honest human-readable ``label`` and a
``recipe`` that rebuilds the same architecture from a checkpoint without the original weight file.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from torch import nn

ENCODER_KINDS = ("none", "ssl", "vit-scratch", "resnet18", "resnet34", "file")


@dataclass(frozen=True)
class EncoderSpec:
    """Parsed ``--encoder`` string: ``kind`` (one of ``ENCODER_KINDS``) and an optional local ``path``."""

    kind: str
    path: str | None = None

    def __str__(self) -> str:
        return self.kind if self.path is None else f"{self.kind}:{self.path}"


def parse_encoder_spec(text: str) -> EncoderSpec:
    """``"ssl:runs/x/encoder.pt"`` -> ``EncoderSpec("ssl", "runs/x/encoder.pt")``; raises ``ValueError``."""
    if not isinstance(text, str) or not text:
        raise ValueError(f"encoder spec must be a non-empty string, got {text!r}")
    kind, sep, path = text.partition(":")
    if kind not in ENCODER_KINDS:
        raise ValueError(f"encoder kind must be one of {ENCODER_KINDS}, got {kind!r} (from {text!r})")
    if kind in ("ssl", "file") and not path:
        raise ValueError(f"encoder {kind!r} needs a path: {kind}:PATH")
    if kind in ("none", "vit-scratch") and sep:
        raise ValueError(f"encoder {kind!r} takes no path, got {text!r}")
    return EncoderSpec(kind, path or None)


# ---------------------------------------------------------------------------------------------------------------
# ResNet for 1-channel maps. Module names follow the torchvision layout so that its ImageNet state dicts load.


class BasicBlock(nn.Module):
    """Two 3x3 convolutions with a residual connection (ResNet-18/34 block)."""

    def __init__(self, in_ch: int, out_ch: int, stride: int) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(in_ch, out_ch, 3, stride, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(out_ch)
        self.conv2 = nn.Conv2d(out_ch, out_ch, 3, 1, 1, bias=False)
        self.bn2 = nn.BatchNorm2d(out_ch)
        self.relu = nn.ReLU(inplace=True)
        self.downsample = None
        if stride != 1 or in_ch != out_ch:
            self.downsample = nn.Sequential(nn.Conv2d(in_ch, out_ch, 1, stride, bias=False), nn.BatchNorm2d(out_ch))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        skip = x if self.downsample is None else self.downsample(x)
        y = self.relu(self.bn1(self.conv1(x)))
        return self.relu(self.bn2(self.conv2(y)) + skip)


RESNET_LAYERS = {18: (2, 2, 2, 2), 34: (3, 4, 6, 3)}


class ResNetTokens(nn.Module):
    """ResNet-18/34 on a (B, 1, S, S) map; the last feature map (B, 512, S/32, S/32) becomes tokens (B, N, 512).

    No classifier. ``out_dim`` = 512, ``num_tokens`` = ``ceil(S/32)^2``, ``input_size`` = S.
    """

    def __init__(self, depth: int, input_size: int) -> None:
        super().__init__()
        if depth not in RESNET_LAYERS:
            raise ValueError(f"depth must be one of {sorted(RESNET_LAYERS)}, got {depth!r}")
        if input_size < 32:
            raise ValueError(f"input_size must be >= 32 for a ResNet, got {input_size}")
        self.depth = depth
        self.input_size = input_size
        self.conv1 = nn.Conv2d(1, 64, 7, 2, 3, bias=False)
        self.bn1 = nn.BatchNorm2d(64)
        self.relu = nn.ReLU(inplace=True)
        self.maxpool = nn.MaxPool2d(3, 2, 1)
        widths = (64, 128, 256, 512)
        in_ch = 64
        for i, (width, blocks) in enumerate(zip(widths, RESNET_LAYERS[depth])):
            stride = 1 if i == 0 else 2
            layer = [BasicBlock(in_ch, width, stride)] + [BasicBlock(width, width, 1) for _ in range(blocks - 1)]
            setattr(self, f"layer{i + 1}", nn.Sequential(*layer))
            in_ch = width
        self.out_dim = 512
        self.eval()  # BatchNorm cannot see a single 1x1 sample in training mode
        with torch.no_grad():
            self.num_tokens = int(self._features(torch.zeros(1, 1, input_size, input_size)).shape[1])
        self.train()

    def _features(self, x: torch.Tensor) -> torch.Tensor:
        x = self.maxpool(self.relu(self.bn1(self.conv1(x))))
        x = self.layer4(self.layer3(self.layer2(self.layer1(x))))
        return x.flatten(2).transpose(1, 2)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """x (B, 1, S, S) -> tokens (B, N, 512)."""
        return self._features(x)

    def load_imagenet(self, path: str | Path) -> None:
        """Load a torchvision ImageNet state dict (``fc.*`` ignored; RGB ``conv1`` summed to one channel)."""
        from macronav.models.checkpoint import read_checkpoint  # noqa: PLC0415

        state = read_checkpoint(path)  # weights only; ValueError naming the file otherwise
        if isinstance(state, dict) and "state_dict" in state:
            state = state["state_dict"]
        if not isinstance(state, dict) or "conv1.weight" not in state:
            raise ValueError(f"{path}: not a ResNet state dict (no 'conv1.weight')")
        state = {k: v for k, v in state.items() if not k.startswith("fc.")}
        conv1 = state["conv1.weight"]
        if conv1.ndim != 4 or conv1.shape[0] != 64:
            raise ValueError(f"{path}: conv1.weight has shape {tuple(conv1.shape)}, expected (64, C, 7, 7)")
        state["conv1.weight"] = conv1.sum(dim=1, keepdim=True)
        missing, unexpected = self.load_state_dict(state, strict=False)
        missing = [k for k in missing if not k.endswith("num_batches_tracked")]
        if missing or unexpected:
            raise ValueError(
                f"{path}: does not match resnet{self.depth} (missing {missing[:5]}, unexpected {unexpected[:5]})"
            )


# ---------------------------------------------------------------------------------------------------------------


class ContextBranch(nn.Module):
    """A context encoder plus the facts the agent needs about it.

    encoder: module (M, 1, S, S) -> (M, N, C). label: honest description, e.g. ``"resnet18 (random init)"``.
    recipe: JSON-able dict that :func:`rebuild_context_branch` turns back into the same architecture.
    frozen: parameters are not trained (they get ``requires_grad=False``).
    """

    def __init__(
        self, encoder: nn.Module, *, spec: str, label: str, recipe: dict[str, Any], out_dim: int, frozen: bool
    ) -> None:
        super().__init__()
        self.encoder = encoder
        self.spec = spec
        self.label = label
        self.recipe = recipe
        self.out_dim = int(out_dim)
        self.frozen = bool(frozen)
        if self.frozen:
            for param in self.encoder.parameters():  # (ScriptModules lack requires_grad_)
                param.requires_grad_(False)
            self.encoder.eval()

    def train(self, mode: bool = True) -> "ContextBranch":
        super().train(mode)
        if self.frozen:
            self.encoder.eval()  # frozen BatchNorm / dropout stay in inference mode
        return self

    def forward(self, context: torch.Tensor) -> torch.Tensor:
        """context (M, 1, S, S) float in [-1, 1] -> tokens (M, N, C)."""
        return self.encoder(context)


def _vit_recipe(encoder: nn.Module, preset: str) -> dict[str, Any]:
    config = getattr(encoder, "config", None)
    if config is not None and hasattr(config, "to_dict"):
        return {"kind": "vit-config", "config": config.to_dict()}
    return {"kind": "vit-preset", "preset": preset}


def _torchscript_bytes(module: nn.Module) -> bytes:
    buffer = io.BytesIO()
    torch.jit.save(module, buffer)
    return buffer.getvalue()


def _torchscript_from_bytes(data: bytes, origin: str) -> nn.Module:
    """A TorchScript module from bytes (TorchScript archives are read by a restricted loader, never pickle)."""
    try:
        return torch.jit.load(io.BytesIO(bytes(data)), map_location="cpu")
    except Exception as exc:
        raise ValueError(
            f"{origin}: embedded encoder is not a TorchScript module ({type(exc).__name__}); pickled modules are "
            "not loaded (they could run code) - save the encoder with torch.jit.save and retrain"
        ) from None


# Recipes a state-dict file (``file:PATH`` holding {"recipe", "state_dict"}) may name.
STATE_DICT_RECIPES = ("resnet", "vit-config", "vit-preset")


def _load_file_module(path: str) -> tuple[nn.Module, dict[str, Any]]:
    """``file:PATH`` -> (module, recipe): a TorchScript module, or a recipe-plus-state-dict file."""
    from macronav.models.checkpoint import check_checkpoint_file, read_checkpoint  # noqa: PLC0415

    check_checkpoint_file(path, "encoder file")  # regular, bounded: never a FIFO, a device or a huge file
    try:
        return torch.jit.load(path, map_location="cpu"), {"kind": "torchscript"}
    except Exception:  # not a TorchScript archive: maybe a state-dict file (read weights-only below)
        pass
    try:
        data = read_checkpoint(path)
    except ValueError as exc:
        raise ValueError(
            f"{path}: not a TorchScript module nor a weights-only state-dict file ({exc}); pickled nn.Module "
            "files are refused because loading them can run code"
        ) from None
    recipe, state = data.get("recipe"), data.get("state_dict")
    if not isinstance(recipe, dict) or recipe.get("kind") not in STATE_DICT_RECIPES or not isinstance(state, dict):
        raise ValueError(
            f"{path}: a state-dict encoder file must hold {{'recipe': {{'kind': one of {STATE_DICT_RECIPES}, ...}}, "
            "'state_dict': {...}}"
        )
    module = _encoder_from_recipe(recipe, path)
    try:
        module.load_state_dict(state)
    except (RuntimeError, TypeError, ValueError) as exc:
        raise ValueError(f"{path}: state_dict does not match its recipe {recipe} ({exc})") from None
    return module, dict(recipe)


def _probe(module: nn.Module, context_size: int, name: str) -> tuple[int, int]:
    was_training = module.training
    module.eval()
    with torch.no_grad():
        out = module(torch.zeros(1, 1, context_size, context_size))
    module.train(was_training)
    if not isinstance(out, torch.Tensor) or out.ndim != 3 or out.shape[0] != 1:
        shape = tuple(out.shape) if isinstance(out, torch.Tensor) else type(out).__name__
        raise ValueError(f"encoder {name} must map (B, 1, S, S) to (B, N, C) tokens; got {shape}")
    return int(out.shape[1]), int(out.shape[2])


def build_context_branch(
    spec: str | EncoderSpec, *, preset: str, context_size: int, freeze: bool = False
) -> ContextBranch | None:
    """Build the encoder named by ``spec`` for context maps of side ``context_size``; ``None`` for ``"none"``.

    preset: ``"small"`` or ``"paper"``, the ViT size for ``vit-scratch``. freeze: keep encoder weights fixed.
    Raises ``ValueError`` for a bad spec or when the encoder's input size differs from ``context_size``.
    """
    parsed = parse_encoder_spec(spec) if isinstance(spec, str) else spec
    kind, path = parsed.kind, parsed.path
    if kind == "none":
        return None
    if kind in ("resnet18", "resnet34"):
        depth = int(kind[len("resnet"):])
        encoder = ResNetTokens(depth, context_size)
        if path is None:
            label = f"{kind} (random init)"
        else:
            encoder.load_imagenet(path)
            label = f"{kind} (ImageNet weights from {path})"
        recipe = {"kind": "resnet", "depth": depth, "input_size": context_size}
        out_dim = encoder.out_dim
    elif kind in ("ssl", "vit-scratch"):
        from macronav import models

        if kind == "ssl":
            encoder = models.load_encoder(path)
            label = f"ViT pre-trained with SSL ({path})"
        else:
            encoder = models.build_encoder(preset)
            label = f"ViT {preset} preset (random init)"
        input_size = getattr(encoder, "input_size", context_size)
        if input_size != context_size:
            raise ValueError(
                f"encoder {parsed} expects {input_size} px context maps, the environment renders {context_size} px"
            )
        recipe = _vit_recipe(encoder, preset)
        out_dim = int(encoder.out_dim)
    elif kind == "file":
        encoder, recipe = _load_file_module(path)
        _, out_dim = _probe(encoder, context_size, str(parsed))
        label = f"local encoder file {path}"
    else:  # pragma: no cover - parse_encoder_spec guarantees the kind
        raise AssertionError(kind)
    if freeze:
        label += ", frozen"
    return ContextBranch(encoder, spec=str(parsed), label=label, recipe=recipe, out_dim=out_dim, frozen=freeze)


def branch_metadata(branch: ContextBranch | None) -> dict[str, Any] | None:
    """What a checkpoint stores to rebuild ``branch`` (weights go in the state dict separately)."""
    if branch is None:
        return None
    meta = {
        "spec": branch.spec,
        "label": branch.label,
        "recipe": branch.recipe,
        "out_dim": branch.out_dim,
        "frozen": branch.frozen,
    }
    if branch.recipe["kind"] == "torchscript":  # the code travels as TorchScript bytes, the weights in the state dict
        meta["torchscript"] = _torchscript_bytes(branch.encoder)
    return meta


def rebuild_context_branch(meta: dict[str, Any] | None) -> ContextBranch | None:
    """Inverse of :func:`branch_metadata`: the same architecture, weights still to be loaded."""
    if meta is None:
        return None
    recipe = meta["recipe"]
    kind = recipe["kind"]
    if kind == "torchscript":
        encoder: nn.Module = _torchscript_from_bytes(meta["torchscript"], meta.get("spec", "checkpoint"))
    elif kind == "module-bytes":  # older checkpoints: accepted only when the bytes are TorchScript
        encoder = _torchscript_from_bytes(meta["module_bytes"], meta.get("spec", "checkpoint"))
    else:
        encoder = _encoder_from_recipe(recipe, meta.get("spec", "checkpoint"))
    return ContextBranch(
        encoder, spec=meta["spec"], label=meta["label"], recipe=recipe, out_dim=meta["out_dim"], frozen=meta["frozen"]
    )


def _encoder_from_recipe(recipe: dict[str, Any], origin: str) -> nn.Module:
    """The architecture a ``resnet`` / ``vit-config`` / ``vit-preset`` recipe names, weights still random."""
    kind = recipe.get("kind")
    try:
        if kind == "resnet":
            return ResNetTokens(int(recipe["depth"]), int(recipe["input_size"]))
        if kind in ("vit-config", "vit-preset"):
            from macronav import models  # noqa: PLC0415

            if kind == "vit-config":
                return _build_vit_from_config(models, recipe["config"])
            return models.build_encoder(recipe["preset"])
    except (KeyError, TypeError) as exc:
        raise ValueError(f"{origin}: encoder recipe {recipe!r} is incomplete ({exc!r})") from None
    raise ValueError(f"{origin}: unknown encoder recipe kind {kind!r}")


def _build_vit_from_config(models: Any, config: dict[str, Any]) -> nn.Module:
    """The ViT of a stored ``EncoderConfig`` dict (``macronav.models.ContextEncoder``), weights still random."""
    return models.ContextEncoder(models.EncoderConfig.from_dict(config))
