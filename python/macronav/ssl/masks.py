"""Mask generators of the three self-supervised tasks (paper §III-B, docs/method.md §6), on a row-major patch grid.

Patch ``i`` sits at row ``i // grid_w`` and column ``i % grid_w``. All generators take a
``numpy.random.Generator`` so that masks are reproducible from a seed. ``True`` means masked.

- :func:`spm`: Stochastic Path Masking, an 8-neighbour random walk of ``T = floor(rho * N)`` steps from a random
  patch that keeps its direction with probability ``smoothness`` and never leaves the grid.
- :func:`fov`: a random centre patch; patches within ``r_fov = sqrt(rho_fov N / pi)`` (patch units, centre to
  centre) are visible, those in ``(r_fov, r_exp]`` with ``r_exp = sqrt((rho_fov + rho_expand) N / pi)`` are masked
  and predicted, the rest are dropped.
- :func:`mae`: ``floor(ratio * n)`` patches chosen uniformly (argsort of uniform noise).

Batched variants draw per-sample parameters and centres (never one centre for the whole batch).
"""

from __future__ import annotations

import math

import numpy as np

# The 8 neighbour steps (d_row, d_col), in a fixed order.
DIRECTIONS = np.array([(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)], dtype=np.int64)


def _check_grid(grid_h: int, grid_w: int) -> None:
    for name, v in (("grid_h", grid_h), ("grid_w", grid_w)):
        if not isinstance(v, (int, np.integer)) or isinstance(v, bool) or v <= 0:
            raise ValueError(f"{name} must be a positive integer, got {v!r}")


def _check_unit(name: str, v: float, low_open: bool = False, high_open: bool = False) -> float:
    v = float(v)
    lo_ok = v > 0 if low_open else v >= 0
    hi_ok = v < 1 if high_open else v <= 1
    if not (math.isfinite(v) and lo_ok and hi_ok):
        lo, hi = ("(" if low_open else "["), (")" if high_open else "]")
        raise ValueError(f"{name} must lie in {lo}0, 1{hi}, got {v!r}")
    return v


def _check_range(name: str, rng_pair: tuple[float, float], low_open: bool, high_open: bool) -> tuple[float, float]:
    if len(rng_pair) != 2:
        raise ValueError(f"{name} must be a (low, high) pair, got {rng_pair!r}")
    lo = _check_unit(f"{name}[0]", rng_pair[0], low_open, high_open)
    hi = _check_unit(f"{name}[1]", rng_pair[1], low_open, high_open)
    if lo > hi:
        raise ValueError(f"{name} must have low <= high, got {rng_pair!r}")
    return lo, hi


def spm_steps(n: int, rho: float) -> int:
    """Walk length ``T = floor(rho * N)`` (a tiny epsilon guards ``0.3 * 10 = 2.9999...``)."""
    return int(math.floor(rho * n + 1e-9))


def spm_walks(
    grid_h: int, grid_w: int, rho: np.ndarray, smoothness: np.ndarray, generator: np.random.Generator
) -> list[np.ndarray]:
    """Random walks for ``B`` samples at once; see :func:`_spm_paths`: walk ``b`` is an int array ``(T_b + 1, 2)``."""
    path, steps = _spm_paths(grid_h, grid_w, rho, smoothness, generator)
    return [path[: steps[i] + 1, i] for i in range(path.shape[1])]


