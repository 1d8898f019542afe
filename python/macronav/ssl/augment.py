"""Augmentations that keep occupancy semantics: the 8 flips/90-degree rotations, and sensor-like input noise.

Rotations are exact 90-degree turns of a square map, so no pixel is ever filled in (no fake obstacles). Noise is
applied to the encoder input only, never to the target:

- beam dropout: a few known pixels fall back to unknown (0), as missed returns leave cells unobserved;
- range jitter: small Gaussian noise on known pixels, as wall cells land one cell early or late and the area
  resampling then shifts pixel means. Values stay in [-1, 1] (clipped to [-1, 1], never to [0, 1]).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class NoiseConfig:
    """Input noise, each kind applied to a sample with its own probability.

    Attributes:
        dropout_p: probability that a sample gets beam dropout.
        dropout_fraction: fraction of its known pixels set to unknown (0).
        jitter_p: probability that a sample gets range jitter.
        jitter_sigma: standard deviation of the jitter on known pixels.
    """

    dropout_p: float = 0.3
    dropout_fraction: float = 0.03
    jitter_p: float = 0.3
    jitter_sigma: float = 0.1


def dihedral(maps: np.ndarray, codes: np.ndarray) -> np.ndarray:
    """Apply one of the 8 symmetries of the square to each map: ``maps (B, S, S)``, ``codes (B,)`` in 0..7.

    Code ``c``: rotate by ``(c % 4) * 90`` degrees, then transpose when ``c >= 4``.
    """
    codes = np.asarray(codes, dtype=np.int64).reshape(-1)
    out = np.empty_like(maps)
    for c in np.unique(codes):  # one strided copy per symmetry present, not one per sample
        sel = np.flatnonzero(codes == c)
        m = np.rot90(maps[sel], k=int(c) % 4, axes=(1, 2))
        out[sel] = m.transpose(0, 2, 1) if c >= 4 else m
    return out


def sensor_noise(maps: np.ndarray, config: NoiseConfig, generator: np.random.Generator) -> np.ndarray:
    """Noisy copy of float maps ``(B, S, S)`` in [-1, 1]; unknown pixels (0) stay unknown."""
    out = maps.astype(np.float32, copy=True)
    b = out.shape[0]
    known = out != 0
    drop = generator.random(b) < config.dropout_p
    if drop.any():
        hit = generator.random(out[drop].shape, dtype=np.float32) < config.dropout_fraction
        sub = out[drop]
        sub[hit & known[drop]] = 0.0
        out[drop] = sub
    jitter = generator.random(b) < config.jitter_p
    if jitter.any():
        sub = out[jitter]
        noise = generator.standard_normal(size=sub.shape, dtype=np.float32)
        noise *= np.float32(config.jitter_sigma)
        sub = np.where(sub != 0, np.clip(sub + noise, -1.0, 1.0), 0.0).astype(np.float32)
        out[jitter] = sub
    return out
