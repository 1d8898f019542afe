"""The package, the extension and the command line hang together."""

import subprocess
import sys

import numpy as np
import pytest
import macronav
import macronav.core as core
from macronav import cli


def test_version_matches_extension():
    # One source: project(VERSION) in CMakeLists.txt, read by CMake (version.hpp) and by the build backend.
    from importlib.metadata import version

    assert macronav.__version__ == core.__version__ == version("macronav")


def test_occupancy_constants_follow_ros_convention():
    assert (core.UNKNOWN, core.FREE, core.OCCUPIED) == (-1, 0, 100)
    assert (core.FREE_THRESHOLD, core.OCCUPIED_THRESHOLD) == (25, 65)
    values = np.arange(-1, 101, dtype=np.int8)
    assert values[core.free_mask(values)].tolist() == list(range(0, 25))
    assert values[core.occupied_mask(values)].tolist() == list(range(65, 101))


def test_cli_lists_its_commands(capsys):
    try:
        cli.main(["--help"])
    except SystemExit as e:
        assert e.code == 0
    out = capsys.readouterr().out
    for name in cli.COMMANDS:
        assert name in out


def test_cli_rejects_unknown_command():
    proc = subprocess.run([sys.executable, "-m", "macronav.cli", "no-such-command"], capture_output=True, text=True)
    assert proc.returncode == 2
    assert "invalid choice" in proc.stderr


def test_bench_entry_rejects_unknown_suite():
    proc = subprocess.run([sys.executable, "-m", "macronav.bench", "nope"], capture_output=True, text=True)
    assert proc.returncode == 2
    assert "usage" in proc.stderr


@pytest.mark.parametrize("args,named", [
    (["--steps", "0"], "--steps"),
    (["--map-size", "3x"], "--map-size"),
    (["--map-size", "5x5"], "--map-size"),
    (["--features", "rich"], "--features"),
])
def test_bench_env_rejects_bad_arguments_by_name(args, named):
    proc = subprocess.run([sys.executable, "-m", "macronav.bench", "env", *args], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 2
    assert named in proc.stderr and "Traceback" not in proc.stderr


def test_bench_env_times_the_extended_features():
    proc = subprocess.run([sys.executable, "-m", "macronav.bench", "env", "--steps", "5", "--features", "extended"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "extended features, 5 steps" in proc.stdout
    assert "| features |" in proc.stdout  # the stage that computes the cost-to-go prior


def test_every_cli_command_module_exposes_the_protocol():
    import importlib

    for name, (module, _) in cli.COMMANDS.items():
        mod = importlib.import_module(module)
        assert callable(mod.add_arguments) and callable(mod.run), name