def _spm_paths(
    grid_h: int, grid_w: int, rho: np.ndarray, smoothness: np.ndarray, generator: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """All ``B`` walks as one array: ``(path (T_max + 1, B, 2) of (row, col), steps (B,))``; walk ``b`` is
    ``path[: steps[b] + 1, b]`` (rows past it are the walk continued, unused).

    ``rho (B,)`` and ``smoothness (B,)`` are per-sample. Each step keeps the previous direction with probability
    ``smoothness``, else draws one of the 8 directions uniformly; a direction that would leave the grid is replaced
    by one drawn uniformly among those that stay inside (so every step moves to an 8-neighbour inside the grid).
    """
    _check_grid(grid_h, grid_w)
    rho = np.asarray(rho, dtype=np.float64).reshape(-1)
    smoothness = np.asarray(smoothness, dtype=np.float64).reshape(-1)
    if rho.shape != smoothness.shape:
        raise ValueError(f"rho and smoothness must have the same length, got {rho.shape} and {smoothness.shape}")
    for r in rho:
        _check_unit("rho", r, low_open=False, high_open=True)
    for s in smoothness:
        _check_unit("smoothness", s)
    if grid_h == 1 and grid_w == 1 and np.any(rho * grid_h * grid_w >= 1):
        raise ValueError("a 1 x 1 patch grid has no neighbour to walk to")
    b = rho.shape[0]
    n = grid_h * grid_w
    steps = np.array([spm_steps(n, r) for r in rho], dtype=np.int64)
    t_max = int(steps.max(initial=0))
    pos = np.stack([generator.integers(0, grid_h, size=b), generator.integers(0, grid_w, size=b)], axis=1)
    direction = generator.integers(0, 8, size=b)
    path = np.empty((t_max + 1, b, 2), dtype=np.int64)
    path[0] = pos
    for t in range(1, t_max + 1):
        keep = generator.random(b) < smoothness
        direction = np.where(keep, direction, generator.integers(0, 8, size=b))
        nxt = pos[:, None, :] + DIRECTIONS[None, :, :]  # (B, 8, 2)
        inside = (nxt[..., 0] >= 0) & (nxt[..., 0] < grid_h) & (nxt[..., 1] >= 0) & (nxt[..., 1] < grid_w)
        bad = ~inside[np.arange(b), direction]
        if bad.any():
            # Uniform choice among the in-grid directions: random keys, -inf where outside, argmax.
            keys = np.where(inside[bad], generator.random((int(bad.sum()), 8)), -1.0)
            direction[bad] = np.argmax(keys, axis=1)
        pos = nxt[np.arange(b), direction]
        path[t] = pos
    return path, steps


def spm_batch(
    batch: int,
    grid_h: int,
    grid_w: int,
    rho_range: tuple[float, float],
    smoothness_range: tuple[float, float],
    generator: np.random.Generator,
) -> np.ndarray:
    """SPM masks ``bool (B, N)`` with ``rho`` and ``s`` drawn uniformly per sample from their ranges."""
    lo, hi = _check_range("rho_range", rho_range, False, True)
    s_lo, s_hi = _check_range("smoothness_range", smoothness_range, False, False)
    rho = generator.uniform(lo, hi, size=batch)
    smooth = generator.uniform(s_lo, s_hi, size=batch)
    masks = np.zeros((batch, grid_h * grid_w), dtype=bool)
    path, steps = _spm_paths(grid_h, grid_w, rho, smooth, generator)
    t, b = np.nonzero(np.arange(path.shape[0])[:, None] <= steps[None, :])  # one scatter for the whole batch
    masks[b, path[t, b, 0] * grid_w + path[t, b, 1]] = True
    return masks


def spm(grid_h: int, grid_w: int, rho: float, smoothness: float, generator: np.random.Generator) -> np.ndarray:
    """One SPM mask ``bool (N,)``: the patches visited by a ``floor(rho N)``-step walk (see :func:`spm_walks`)."""
    walk = spm_walks(grid_h, grid_w, np.array([rho]), np.array([smoothness]), generator)[0]
    mask = np.zeros(grid_h * grid_w, dtype=bool)
    mask[walk[:, 0] * grid_w + walk[:, 1]] = True
    return mask


def fov_radii(n: int, rho_fov: float, rho_expand: float) -> tuple[float, float]:
    """``(r_fov, r_exp) = (sqrt(rho_fov N / pi), sqrt((rho_fov + rho_expand) N / pi))`` in patch units."""
    return math.sqrt(rho_fov * n / math.pi), math.sqrt((rho_fov + rho_expand) * n / math.pi)


def fov_from_centres(
    grid_h: int, grid_w: int, centres: np.ndarray, rho_fov: float, rho_expand: float
) -> tuple[np.ndarray, np.ndarray]:
    """FOV masks for given centre patches ``centres (B, 2)`` (row, col): ``(visible (B, N), predict (B, N))``."""
    _check_grid(grid_h, grid_w)
    _check_unit("rho_fov", rho_fov, low_open=True)
    if not (math.isfinite(float(rho_expand)) and rho_expand > 0):
        raise ValueError(f"rho_expand must be positive, got {rho_expand!r}")
    r_fov, r_exp = fov_radii(grid_h * grid_w, rho_fov, rho_expand)
    rows, cols = np.divmod(np.arange(grid_h * grid_w), grid_w)
    centres = np.asarray(centres, dtype=np.float64).reshape(-1, 2)
    dist = np.hypot(rows[None, :] - centres[:, :1], cols[None, :] - centres[:, 1:])
    visible = dist <= r_fov + 1e-9
    predict = (dist <= r_exp + 1e-9) & ~visible
    return visible, predict


def fov_batch(
    batch: int, grid_h: int, grid_w: int, rho_fov: float, rho_expand: float, generator: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """FOV masks with one uniformly drawn centre patch per sample: ``(visible (B, N), predict (B, N))``."""
    _check_grid(grid_h, grid_w)
    centres = np.stack([generator.integers(0, grid_h, size=batch), generator.integers(0, grid_w, size=batch)], axis=1)
    return fov_from_centres(grid_h, grid_w, centres, rho_fov, rho_expand)


def fov(
    grid_h: int, grid_w: int, rho_fov: float, rho_expand: float, generator: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """One FOV mask pair ``(visible bool (N,), predict bool (N,))`` around a random centre patch."""
    visible, predict = fov_batch(1, grid_h, grid_w, rho_fov, rho_expand, generator)
    return visible[0], predict[0]


def mae_count(n: int, ratio: float) -> int:
    """Number of masked patches, ``floor(ratio * n)``."""
    return int(math.floor(ratio * n + 1e-9))


def mae_batch(batch: int, n: int, ratio: float, generator: np.random.Generator) -> np.ndarray:
    """MAE masks ``bool (B, N)``: per sample, the ``floor(ratio N)`` patches with the smallest uniform noise."""
    if not isinstance(n, (int, np.integer)) or n <= 0:
        raise ValueError(f"n must be a positive integer, got {n!r}")
    _check_unit("ratio", ratio, high_open=True)
    order = np.argsort(generator.random((batch, n)), axis=1)
    masks = np.zeros((batch, n), dtype=bool)
    np.put_along_axis(masks, order[:, : mae_count(n, ratio)], True, axis=1)
    return masks


def mae(n: int, ratio: float, generator: np.random.Generator) -> np.ndarray:
    """One MAE mask ``bool (N,)`` with exactly ``floor(ratio N)`` masked patches, uniformly chosen."""
    return mae_batch(1, n, ratio, generator)[0]
