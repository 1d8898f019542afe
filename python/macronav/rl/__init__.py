"""Discrete SAC training of the context-aware navigation policy (docs/method.md §7-8).

- :mod:`macronav.rl.sac`: networks wrapper (:class:`PolicyModel`), losses and updates (:class:`SACLearner`).
- :mod:`macronav.rl.replay`: episode replay sampled as LSTM windows with burn-in.
- :mod:`macronav.rl.rollout`: rollout workers; inline, local-process and Ray backends.
- :mod:`macronav.rl.trainer`: the training loop, validation, logs and checkpoints.
- :mod:`macronav.rl.agent`: :func:`load_policy` for ``macronav eval --policy checkpoint:PATH``.
- :mod:`macronav.rl.cli`: ``macronav train``.

Design decisions the paper leaves open (see each module for details):

- Actor and twin critics share one trunk *design* (node self-attention restricted to the observed kNN edges,
  trajectory LSTM, two cross-attentions) but not weights; the critic sees exactly the policy's observation.
- One context encoder serves actor and critics and is fine-tuned through the critic loss (the actor gets detached
  tokens); a frozen encoder lets workers store its tokens in the replay buffer (``cache_tokens``) so the learner
  never runs it.
- The replay buffer keeps whole episodes and samples LSTM windows with burn-in, zero state at the window start.
- The best checkpoint is chosen by periodic greedy validation on held-out episodes (an episode list, or procedural
  seeds 900000+ while no list is shipped), never by replay reward.
"""
