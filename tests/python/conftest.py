"""Fixtures shared by several test modules (pytest loads this file for every test under tests/python)."""

from __future__ import annotations

import importlib.util
from pathlib import Path
from types import ModuleType

import pytest
import torch

BENCHMARKS = Path(__file__).resolve().parents[2] / "benchmarks"


def load_benchmark(relative: str) -> ModuleType:
    """A benchmark script (not a package module) imported from its file, e.g. ``"learning/readout_scaling.py"``."""
    path = BENCHMARKS / relative
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def one_thread():
    """Tiny networks run far faster on one intra-op thread (measured ~10x on the shared 2-core machine).
    Modules that train or run small policies use it for all their tests:
    ``pytestmark = pytest.mark.usefixtures("one_thread")``."""
    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(previous)
