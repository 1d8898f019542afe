"""The C++ map core, re-exported from the compiled extension ``macronav._core``.

Conventions (SPEC §2): grids are int8, C-contiguous ``(H, W)``, ``UNKNOWN = -1``, ``FREE = 0``,
``OCCUPIED = 100``; a cell is free for ``0 <= v < 25`` and occupied for ``v >= 65``. Points are float64
``(x, y)`` in cell units; cell ``(row, col)`` covers ``[col, col+1) x [row, row+1)``.
"""

from macronav._core import *  # noqa: F401,F403
from macronav._core import __version__  # noqa: F401
