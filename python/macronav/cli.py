"""The ``macronav`` command line. Each subcommand lives in its own module, imported only when used,
so ``macronav maps ...`` never pays for importing PyTorch.

Exit codes: 0 success; 2 a usage or input error (bad argument, missing or invalid file, a policy that does not load,
an evaluation worker that failed), printed as one line ``macronav: error: ...`` on stderr; 130 interrupted.
Any other exit with a traceback is a bug. ``MACRONAV_TRACEBACK=1`` shows the traceback of input errors too.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

# name -> (module, one-line help). Each module defines add_arguments(parser) and run(args) -> int.
COMMANDS: dict[str, tuple[str, str]] = {
    "maps": ("macronav.maps.cli", "generate, show and summarise maps"),
    "episodes": ("macronav.maps.episodes_cli", "make deterministic episode lists by difficulty"),
    "demo": ("macronav.evaluation.demo", "run the main job on built-in defaults"),
    "eval": ("macronav.evaluation.cli", "evaluate a policy: SR and SPL per level"),
    "ssl-data": ("macronav.ssl.data_cli", "write context-map shards for pre-training"),
    "pretrain": ("macronav.ssl.pretrain_cli", "pre-train the context encoder (SPM, FOV, MAE)"),
    "probe": ("macronav.ssl.probe", "linear probes of frozen context tokens: map completion, dead ends"),
    "train": ("macronav.rl.cli", "train the policy with discrete SAC, PPO or TD3 (--algo)"),
    "diagnose": ("macronav.evaluation.diagnose", "does a trained policy use its map, features and memory?"),
    "export": ("macronav.deploy.export", "export a trained policy to ONNX for the onboard planner"),
    "ros": ("macronav.deploy.ros_node", "run the planner as a ROS 2 node (needs the [ros] extra)"),
}


# Smallest accepted value of each integer option, per command (negative counts are errors, never a silent no-op).
INT_MINIMUMS: dict[str, dict[str, int]] = {
    "maps": {"count": 1, "width": 1, "height": 1, "scale": 1, "scans": 1, "limit": 0, "episode": 0, "seed": 0},
    "episodes": {"n": 1, "width": 1, "height": 1, "pairs_per_map": 1, "seed": 0},
    "demo": {"episodes": 1, "workers": 1, "seed": 0},
    "eval": {"workers": 1, "limit": 0, "pngs": 0, "gif": -1, "seed": 0},
    "ssl-data": {"n": 1, "n_val": 0, "size": 1, "window_cells": 1, "trajectories_per_map": 1,
                 "snapshots_per_trajectory": 1, "shard_size": 1, "workers": 1, "seed": 0},
    "pretrain": {"steps": 1, "batch_size": 1, "warmup_steps": 0, "threads": 0, "val_every": 0, "ckpt_every": 0,
                 "val_samples": 1, "seed": 0},
    "diagnose": {"limit": 0, "seed": 0},
    "export": {"check": 0},
    "train": {"total_steps": 1, "workers": 0, "envs_per_worker": 1, "steps_per_round": 1, "val_episodes": 0,
              "eval_every": 0, "checkpoint_every": 0, "learner_threads": 1, "batch_size": 1, "seq_len": 1,
              "burn_in": 0, "n_step": 1, "replay_capacity": 1, "learning_starts": 0, "token_pool": 1,
              "target_copy_every": 0, "seed": 0},
}

# Largest accepted value of the options that start processes or threads (`--workers 100000` would fork until the
# machine stops answering; the bound is far above any real machine's cores),
MAX_PROCESSES = 256
# and of the counts of files or episodes a command writes: a typo such as `--count 99999999999` would fill the disk.
MAX_OUTPUTS = 1 << 24
INT_MAXIMUMS: dict[str, dict[str, int]] = {
    "maps": {"count": MAX_OUTPUTS},
    "episodes": {"n": MAX_OUTPUTS, "pairs_per_map": MAX_OUTPUTS},
    "demo": {"workers": MAX_PROCESSES, "episodes": MAX_OUTPUTS},
    "eval": {"workers": MAX_PROCESSES},
    "ssl-data": {"workers": MAX_PROCESSES, "n": MAX_OUTPUTS, "n_val": MAX_OUTPUTS},
    "pretrain": {"threads": MAX_PROCESSES},
    "train": {"workers": MAX_PROCESSES, "envs_per_worker": MAX_PROCESSES, "learner_threads": MAX_PROCESSES},
}

# Exceptions that mean "bad input", not "bug": one line and exit 2. (MapFileError and JSON errors are ValueErrors;
# a missing, unreadable or wrong-kind file is an OSError, as is the evaluation's EvaluationError, a failed or dead
# worker process; an ImportError is a missing optional dependency such as onnxruntime.)
USER_ERRORS: tuple[type[BaseException], ...] = (ValueError, OSError, MemoryError, ImportError)


class _UsageError(Exception):
    """A command-line syntax error (from argparse), reported by main like any input error."""


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error: ``macronav: error: macronav eval: ... (see macronav eval --help)``."""

    def error(self, message: str):  # noqa: ANN201 - NoReturn
        raise _UsageError(f"{self.prog}: {message} (see {self.prog} --help)")


