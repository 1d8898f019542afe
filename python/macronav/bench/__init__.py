"""Benchmarks that time MacroNav against peers in the same run: ``python -m macronav.bench core|env|ssl``."""
