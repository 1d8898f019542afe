"""Discrete SAC training of the context-aware navigation policy (SPEC §7-8).

- :mod:`macronav.rl.sac`: networks wrapper (:class:`PolicyModel`), losses and updates (:class:`SACLearner`).
- :mod:`macronav.rl.replay`: episode replay sampled as LSTM windows with burn-in.
- :mod:`macronav.rl.rollout`: rollout workers; inline, local-process and Ray backends.
- :mod:`macronav.rl.trainer`: the training loop, validation, logs and checkpoints.
- :mod:`macronav.rl.agent`: :func:`load_policy` for ``macronav eval --policy checkpoint:PATH``.
- :mod:`macronav.rl.cli`: ``macronav train``.
"""
