"""MacroNav: learning-based robot navigation in unknown environments.

The performance-critical map operations live in the C++ core (``macronav.core``); this package adds
map files, the Gymnasium environment, the context encoder, the policy and its training.
"""

from macronav._core import __version__

__all__ = ["__version__"]
