"""``python -m macronav.bench SUITE [options]``; each suite is a module ``macronav.bench.<suite>`` with main(argv)."""

from __future__ import annotations

import importlib
import sys

SUITES = {"core": "macronav.bench.core", "env": "macronav.bench.env", "ssl": "macronav.bench.ssl",
          "decide": "macronav.bench.decide", "train": "macronav.bench.train"}


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] not in SUITES:
        print(f"usage: python -m macronav.bench {{{','.join(SUITES)}}} [options]", file=sys.stderr)
        return 2
    return int(importlib.import_module(SUITES[argv[0]]).main(argv[1:]) or 0)


if __name__ == "__main__":
    sys.exit(main())
