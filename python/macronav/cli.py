"""The ``macronav`` command line. Each subcommand lives in its own module, imported only when used,
so ``macronav maps ...`` never pays for importing PyTorch."""

from __future__ import annotations

import argparse
import importlib
import sys

# name -> (module, one-line help). Each module defines add_arguments(parser) and run(args) -> int.
COMMANDS: dict[str, tuple[str, str]] = {
    "maps": ("macronav.maps.cli", "generate, show and summarise maps"),
    "episodes": ("macronav.maps.episodes_cli", "make deterministic episode lists by difficulty"),
    "demo": ("macronav.evaluation.demo", "run the main job on built-in defaults"),
    "eval": ("macronav.evaluation.cli", "evaluate a policy: SR and SPL per level"),
    "ssl-data": ("macronav.ssl.data_cli", "write context-map shards for pre-training"),
    "pretrain": ("macronav.ssl.pretrain_cli", "pre-train the context encoder (SPM, FOV, MAE)"),
    "train": ("macronav.rl.cli", "train the policy with discrete SAC"),
    "export": ("macronav.deploy.export", "export a trained policy to ONNX for the onboard planner"),
    "ros": ("macronav.deploy.ros_node", "run the planner as a ROS 2 node (needs the [ros] extra)"),
}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="macronav", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    for name, (_, text) in COMMANDS.items():
        sub.add_parser(name, help=text, add_help=False)
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] not in COMMANDS:
        parser.parse_args(argv)  # prints usage or the error and exits
        return 2
    # Imported only now, so one subcommand's heavy (or broken) imports never affect another.
    module = importlib.import_module(COMMANDS[argv[0]][0])
    cmd_parser = argparse.ArgumentParser(prog=f"macronav {argv[0]}", description=COMMANDS[argv[0]][1])
    module.add_arguments(cmd_parser)
    args = cmd_parser.parse_args(argv[1:])
    return int(module.run(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
