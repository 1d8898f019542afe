"""Neural network models: the ViT context encoder (``encoder``) and, beside it, the policy networks.

``build_encoder(preset, **overrides)`` makes a :class:`ContextEncoder` mapping ``(B, 1, S, S)`` context maps to
``(B, N, d)`` tokens; ``load_encoder(path)`` loads one from a pre-training checkpoint by itself.
"""

from macronav.models.encoder import (
    PRESETS,
    ContextEncoder,
    EncoderConfig,
    build_encoder,
    load_encoder,
    paper_config,
    save_encoder,
    small_config,
)

__all__ = [
    "PRESETS",
    "ContextEncoder",
    "EncoderConfig",
    "build_encoder",
    "load_encoder",
    "paper_config",
    "save_encoder",
    "small_config",
]
