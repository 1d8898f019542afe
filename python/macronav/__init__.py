"""MacroNav: learning-based robot navigation in unknown environments.

The performance-critical map operations live in the C++ core (``macronav.core``); this package adds
map files, the Gymnasium environment, the context encoder, the policy and its training.
"""

from macronav._core import __version__

ENV_ID = "macronav/Nav-v0"


def _register_env() -> None:
    """Register ``macronav/Nav-v0`` with Gymnasium on ``import macronav``, as Gymnasium plugin packages do (the entry
    point is a string: the environment module is imported only by ``gym.make``)."""
    try:
        import gymnasium as gym  # noqa: PLC0415
    except ImportError:  # pragma: no cover - gymnasium is a dependency; the map core works without it
        return
    if ENV_ID not in gym.registry:
        # the environment enforces its own step limit (truncated at NavConfig.max_steps), so no TimeLimit wrapper
        gym.register(id=ENV_ID, entry_point="macronav.envs.nav_env:NavEnv", disable_env_checker=False)


_register_env()

__all__ = ["ENV_ID", "__version__"]
