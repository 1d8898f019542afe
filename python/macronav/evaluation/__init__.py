"""Evaluation: run policies on deterministic episode lists and report SR and SPL (docs/method.md §9).

- :mod:`macronav.evaluation.runner`: ``evaluate(EvalOptions)`` plays the episodes in parallel worker processes
  through the one episode loop (``macronav.envs.episode.run_episode``) and writes summaries, per-episode CSVs and
  trajectory images;
- :mod:`macronav.evaluation.metrics`: SR, SPL and their tables; :mod:`macronav.evaluation.report`: paired
  comparisons of evaluation folders;
- :mod:`macronav.evaluation.policies`: policies by name (baselines, ``checkpoint:PATH``, ``onnx:DIR``);
- :mod:`macronav.evaluation.cli` and :mod:`macronav.evaluation.demo`: ``macronav eval`` and ``macronav demo``.
"""
