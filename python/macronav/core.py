"""The C++ map core, re-exported from the compiled extension ``macronav._core``.

Conventions (docs/method.md §2): grids are int8, C-contiguous ``(H, W)``, ``UNKNOWN = -1``, ``FREE = 0``,
``OCCUPIED = 100``; a cell is free for ``0 <= v < 25`` and occupied for ``v >= 65``. Points are float64
``(x, y)`` in cell units; cell ``(row, col)`` covers ``[col, col+1) x [row, row+1)``.
"""

import numpy as np

from macronav._core import *  # noqa: F401,F403
from macronav._core import FREE_THRESHOLD, OCCUPIED_THRESHOLD, __version__  # noqa: F401


def free_mask(grid: np.ndarray) -> np.ndarray:
    """Known-free cells of an occupancy grid: ``0 <= v < FREE_THRESHOLD`` (a bool array of its shape)."""
    return (grid >= 0) & (grid < FREE_THRESHOLD)


def occupied_mask(grid: np.ndarray) -> np.ndarray:
    """Occupied cells of an occupancy grid: ``v >= OCCUPIED_THRESHOLD`` (a bool array of its shape)."""
    return grid >= OCCUPIED_THRESHOLD