def print_error(message: str) -> int:
    """Prints ``macronav: error: MESSAGE`` as one line on stderr (after closing progress bars); returns 2."""
    message = " ".join(str(message).split())  # one line, however the message was built
    tqdm = sys.modules.get("tqdm")
    if tqdm is not None:  # end a progress bar's line first, so the error starts a line of its own
        for bar in list(getattr(tqdm.tqdm, "_instances", ())):
            bar.close()
    print(f"macronav: error: {message}", file=sys.stderr)
    return 2


def _check_ints(command: str, args: argparse.Namespace) -> None:
    for table, rule in ((INT_MINIMUMS, ">="), (INT_MAXIMUMS, "<=")):
        for dest, bound in table.get(command, {}).items():
            value = getattr(args, dest, None)
            if isinstance(value, int) and not isinstance(value, bool) and (
                    value < bound if rule == ">=" else value > bound):
                raise ValueError(f"--{dest.replace('_', '-')} must be {rule} {bound}, got {value}")


def main(argv: list[str] | None = None) -> int:
    """Runs one subcommand; an input error prints one line ``macronav: error: ...`` and exits 2."""
    try:
        return _main(argv)
    except KeyboardInterrupt:
        print("macronav: interrupted", file=sys.stderr)
        return 130
    except SystemExit as exc:
        if isinstance(exc.code, str):  # raise SystemExit("message") in a subcommand: an input error
            return print_error(exc.code)
        raise
    except _UsageError as exc:
        return print_error(str(exc))
    except Exception as exc:
        if not isinstance(exc, USER_ERRORS) or os.environ.get("MACRONAV_TRACEBACK"):
            raise
        text = str(exc) or type(exc).__name__
        if isinstance(exc, OSError) and exc.filename is not None and exc.strerror:  # "[Errno 2] ...: 'x'" -> "x: ..."
            text = f"{exc.filename}: {exc.strerror}"
            if isinstance(exc, FileExistsError):  # mkdir(exist_ok=True) on a path that is a file
                text = f"{exc.filename}: exists and is not a folder"
        return print_error(text)


def _main(argv: list[str] | None) -> int:
    parser = _Parser(prog="macronav", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    for name, (_, text) in COMMANDS.items():
        sub.add_parser(name, help=text, add_help=False)
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] not in COMMANDS:
        parser.parse_args(argv)  # --help exits 0; anything else is a _UsageError
        return 2
    # Imported only now, so one subcommand's heavy (or broken) imports never affect another.
    module = importlib.import_module(COMMANDS[argv[0]][0])
    cmd_parser = _Parser(prog=f"macronav {argv[0]}", description=COMMANDS[argv[0]][1])
    module.add_arguments(cmd_parser)
    args = cmd_parser.parse_args(argv[1:])
    _check_ints(argv[0], args)
    return int(module.run(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
